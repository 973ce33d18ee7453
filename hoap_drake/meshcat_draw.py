"""Drawing into Meshcat: boxes, polylines, footstep outlines and markers under one scene path.

The scene objects a run shows beside the robot (perceived obstacles, planned paths, footsteps,
start and goal), drawn once before a recording starts so that the recording's static HTML keeps
them. Plain functions on a `pydrake.geometry.Meshcat`; every one takes a Meshcat path (e.g.
``perception/boxes/obstacle_0``) under which it (re)places its object, world-frame poses and
points (m), and an `Rgba` (alpha < 1: see-through). Used by the perception scenario
(`hoap_drake.perception.plots.draw_in_meshcat`) and the scenarios' visualization
(`hoap_drake.scenarios.visualization`).
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw

#: Default colours: perceived obstacles (see-through slate), paths (red), footsteps (right
#: red, left blue), markers.
OBSTACLE_RGBA = Rgba(0.2, 0.2, 0.25, 0.35)
PATH_RGBA = Rgba(0.9, 0.1, 0.1, 1.0)
RIGHT_FOOT_RGBA = Rgba(0.85, 0.2, 0.2, 1.0)
LEFT_FOOT_RGBA = Rgba(0.2, 0.35, 0.85, 1.0)


def _points_3xN(points, z: float) -> np.ndarray:
    """(N, 2) or (N, 3) points -> a 3 x N array (2D points at height `z`)."""
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] not in (2, 3) or len(P) < 1:
        raise ValueError(f"points must be an (N, 2) or (N, 3) array with N >= 1, got shape "
                         f"{P.shape}")
    if P.shape[1] == 2:
        P = np.column_stack([P, np.full(len(P), z)])
    if not np.all(np.isfinite(P)):
        raise ValueError("points must be finite")
    return P.T.copy()


def draw_box(meshcat: Meshcat, path: str, size, X_WB: RigidTransform,
             rgba: Rgba = OBSTACLE_RGBA) -> None:
    """A box of `size` (x, y, z extents, m; each at least 1 mm) centred at the pose `X_WB`."""
    size = np.maximum(np.asarray(size, dtype=float), 1e-3)
    meshcat.SetObject(path, Box(*size), rgba)
    meshcat.SetTransform(path, X_WB)


def draw_polyline(meshcat: Meshcat, path: str, points, *, z: float = 0.01,
                  line_width: float = 4.0, rgba: Rgba = PATH_RGBA) -> None:
    """A polyline through `points` ((N, 2) at height `z`, or (N, 3), m), `line_width` pixels
    wide (browsers may draw 1 px whatever the width)."""
    meshcat.SetLine(path, _points_3xN(points, z), line_width, rgba)


def footprint_corners(x: float, y: float, yaw: float, length: float, width: float,
                      centre_ahead: float = 0.0) -> np.ndarray:
    """The 4 corners (4 x 2, m, counter-clockwise) of a `length` x `width` sole at (x, y)
    heading `yaw` (rad), its centre `centre_ahead` m ahead of (x, y) along the heading."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * [length / 2, width / 2]
    local = half + [centre_ahead, 0.0]
    return local @ R.T + [x, y]


def draw_footsteps(meshcat: Meshcat, path: str, steps, *, length: float, width: float,
                   centre_ahead: float = 0.0, sides=None, z: float = 0.002,
                   line_width: float = 2.0) -> None:
    """Footstep outlines: `steps` is (N, 3) rows (x, y, yaw) in m, m, rad (where the ankle
    lands, heading); each a `length` x `width` rectangle whose centre lies `centre_ahead` m
    ahead of (x, y). `sides` ("R" / "L" per step, or None) colours them right red, left blue;
    the outlines go under ``path/right`` and ``path/left`` (``path/steps`` without sides)."""
    S = np.asarray(steps, dtype=float)
    if S.ndim != 2 or S.shape[1] != 3:
        raise ValueError(f"steps must be an (N, 3) array of x, y, yaw, got shape {S.shape}")
    if sides is not None and len(sides) != len(S):
        raise ValueError(f"{len(sides)} sides for {len(S)} steps")
    groups = {"steps": (list(range(len(S))), PATH_RGBA)} if sides is None else {
        "right": ([i for i, s in enumerate(sides) if s == "R"], RIGHT_FOOT_RGBA),
        "left": ([i for i, s in enumerate(sides) if s == "L"], LEFT_FOOT_RGBA)}
    for name, (indices, rgba) in groups.items():
        if indices:
            draw_outlines(meshcat, f"{path}/{name}",
                          [footprint_corners(*S[i], length, width, centre_ahead)
                           for i in indices], z=z, line_width=line_width, rgba=rgba)


def draw_outlines(meshcat: Meshcat, path: str, polygons, *, z: float = 0.002,
                  line_width: float = 2.0, rgba: Rgba = PATH_RGBA) -> None:
    """Closed outlines of `polygons` (each (K, 2) at height `z`, or (K, 3), m) as one set of
    line segments at `path`."""
    polygons = [np.asarray(P, dtype=float) for P in polygons]
    if not polygons:
        raise ValueError("no polygons to draw")
    A = np.vstack(polygons)
    B = np.vstack([np.roll(P, -1, axis=0) for P in polygons])
    meshcat.SetLineSegments(path, _points_3xN(A, z), _points_3xN(B, z), line_width, rgba)


def draw_marker(meshcat: Meshcat, path: str, p_WM, *, radius: float = 0.03,
                rgba: Rgba = PATH_RGBA) -> None:
    """A sphere of `radius` (m) at the point `p_WM` ((x, y) on the floor at height `radius`,
    or (x, y, z), m)."""
    p = np.asarray(p_WM, dtype=float)
    if p.shape == (2,):
        p = np.array([p[0], p[1], radius])
    meshcat.SetObject(path, Sphere(radius), rgba)
    meshcat.SetTransform(path, RigidTransform(p))


def pose_xyz_rpy(xyz, rpy=(0.0, 0.0, 0.0)) -> RigidTransform:
    """A `RigidTransform` from a position (m) and roll-pitch-yaw angles (rad)."""
    return RigidTransform(RollPitchYaw(*rpy), np.asarray(xyz, dtype=float))
