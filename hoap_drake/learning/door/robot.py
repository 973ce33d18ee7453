"""HOAP-3's geometry for the door task: its shoulder, rest hand, arm reach and width, the robot's
door, the angle that lets it pass, and the kinematic helpers of the door learning.

Everything is computed from the models (``models/hoap3.urdf`` through
``MakeHoap3DynamicsPlant`` and ``models/door.sdf``), not typed in: the right shoulder
(``RARM_JOINT1``) and the rest hand in the COM-pose frame C of the standing posture; the
straight arm's shoulder-to-grasp-point length and the reach with the elbow at its flexion
limit (the reach annulus); the width across the shoulders and arms; the door's panel and knob.
The grasp point is `hoap_drake.robot.hoap3.GRASP_POINT_H`, the one the simulation's arm IK and
grasp use. ``pass_angle`` is the least door angle whose clear width holds the robot.
``approach_goal`` places the robot where the knob is reachable (DataError when no pose
reaches it); ``adapt_reference`` carries a human GMR path to the robot's start and goal.
"""

import dataclasses
import math
import xml.etree.ElementTree as ET
from functools import lru_cache

import numpy as np

from hoap_drake.errors import DataError
from hoap_drake.learning.door.plan import STATE_NAMES
from hoap_drake.learning.door.rewards import DoorGeometry

__all__ = ["RobotBody", "robot_body", "robot_door", "pass_angle", "in_D", "panel_distance",
           "approach_goal", "adapt_reference"]


# --------------------------------------------------------------------------- robot geometry
@dataclasses.dataclass(frozen=True)
class RobotBody:
    """HOAP-3's geometry for the door task, in the COM-pose frame C (origin at the COM's floor
    projection, x forward, y left, z up from the floor).

    Attributes:
        p_CS: right shoulder (RARM_JOINT1), m. p_CH: right hand (gripper centre) at rest, m.
        arm_length: straight arm, shoulder to hand, m. reach_max, reach_min: the reach
        annulus (module docstring), m. width: across the shoulders and arms, m.
        body_radius: the clearance disc, m.
    """

    p_CS: tuple
    p_CH: tuple
    arm_length: float
    reach_max: float
    reach_min: float
    width: float
    body_radius: float


@lru_cache(maxsize=None)
def _arm_model() -> tuple:
    from hoap_drake.robot.dynamics import MakeHoap3DynamicsPlant
    from hoap_drake.robot.hoap3 import BASE_BODY, GRASP_POINT_H, MODELS_DIR, hand_link_name, \
        posture, set_posture, standing_base_pose

    plant, model = MakeHoap3DynamicsPlant()
    ctx = plant.CreateDefaultContext()
    standing = posture("standing")
    X_WB = standing_base_pose(plant, ctx, model, standing)
    plant.SetFreeBodyPose(ctx, plant.GetBodyByName(BASE_BODY, model), X_WB)

    def points(angles):
        set_posture(plant, ctx, model, angles)
        sh = plant.GetFrameByName("RARM_LINK1", model).CalcPoseInWorld(ctx).translation()
        elbow = plant.GetFrameByName("RARM_LINK4", model).CalcPoseInWorld(ctx).translation()
        hand = plant.GetFrameByName(hand_link_name("R"), model).CalcPoseInWorld(ctx) @ \
            GRASP_POINT_H  # the grasp point the simulation's arm IK and grasp use
        return sh, elbow, hand

    sh, elbow, hand = points(standing)
    com = plant.CalcCenterOfMassPositionInWorld(ctx, [model])
    sh0, _, hand0 = points(posture("zero"))  # the arm straight out ahead
    arm = float(np.linalg.norm(hand0 - sh0))
    from hoap_drake.robot.joints import joint

    bent = dict(posture("zero"))
    bent["RARM_JOINT4"] = float(joint("RARM_JOINT4").lower)  # the elbow at its flexion limit
    sh_b, _, hand_b = points(bent)
    reach_min = float(np.linalg.norm(hand_b - sh_b))
    # The upper arm's radius, from the model's own primitive geometry (the shipped URDF's
    # visuals are meshes; the primitives are the URDF generator's, meshes=False).
    from hoap_drake.robot.urdf import hoap3_urdf_text

    root = ET.fromstring(hoap3_urdf_text(meshes=False))
    radius = None
    for link in root.iter("link"):
        if link.get("name") == "RARM_LINK3":
            cyl = link.find("visual/geometry/cylinder")
            radius = float(cyl.get("radius"))
    if radius is None:
        raise DataError("hoap3_urdf_text(meshes=False): RARM_LINK3 has no cylinder geometry; "
                        "cannot size the robot's width")
    half = max(abs(sh[1] - com[1]), abs(elbow[1] - com[1])) + radius
    off = np.array([com[0], com[1], 0.0])
    return (tuple(sh - off), tuple(hand - off), arm, reach_min, 2.0 * half)


def robot_body(config) -> RobotBody:
    """HOAP-3's shoulder, rest hand, reach and width from the model (cached); ``config`` (a
    `DoorLearnConfig`) gives ``reach_fraction`` and ``body_radius``."""
    p_CS, p_CH, arm, reach_min, width = _arm_model()
    return RobotBody(p_CS=p_CS, p_CH=p_CH, arm_length=arm,
                     reach_max=config.reach_fraction * arm, reach_min=reach_min, width=width,
                     body_radius=float(config.body_radius))


@lru_cache(maxsize=None)
def robot_door() -> DoorGeometry:
    """The robot's door from models/door.sdf: panel size, knob frame (closed)."""
    from hoap_drake.robot.hoap3 import MODELS_DIR

    path = MODELS_DIR / "door.sdf"
    root = ET.parse(path).getroot()
    size = knob = None
    for el in root.iter("collision"):
        if el.get("name") == "panel_collision":
            size = [float(v) for v in el.find("geometry/box/size").text.split()]
    for el in root.iter("frame"):
        if el.get("name") == "knob":
            knob = [float(v) for v in el.find("pose").text.split()[:3]]
    if size is None or knob is None:
        raise DataError(f"{path}: expected a 'panel_collision' box and a 'knob' frame")
    return DoorGeometry(width=size[0], knob_D=tuple(knob), thickness=size[1], height=size[2])


def pass_angle(body: RobotBody, door: DoorGeometry, margin: float) -> float:
    """The least door angle (rad) whose clear width width sin(alpha) - thickness holds the
    robot's width plus margin; DataError if the door is too narrow at any angle."""
    need = (body.width + margin + door.thickness) / door.width
    if need > 1.0:
        raise DataError(f"door of width {door.width} m: its clear opening (at most "
                        f"{door.width - door.thickness:.3f} m) is narrower than the robot "
                        f"({body.width:.3f} m + {margin} m margin); use a wider door")
    return math.asin(need)


# --------------------------------------------------------------------------- kinematics
def _rot(theta):
    c, s = np.cos(theta), np.sin(theta)
    return c, s


def in_D(com, p_C):
    """A point p_C (3,) of frame C at COM poses com (..., 3) -> (..., 3) in D."""
    c, s = _rot(com[..., 2])
    x = com[..., 0] + c * p_C[0] - s * p_C[1]
    y = com[..., 1] + s * p_C[0] + c * p_C[1]
    return np.stack([x, y, np.full_like(x, p_C[2])], axis=-1)


def panel_distance(p_xy, alpha, door: DoorGeometry):
    """Distance (...) from floor points to the panel's mid-plane segment at angle alpha."""
    h = door.thickness / 2
    c, s = np.cos(alpha), np.sin(alpha)
    a = np.stack([h * s, -h * c], axis=-1)  # the mid-plane's hinge end (room face at y = 0)
    u = np.stack([c, s], axis=-1)
    rel = p_xy - a
    t = np.clip((rel * u).sum(-1), 0.0, door.width)
    return np.linalg.norm(rel - t[..., None] * u, axis=-1)


def approach_goal(scaled_goal, body: RobotBody, door: DoorGeometry, W, *, margin=0.01,
                  n: int = 41) -> np.ndarray:
    """The COM pose (x, y, theta) nearest (W metric) to scaled_goal from which the knob is
    within reach (with margin) and the body clear of the closed door; DataError if none is."""
    g = np.asarray(scaled_goal, dtype=float)
    knob = np.asarray(door.knob_D)
    xs = np.linspace(knob[0] - 0.45, knob[0] + 0.45, n)
    ys = np.linspace(body.body_radius, body.body_radius + 0.6, n)
    ts = np.linspace(-math.pi, 0.0, 25)
    X, Y, T = np.meshgrid(xs, ys, ts, indexing="ij")
    com = np.stack([X, Y, T], axis=-1).reshape(-1, 3)
    d = np.linalg.norm(in_D(com, body.p_CS) - knob, axis=-1)
    ok = ((d <= body.reach_max - margin) & (d >= body.reach_min + margin)
          & (panel_distance(com[:, :2], 0.0, door) >= body.body_radius + door.thickness / 2)
          & (com[:, 1] >= body.body_radius))
    if not np.any(ok):
        dz = knob[2] - body.p_CS[2]
        raise DataError(
            f"door knob at {tuple(round(v, 3) for v in knob)} m in D: no approach pose puts it "
            f"within the right arm's reach ({body.reach_min:.3f}-{body.reach_max:.3f} m from "
            f"the shoulder, {body.p_CS[2]:.3f} m high; the knob is {dz:+.3f} m above it) with "
            f"the body ({body.body_radius} m disc) clear of the door; use a door whose knob the "
            "robot can reach (models/door.sdf: 0.48 m high)")
    w = np.asarray(W, dtype=float)[:3]
    err = com[ok] - g
    err[:, 2] = (err[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return com[ok][int(np.argmin((err * err * w).sum(-1)))]


def adapt_reference(path, start, goal, dims) -> np.ndarray:
    """The human's GMR path (already in robot units) moved to start at ``start`` and end at
    ``goal`` (both (6,)): the offsets at the two ends are blended by arc-length fraction, which
    keeps the path's shape (4.3.3: "an adapted trajectory for the robot")."""
    path = np.array(path, dtype=float)
    dims = list(dims)
    seg = np.linalg.norm(np.diff(path[:, dims], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    w = (s / s[-1] if s[-1] > 0 else np.linspace(0, 1, len(s)))[:, None]
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    out = path + (1 - w) * (start - path[0]) + w * (goal - path[-1])
    others = [i for i in range(len(STATE_NAMES)) if i not in dims]
    out[:, others] = start[others]
    return out
