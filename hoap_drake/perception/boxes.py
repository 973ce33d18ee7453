"""Bounding boxes of obstacle clusters standing on the floor.

`fit_box` gives an oriented box (the minimum-area rectangle of the points in the floor frame,
`min_area_rectangle`, extruded from the floor to a high percentile of the heights; yaw in
[-pi/4, pi/4)) and an axis-aligned box; `floor_frame` is the floor frame F (z along the
floor's normal).

Derivations and findings: docs/chapter6.md#obstacle-boxes
"""

import math

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from hoap_drake.environment import Obstacle, Plane


def floor_frame(floor: Plane) -> tuple[np.ndarray, np.ndarray]:
    """(R_WF, p_WF): the floor frame, F's z the upward normal (docs/chapter6.md#obstacle-boxes)."""
    n = floor.normal if floor.normal[2] >= 0 else -floor.normal
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - n[1] * n
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(n, x), n])
    offset = floor.offset if floor.normal[2] >= 0 else -floor.offset
    return R, -offset * n


def min_area_rectangle(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(centre (2,), size (2,), angle) of the smallest rectangle holding the 2-D points; the
    angle (rad, in [-pi/4, pi/4)) turns the frame's x axis onto the rectangle's first side."""
    uv = np.asarray(uv, dtype=float)
    try:
        hull = uv[ConvexHull(uv).vertices] if len(uv) >= 3 else uv
    except QhullError:  # collinear or repeated points
        hull = uv
    if len(hull) < 2:
        return uv.mean(axis=0), np.zeros(2), 0.0
    edges = np.diff(np.vstack([hull, hull[:1]]), axis=0)
    angles = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), math.pi / 2))
    c, s = np.cos(angles), np.sin(angles)
    # Hull points in each candidate frame: a = p . (c, s), b = p . (-s, c).
    a = hull[:, :1] * c + hull[:, 1:] * s
    b = -hull[:, :1] * s + hull[:, 1:] * c
    area = (a.max(0) - a.min(0)) * (b.max(0) - b.min(0))
    k = int(np.argmin(area))
    theta = float(angles[k])
    size = np.array([a[:, k].max() - a[:, k].min(), b[:, k].max() - b[:, k].min()])
    mid = np.array([(a[:, k].max() + a[:, k].min()) / 2, (b[:, k].max() + b[:, k].min()) / 2])
    centre = np.array([mid[0] * c[k] - mid[1] * s[k], mid[0] * s[k] + mid[1] * c[k]])
    if theta >= math.pi / 4:  # the equivalent heading closest to the axes, sides swapped
        theta -= math.pi / 2
        size = size[::-1]
    return centre, size, theta


def fit_box(points_W: np.ndarray, floor: Plane, obstacle_id: str,
            top_percentile: float = 100.0) -> Obstacle:
    """The oriented and the axis-aligned box of one cluster standing on `floor`; its height is
    the `top_percentile` percentile of the points' heights (100: the highest point)."""
    R_WF, p_WF = floor_frame(floor)
    p_F = (points_W - p_WF) @ R_WF
    height = max(float(np.percentile(p_F[:, 2], top_percentile)), 0.0)
    centre_uv, size_uv, theta = min_area_rectangle(p_F[:, :2])
    c, s = math.cos(theta), math.sin(theta)
    R_FB = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    centre_W = p_WF + R_WF @ np.r_[centre_uv, height / 2]
    feet = points_W - np.outer(p_F[:, 2], R_WF[:, 2])
    both = np.vstack([points_W, feet])
    return Obstacle(id=obstacle_id, center=centre_W, size=np.r_[size_uv, height],
                    rotation=R_WF @ R_FB, aabb_min=both.min(0), aabb_max=both.max(0),
                    n_points=len(points_W))
