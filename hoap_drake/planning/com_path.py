"""A COM path for HOAP-3 through the perceived room (thesis 6.3.1 and 6.4.1), ready for the
walking footstep planner.

`plan_com_path(environment, start_xy, goal_xy, ...)` -> `PlanResult`: the free space of a disc
of radius ``robot_radius + margin`` (`FreeSpace`), RRT-Connect (seeded), shortcutting, corners
rounded by arcs no tighter than ``min_corner_radius`` (else left sharp, and the walker turns
there in place), and resampling. The default ``min_corner_radius`` (0.2 m) is the tightest arc
`plan_along_path` walks at full step length.

Derivations and findings: docs/chapter6.md#com-path
"""

import dataclasses
import math
import time
from typing import Optional

import numpy as np

from hoap_drake.environment import Environment
from hoap_drake.planning.free_space import FreeSpace
from hoap_drake.planning.rrt import PlanningError, rrt_connect

#: The radius of HOAP-3's footprint disc: half the diagonal of its two soles together
#: (about 108 x 160 mm), m.
HOAP3_FOOTPRINT_RADIUS = 0.5 * math.hypot(0.108, 0.160)


@dataclasses.dataclass
class PathConfig:
    """Settings of `plan_com_path` beyond its required arguments (SI units)."""

    step: float = 0.2
    shortcut_attempts: int = 60
    smoothing_allowance: float = 0.05
    corner_radius: float = 0.3
    min_corner_radius: float = 0.2
    spacing: float = 0.05
    max_vertex_turn: float = 0.1
    grid_resolution: float = 0.02

    def validate(self, where: str = "path") -> "PathConfig":
        from hoap_drake.errors import ConfigError

        for name in ("step", "spacing", "max_vertex_turn", "grid_resolution"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{where}.{name} must be > 0, got {getattr(self, name)}")
        for name in ("smoothing_allowance", "corner_radius", "min_corner_radius"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{where}.{name} must be >= 0, got {getattr(self, name)}")
        if self.shortcut_attempts < 0:
            raise ConfigError(f"{where}.shortcut_attempts must be >= 0")
        return self


@dataclasses.dataclass
class PlanResult:
    """A planned COM path and how it was found.

    Attributes:
      path: the final path (K x 2), start to goal.
      rrt_path: the RRT-Connect path before shortcutting; shortcut: after shortcutting.
      stats: RRT statistics (iterations, tree sizes, time) and the times of each stage, ms.
      trees: the RRT's start and goal trees (their vertices and parents), for plots.
      clearance_min: least distance from the path to an obstacle or a wall, m.
      curvature_max: the curvature of the tightest rounded corner, 1/m (0: none).
      sharp_corners: corners left sharp (no arc of at least ``min_corner_radius`` fits there):
        the walker turns in place at them.
      length: the path's length, m.
    """

    path: np.ndarray
    rrt_path: np.ndarray
    shortcut: np.ndarray
    stats: dict
    trees: tuple
    clearance_min: float
    curvature_max: float
    sharp_corners: int
    length: float


def footprints(environment: Environment) -> list:
    """The obstacles' footprints (name, centre xy, yaw, half sizes xy) for `FreeSpace`."""
    return [(o.id, o.center[:2], o.yaw, o.size[:2] / 2) for o in environment.obstacles]


def free_space(environment: Environment, robot_radius: float, margin: float,
               resolution: float = 0.01) -> FreeSpace:
    return FreeSpace(footprints(environment), environment.bounds, robot_radius + margin,
                     resolution)


def path_length(path) -> float:
    P = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()) if len(P) > 1 else 0.0


def path_clearance(space: FreeSpace, path) -> float:
    """Exact least distance from the polyline to an obstacle footprint or a wall, m."""
    P = np.asarray(path, dtype=float)
    walls = float(space.wall_distances(P).min())   # the room is convex: vertices suffice
    obstacles = min((space.segment_obstacle_distance(a, b) for a, b in zip(P[:-1], P[1:])),
                    default=float(space.clearance(P).min()))
    return min(walls, obstacles)


def _check_end(space: FreeSpace, q, which: str) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (2,) or not np.all(np.isfinite(q)):
        raise PlanningError(f"{which} {q.tolist() if q.ndim else q} must be a finite (x, y) in m")
    if space.point_free(q):
        return q
    name, dist = space.nearest(q)
    need = (f"needs {space.radius:.3f} m: robot radius plus margin; move the {which} or lower "
            "the margin")
    if dist < 0:
        where = "outside the room" if name.startswith("the wall") else f"inside obstacle {name}"
        raise PlanningError(f"{which} ({q[0]:.3f}, {q[1]:.3f}) lies {where}; {need}",
                            {"which": which, "nearest": name, "distance_m": dist})
    raise PlanningError(f"{which} ({q[0]:.3f}, {q[1]:.3f}) is {dist:.3f} m from {name}, {need}",
                        {"which": which, "nearest": name, "distance_m": dist})


def shortcut(path: np.ndarray, motion_free, attempts: int, rng: np.random.Generator) -> np.ndarray:
    """Random shortcuts between points along the path, then a greedy pass over its vertices."""
    P = [np.asarray(p, dtype=float) for p in path]
    for _ in range(attempts):
        if len(P) < 3:
            break
        seg = np.linalg.norm(np.diff(np.array(P), axis=0), axis=1)
        S = np.r_[0.0, np.cumsum(seg)]
        s1, s2 = np.sort(rng.uniform(0.0, S[-1], size=2))
        i, j = int(np.searchsorted(S, s1, side="right") - 1), int(np.searchsorted(S, s2, side="right") - 1)
        if j <= i:
            continue
        a = P[i] + (s1 - S[i]) / seg[i] * (P[i + 1] - P[i]) if seg[i] > 0 else P[i]
        j = min(j, len(P) - 2)
        b = P[j] + (s2 - S[j]) / seg[j] * (P[j + 1] - P[j]) if seg[j] > 0 else P[j]
        if motion_free(a, b):
            P = P[:i + 1] + [a, b] + P[j + 1:]
    # Greedy: from each kept vertex, jump to the farthest vertex in sight.
    out = [P[0]]
    i = 0
    while i < len(P) - 1:
        j = len(P) - 1
        while j > i + 1 and not motion_free(P[i], P[j]):
            j -= 1
        out.append(P[j])
        i = j
    # Drop repeated points.
    Q = [out[0]]
    for p in out[1:]:
        if np.linalg.norm(p - Q[-1]) > 1e-9:
            Q.append(p)
    return np.array(Q)


def _arc_free(space: FreeSpace, centre, r, a0, a1, radius) -> bool:
    n = max(8, int(abs(a1 - a0) * r / 0.005) + 1)
    a = np.linspace(a0, a1, n)
    pts = centre + r * np.column_stack([np.cos(a), np.sin(a)])
    return bool(space.clearance(pts).min() >= radius)


def round_corners(path: np.ndarray, space: FreeSpace, corner_radius: float, spacing: float,
                  max_turn: float, min_radius: float = 0.0) -> tuple[np.ndarray, float, int]:
    """Fillets at the interior vertices (docs/chapter6.md#com-path, step 4), resampling (step 5).
    Returns (path, curvature of the tightest arc in 1/m, number of corners left sharp)."""
    P = np.asarray(path, dtype=float)
    if len(P) < 3 or corner_radius <= 0:
        return _resample_line(P, spacing), 0.0, _sharp_corners(P)
    # For each interior vertex: the fillet (tangent points, centre, radius, angles) or None.
    seg = np.diff(P, axis=0)
    L = np.linalg.norm(seg, axis=1)
    fillets = []
    for k in range(1, len(P) - 1):
        u_in, u_out = seg[k - 1] / L[k - 1], seg[k] / L[k]
        cross = u_in[0] * u_out[1] - u_in[1] * u_out[0]
        phi = math.atan2(cross, float(u_in @ u_out))           # signed turn
        if abs(phi) < 1e-6:
            fillets.append(None)
            continue
        r = min(corner_radius, min(L[k - 1], L[k]) / 2 / math.tan(abs(phi) / 2))
        found = None
        while r >= max(min_radius, 0.01):
            t = r * math.tan(abs(phi) / 2)
            p_in, p_out = P[k] - u_in * t, P[k] + u_out * t
            normal = np.array([-u_in[1], u_in[0]]) * (1 if phi > 0 else -1)
            centre = p_in + normal * r
            a0 = math.atan2(*(p_in - centre)[::-1])
            a1 = a0 + phi
            if _arc_free(space, centre, r, a0, a1, space.radius):
                found = (p_in, p_out, centre, r, a0, a1)
                break
            r *= 0.8
        fillets.append(found)
    pieces = [P[:1]]
    cursor = P[0]
    curv = 0.0
    sharp = 0
    for k in range(1, len(P) - 1):
        f = fillets[k - 1]
        if f is None:
            pieces.append(_resample_line(np.array([cursor, P[k]]), spacing)[1:])
            cursor = P[k]
            turn = abs(math.remainder(math.atan2(seg[k][1], seg[k][0])
                                      - math.atan2(seg[k - 1][1], seg[k - 1][0]), 2 * math.pi))
            if turn > 1e-6:
                sharp += 1
            continue
        p_in, p_out, centre, r, a0, a1 = f
        pieces.append(_resample_line(np.array([cursor, p_in]), spacing)[1:])
        n = max(1, int(math.ceil(max(abs(a1 - a0) / max_turn, abs(a1 - a0) * r / spacing))))
        a = np.linspace(a0, a1, n + 1)[1:]
        pieces.append(centre + r * np.column_stack([np.cos(a), np.sin(a)]))
        cursor = p_out
        curv = max(curv, 1.0 / r)
    pieces.append(_resample_line(np.array([cursor, P[-1]]), spacing)[1:])
    out = np.vstack([p for p in pieces if len(p)])
    keep = np.r_[True, np.linalg.norm(np.diff(out, axis=0), axis=1) > 1e-9]
    return out[keep], curv, sharp


def _resample_line(P: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline with extra points so that consecutive points are at most `spacing` apart."""
    out = [P[:1]]
    for a, b in zip(P[:-1], P[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / spacing - 1e-9)))
        out.append(a + np.outer(np.arange(1, n + 1) / n, b - a))
    return np.vstack(out)


def _sharp_corners(P: np.ndarray) -> int:
    if len(P) < 3:
        return 0
    seg = np.diff(P, axis=0)
    h = np.arctan2(seg[:, 1], seg[:, 0])
    return int(np.count_nonzero(np.abs(np.remainder(np.diff(h) + math.pi, 2 * math.pi) - math.pi)
                                > 1e-6))


def plan_com_path_detailed(environment: Environment, start_xy, goal_xy, *,
                           robot_radius: float = HOAP3_FOOTPRINT_RADIUS, margin: float = 0.05,
                           seed: int = 0, max_iterations: int = 5000,
                           config: Optional[PathConfig] = None,
                           space: Optional[FreeSpace] = None) -> PlanResult:
    """`plan_com_path` with everything it found (`PlanResult`)."""
    config = (config or PathConfig()).validate()
    timings = {}
    t = time.perf_counter()
    if space is None:
        space = free_space(environment, robot_radius, margin, config.grid_resolution)
    elif abs(space.radius - (robot_radius + margin)) > 1e-12:
        raise PlanningError(f"the given free space is for R = {space.radius} m, not "
                            f"robot_radius + margin = {robot_radius + margin} m")
    timings["free_space_ms"] = (time.perf_counter() - t) * 1e3
    start = _check_end(space, start_xy, "start")
    goal = _check_end(space, goal_xy, "goal")
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = space.bounds
    R = space.radius
    lo, hi = np.array([x0 + R, y0 + R]), np.array([x1 - R, y1 - R])
    if not np.all(hi > lo):
        raise PlanningError(f"the room {space.bounds} is narrower than the robot's disc of "
                            f"diameter {2 * R:.3f} m")

    def sample(rng):
        for _ in range(1000):
            q = rng.uniform(lo, hi)
            if space.point_free(q):
                return q
        raise PlanningError("no free configuration in 1000 samples: the obstacles, inflated by "
                            f"{R:.3f} m, fill the room")

    t = time.perf_counter()
    rrt = rrt_connect(start, goal, sample, space.segment_free, step=config.step,
                      max_iterations=max_iterations, rng=rng)
    timings["rrt_ms"] = (time.perf_counter() - t) * 1e3
    t = time.perf_counter()
    wide = R + config.smoothing_allowance
    short = shortcut(rrt.path, lambda a, b: space.segment_free(a, b, wide),
                     config.shortcut_attempts, rng)
    # Where the wider disc could not pass, shortcut again with the true one.
    short = shortcut(short, space.segment_free, config.shortcut_attempts // 2, rng)
    timings["shortcut_ms"] = (time.perf_counter() - t) * 1e3
    t = time.perf_counter()
    final, curvature, sharp = round_corners(short, space, config.corner_radius, config.spacing,
                                            config.max_vertex_turn, config.min_corner_radius)
    timings["smooth_ms"] = (time.perf_counter() - t) * 1e3
    clearance = path_clearance(space, final)
    stats = dict(rrt.stats, **timings,
                 total_ms=sum(timings.values()),
                 exact_point_checks=space.exact_point_checks,
                 exact_segment_checks=space.exact_segment_checks)
    return PlanResult(final, rrt.path, short, stats, rrt.trees, clearance, curvature, sharp,
                      path_length(final))


def plan_com_path(environment: Environment, start_xy, goal_xy, *,
                  robot_radius: float = HOAP3_FOOTPRINT_RADIUS, margin: float = 0.05,
                  seed: int = 0, max_iterations: int = 5000,
                  config: Optional[PathConfig] = None) -> np.ndarray:
    """A collision-free COM path (K x 2, World x-y, m) from `start_xy` to `goal_xy`.

    The COM's disc of radius ``robot_radius + margin`` keeps clear of every obstacle of
    `environment` and of its room bounds; the path is RRT-Connect's (seeded: the same seed gives
    the same path), shortcut, its corners rounded and resampled (docs/chapter6.md#com-path).
    Raises PlanningError naming the obstacle when the start or goal is in collision, and with the
    search statistics (iterations, tree sizes, closest approach) when no path is found within
    `max_iterations`.
    """
    return plan_com_path_detailed(environment, start_xy, goal_xy, robot_radius=robot_radius,
                                  margin=margin, seed=seed, max_iterations=max_iterations,
                                  config=config).path
