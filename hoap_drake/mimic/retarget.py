"""Retargeting a dancer's tags to HOAP-3: scaling, foot contacts and two retargeters (thesis 2.4.1).

- `Hoap3Tags`: the 12 tags on HOAP-3 (`hoap_drake.mimic.clip.TAG_NAMES`: shoulder and elbow
  joint centres, the grasp point, hip / knee / ankle joint centres), their positions and
  translational Jacobians on a private plant.
- `scale_tags(p_WT_h, tags)`: the human tags scaled to HOAP-3 by segment lengths: the pelvis
  moves by the human's pelvis displacement times the leg-length ratio; hips at HOAP-3's hip width
  across the human's hip line; every limb segment keeps the human's direction with HOAP-3's
  length; the shoulders sit where HOAP-3's are in the trunk frame built from the human's
  shoulder and hip lines (`trunk_frames`).
- `foot_contacts(t, p_WF)`: a foot is on the floor where its height is within ``height_tol`` of
  its lowest and its speed under ``speed_tol`` (intervals shorter than ``min_duration`` dropped).
- `PseudoInverseRetargeter`: the thesis' retargeter: the arms by eq. 2.76-2.79 (the Jacobian
  pseudo-inverse of `hoap_drake.mimic.arm.ArmDifferentialIK`, the null-space term away from the
  joint limits) on the scaled hand tracks, the waist pitch from the trunk's lean; the legs are
  left to the walking stack (footsteps from the contacts).
- `QpRetargeter`: beyond the thesis, one `MathematicalProgram` (a QP) per frame over the
  whole-body velocity v (34): tag tracking as the cost, the stance feet fixed, the COM inside the
  stance feet's support polygon, joint-position and joint-velocity limits as constraints.

Derivations and findings: docs/dance.md#retargeting
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import MathematicalProgram, OsqpSolver

from hoap_drake.errors import DataError, SimulationError
from hoap_drake.mimic.arm import ArmDifferentialIK
from hoap_drake.mimic.clip import TAG_NAMES
from hoap_drake.robot.contact import FOOT_BODIES, sole_corners_F
from hoap_drake.robot.dynamics import MakeHoap3DynamicsPlant
from hoap_drake.robot.hoap3 import (
    BASE_BODY, GRASP_POINT_H, TRUNK_BODY, actuated_joints, hand_link_name, posture,
    standing_base_pose)
from hoap_drake.robot.joints import joint

__all__ = ["Hoap3Tags", "trunk_frames", "scale_tags", "foot_contacts", "flights", "Retargeted",
           "PseudoInverseRetargeter", "QpRetargeter", "tag_errors", "WAIST_JOINT"]

_I = {n: k for k, n in enumerate(TAG_NAMES)}
#: The joint whose child-frame origin is each tag (None: the grasp point of the hand).
_TAG_JOINT = {"r_shoulder": "RARM_JOINT1", "l_shoulder": "LARM_JOINT1",
              "r_elbow": "RARM_JOINT4", "l_elbow": "LARM_JOINT4", "r_hand": None,
              "l_hand": None, "r_hip": "RLEG_JOINT1", "l_hip": "LLEG_JOINT1",
              "r_knee": "RLEG_JOINT4", "l_knee": "LLEG_JOINT4", "r_foot": "RLEG_JOINT5",
              "l_foot": "LLEG_JOINT5"}
#: The waist's one joint (pitch): the trunk's lean.
WAIST_JOINT = "BODY_JOINT1"
#: Limb segments (from, to) scaled by their lengths.
_SEGMENTS = (("r_shoulder", "r_elbow"), ("r_elbow", "r_hand"), ("l_shoulder", "l_elbow"),
             ("l_elbow", "l_hand"), ("r_hip", "r_knee"), ("r_knee", "r_foot"),
             ("l_hip", "l_knee"), ("l_knee", "l_foot"))


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


class Hoap3Tags:
    """The 12 tags on HOAP-3 (module docstring) on a private floating-base plant.

    Attributes:
      plant, model, context: the private plant (`MakeHoap3DynamicsPlant`) and its context.
      q_standing: the robot's positions (35,) standing (the `standing` posture on the floor).
      p_standing: the tags (12, 3) standing, m.
      lengths: segment (from, to) -> its length on HOAP-3, m.
      hip_width: the distance between the hip joint centres, m.
      leg_length: hip to ankle, standing straight (thigh + shank), m.
      p_TS: the shoulders' midpoint from the hips' midpoint in the trunk frame standing (3,), m.
      shoulder_half_width: half the distance between the shoulder joint centres, m.
    """

    def __init__(self):
        self.plant, self.model = MakeHoap3DynamicsPlant()
        plant, model = self.plant, self.model
        self.context = plant.CreateDefaultContext()
        self._frames, self._points = [], []
        for name in TAG_NAMES:
            j = _TAG_JOINT[name]
            if j is None:
                side = "R" if name.startswith("r") else "L"
                self._frames.append(plant.GetBodyByName(hand_link_name(side), model).body_frame())
                self._points.append(GRASP_POINT_H.copy())
            else:
                self._frames.append(plant.GetJointByName(j, model).frame_on_child())
                self._points.append(np.zeros(3))
        self.joints = actuated_joints(plant, model)
        self.joint_names = [j.name() for j in self.joints]
        self.q_index = np.array([j.position_start() for j in self.joints])
        self.v_index = np.array([j.velocity_start() for j in self.joints])
        angles = posture("standing")
        ctx = plant.CreateDefaultContext()
        X_WB = standing_base_pose(plant, ctx, model, angles)
        plant.SetFreeBodyPose(ctx, plant.GetBodyByName(BASE_BODY, model), X_WB)
        self.q_standing = plant.GetPositions(ctx, model).copy()
        p = self.positions(self.q_standing)
        self.p_standing = p
        self.lengths = {seg: float(np.linalg.norm(p[_I[seg[1]]] - p[_I[seg[0]]]))
                        for seg in _SEGMENTS}
        # Straight-leg lengths (the standing knees are bent), from the joint origins.
        thigh = self._origin_distance("RLEG_JOINT3", "RLEG_JOINT4")
        shank = self._origin_distance("RLEG_JOINT4", "RLEG_JOINT5")
        self.lengths[("r_hip", "r_knee")] = self.lengths[("l_hip", "l_knee")] = thigh
        self.lengths[("r_knee", "r_foot")] = self.lengths[("l_knee", "l_foot")] = shank
        self.leg_length = thigh + shank
        self.hip_width = float(np.linalg.norm(p[_I["l_hip"]] - p[_I["r_hip"]]))
        R_WT = plant.EvalBodyPoseInWorld(
            self._set(self.q_standing), plant.GetBodyByName(TRUNK_BODY, model)).rotation().matrix()
        hips = 0.5 * (p[_I["r_hip"]] + p[_I["l_hip"]])
        shoulders = 0.5 * (p[_I["r_shoulder"]] + p[_I["l_shoulder"]])
        R = trunk_frames(p[None])[0][0]
        self.p_TS = R.T @ (shoulders - hips)
        self.R_WT_standing = R_WT
        self.shoulder_half_width = 0.5 * float(np.linalg.norm(p[_I["l_shoulder"]]
                                                              - p[_I["r_shoulder"]]))
        # The lean of the hips-to-shoulders line exceeds the waist angle by this (the
        # shoulders sit behind the waist axis), rad.
        R_T0, R_P0 = trunk_frames(p[None])
        w = self.joint_names.index(WAIST_JOINT)
        self.waist_lean_offset = float(_lean(R_T0, R_P0)[0] - self.q_standing[self.q_index[w]])
        self.position_lower = np.array([joint(n).lower for n in self.joint_names])
        self.position_upper = np.array([joint(n).upper for n in self.joint_names])
        self.velocity_limit = np.array([joint(n).velocity_limit for n in self.joint_names])

    def _origin_distance(self, a: str, b: str) -> float:
        ctx = self.plant.CreateDefaultContext()
        fa = self.plant.GetJointByName(a, self.model).frame_on_child()
        fb = self.plant.GetJointByName(b, self.model).frame_on_child()
        return float(np.linalg.norm(fb.CalcPose(ctx, fa).translation()))

    def _set(self, q):
        self.plant.SetPositions(self.context, self.model, q)
        return self.context

    def positions(self, q) -> np.ndarray:
        """The tags (12, 3) in World at the robot positions q (35,), m."""
        ctx = self._set(q)
        W = self.plant.world_frame()
        return np.array([self.plant.CalcPointsPositions(ctx, f, p[:, None], W)[:, 0]
                         for f, p in zip(self._frames, self._points)])

    def jacobians(self, q) -> np.ndarray:
        """d p_tag / d v (12, 3, 34) at q (35,), World, m per (rad/s or m/s)."""
        ctx = self._set(q)
        W = self.plant.world_frame()
        return np.array([self.plant.CalcJacobianTranslationalVelocity(
            ctx, JacobianWrtVariable.kV, f, p, W, W) for f, p in zip(self._frames, self._points)])


def trunk_frames(p_WT: np.ndarray):
    """(R_WTrunk, R_WPelvis), each (N, 3, 3), from the tags (N, 12, 3).

    The pelvis frame: y along the hip line (right to left hip), z World's vertical, x = y x z
    forward. The trunk frame: y along the shoulder line, z from the hips' midpoint to the
    shoulders' (made orthogonal to y), x = y x z.
    """
    p = np.asarray(p_WT, dtype=float)
    y_p = p[:, _I["l_hip"]] - p[:, _I["r_hip"]]
    y_p[:, 2] = 0.0
    y_p = _unit(y_p)
    z_p = np.broadcast_to([0.0, 0.0, 1.0], y_p.shape)
    R_P = np.stack([np.cross(y_p, z_p), y_p, z_p], axis=-1)
    y_t = _unit(p[:, _I["l_shoulder"]] - p[:, _I["r_shoulder"]])
    up = (0.5 * (p[:, _I["l_shoulder"]] + p[:, _I["r_shoulder"]])
          - 0.5 * (p[:, _I["l_hip"]] + p[:, _I["r_hip"]]))
    z_t = _unit(up - np.sum(up * y_t, axis=-1, keepdims=True) * y_t)
    R_T = np.stack([np.cross(y_t, z_t), y_t, z_t], axis=-1)
    return R_T, R_P


def scale_tags(p_WT_h: np.ndarray, tags: Hoap3Tags, *, start_xy=(0.0, 0.0),
               start_yaw: float = 0.0) -> np.ndarray:
    """The human tags (N, 12, 3) scaled to HOAP-3 (module docstring), (N, 12, 3) in World, m.

    The robot's standing pelvis is the reference of the first frame; the human's pelvis
    displacement from its first frame is scaled by the leg-length ratio and turned so that the
    human's first heading becomes `start_yaw`, from `start_xy`.
    """
    p = np.asarray(p_WT_h, dtype=float)
    if p.ndim != 3 or p.shape[1:] != (len(TAG_NAMES), 3) or not np.all(np.isfinite(p)):
        raise DataError(f"scale_tags: tags of shape {p.shape}; expected finite (N, 12, 3)")
    R_T, R_P = trunk_frames(p)
    hips_h = 0.5 * (p[:, _I["r_hip"]] + p[:, _I["l_hip"]])
    leg_h = np.median(np.linalg.norm(p[:, _I["r_knee"]] - p[:, _I["r_hip"]], axis=1)
                      + np.linalg.norm(p[:, _I["r_foot"]] - p[:, _I["r_knee"]], axis=1))
    s = tags.leg_length / leg_h
    yaw0 = math.atan2(R_P[0, 1, 0], R_P[0, 0, 0])
    c, sn = math.cos(start_yaw - yaw0), math.sin(start_yaw - yaw0)
    Rz = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    ps = tags.p_standing
    hips_r0 = 0.5 * (ps[_I["r_hip"]] + ps[_I["l_hip"]]) + np.r_[start_xy, 0.0]
    out = np.empty_like(p)
    hips_r = hips_r0 + s * (hips_h - hips_h[0]) @ Rz.T
    R_Pr = Rz @ R_P
    R_Tr = Rz @ R_T
    half = 0.5 * tags.hip_width
    out[:, _I["r_hip"]] = hips_r - half * R_Pr[:, :, 1]
    out[:, _I["l_hip"]] = hips_r + half * R_Pr[:, :, 1]
    shoulders = hips_r + np.einsum("nij,j->ni", R_Tr, tags.p_TS)
    out[:, _I["r_shoulder"]] = shoulders - tags.shoulder_half_width * R_Tr[:, :, 1]
    out[:, _I["l_shoulder"]] = shoulders + tags.shoulder_half_width * R_Tr[:, :, 1]
    for a, b in _SEGMENTS:
        u = _unit(p[:, _I[b]] - p[:, _I[a]]) @ Rz.T
        out[:, _I[b]] = out[:, _I[a]] + tags.lengths[(a, b)] * u
    return out


def _runs(mask: np.ndarray):
    """(start, end) index pairs (inclusive) of the True runs of a 1-D mask."""
    d = np.diff(np.r_[0, mask.astype(int), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1))


def foot_contacts(t: np.ndarray, p_WF: np.ndarray, *, height_tol: float = 0.05,
                  speed_tol: float = 1.5, min_duration: float = 0.05,
                  max_flight: float = 0.15, jump_clearance: float = 0.06) -> np.ndarray:
    """Whether each foot (N, 2, 3: right, left ankle) is on the floor, (N, 2) bool.

    On the floor: the ankle within `height_tol` of the floor level (the median height of the
    lower ankle: robust to the tracker's noise; a foot on its toes still counts) and slower
    than `speed_tol`; contacts
    shorter than `min_duration` are dropped; a gap with neither foot down shorter than
    `max_flight` (first to last sample without contact; 0.15 s is a 3 cm jump), or in which
    the lower ankle never rises `jump_clearance` above the floor level (a foot sliding or
    turning faster than `speed_tol`, or the tracker's noise), is given to the lower foot; the
    rest is left without contact: a jump, which the retargeters refuse.
    `p_WF` are the filtered tracks (through occlusions, the filter's estimate).
    """
    t = np.asarray(t, dtype=float)
    p = np.asarray(p_WF, dtype=float)
    if p.ndim != 3 or p.shape[1:] != (2, 3) or p.shape[0] != t.size:
        raise DataError(f"foot_contacts: feet of shape {p.shape}; expected ({t.size}, 2, 3)")
    v = np.linalg.norm(np.gradient(p, t, axis=0), axis=-1)
    z = p[..., 2]
    floor = float(np.median(z.min(axis=1)))
    on = (z <= floor + height_tol) & (v <= speed_tol)
    for f in range(2):
        for a, b in _runs(on[:, f]):
            if t[b] - t[a] < min_duration and 0 < a and b < t.size - 1:
                on[a:b + 1, f] = False
    for a, b in _runs(~on.any(axis=1)):
        lower = z[a:b + 1].min(axis=1)
        if t[b] - t[a] <= max_flight + 1e-9 or lower.max() - floor <= jump_clearance:
            on[np.arange(a, b + 1), np.argmin(z[a:b + 1], axis=1)] = True
    return on


def flights(t: np.ndarray, contacts: np.ndarray) -> list[tuple[float, float]]:
    """The (start, end) times, s, where neither foot is on the floor."""
    return [(float(t[a]), float(t[b])) for a, b in _runs(~np.asarray(contacts).any(axis=1))]


@dataclasses.dataclass
class Retargeted:
    """A retargeter's output over a clip's frames.

    Attributes:
      t: (N,) s; q: (N, 35) the robot's positions (floating base first, plant order);
      p_robot: (N, 12, 3) the robot's tags, m; solve_time: (N,) wall time per frame, s;
      joint_names: the actuated joints (actuator order) of `joint_angles`;
      joint_angles: (N, 28) rad.
    """

    t: np.ndarray
    q: np.ndarray
    p_robot: np.ndarray
    solve_time: np.ndarray
    joint_names: list
    joint_angles: np.ndarray


def tag_errors(p_robot: np.ndarray, p_target: np.ndarray) -> dict:
    """Per tag: {"mean": m, "max": m} of the distance between robot and scaled human tags."""
    d = np.linalg.norm(np.asarray(p_robot) - np.asarray(p_target), axis=-1)
    return {name: {"mean": float(d[:, k].mean()), "max": float(d[:, k].max())}
            for k, name in enumerate(TAG_NAMES)}


def _lean(R_T: np.ndarray, R_P: np.ndarray) -> np.ndarray:
    """The trunk's forward lean in the pelvis frame (N,), rad."""
    z_t = R_T[:, :, 2]
    return np.arctan2(np.sum(z_t * R_P[:, :, 0], axis=-1), np.sum(z_t * R_P[:, :, 2], axis=-1))


def _waist_angle(tags, R_T: np.ndarray, R_P: np.ndarray, lower: float,
                 upper: float) -> np.ndarray:
    """The waist angle giving HOAP-3's trunk the lean of the targets' (rad), clipped to the
    waist's limits."""
    return np.clip(_lean(R_T, R_P) - tags.waist_lean_offset, lower, upper)


def _base_following(tags: Hoap3Tags, p_target: np.ndarray, R_P: np.ndarray) -> np.ndarray:
    """The floating base's positions (N, 7: quaternion wxyz, xyz) that carry the standing
    robot's hips onto the targets' hip midpoint with the targets' pelvis yaw (what the walking
    stack does for the pseudo-inverse retargeter in the simulation)."""
    ps = tags.p_standing
    hips0 = 0.5 * (ps[_I["r_hip"]] + ps[_I["l_hip"]])
    q0 = tags.q_standing
    p_B0 = q0[4:7] - hips0
    hips = 0.5 * (p_target[:, _I["r_hip"]] + p_target[:, _I["l_hip"]])
    yaw = np.arctan2(R_P[:, 1, 0], R_P[:, 0, 0])
    out = np.empty((len(yaw), 7))
    w0, v0 = q0[0], q0[1:4]
    for k, y in enumerate(yaw):
        qz = np.array([math.cos(y / 2), 0.0, 0.0, math.sin(y / 2)])
        # quaternion product qz * q0 (w first)
        w = qz[0] * w0 - np.dot(qz[1:], v0)
        v = qz[0] * v0 + w0 * qz[1:] + np.cross(qz[1:], v0)
        c, s = math.cos(y), math.sin(y)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        out[k, 0], out[k, 1:4] = w, v
        out[k, 4:7] = hips[k] + Rz @ p_B0
    return out


class PseudoInverseRetargeter:
    """The arms by eq. 2.76-2.79 and the waist from the trunk's lean; the lower body standing.

    Args:
      tags: the robot's tags (`Hoap3Tags`).
      gain: K of eq. 2.76, 1/s.
      damping, null_gain: the `ArmDifferentialIK`'s lambda (m) and k_l (1/s, eq. 2.79).
      substeps: integration steps per frame.
      waist_range: [lo, hi] of the waist angle, rad, within the joint's limits (HOAP-3 cannot
        lean as far as a dancer and keep its balance).
    """

    def __init__(self, tags: Hoap3Tags, *, gain: float = 30.0, damping: float = 0.03,
                 null_gain: float = 2.0, substeps: int = 1, waist_range=None):
        self.tags = tags
        self.arms = {s: ArmDifferentialIK(s, damping=damping, null_gain=null_gain) for s in "RL"}
        self.gain, self.substeps = float(gain), int(substeps)
        self._w = tags.joint_names.index(WAIST_JOINT)
        lo, hi = tags.position_lower[self._w], tags.position_upper[self._w]
        if waist_range is not None:
            lo, hi = max(lo, float(waist_range[0])), min(hi, float(waist_range[1]))
        self.waist_range = (lo, hi)
        self._vmax = {s: tags.velocity_limit[[tags.joint_names.index(n) for n in a.joint_names]]
                      for s, a in self.arms.items()}

    def run(self, t, p_target, v_target, *, rate_limit: bool = True) -> Retargeted:
        """The robot following the scaled tags `p_target` (N, 12, 3) with velocities
        `v_target` (N, 12, 3) over times t (N,). With `rate_limit`, each arm joint moves at
        most its velocity limit times the frame's step."""
        import time

        tags = self.tags
        t = np.asarray(t, dtype=float)
        R_T, R_P = trunk_frames(p_target)
        waist = _waist_angle(tags, R_T, R_P, *self.waist_range)
        q = tags.q_standing.copy()
        q_arm = {s: q[a.position_indices].copy() for s, a in self.arms.items()}
        hand = {"R": _I["r_hand"], "L": _I["l_hand"]}
        shoulder = {"R": _I["r_shoulder"], "L": _I["l_shoulder"]}
        Q, P, T = [], [], []
        iw = tags.q_index[self._w]
        base = _base_following(tags, p_target, R_P)
        for k in range(t.size):
            t0 = time.perf_counter()
            dt = (t[k] - t[k - 1]) if k > 0 else (t[1] - t[0])
            q[iw] = waist[k]
            q[:7] = base[k]
            h = dt / self.substeps
            for s, arm in self.arms.items():
                # The arm's shape (hand from shoulder) on the robot's own shoulder.
                # Eq. 2.76 by explicit Euler over [t_{k-1}, t_k]: the target and its velocity
                # at the step's start (k - 1), the Jacobian on the current angles.
                j = max(k - 1, 0)
                p_sh = tags.positions(q)[shoulder[s]]
                target = p_sh + (p_target[j, hand[s]] - p_target[j, shoulder[s]])
                v = v_target[j, hand[s]]
                for _ in range(self.substeps if k > 0 else 40):
                    q[arm.position_indices] = q_arm[s]
                    q_prev = q_arm[s]
                    q_arm[s], _, _ = arm.step(q, q_arm[s], target, v if k > 0 else 0 * v,
                                              h, self.gain if k > 0 else 0.5 / h)
                    if rate_limit and k > 0:
                        q_arm[s] = q_prev + np.clip(q_arm[s] - q_prev, -self._vmax[s] * h,
                                                    self._vmax[s] * h)
                q[arm.position_indices] = q_arm[s]
            T.append(time.perf_counter() - t0)
            Q.append(q.copy())
            P.append(tags.positions(q))
        Q = np.array(Q)
        return Retargeted(t, Q, np.array(P), np.array(T), tags.joint_names,
                          Q[:, tags.q_index])


class QpRetargeter:
    """One QP per frame over the whole-body velocity (module docstring).

    Args:
      tags: the robot's tags (`Hoap3Tags`).
      weights: (12,) per-tag weights of the tracking cost.
      com_margin: the COM stays this far inside the support polygon, m.
      regularization: weight of |v|^2 in the cost.
      substeps: QPs per frame (each over dt / substeps).
    """

    def __init__(self, tags: Hoap3Tags, *, weights=None, com_margin: float = 0.01,
                 regularization: float = 1e-6, substeps: int = 1):
        self.tags = tags
        self.weights = np.ones(len(TAG_NAMES)) if weights is None else np.asarray(weights, float)
        self.com_margin, self.reg, self.substeps = com_margin, regularization, int(substeps)
        plant = tags.plant
        self._feet = {s: plant.GetBodyByName(FOOT_BODIES[s], tags.model).body_frame() for s in "RL"}
        self._solver = OsqpSolver()
        self.nv = plant.num_velocities()

    def _support(self, q, stance):
        plant, ctx = self.tags.plant, self.tags._set(q)
        pts = []
        for s in stance:
            X = self._feet[s].CalcPoseInWorld(ctx)
            pts.append((X.GetAsMatrix4() @ np.c_[sole_corners_F(s), np.ones(4)].T).T[:, :2])
        from scipy.spatial import ConvexHull

        pts = np.vstack(pts)
        poly = pts[ConvexHull(pts).vertices]
        e = np.roll(poly, -1, axis=0) - poly
        n = np.c_[e[:, 1], -e[:, 0]] / np.linalg.norm(e, axis=1)[:, None]  # outward (CCW)
        b = np.sum(n * poly, axis=1) - self.com_margin
        return n, b

    def step(self, q, targets, stance, dt):
        """One QP: the positions after dt, (35,). `stance`: sides on the floor."""
        tags, plant = self.tags, self.tags.plant
        ctx = tags._set(q)
        W = plant.world_frame()
        p = tags.positions(q)
        J = tags.jacobians(q)
        prog = MathematicalProgram()
        v = prog.NewContinuousVariables(self.nv, "v")
        # Tracking cost: sum_k w_k |p_k + J_k v dt - target_k|^2 + reg |v|^2.
        H = self.reg * np.eye(self.nv)
        g = np.zeros(self.nv)
        for k in range(len(TAG_NAMES)):
            A = J[k] * dt
            r = p[k] - targets[k]
            H += self.weights[k] * A.T @ A
            g += self.weights[k] * A.T @ r
        prog.AddQuadraticCost(2 * H, 2 * g, v, is_convex=True)
        for s in stance:
            Jf = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, self._feet[s],
                                                   np.zeros(3), W, W)
            prog.AddLinearEqualityConstraint(Jf, np.zeros(6), v)
        if stance:
            n, b = self._support(q, stance)
            Jc = plant.CalcJacobianCenterOfMassTranslationalVelocity(
                ctx, JacobianWrtVariable.kV, W, W)[:2]
            com = plant.CalcCenterOfMassPositionInWorld(ctx)[:2]
            # n (com + Jc v dt) <= b, relaxed to the current violation if already outside.
            rhs = np.maximum(b - n @ com, 0.0)
            prog.AddLinearConstraint(n @ Jc * dt, np.full(len(b), -np.inf), rhs, v)
        iv, iq = tags.v_index, tags.q_index
        qj = q[iq]
        lo = np.maximum(-tags.velocity_limit, (tags.position_lower - qj) / dt)
        hi = np.minimum(tags.velocity_limit, (tags.position_upper - qj) / dt)
        lo = np.minimum(lo, 0.0)
        hi = np.maximum(hi, 0.0)
        prog.AddBoundingBoxConstraint(lo, hi, v[iv])
        result = self._solver.Solve(prog)
        if not result.is_success():
            raise SimulationError(f"QpRetargeter: the QP failed ({result.get_solution_result()})")
        vs = result.GetSolution(v)
        qdot = plant.MapVelocityToQDot(ctx, vs)
        q_next = q + qdot * dt
        b = plant.GetBodyByName(BASE_BODY, tags.model).floating_positions_start()
        q_next[b:b + 4] /= np.linalg.norm(q_next[b:b + 4])
        return q_next

    def run(self, t, p_target, contacts, *, q0=None) -> Retargeted:
        """The robot following `p_target` (N, 12, 3) with the feet on the floor where
        `contacts` (N, 2: right, left) says; refuses a frame with no foot on the floor (a jump:
        SimulationError naming the time)."""
        import time

        tags = self.tags
        t = np.asarray(t, dtype=float)
        q = tags.q_standing.copy() if q0 is None else np.asarray(q0, float).copy()
        Q, P, T = [], [], []
        for k in range(t.size):
            t0 = time.perf_counter()
            stance = [s for s, on in zip("RL", contacts[k]) if on]
            if not stance:
                raise SimulationError(f"QpRetargeter: no foot on the floor at t = {t[k]:.3f} s "
                                      "(a jump); HOAP-3 cannot follow a flight phase")
            if k > 0:
                h = (t[k] - t[k - 1]) / self.substeps
                for _ in range(self.substeps):
                    q = self.step(q, p_target[k], stance, h)
            else:
                for _ in range(10):  # settle on the first frame's targets
                    q = self.step(q, p_target[0], ["R", "L"], 1.0 / 60)
            T.append(time.perf_counter() - t0)
            Q.append(q.copy())
            P.append(tags.positions(q))
        Q = np.array(Q)
        return Retargeted(t, Q, np.array(P), np.array(T), tags.joint_names, Q[:, tags.q_index])
