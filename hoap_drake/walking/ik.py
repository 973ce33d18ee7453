"""Whole-body inverse kinematics for walking: COM and sole poses -> joint angles (thesis 2.3.4).

- `leg_ik`, `leg_ik_batch`: closed-form IK of one leg (hip yaw, roll, pitch, knee, ankle pitch,
  roll) from pelvis and sole poses; exact, about 20 us per call or 1-2 us per sample batched.
  Out-of-reach soles and angles beyond the joint limits raise DataError.
- `WholeBodyIK`: the pelvis position that puts the COM on target (upper body fixed, pelvis
  level) by Newton / chord steps with an exact Jacobian, legs from `leg_ik`; 1e-9 m, about
  0.14 ms per sample along a trajectory.
- `drake_ik_reference`: the same problem for Drake's ``InverseKinematics`` (SNOPT / IPOPT), a
  check, 15-40 times slower; `hoap_drake.bench.walking.bench_ik` times the routes.

Derivations and findings: docs/chapter2.md#whole-body-inverse-kinematics
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (BodyIndex, JacobianWrtVariable, ModelInstanceIndex,
                                    world_model_instance)

from hoap_drake.errors import DataError, ModelError
from hoap_drake.robot.hoap3 import (BASE_BODY, SOLE_FRAMES, actuated_joints, complete_posture,
                                    posture)
from hoap_drake.robot.joints import joint, leg_joint_names
from hoap_drake.robot.urdf import ANKLE_TO_SOLE, HIP_OFFSET, SHANK, THIGH

__all__ = [
    "leg_ik",
    "leg_ik_batch",
    "leg_hip_position",
    "WholeBodyIK",
    "drake_ik_reference",
    "sole_pose",
]

_SIDE_NAME = {"R": "right", "L": "left"}
#: Leg reach, m (straight knee) and its lower bound.
REACH_MAX = THIGH + SHANK
REACH_MIN = abs(THIGH - SHANK)
#: Slack on the reach and the joint limits for rounding (a straight knee reads acos(1 + 1e-16)).
_REACH_SLACK = 1e-12
_LIMIT_SLACK = 1e-12
#: Newton tolerance on the COM, m (Euclidean norm of the error).
COM_TOLERANCE = 1e-9


def _check_side(side: str) -> None:
    if side not in _SIDE_NAME:
        raise ModelError(f"leg side must be 'R' or 'L', got {side!r}")


def _where(where: str) -> str:
    return f" at {where}" if where else ""


def leg_hip_position(side: str) -> np.ndarray:
    """The hip H of the leg `side` in the pelvis frame (WAIST_LINK), m."""
    _check_side(side)
    s = 1.0 if side == "L" else -1.0
    return np.array([HIP_OFFSET[0], s * HIP_OFFSET[1], HIP_OFFSET[2]])


_LIMITS = {s: (np.array([joint(n).lower for n in leg_joint_names(s)]),
               np.array([joint(n).upper for n in leg_joint_names(s)])) for s in _SIDE_NAME}


def _wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


def _leg_angles(side, p_WP, R_WP, p_WS, R_WS):
    """The closed form on stacked arrays (..., 3) and (..., 3, 3).

    Returns (q (..., 6), hip-ankle distance (...)); q holds NaN where the sole is out of reach.
    """
    p_PH = leg_hip_position(side)
    p_WH = p_WP + np.einsum("...ij,j->...i", R_WP, p_PH)
    p_WA = p_WS + R_WS[..., :, 2] * ANKLE_TO_SOLE
    r = np.einsum("...ji,...j->...i", R_WS, p_WH - p_WA)  # hip in the foot frame
    d2 = np.einsum("...i,...i->...", r, r)
    dist = np.sqrt(d2)
    c4 = (d2 - THIGH * THIGH - SHANK * SHANK) / (2.0 * THIGH * SHANK)
    ok = (dist <= REACH_MAX + _REACH_SLACK) & (dist >= REACH_MIN - _REACH_SLACK)
    c4 = np.where(ok, np.clip(c4, -1.0, 1.0), np.nan)
    q4 = np.arccos(c4)
    # Ankle roll in (-90, 90] deg (the branch inside its +-24 deg limits), so the hip may lie
    # below the ankle in the foot's frame (w_z < 0) when the ankle pitch and knee fold far.
    sign_z = np.where(r[..., 2] < 0.0, -1.0, 1.0)
    q6 = np.arctan2(sign_z * r[..., 1], sign_z * r[..., 2])
    vx = -THIGH * np.sin(q4)
    vz = SHANK + THIGH * np.cos(q4)
    q5 = _wrap(np.arctan2(vx, vz) - np.arctan2(r[..., 0], sign_z * np.hypot(r[..., 1], r[..., 2])))
    # R_hip = R_WP^T R_WS Rx(q6)^T Ry(q4 + q5)^T
    c6, s6 = np.cos(q6), np.sin(q6)
    a = q4 + q5
    ca, sa = np.cos(a), np.sin(a)
    M = np.einsum("...ji,...jk->...ik", R_WP, R_WS)
    # M Rx(-q6): columns 1, 2 mix.
    m1 = M[..., :, 1] * c6[..., None] - M[..., :, 2] * s6[..., None]
    m2 = M[..., :, 1] * s6[..., None] + M[..., :, 2] * c6[..., None]
    m0 = M[..., :, 0]
    # (...) Ry(-a): columns 0, 2 mix; column 1 unchanged.
    h0 = m0 * ca[..., None] + m2 * sa[..., None]
    h2 = -m0 * sa[..., None] + m2 * ca[..., None]
    h1 = m1
    q2 = np.arcsin(np.clip(h1[..., 2], -1.0, 1.0))
    q1 = np.arctan2(-h1[..., 0], h1[..., 1])
    q3 = np.arctan2(-h0[..., 2], h2[..., 2])
    q = np.stack([q1, q2, q3, q4, q5, q6], axis=-1)
    return q, dist


def _leg_angles_scalar(side, p_WP, R_WP, p_WS, R_WS):
    """`_leg_angles` for one sample in plain floats (about 10x faster than numpy on one sample).

    Returns (q (6,) or None where out of reach, hip-ankle distance).
    """
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = R_WP.tolist()
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = R_WS.tolist()
    hx, hy, hz = HIP_OFFSET[0], (HIP_OFFSET[1] if side == "L" else -HIP_OFFSET[1]), HIP_OFFSET[2]
    px, py, pz = p_WP.tolist()
    sx, sy, sz = p_WS.tolist()
    # hip minus ankle, world
    dx = px + a00 * hx + a01 * hy + a02 * hz - (sx + b02 * ANKLE_TO_SOLE)
    dy = py + a10 * hx + a11 * hy + a12 * hz - (sy + b12 * ANKLE_TO_SOLE)
    dz = pz + a20 * hx + a21 * hy + a22 * hz - (sz + b22 * ANKLE_TO_SOLE)
    rx = b00 * dx + b10 * dy + b20 * dz
    ry = b01 * dx + b11 * dy + b21 * dz
    rz = b02 * dx + b12 * dy + b22 * dz
    d2 = rx * rx + ry * ry + rz * rz
    dist = math.sqrt(d2)
    if not (REACH_MIN - _REACH_SLACK <= dist <= REACH_MAX + _REACH_SLACK):
        return None, dist
    c4 = min(1.0, max(-1.0, (d2 - THIGH * THIGH - SHANK * SHANK) / (2.0 * THIGH * SHANK)))
    q4 = math.acos(c4)
    sign_z = -1.0 if rz < 0.0 else 1.0
    q6 = math.atan2(sign_z * ry, sign_z * rz)
    q5 = math.atan2(-THIGH * math.sin(q4), SHANK + THIGH * c4) - math.atan2(
        rx, sign_z * math.hypot(ry, rz))
    q5 = math.atan2(math.sin(q5), math.cos(q5))
    # M = R_WP^T R_WS
    m = [[a00 * b00 + a10 * b10 + a20 * b20, a00 * b01 + a10 * b11 + a20 * b21,
          a00 * b02 + a10 * b12 + a20 * b22],
         [a01 * b00 + a11 * b10 + a21 * b20, a01 * b01 + a11 * b11 + a21 * b21,
          a01 * b02 + a11 * b12 + a21 * b22],
         [a02 * b00 + a12 * b10 + a22 * b20, a02 * b01 + a12 * b11 + a22 * b21,
          a02 * b02 + a12 * b12 + a22 * b22]]
    c6, s6 = math.cos(q6), math.sin(q6)
    a = q4 + q5
    ca, sa = math.cos(a), math.sin(a)
    h = []
    for row in m:
        m1 = row[1] * c6 - row[2] * s6
        m2 = row[1] * s6 + row[2] * c6
        h.append((row[0] * ca + m2 * sa, m1, -row[0] * sa + m2 * ca))
    q2 = math.asin(min(1.0, max(-1.0, h[2][1])))
    q1 = math.atan2(-h[0][1], h[1][1])
    q3 = math.atan2(-h[2][0], h[2][2])
    return np.array([q1, q2, q3, q4, q5, q6]), dist


def _reach_error(side: str, dist: float, where: str) -> DataError:
    foot = _SIDE_NAME[side]
    if not math.isfinite(dist):
        return DataError(f"{foot} foot{_where(where)}: the hip-ankle distance is {dist}; "
                         "check the pelvis and sole poses for NaN or infinite values")
    if dist > REACH_MAX:
        return DataError(
            f"{foot} foot{_where(where)}: sole out of reach, hip-ankle distance {dist:.4f} m > "
            f"{REACH_MAX:.3f} m (straight leg); bring the sole target closer to the hip or "
            "lower the pelvis / COM")
    return DataError(
        f"{foot} foot{_where(where)}: hip-ankle distance {dist:.4f} m < {REACH_MIN:.3f} m; "
        "the sole target is inside the leg's reach hole, move it away from the hip")


def _limit_error(side: str, k: int, value: float, where: str) -> DataError:
    name = leg_joint_names(side)[k]
    spec = joint(name)
    what = ("hip yaw", "hip roll", "hip pitch", "knee", "ankle pitch", "ankle roll")[k]
    return DataError(
        f"{_SIDE_NAME[side]} foot{_where(where)}: {name} ({what}) would be "
        f"{math.degrees(value):.2f} deg, outside its limits [{math.degrees(spec.lower):.1f}, "
        f"{math.degrees(spec.upper):.1f}] deg; change the sole or COM target (less step length, "
        "turn, height change or sideways shift)")


def _check_limits(side: str, q: np.ndarray, where_of) -> None:
    lo, hi = _LIMITS[side]
    bad = (q < lo - _LIMIT_SLACK) | (q > hi + _LIMIT_SLACK)
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        raise _limit_error(side, int(idx[-1]), float(q[tuple(idx)]), where_of(idx[:-1]))


def _as_array(name: str, value, shape: tuple, where: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise DataError(f"{name}{_where(where)} is not a numeric array ({e})") from None
    if a.shape != shape:
        raise DataError(f"{name}{_where(where)} has shape {a.shape}; expected {shape}")
    if not np.all(np.isfinite(a)):
        raise DataError(f"{name}{_where(where)} has NaN or infinite values; give finite values")
    return a


def _pose_arrays(name: str, X, where: str) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(X, RigidTransform):
        raise DataError(f"{name}{_where(where)} is a {type(X).__name__}; give a RigidTransform")
    p = X.translation()
    R = X.rotation().matrix()
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(R))):
        raise DataError(f"{name}{_where(where)} has NaN or infinite values; give a finite pose")
    return p, R


def leg_ik(side: str, X_WP: RigidTransform, X_WS: RigidTransform, *, where: str = "") -> np.ndarray:
    """Closed-form IK of one leg.

    Args:
      side: ``"R"`` or ``"L"``.
      X_WP: the pelvis (WAIST_LINK) pose in world.
      X_WS: the sole frame (``RLEG_SOLE`` / ``LLEG_SOLE``) pose in world.
      where: what to add to error messages, e.g. ``"t = 1.200 s"``.

    Returns:
      (6,) [hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll], rad, in the sign
      conventions of `hoap_drake.robot.joints`.

    Raises:
      DataError: the sole is out of reach or an angle lies outside its joint's limits.
    """
    _check_side(side)
    p_WP, R_WP = _pose_arrays("X_WP (pelvis pose)", X_WP, where)
    p_WS, R_WS = _pose_arrays(f"X_WS ({_SIDE_NAME[side]} sole pose)", X_WS, where)
    q, dist = _leg_angles_scalar(side, p_WP, R_WP, p_WS, R_WS)
    if q is None:
        raise _reach_error(side, dist, where)
    _check_limits(side, q, lambda idx: where)
    return q


def leg_ik_batch(side: str, p_WP, R_WP, p_WS, R_WS, *, t=None, where: str = "") -> np.ndarray:
    """`leg_ik` on K samples at once (numpy).

    Args:
      side: ``"R"`` or ``"L"``.
      p_WP: (K, 3) pelvis positions; R_WP: (K, 3, 3) pelvis rotation matrices.
      p_WS: (K, 3) sole positions; R_WS: (K, 3, 3) sole rotation matrices.
      t: optional (K,) times, s, to name the first failing sample in an error.
      where: prefix for error messages.

    Returns:
      (K, 6) joint angles, rad (order as `leg_ik`).
    """
    _check_side(side)
    p_WP = np.asarray(p_WP, dtype=float)
    K = p_WP.shape[0] if p_WP.ndim == 2 else -1
    if K < 1:
        raise DataError(f"leg_ik_batch{_where(where)}: p_WP has shape {p_WP.shape}; "
                        "expected (K, 3)")
    p_WP = _as_array("p_WP", p_WP, (K, 3), where)
    R_WP = _as_array("R_WP", R_WP, (K, 3, 3), where)
    p_WS = _as_array("p_WS", p_WS, (K, 3), where)
    R_WS = _as_array("R_WS", R_WS, (K, 3, 3), where)
    if t is not None:
        t = _as_array("t", t, (K,), where)

    def where_of(k) -> str:
        k = int(np.asarray(k).reshape(-1)[0])
        label = f"t = {t[k]:.3f} s" if t is not None else f"sample {k}"
        return f"{where}, {label}" if where else label

    q, dist = _leg_angles(side, p_WP, R_WP, p_WS, R_WS)
    bad = np.isnan(q[:, 3])
    if np.any(bad):
        k = int(np.argmax(bad))
        raise _reach_error(side, float(dist[k]), where_of(k))
    _check_limits(side, q, where_of)
    return q


def sole_pose(p, yaw: float) -> RigidTransform:
    """A flat sole at `p` (3,) turned by `yaw` (rad) about the vertical."""
    return RigidTransform(RotationMatrix.MakeZRotation(float(yaw)), np.asarray(p, dtype=float))


def _yaw_of(R: np.ndarray) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def _mean_yaw(a: float, b: float) -> float:
    d = math.atan2(math.sin(b - a), math.cos(b - a))
    return a + 0.5 * d


def _rotz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _straight_note(side: str | None) -> str:
    if side is None:
        return ""
    return f" (the {_SIDE_NAME[side]} leg straightens on the way: out of reach)"


class _Unreachable(Exception):
    def __init__(self, side: str, dist: float):
        self.side, self.dist = side, dist


class WholeBodyIK:
    """COM and sole poses -> pelvis pose and 28 joint angles (legs closed-form, upper body fixed).

    Args:
      plant: a finalized MultibodyPlant holding HOAP-3 with its floating base (e.g.
        `MakeHoap3DynamicsPlant()`); the COM is that of `model`'s bodies, with the URDF's masses.
      model: HOAP-3's model instance.
      upper_body: joint angles (rad) by manual name for the arms, head and waist (leg entries
        are ignored; joints left out are zero); default the ``standing`` posture.

    Attributes:
      iterations: the Newton (or chord) steps of the last `solve`; each costs one COM
        evaluation, the start another.
      jacobian_evaluations: the Jacobians the last `solve` evaluated (0 when the previous one
        still contracted the error tenfold per step).
    """

    def __init__(self, plant: MultibodyPlant, model: ModelInstanceIndex, *,
                 upper_body: Mapping[str, float] | None = None):
        if not plant.is_finalized():
            raise ModelError("WholeBodyIK: the plant is not finalized; call plant.Finalize() first")
        self.plant, self.model = plant, model
        self._base = plant.GetBodyByName(BASE_BODY, model)
        if not self._base.is_floating_base_body() or not self._base.has_quaternion_dofs():
            raise ModelError(f"WholeBodyIK: {BASE_BODY} is not a quaternion floating body; "
                             "build the plant with a floating base "
                             "(MakeHoap3DynamicsPlant(weld_base=False))")
        self.upper_body = complete_posture(
            posture("standing") if upper_body is None else upper_body,
            where="WholeBodyIK upper_body")
        self._context = plant.CreateDefaultContext()
        self._joints = actuated_joints(plant, model)
        self.joint_names: list[str] = [j.name() for j in self._joints]  # actuator order
        self._q_pos = np.array([j.position_start() for j in self._joints])
        self._q0 = plant.GetPositions(self._context).copy()
        for j in self._joints:
            self._q0[j.position_start()] = self.upper_body[j.name()]
        self._qb = self._base.floating_positions_start()  # qw qx qy qz x y z
        vb = self._base.floating_velocities_start_in_v()  # wx wy wz vx vy vz
        self._v_base_trans = np.arange(vb + 3, vb + 6)
        by_name = {j.name(): j for j in self._joints}
        self._leg_q = {}
        self._leg_v = {}
        for s in _SIDE_NAME:
            names = leg_joint_names(s)
            self._leg_q[s] = np.array([by_name[n].position_start() for n in names])
            self._leg_v[s] = np.array([by_name[n].velocity_start() for n in names])
        self._sole = {s: plant.GetFrameByName(SOLE_FRAMES[s], model) for s in _SIDE_NAME}
        self._upper_mask = np.array(["LEG" not in n for n in self.joint_names])
        self._world = plant.world_frame()
        self._instances = [model]
        # Pelvis offset from the COM (pelvis frame) in the standing posture: the cold start.
        self._cold_offset_P = self._standing_offset()
        self._warm_offset_P: np.ndarray | None = None
        self._J: np.ndarray | None = None
        self.iterations = 0
        self.jacobian_evaluations = 0

    # -- the composed map ------------------------------------------------------------------

    def _standing_offset(self) -> np.ndarray:
        from hoap_drake.robot.hoap3 import standing_base_pose

        ctx = self.plant.CreateDefaultContext()
        angles = dict(self.upper_body)
        angles.update({n: v for n, v in posture("standing").items() if "LEG" in n})
        X_WP = standing_base_pose(self.plant, ctx, self.model, angles)
        self.plant.SetFreeBodyPose(ctx, self._base, X_WP)
        com = self.plant.CalcCenterOfMassPositionInWorld(ctx, self._instances)
        return X_WP.translation() - com

    def _legs(self, p_WP, R_WP, soles) -> dict:
        out = {}
        for s, (p_WS, R_WS) in soles.items():
            q, dist = _leg_angles_scalar(s, p_WP, R_WP, p_WS, R_WS)
            if q is None:
                raise _Unreachable(s, dist)
            out[s] = q
        return out

    def _set(self, p_WP, quat_WP, legs) -> np.ndarray:
        q = self._q0.copy()
        q[self._qb:self._qb + 4] = quat_WP
        q[self._qb + 4:self._qb + 7] = p_WP
        for s, ql in legs.items():
            q[self._leg_q[s]] = ql
        self.plant.SetPositions(self._context, q)
        return q

    def _com(self) -> np.ndarray:
        return self.plant.CalcCenterOfMassPositionInWorld(self._context, self._instances)

    def _jacobian(self) -> np.ndarray:
        """dCOM/dp at the context's configuration (soles fixed, pelvis orientation fixed)."""
        kV = JacobianWrtVariable.kV
        J_com = self.plant.CalcJacobianCenterOfMassTranslationalVelocity(
            self._context, self._instances, kV, self._world, self._world)
        J = J_com[:, self._v_base_trans].copy()
        for s, frame in self._sole.items():
            J_S = self.plant.CalcJacobianSpatialVelocity(
                self._context, kV, frame, np.zeros(3), self._world, self._world)
            dq_dp = -np.linalg.solve(J_S[:, self._leg_v[s]], J_S[:, self._v_base_trans])
            J += J_com[:, self._leg_v[s]] @ dq_dp
        self.jacobian_evaluations += 1
        return J

    # -- public ----------------------------------------------------------------------------

    def set_upper_body_positions(self, q_joints) -> None:
        """Sets the arms, head and waist from a (28,) vector in actuator order (rad); the leg
        entries are ignored (the legs are solved). The standing cold start is kept: the warm
        start absorbs the upper body's COM shift at the next `solve`."""
        q_joints = np.asarray(q_joints, dtype=float)
        if q_joints.shape != (len(self._joints),) or not np.all(np.isfinite(q_joints)):
            raise DataError(f"WholeBodyIK.set_upper_body_positions: expected {len(self._joints)} "
                            f"finite joint angles in actuator order, got shape {q_joints.shape}")
        upper = self._upper_mask
        self._q0[self._q_pos[upper]] = q_joints[upper]
        for j, v, u in zip(self._joints, q_joints, upper):
            if u:
                self.upper_body[j.name()] = float(v)

    def reset(self) -> None:
        """Forgets the warm start (the next solve starts from the standing posture's offset)."""
        self._warm_offset_P = None
        self._J = None

    def solve(self, p_WCom, X_WS_R: RigidTransform, X_WS_L: RigidTransform, *,
              pelvis_yaw: float | None = None, where: str = "",
              max_iterations: int = 30) -> tuple[RigidTransform, np.ndarray]:
        """The pelvis pose and joint angles that put the COM at `p_WCom` and the soles at X_WS.

        Args:
          p_WCom: (3,) COM target in world, m.
          X_WS_R, X_WS_L: the right and left sole poses in world.
          pelvis_yaw: the pelvis yaw, rad; default the mean of the two soles' yaws.
          where: added to error messages (e.g. ``"t = 1.200 s"``).
          max_iterations: Newton iterations before giving up.

        Returns:
          (X_WP, q_joints): the pelvis (WAIST_LINK) pose and the (28,) joint angles in the
          plant's actuator order (`actuated_joints`), rad. The COM matches to 1e-9 m.

        Raises:
          DataError: a non-finite input, a sole out of reach (naming the foot), a joint beyond
            its limit, or a COM target no pelvis position reaches.
        """
        p_target = _as_array("p_WCom (COM target)", p_WCom, (3,), where)
        soles = {"R": _pose_arrays("X_WS_R (right sole pose)", X_WS_R, where),
                 "L": _pose_arrays("X_WS_L (left sole pose)", X_WS_L, where)}
        if pelvis_yaw is None:
            pelvis_yaw = _mean_yaw(_yaw_of(soles["R"][1]), _yaw_of(soles["L"][1]))
        else:
            pelvis_yaw = float(pelvis_yaw)
            if not math.isfinite(pelvis_yaw):
                raise DataError(f"pelvis_yaw{_where(where)} is {pelvis_yaw}; give a finite yaw "
                                "(rad)")
        R_WP = _rotz(pelvis_yaw)
        quat = np.array([math.cos(pelvis_yaw / 2), 0.0, 0.0, math.sin(pelvis_yaw / 2)])
        self.iterations = 0
        self.jacobian_evaluations = 0

        offset_P = self._warm_offset_P if self._warm_offset_P is not None else self._cold_offset_P
        p = p_target + R_WP @ offset_P
        try:
            legs = self._legs(p, R_WP, soles)
        except _Unreachable:
            # The warm start does not fit these soles: try the standing offset.
            p = p_target + R_WP @ self._cold_offset_P
            try:
                legs = self._legs(p, R_WP, soles)
            except _Unreachable as e:
                raise _reach_error(e.side, e.dist, where) from None
        self._set(p, quat, legs)
        err = self._com() - p_target
        J = self._J
        fresh = False
        straightened = None  # the last leg that ran out of reach on the way, for the messages
        e_norm = float(np.linalg.norm(err))
        while e_norm > COM_TOLERANCE:
            if self.iterations >= max_iterations:
                raise DataError(
                    f"WholeBodyIK{_where(where)}: the COM stays {e_norm:.2e} m from the target "
                    f"{p_target.round(4).tolist()} after {max_iterations} iterations"
                    f"{_straight_note(straightened)}; the target is probably not reachable with "
                    "these soles (move it towards the feet or lower it)")
            if J is None:
                J = self._jacobian()
                fresh = True
            step = -np.linalg.solve(J, err)
            alpha = 1.0
            accepted = False
            while True:
                p_try = p + alpha * step
                try:
                    legs_try = self._legs(p_try, R_WP, soles)
                    self._set(p_try, quat, legs_try)
                    err_try = self._com() - p_target
                    e_try = float(np.linalg.norm(err_try))
                    failure = None
                except _Unreachable as e:
                    failure, e_try, straightened = e, math.inf, e.side
                if e_try < e_norm:
                    accepted = True
                    break
                if not fresh:
                    break  # a stale Jacobian: re-evaluate it and retry from p
                alpha *= 0.5  # backtrack along the Newton step
                if alpha < 1e-6:
                    if failure is not None:
                        raise _reach_error(failure.side, failure.dist, where) from None
                    raise DataError(
                        f"WholeBodyIK{_where(where)}: no pelvis position brings the COM closer "
                        f"than {e_norm:.2e} m to the target {p_target.round(4).tolist()}"
                        f"{_straight_note(straightened)}; move the target towards the feet or "
                        "lower it")
            self.iterations += 1
            fresh = False
            if accepted:
                if e_try > 0.1 * e_norm:
                    J = None  # slow contraction: re-evaluate the Jacobian at the new point
                p, legs, err, e_norm = p_try, legs_try, err_try, e_try
            else:
                J = None
                self._set(p, quat, legs)  # the Jacobian is evaluated at the context's q
        self._set(p, quat, legs)
        if J is not None:
            self._J = J
        for s, q in legs.items():
            _check_limits(s, q, lambda idx: where)
        self._warm_offset_P = R_WP.T @ (p - p_target)
        q_joints = np.empty(len(self._joints))
        q_full = self.plant.GetPositions(self._context)
        q_joints[:] = q_full[self._q_pos]
        return RigidTransform(RotationMatrix(R_WP), p), q_joints

    def solve_trajectory(self, p_WCom, feet: Mapping[str, tuple], pelvis_yaw=None, t=None
                         ) -> tuple[np.ndarray, np.ndarray]:
        """`solve` along a trajectory, warm-started sample to sample.

        Args:
          p_WCom: (K, 3) COM targets, m.
          feet: ``{"R": (p (K, 3), yaw (K,)), "L": (...)}``: flat sole positions and yaws.
          pelvis_yaw: (K,) pelvis yaws, rad, or None for the mean of the soles' yaws.
          t: (K,) times, s, for error messages (default: the sample index).

        Returns:
          (base_q, q_joints): (K, 7) floating-base positions [qw, qx, qy, qz, x, y, z] of
          WAIST_LINK and (K, 28) joint angles in actuator order.
        """
        p_WCom = np.asarray(p_WCom, dtype=float)
        if p_WCom.ndim != 2 or p_WCom.shape[1] != 3 or p_WCom.shape[0] < 1:
            raise DataError(f"solve_trajectory: p_WCom has shape {p_WCom.shape}; expected (K, 3)")
        K = p_WCom.shape[0]
        if t is not None:
            t = _as_array("solve_trajectory: t", t, (K,), "")
        if set(feet) != {"R", "L"}:
            raise DataError(f"solve_trajectory: feet has keys {sorted(feet)}; give 'R' and 'L', "
                            "each (p (K, 3), yaw (K,))")
        p_f, yaw_f = {}, {}
        for s in ("R", "L"):
            try:
                p_s, y_s = feet[s]
            except (TypeError, ValueError):
                raise DataError(f"solve_trajectory: feet[{s!r}] is not a pair (p (K, 3), yaw (K,))"
                                ) from None
            p_f[s] = _as_array(f"solve_trajectory: {_SIDE_NAME[s]} sole positions", p_s, (K, 3), "")
            yaw_f[s] = _as_array(f"solve_trajectory: {_SIDE_NAME[s]} sole yaws", y_s, (K,), "")
        if pelvis_yaw is not None:
            pelvis_yaw = _as_array("solve_trajectory: pelvis_yaw", pelvis_yaw, (K,), "")
        base_q = np.empty((K, 7))
        q_joints = np.empty((K, len(self._joints)))
        for k in range(K):
            where = f"t = {t[k]:.3f} s" if t is not None else f"sample {k}"
            X_WP, qj = self.solve(
                p_WCom[k], sole_pose(p_f["R"][k], yaw_f["R"][k]),
                sole_pose(p_f["L"][k], yaw_f["L"][k]),
                pelvis_yaw=None if pelvis_yaw is None else pelvis_yaw[k], where=where)
            base_q[k, :4] = X_WP.rotation().ToQuaternion().wxyz()
            base_q[k, 4:] = X_WP.translation()
            q_joints[k] = qj
        return base_q, q_joints

    def full_positions(self, X_WP: RigidTransform, q_joints) -> np.ndarray:
        """The plant's (nq,) positions for a pelvis pose and (28,) joint angles (actuator order)."""
        q = self._q0.copy()
        q[self._qb:self._qb + 4] = X_WP.rotation().ToQuaternion().wxyz()
        q[self._qb + 4:self._qb + 7] = X_WP.translation()
        q[self._q_pos] = q_joints
        return q


def drake_ik_reference(plant: MultibodyPlant, model: ModelInstanceIndex, p_WCom,
                       X_WS_R: RigidTransform, X_WS_L: RigidTransform, pelvis_yaw: float,
                       upper_body: Mapping[str, float], q_guess, *, solver: str = "snopt",
                       orientation: str = "constraint", tolerance: float = 1e-10) -> np.ndarray:
    """The whole-body problem posed with Drake's InverseKinematics; returns the plant's q (nq,).

    COM, both sole poses and the pelvis orientation (zero roll and pitch, `pelvis_yaw`) are
    constrained, the upper-body joints fixed by bounds to `upper_body`; no cost, solved from
    `q_guess` by SNOPT or IPOPT.

    Orientation, two formulations (docs/chapter2.md#drake-reference-ik):

    - ``"constraint"``: Drake's ``OrientationConstraint`` with a zero angle bound; good to only
      about 1e-6 rad (SNOPT) or 1e-4-1e-3 rad (IPOPT).
    - ``"points"``: six well-conditioned position equalities per sole in the target sole frame and
      the pelvis quaternion fixed by bounds; agrees with the analytic route to about 1e-9 rad.

    Raises:
      DataError if the solver does not report success; ModelError for a plant with other
      massive models (pydrake's ComPositionConstraint counts every body).
    """
    from pydrake.multibody.inverse_kinematics import ComPositionConstraint, InverseKinematics
    from pydrake.solvers import IpoptSolver, SnoptSolver

    p_WCom = _as_array("p_WCom", p_WCom, (3,), "drake_ik_reference")
    if orientation not in ("constraint", "points"):
        raise ModelError(f"drake_ik_reference: orientation {orientation!r} is not 'constraint' "
                         "or 'points'")
    ik = InverseKinematics(plant, with_joint_limits=True)
    prog = ik.get_mutable_prog()
    q = ik.q()
    world = plant.world_frame()
    # pydrake 1.51 accepts only model_instances=None (every body but the world's): the plant must
    # hold no other massive model, or the two COMs differ.
    others = [plant.GetModelInstanceName(plant.get_body(b).model_instance())
              for b in (BodyIndex(i) for i in range(plant.num_bodies()))
              if plant.get_body(b).model_instance() not in (model, world_model_instance())
              and plant.get_body(b).default_mass() > 0.0]
    if others:
        raise ModelError(f"drake_ik_reference: the plant holds other massive models "
                         f"({sorted(set(others))}) that Drake's ComPositionConstraint would count; "
                         "use a plant holding HOAP-3 alone (MakeHoap3DynamicsPlant())")
    com_context = plant.CreateDefaultContext()  # the constraint's own context, kept alive by ik
    com = prog.NewContinuousVariables(3, "p_WCom")
    com_constraint = ComPositionConstraint(plant, None, world, com_context)
    prog.AddConstraint(com_constraint, np.concatenate([q, com]))
    prog.AddBoundingBoxConstraint(p_WCom, p_WCom, com)
    inf = np.inf
    for side, X in (("R", X_WS_R), ("L", X_WS_L)):
        frame = plant.GetFrameByName(SOLE_FRAMES[side], model)
        if orientation == "constraint":
            p = X.translation()
            ik.AddPositionConstraint(frame, np.zeros(3), world, p, p)
            ik.AddOrientationConstraint(world, X.rotation(), frame, RotationMatrix(), 0.0)
        else:
            L = 0.05
            ik.AddPositionConstraint(frame, np.zeros(3), world, X, np.zeros(3), np.zeros(3))
            ik.AddPositionConstraint(frame, [L, 0.0, 0.0], world, X, [-inf, 0.0, 0.0],
                                     [inf, 0.0, 0.0])
            ik.AddPositionConstraint(frame, [0.0, L, 0.0], world, X, [-inf, -inf, 0.0],
                                     [inf, inf, 0.0])
    R_WP = RotationMatrix.MakeZRotation(float(pelvis_yaw))
    base = plant.GetBodyByName(BASE_BODY, model)
    if orientation == "constraint":
        ik.AddOrientationConstraint(world, R_WP, base.body_frame(), RotationMatrix(), 0.0)
    else:
        i = base.floating_positions_start()
        wxyz = R_WP.ToQuaternion().wxyz()
        prog.AddBoundingBoxConstraint(wxyz, wxyz, q[i:i + 4])
    full = complete_posture(upper_body, where="drake_ik_reference upper_body")
    for j in actuated_joints(plant, model):
        if "LEG" not in j.name():
            i = j.position_start()
            prog.AddBoundingBoxConstraint(full[j.name()], full[j.name()], q[i])
    prog.SetInitialGuess(q, np.asarray(q_guess, dtype=float))
    prog.SetInitialGuess(com, p_WCom)
    if solver == "snopt":
        s = SnoptSolver()
        for key in ("Major feasibility tolerance", "Minor feasibility tolerance"):
            prog.SetSolverOption(s.solver_id(), key, tolerance)
        prog.SetSolverOption(s.solver_id(), "Major optimality tolerance", 1e-10)
    elif solver == "ipopt":
        s = IpoptSolver()
        prog.SetSolverOption(s.solver_id(), "tol", tolerance)
        prog.SetSolverOption(s.solver_id(), "constr_viol_tol", tolerance)
        prog.SetSolverOption(s.solver_id(), "print_level", 0)
    else:
        raise ModelError(f"drake_ik_reference: solver {solver!r} is not 'snopt' or 'ipopt'")
    result = s.Solve(prog)
    if not result.is_success():
        raise DataError(f"drake_ik_reference: {solver} did not solve the COM {p_WCom.tolist()} "
                        f"problem ({result.get_solution_result()}); try another guess")
    return result.GetSolution(q)
