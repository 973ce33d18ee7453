"""Closed-form inverse kinematics of one HOAP-3 leg: pelvis and sole poses -> six joint angles.

- `leg_ik`, `leg_ik_batch`: hip yaw, roll, pitch, knee, ankle pitch, roll from the pelvis and
  sole poses (thesis 2.3.4); exact, about 20 us per call or 1-2 us per sample batched.
  Out-of-reach soles and angles beyond the joint limits raise DataError.
- `leg_hip_position` (the hip in the pelvis frame), `sole_pose` (a flat sole pose).

The whole-body COM IK built on it is in `walking.whole_body_ik`.

Derivations and findings: docs/chapter2.md#closed-form-leg-ik
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from hoap_drake.errors import DataError, ModelError
from hoap_drake.robot.joints import joint, leg_joint_names
from hoap_drake.robot.urdf import ANKLE_TO_SOLE, HIP_OFFSET, SHANK, THIGH

__all__ = [
    "leg_ik",
    "leg_ik_batch",
    "leg_hip_position",
    "sole_pose",
]

_SIDE_NAME = {"R": "right", "L": "left"}
#: Leg reach, m (straight knee) and its lower bound.
REACH_MAX = THIGH + SHANK
REACH_MIN = abs(THIGH - SHANK)
#: Slack on the reach and the joint limits for rounding (a straight knee reads acos(1 + 1e-16)).
_REACH_SLACK = 1e-12
_LIMIT_SLACK = 1e-12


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
