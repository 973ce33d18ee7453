"""Loading HOAP-3 into a MultibodyPlant, its named postures and the floor.

`AddHoap3(plant)` parses `package://hoap_drake/hoap3.urdf` through Drake's package map. The
postures are joint-space dictionaries by manual name (joints left out are zero); `posture_vector`
turns one into the plant's actuated-joint order after checking names and limits,
`sagittal_posture` maps the triple pendulum's angles (thesis 2.2.3) to joints, and
`standing_base_pose` finds the floating-base pose that puts both soles flat on the floor.

Derivations and findings: docs/chapter2.md#loading-and-postures
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from hoap_drake.errors import ModelError
from hoap_drake.robot.joints import JOINT_NAMES, joint
from hoap_drake.robot.urdf import URDF_FILES

#: The repository's `models/` folder, registered in the package map as `hoap_drake`.
MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
PACKAGE_NAME = "hoap_drake"

#: Frame names of the soles (on the sole plane, below the ankle axes).
SOLE_FRAMES = {"R": "RLEG_SOLE", "L": "LLEG_SOLE"}
BASE_BODY = "WAIST_LINK"
TRUNK_BODY = "BODY_LINK"
#: Sizes of HOAP-3's model: actuated joints, positions (floating base quaternion + xyz + joints)
#: and velocities (floating base spatial velocity + joints).
NJ = len(JOINT_NAMES)
NQ = 7 + NJ
NV = 6 + NJ


def resolve_package_file(url: str, where: str) -> Path:
    """The file of ``package://hoap_drake/...`` (through Drake's package map, with the
    project's package registered) or of a plain path; ModelError naming `where` when it does
    not exist."""
    if url.startswith("package://"):
        package_map = PackageMap()
        package_map.Add(PACKAGE_NAME, str(MODELS_DIR))
        try:
            path = Path(package_map.ResolveUrl(url))
        except RuntimeError as e:
            raise ModelError(f"{where}: cannot resolve {url}: {' '.join(str(e).split())}") from e
    else:
        path = Path(url).expanduser()
    if not path.is_file():
        raise ModelError(f"{where}: {url} is not a file")
    return path


def RegisterHoap3Package(parser: Parser) -> None:
    """Adds `models/` to the parser's package map as ``hoap_drake`` (once)."""
    package_map = parser.package_map()
    if package_map.Contains(PACKAGE_NAME):
        return
    if not (MODELS_DIR / "package.xml").is_file():
        raise ModelError(
            f"the models folder {MODELS_DIR} has no package.xml; reinstall hoap_drake from a "
            "clone of the repository (pip install -e .)"
        )
    package_map.Add(PACKAGE_NAME, str(MODELS_DIR))


def AddHoap3(plant: MultibodyPlant, *, foot_contact: str = "hydroelastic",
             name: str = "hoap3", parser: Parser | None = None) -> ModelInstanceIndex:
    """Adds HOAP-3 (floating base, 28 actuated joints, in-plant PD gains) to `plant`.

    Args:
      plant: a MultibodyPlant not yet finalized.
      foot_contact: ``hydroelastic`` (a compliant box per sole) or ``points`` (a sphere at each
        sole corner); see `hoap_drake.robot.urdf`.
      name: the model instance name.
      parser: an existing Parser to use (its package map gains ``hoap_drake``).

    Returns:
      The model instance of the robot.
    """
    if foot_contact not in URDF_FILES:
        raise ModelError(
            f"foot_contact {foot_contact!r} is not one of {sorted(URDF_FILES)}"
        )
    parser = parser or Parser(plant)
    RegisterHoap3Package(parser)
    parser.SetAutoRenaming(True)
    (model,) = parser.AddModels(url=f"package://{PACKAGE_NAME}/{URDF_FILES[foot_contact]}")
    if name != "hoap3":
        plant.RenameModelInstance(model, name)
    return model


def AddFloor(plant: MultibodyPlant, *, parser: Parser | None = None) -> ModelInstanceIndex:
    """Adds the rigid floor of `models/floor.sdf` at z = 0, welded to the world.

    Scenario files place the same model with a directive; this is the code path for tests and
    tools that build a plant by hand.
    """
    parser = parser or Parser(plant)
    RegisterHoap3Package(parser)
    (model,) = parser.AddModels(url=f"package://{PACKAGE_NAME}/floor.sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("floor", model))
    return model


def sagittal_posture(q1: float, q2: float, q3: float, *,
                     waist: float | None = None) -> dict[str, float]:
    """Joint angles of both legs and the waist for the triple pendulum's absolute angles.

    q1 shank, q2 thigh, q3 trunk (thesis 2.2.3, fig. 2.3), from the vertical, positive forward;
    the soles stay flat (knee = q1 - q2, ankle pitch = -q1), and the trunk's lean is split
    between pelvis pitch psi and waist (waist = q3 - psi, hip pitch = q2 - psi).

    - ``waist=None`` (default): the waist takes q3 clipped to [0, 89] deg; the rest pitches the
      pelvis.
    - ``waist=w``: the waist is held at w and the pelvis pitches (psi = q3 - w), as on the real
      HOAP-3.

    `standing_base_pose` finds the pelvis pose that puts the soles flat on the floor. Radians.
    See docs/chapter2.md#sagittal-posture.
    """
    if waist is None:
        spec = joint("BODY_JOINT1")
        waist = min(max(q3, spec.lower), spec.upper)
    psi = q3 - waist
    out = {}
    for side in ("R", "L"):
        out[f"{side}LEG_JOINT3"] = q2 - psi
        out[f"{side}LEG_JOINT4"] = q1 - q2
        out[f"{side}LEG_JOINT5"] = -q1
    out["BODY_JOINT1"] = waist
    return out


def _arms_down(elbow_deg: float = -20.0, abduction_deg: float = 6.0) -> dict[str, float]:
    """Arms hanging beside the trunk, slightly out and with the elbows a little bent."""
    d = math.radians
    return {
        "RARM_JOINT1": d(90.0), "LARM_JOINT1": d(90.0),
        "RARM_JOINT2": -d(abduction_deg), "LARM_JOINT2": d(abduction_deg),
        "RARM_JOINT4": d(elbow_deg), "LARM_JOINT4": d(elbow_deg),
    }


def _standing() -> dict[str, float]:
    # Knees bent 40 degrees, shank and thigh 20 degrees either side of the vertical, so the
    # hips stand above the ankles; the trunk leans 10 degrees forward, which brings the COM
    # (0.299 m high) 12 mm ahead of the ankles, near the sole's centre 14 mm ahead of them
    # (checked in tests/robot/test_hoap3.py).
    d = math.radians
    return {**sagittal_posture(d(20.0), d(-20.0), d(10.0)), **_arms_down()}


def _seated() -> dict[str, float]:
    # The start of the real stand-up recording (../shared/data/hoap3-standup): absolute
    # sagittal angles 27.5, -53.3, 11.5 degrees; the pelvis upright (it sits flat on the seat).
    d = math.radians
    return {**sagittal_posture(d(27.5), d(-53.3), d(11.5)), **_arms_down()}


POSTURES: Mapping[str, Mapping[str, float]] = {
    "zero": {},
    "standing": _standing(),
    "seated": _seated(),
}
"""Named postures: joint angles (rad) by manual name; joints left out are zero."""


def posture(name: str) -> dict[str, float]:
    """Returns the named posture (all 28 joints, rad)."""
    if name not in POSTURES:
        raise ModelError(f"unknown posture {name!r}; the postures are {', '.join(POSTURES)}")
    return complete_posture(POSTURES[name], where=f"posture {name!r}")


def complete_posture(angles: Mapping[str, float], where: str = "posture") -> dict[str, float]:
    """Checks `angles` (rad by joint name) and fills the joints left out with zero.

    Raises ModelError naming the joint if a name is unknown, an angle is not finite, or an angle
    lies outside the joint's limits (the manual's, 1 degree inside).
    """
    out = {n: 0.0 for n in JOINT_NAMES}
    for name, value in angles.items():
        spec = joint(name) if name in out else None
        if spec is None:
            raise ModelError(f"{where}: unknown joint {name!r}; the joints are "
                             f"{', '.join(JOINT_NAMES)}")
        value = float(value)
        if not math.isfinite(value):
            raise ModelError(f"{where}: joint {name} angle is {value}; give a finite angle in rad")
        if not spec.lower - 1e-12 <= value <= spec.upper + 1e-12:
            raise ModelError(
                f"{where}: joint {name} angle {math.degrees(value):.2f} deg is outside its limits "
                f"[{math.degrees(spec.lower):.1f}, {math.degrees(spec.upper):.1f}] deg"
            )
        out[name] = value
    for name in JOINT_NAMES:
        if out[name] == 0.0 and not joint(name).lower <= 0.0 <= joint(name).upper:
            raise ModelError(
                f"{where}: joint {name} is left at 0 deg, outside its limits "
                f"[{math.degrees(joint(name).lower):.1f}, {math.degrees(joint(name).upper):.1f}] deg;"
                " give it an angle"
            )
    return out


def actuated_joints(plant: MultibodyPlant, model: ModelInstanceIndex) -> list:
    """The robot's actuated joints in actuator order (the order of `desired_state`)."""
    return [plant.get_joint_actuator(a).joint() for a in plant.GetJointActuatorIndices(model)]


def posture_vector(plant: MultibodyPlant, model: ModelInstanceIndex,
                   angles: Mapping[str, float]) -> np.ndarray:
    """The posture as a vector in the model's actuator order (rad)."""
    full = complete_posture(angles)
    return np.array([full[j.name()] for j in actuated_joints(plant, model)])


def set_posture(plant: MultibodyPlant, context, model: ModelInstanceIndex,
                angles: Mapping[str, float]) -> None:
    """Sets the joint angles of `model` in the plant `context` (the base is left as it is)."""
    full = complete_posture(angles)
    for j in actuated_joints(plant, model):
        j.set_angle(context, full[j.name()])


def standing_base_pose(plant: MultibodyPlant, context, model: ModelInstanceIndex,
                       angles: Mapping[str, float]) -> RigidTransform:
    """The base pose X_WB that puts both soles flat on z = 0, their midpoint at x = y = 0.

    The right sole is laid flat (its yaw kept) and the base follows; the posture must leave the
    left sole parallel to the right one and on the same plane (as `sagittal_posture` does),
    otherwise ModelError.
    """
    set_posture(plant, context, model, angles)
    base = plant.GetBodyByName(BASE_BODY, model)
    plant.SetFreeBodyPose(context, base, RigidTransform())
    X_BR = plant.GetFrameByName(SOLE_FRAMES["R"], model).CalcPoseInWorld(context)
    X_BL = plant.GetFrameByName(SOLE_FRAMES["L"], model).CalcPoseInWorld(context)
    R_BR = X_BR.rotation().matrix()
    yaw = math.atan2(R_BR[1, 0], R_BR[0, 0])
    X_WR = RigidTransform(RotationMatrix.MakeZRotation(yaw), [0.0, 0.0, 0.0])
    X_WB = X_WR @ X_BR.inverse()
    X_WL = X_WB @ X_BL
    if (not np.allclose(X_WL.rotation().matrix(), X_WR.rotation().matrix(), atol=1e-9)
            or abs(X_WL.translation()[2]) > 1e-9):
        raise ModelError("standing_base_pose: the posture does not leave the soles parallel "
                         "and on one plane; use a posture with flat soles (e.g. sagittal_posture)")
    p_mid = 0.5 * X_WL.translation()  # the right sole is at the origin
    return RigidTransform([-p_mid[0], -p_mid[1], 0.0]) @ X_WB


def standing_com_height(plant: MultibodyPlant, model: ModelInstanceIndex,
                        posture_name: str = "standing") -> float:
    """The COM height of a named posture standing flat on the floor, m (0.299 m for HOAP-3's
    `standing`): the walking planners' ``zc`` when a config gives 0."""
    context = plant.CreateDefaultContext()
    X_WB = standing_base_pose(plant, context, model, posture(posture_name))
    plant.SetFreeBodyPose(context, plant.GetBodyByName(BASE_BODY, model), X_WB)
    return float(plant.CalcCenterOfMassPositionInWorld(context, [model])[2])


#: The grasp point (the gripper's centre) in the hand link's frame, m.
GRASP_POINT_H = np.array([0.045, 0.0, 0.0])


def hand_link_name(side: str) -> str:
    """The hand link of the ``side`` ("R" or "L") arm, ``{side}ARM_LINK6``; DataError otherwise."""
    if side not in ("R", "L"):
        from hoap_drake.errors import DataError

        raise DataError(f"arm side = {side!r}: expected 'R' or 'L'")
    return f"{side}ARM_LINK6"
