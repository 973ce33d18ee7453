"""The HOAP-3 joint table, by the manual's names.

One `JointSpec` row per actuated joint: device id (thesis appendix A), axis at the manual's zero
posture (x forward, y left, z up), limits (manual table 6.4-1), average and peak torques (table
6.5-1), an estimated velocity limit and the in-plant PD gains. This table is the single source of
truth: the URDF in `models/` is written from it (`hoap_drake.robot.urdf`). One right-handed sign
convention serves both sides (e.g. leg pitch positive moves the distal segment backward, knee
flexion positive).

Derivations and findings: docs/chapter2.md#joint-table
"""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping

from hoap_drake.errors import ModelError

#: Position limits are kept this far inside the manual's mechanical limits.
LIMIT_MARGIN_DEG = 1.0


@dataclasses.dataclass(frozen=True)
class JointSpec:
    """One actuated joint of HOAP-3.

    Attributes:
      name: the manual's name, e.g. ``RLEG_JOINT3``.
      device_id: the thesis' device id (appendix A); hands share 23, head 22.
      axis: unit axis in the parent frame at the zero posture.
      manual_lower_deg, manual_upper_deg: the manual's limits (table 6.4-1), degrees.
      torque_avg, torque_peak: table 6.5-1, N m. The peak is the actuator's effort limit.
      velocity_limit: rad/s (an estimate; see docs/chapter2.md#velocity-limits).
      kp, kd: in-plant PD gains, N m/rad and N m s/rad.
    """

    name: str
    device_id: int
    axis: tuple[float, float, float]
    manual_lower_deg: float
    manual_upper_deg: float
    torque_avg: float
    torque_peak: float
    velocity_limit: float
    kp: float
    kd: float

    @property
    def lower(self) -> float:
        """Lower position limit, rad, 1 degree inside the manual's."""
        return math.radians(self.manual_lower_deg + LIMIT_MARGIN_DEG)

    @property
    def upper(self) -> float:
        """Upper position limit, rad, 1 degree inside the manual's."""
        return math.radians(self.manual_upper_deg - LIMIT_MARGIN_DEG)

    @property
    def actuator_name(self) -> str:
        return self.name + "_motor"


_X, _Y, _Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
_DC_VEL = 6.0  # rad/s, estimate for the type 2 / 3 DC motors
_RC_VEL = 5.2  # rad/s, estimate for the RC servos
# (avg, peak) torques, N m, by motor type (table 6.5-1).
_TYPE2 = (1.5, 3.0)
_TYPE3 = (2.0, 4.5)
_RC_HAND = (0.28, 0.36)
_RC_HEAD = (0.87, 1.12)
_LEG_GAINS = (200.0, 5.0)
_ARM_GAINS = (50.0, 1.0)
_RC_GAINS = (5.0, 0.1)


def _leg(side: str, first_id: int) -> list[JointSpec]:
    right = side == "R"
    rows = [
        # joint, axis, (lower, upper) right, (lower, upper) left, torques
        (1, _Z, (-91, 31), (-31, 91), _TYPE2),  # hip yaw
        (2, _X, (-31, 21), (-21, 31), _TYPE3),  # hip roll
        (3, _Y, (-82, 71), (-82, 71), _TYPE2),  # hip pitch
        (4, _Y, (-1, 130), (-1, 130), _TYPE3),  # knee
        (5, _Y, (-61, 61), (-61, 61), _TYPE3),  # ankle pitch
        (6, _X, (-25, 25), (-25, 25), _TYPE2),  # ankle roll
    ]
    out = []
    for k, axis, lim_r, lim_l, (avg, peak) in rows:
        lo, hi = lim_r if right else lim_l
        out.append(JointSpec(f"{side}LEG_JOINT{k}", first_id + k - 1, axis, lo, hi, avg, peak,
                             _DC_VEL, *_LEG_GAINS))
    return out


def _arm(side: str, first_id: int) -> list[JointSpec]:
    right = side == "R"
    rows = [
        (1, _Y, (-91, 151), (-91, 151), _TYPE2, _DC_VEL, _ARM_GAINS),  # shoulder pitch
        (2, _Z, (-96, 1), (-1, 96), _TYPE2, _DC_VEL, _ARM_GAINS),  # shoulder roll
        (3, _X, (-91, 91), (-91, 91), _TYPE2, _DC_VEL, _ARM_GAINS),  # shoulder yaw
        (4, _Y, (-115, 1), (-115, 1), _TYPE2, _DC_VEL, _ARM_GAINS),  # elbow
        (5, _Z, (-60, 60), (-60, 60), _RC_HAND, _RC_VEL, _RC_GAINS),  # fingers
        (6, _X, (-90, 90), (-90, 90), _RC_HAND, _RC_VEL, _RC_GAINS),  # hand torsion
    ]
    out = []
    for k, axis, lim_r, lim_l, (avg, peak), vel, gains in rows:
        lo, hi = lim_r if right else lim_l
        device = first_id + k - 1 if k <= 4 else 23
        out.append(JointSpec(f"{side}ARM_JOINT{k}", device, axis, lo, hi, avg, peak, vel, *gains))
    return out


JOINTS: tuple[JointSpec, ...] = tuple(
    _leg("R", 1) + _leg("L", 11) + _arm("R", 7) + _arm("L", 17)
    + [JointSpec("BODY_JOINT1", 21, _Y, -1, 90, *_TYPE3, _DC_VEL, *_LEG_GAINS)]
    + [
        JointSpec("HEAD_JOINT1", 22, _Z, -60, 60, *_RC_HEAD, _RC_VEL, *_RC_GAINS),
        JointSpec("HEAD_JOINT2", 22, _Y, -45, 15, *_RC_HEAD, _RC_VEL, *_RC_GAINS),
        JointSpec("HEAD_JOINT3", 22, _X, -15, 15, *_RC_HEAD, _RC_VEL, *_RC_GAINS),
    ]
)
"""The 28 actuated joints, legs first (right, left), then arms, waist and head."""

JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)
_BY_NAME: Mapping[str, JointSpec] = {j.name: j for j in JOINTS}


def joint(name: str) -> JointSpec:
    """Returns the row of the joint called `name` (the manual's name, e.g. ``LLEG_JOINT4``)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ModelError(
            f"unknown HOAP-3 joint {name!r}; the joints are {', '.join(JOINT_NAMES)}"
        ) from None


def leg_joint_names(side: str) -> tuple[str, ...]:
    """The six joints of the right (``"R"``) or left (``"L"``) leg, hip to ankle."""
    if side not in ("R", "L"):
        raise ModelError(f"leg side must be 'R' or 'L', got {side!r}")
    return tuple(f"{side}LEG_JOINT{k}" for k in range(1, 7))
