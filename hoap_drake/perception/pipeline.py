"""The perception pipeline of thesis 6.2, as plain numpy / scipy (no Drake systems here).

points in World -> crop to the room -> voxel grid (6.2.2) -> normals by PCA oriented to the
viewpoint (eq. 6.1-6.3) -> RANSAC floor plane (6.2.3, eq. 6.4) -> Euclidean clustering of the
rest (6.2.4, algorithm 4) -> a box per obstacle.

`extract_environment(points_W, config)` returns the `Environment`; `run_pipeline` also returns
the intermediate clouds, labels, counts and the time of each stage (`PipelineResult`). Stage
functions: `crop_mask`, `voxel_grid`, `block_neighbours`, `estimate_normals`, `ransac_floor`,
`wall_points`. Settings in `PipelineConfig`; too small a floor raises `PerceptionError`.
Obstacles are numbered ``obstacle_0`` ... in order of their centre's x then y.

Derivations and findings: docs/chapter6.md#point-cloud-pipeline
"""

import dataclasses
import math
import time
from typing import Optional

import numpy as np

from hoap_drake.environment import Environment, Plane
from hoap_drake.errors import ConfigError, DataError
from hoap_drake.perception.boxes import fit_box
from hoap_drake.perception.clustering import euclidean_clusters

#: Point labels in `PipelineResult.labels`.
FLOOR, OBSTACLE, REJECTED, WALL = 0, 1, 2, 3


class PerceptionError(DataError):
    """A frame the front end cannot turn into an environment (empty, no floor, ...)."""


@dataclasses.dataclass
class PipelineConfig:
    """Parameters of the pipeline (SI units, radians); see docs/chapter6.md#stages."""

    room_bounds: list[float] = dataclasses.field(default_factory=lambda: [-1.5, 1.5, -1.2, 1.2])
    wall_margin: float = 0.02
    wall_band: float = 0.09
    wall_normal_tolerance: float = 0.6
    crop_z: list[float] = dataclasses.field(default_factory=lambda: [-0.2, 1.0])
    voxel_size: float = 0.03
    min_points_per_voxel: int = 4
    normal_reach: int = 1
    floor_max_tilt: float = 0.35
    floor_threshold: float = 0.012
    floor_threshold_range2: float = 0.0015
    floor_normal_tolerance: float = 0.6
    ransac_iterations: int = 64
    ransac_sample: int = 2000
    refine_iterations: int = 2
    min_floor_fraction: float = 0.3
    cluster_tolerance: float = 0.065
    min_cluster_size: int = 12
    max_cluster_size: int = 200000
    min_obstacle_height: float = 0.035
    min_box_support: int = 3
    top_percentile: float = 97.0
    seed: int = 0

    def validate(self, where: str = "pipeline") -> "PipelineConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        b = self.room_bounds
        if len(b) != 4 or not (b[0] < b[1] and b[2] < b[3]):
            raise ConfigError(f"{where}.room_bounds must be [x_min, x_max, y_min, y_max] with "
                              f"min < max (m), got {b}")
        if not (0 <= 2 * self.wall_margin < min(b[1] - b[0], b[3] - b[2])):
            raise ConfigError(f"{where}.wall_margin {self.wall_margin} must be >= 0 and leave "
                              "some room")
        if len(self.crop_z) != 2 or not self.crop_z[0] < self.crop_z[1]:
            raise ConfigError(f"{where}.crop_z must be [z_min, z_max] with z_min < z_max (m), got "
                              f"{self.crop_z}")
        positive = ("voxel_size", "floor_threshold", "cluster_tolerance", "floor_normal_tolerance",
                    "wall_normal_tolerance")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"{where}.{name} must be > 0, got {getattr(self, name)}")
        if not 0.001 <= self.voxel_size <= 0.2:
            raise ConfigError(f"{where}.voxel_size {self.voxel_size} m is outside [0.001, 0.2] "
                              "(the thesis shows 0.005-0.08 m)")
        for name in ("ransac_iterations", "ransac_sample"):
            if getattr(self, name) < 3:
                raise ConfigError(f"{where}.{name} must be >= 3, got {getattr(self, name)}")
        if not 1 <= self.normal_reach <= 3:
            raise ConfigError(f"{where}.normal_reach must be 1, 2 or 3 voxels, got "
                              f"{self.normal_reach}")
        if self.min_points_per_voxel < 1:
            raise ConfigError(f"{where}.min_points_per_voxel must be >= 1")
        if not 0 < self.floor_max_tilt < math.pi / 2:
            raise ConfigError(f"{where}.floor_max_tilt must be in (0, pi/2) rad")
        if not 0 < self.min_floor_fraction <= 1:
            raise ConfigError(f"{where}.min_floor_fraction must be in (0, 1]")
        if not 1 <= self.min_cluster_size <= self.max_cluster_size:
            raise ConfigError(f"{where}: need 1 <= min_cluster_size <= max_cluster_size")
        if self.min_obstacle_height < 0 or self.floor_threshold_range2 < 0 or self.wall_band < 0:
            raise ConfigError(f"{where}: min_obstacle_height, floor_threshold_range2 and "
                              "wall_band must be >= 0")
        if not 50 <= self.top_percentile <= 100:
            raise ConfigError(f"{where}.top_percentile must be in [50, 100], got "
                              f"{self.top_percentile}")
        if self.refine_iterations < 0:
            raise ConfigError(f"{where}.refine_iterations must be >= 0")
        return self

    def crop_box(self) -> tuple[np.ndarray, np.ndarray]:
        b, m = self.room_bounds, self.wall_margin
        return (np.array([b[0] + m, b[2] + m, self.crop_z[0]]),
                np.array([b[1] - m, b[3] - m, self.crop_z[1]]))


@dataclasses.dataclass
class PipelineResult:
    """Everything one frame produced.

    Attributes:
      environment: the floor, the obstacles and the room bounds.
      points: the voxel-grid cloud (M x 3, World); normals: its unit normals (M x 3).
      labels: per voxel point, FLOOR, OBSTACLE, WALL or REJECTED (none of those: below the
        floor, beside it, or in a dropped cluster).
      cluster: per voxel point, the index of its obstacle in ``environment.obstacles``, or -1.
      timings_ms: wall time of each stage, ms (in order).
      stats: counts (points in, cropped, voxels, floor inliers, clusters kept / dropped) and the
        floor fraction.
    """

    environment: Environment
    points: np.ndarray
    normals: np.ndarray
    labels: np.ndarray
    cluster: np.ndarray
    timings_ms: dict
    stats: dict


#: Empty cells around the voxel grid, so that neighbour blocks (reach <= PAD) need no bounds test.
PAD = 3


@dataclasses.dataclass
class VoxelCloud:
    """The voxel-grid cloud: centroids (M x 3), raw points per voxel (M,), and each voxel's
    linear key in the dense grid of shape `dims` (cubes of side `leaf`, the first real one at
    `origin`, with PAD empty cells on every side)."""

    points: np.ndarray
    counts: np.ndarray
    keys: np.ndarray
    dims: np.ndarray
    origin: np.ndarray
    leaf: float


def voxel_grid(points: np.ndarray, leaf: float, origin: np.ndarray, extent: np.ndarray,
               min_points: int = 1) -> VoxelCloud:
    """Centroids of the points in each cube of side `leaf` (cubes from `origin`) holding at
    least `min_points` of them (PCL's VoxelGrid with a minimum points number per voxel).

    `points` is N x 3, or a tuple of its three columns (contiguous arrays, any float type)."""
    inner = np.maximum(np.ceil(np.asarray(extent) / leaf).astype(np.int64), 1)
    dims = inner + 2 * PAD
    size = int(np.prod(dims))
    if size > 50_000_000:
        raise ConfigError(f"voxel grid of {inner.tolist()} cells is too large: raise voxel_size or "
                          "shrink the crop box")
    if isinstance(points, tuple):
        cols = list(points)
    else:
        cols = [np.ascontiguousarray(points[:, k]) for k in range(3)]
    key = None
    for k in range(3):
        # In the columns' own precision (float32 from the projector: half the memory traffic).
        dtype = cols[k].dtype.type
        i = ((cols[k] - dtype(origin[k])) * dtype(1.0 / leaf)).astype(np.intp)
        np.clip(i, 0, inner[k] - 1, out=i)
        i += PAD
        key = i if key is None else key * dims[k] + i
    counts = np.bincount(key, minlength=size)
    occupied = np.flatnonzero(counts >= max(min_points, 1))
    out = np.empty((len(occupied), 3))
    for k in range(3):
        out[:, k] = np.bincount(key, weights=cols[k], minlength=size)[occupied]
    n = counts[occupied]
    return VoxelCloud(out / n[:, None], n, occupied, dims, np.asarray(origin, float), leaf)


def block_neighbours(cloud: VoxelCloud, reach: int = 1) -> np.ndarray:
    """((2 reach + 1)^3, M) indices of each voxel's occupied neighbours in its block (itself
    included), M (one past the last point) where the neighbouring cube is empty."""
    if not 1 <= reach <= PAD:
        raise ConfigError(f"neighbour block reach {reach} must be in [1, {PAD}]")
    dims = cloud.dims
    M = len(cloud.keys)
    slot = np.full(int(np.prod(dims)), M, dtype=np.intp)
    slot[cloud.keys] = np.arange(M)
    r = np.arange(-reach, reach + 1)
    d = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    dk = (d[:, 0] * dims[1] + d[:, 1]) * dims[2] + d[:, 2]
    return slot[dk[:, None] + cloud.keys[None, :]]


def smallest_eigenvectors(C: np.ndarray) -> np.ndarray:
    """Unit eigenvectors of the smallest eigenvalue of symmetric 3 x 3 matrices (n x 3 x 3), in
    closed form (trigonometric eigenvalues, then the largest cross product of two rows of
    C - lambda I); +z for an isotropic matrix."""
    a00, a11, a22 = C[:, 0, 0], C[:, 1, 1], C[:, 2, 2]
    a01, a02, a12 = C[:, 0, 1], C[:, 0, 2], C[:, 1, 2]
    q = (a00 + a11 + a22) / 3
    p1 = a01 ** 2 + a02 ** 2 + a12 ** 2
    p2 = (a00 - q) ** 2 + (a11 - q) ** 2 + (a22 - q) ** 2 + 2 * p1
    p = np.sqrt(p2 / 6)
    safe = np.where(p > 0, p, 1.0)
    b00, b11, b22 = (a00 - q) / safe, (a11 - q) / safe, (a22 - q) / safe
    b01, b02, b12 = a01 / safe, a02 / safe, a12 / safe
    det = b00 * (b11 * b22 - b12 ** 2) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
    phi = np.arccos(np.clip(det / 2, -1.0, 1.0)) / 3
    lam = q + 2 * p * np.cos(phi + 2 * math.pi / 3)
    r0 = np.stack([a00 - lam, a01, a02], axis=1)
    r1 = np.stack([a01, a11 - lam, a12], axis=1)
    r2 = np.stack([a02, a12, a22 - lam], axis=1)
    cands = np.stack([np.cross(r0, r1), np.cross(r0, r2), np.cross(r1, r2)], axis=1)
    norms = np.einsum("nci,nci->nc", cands, cands)
    best = np.argmax(norms, axis=1)
    v = cands[np.arange(len(C)), best]
    nv = np.sqrt(norms[np.arange(len(C)), best])
    degenerate = ~(nv > 1e-30) | ~(p > 0)
    v = v / np.where(degenerate, 1.0, nv)[:, None]
    v[degenerate] = (0.0, 0.0, 1.0)
    return v


def estimate_normals(cloud: VoxelCloud, viewpoint: np.ndarray, reach: int = 1,
                     neighbours: Optional[np.ndarray] = None,
                     return_projected: bool = False):
    """Unit normals of the voxel cloud by PCA of each point's neighbours (eq. 6.1, 6.3), facing
    `viewpoint` (eq. 6.2).

    The neighbours of a voxel are the occupied voxels of its (2 reach + 1)^3 block (itself
    included, `block_neighbours`). With `return_projected`, also returns each point projected
    onto its neighbourhood's plane, where the depth noise is averaged out
    (docs/chapter6.md#normals-from-voxel-blocks).
    """
    V = cloud.points
    j = block_neighbours(cloud, reach) if neighbours is None else neighbours
    c = V.mean(axis=0)
    X = V - c
    F = np.empty((len(V) + 1, 10))
    F[:-1, 0:3] = X
    F[:-1, 3] = X[:, 0] * X[:, 0]
    F[:-1, 4] = X[:, 0] * X[:, 1]
    F[:-1, 5] = X[:, 0] * X[:, 2]
    F[:-1, 6] = X[:, 1] * X[:, 1]
    F[:-1, 7] = X[:, 1] * X[:, 2]
    F[:-1, 8] = X[:, 2] * X[:, 2]
    F[:-1, 9] = 1.0
    F[-1] = 0.0                                            # index M: an empty neighbour
    S = np.zeros((len(V), 10))
    for row in j:
        S += np.take(F, row, axis=0)
    n = S[:, 9]
    m = S[:, 0:3] / n[:, None]
    C = np.empty((len(V), 3, 3))                           # eq. 6.1
    for col, (a, b) in zip(range(3, 9), ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
        C[:, a, b] = C[:, b, a] = S[:, col] / n - m[:, a] * m[:, b]
    normals = smallest_eigenvectors(C)                     # eq. 6.3
    flip = np.einsum("ni,ni->n", normals, viewpoint - V) < 0
    normals[flip] *= -1.0                                  # eq. 6.2
    if not return_projected:
        return normals
    # Each point moved onto its neighbourhood's plane (first-order moving least squares).
    along = np.einsum("ni,ni->n", X - m, normals)
    return normals, V - along[:, None] * normals


def _plane_through(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (H x 3, z >= 0) and offsets (H,) of the planes through H point triples."""
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    norm = np.linalg.norm(n, axis=1)
    norm[norm == 0] = np.inf
    n = n / norm[:, None]
    n[n[:, 2] < 0] *= -1.0
    return n, -np.einsum("hi,hi->h", n, p[:, 0])


def _fit_plane(points: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, float]:
    """Weighted least-squares plane (unit normal with z >= 0, offset) through points."""
    w = weights / weights.sum()
    c = w @ points
    X = points - c
    _, vecs = np.linalg.eigh((X * w[:, None]).T @ X)
    n = vecs[:, 0]
    if n[2] < 0:
        n = -n
    return n, -float(n @ c)


def ransac_floor(points: np.ndarray, normals: np.ndarray, threshold: np.ndarray,
                 config: PipelineConfig, rng: np.random.Generator,
                 weights: Optional[np.ndarray] = None) -> tuple[Plane, np.ndarray]:
    """The floor plane and its inlier mask (docs/chapter6.md#stages). PerceptionError if none.

    The refit weighs each voxel point by `weights` (the raw points it stands for), so that it
    fits the raw points: unweighted, the sparse voxels of the noise's tails would pull it."""
    weights = np.ones(len(points)) if weights is None else np.asarray(weights, dtype=float)
    n_pts = len(points)
    cos_tilt = math.cos(config.floor_max_tilt)
    cos_normal = math.cos(config.floor_normal_tolerance)
    sample = rng.choice(n_pts, size=min(config.ransac_sample, n_pts), replace=False)
    Ps, Ns, Ts = points[sample], normals[sample], threshold[sample]
    triples = rng.integers(0, len(sample), size=(config.ransac_iterations, 3))
    hyp_n, hyp_d = _plane_through(Ps[triples])
    ok = hyp_n[:, 2] >= cos_tilt
    if not np.any(ok):
        raise PerceptionError(
            f"no floor plane: none of {config.ransac_iterations} RANSAC planes through the "
            f"{n_pts} points is within floor_max_tilt {math.degrees(config.floor_max_tilt):.0f} "
            "deg of level; check the camera pose and the crop box")
    hyp_n, hyp_d = hyp_n[ok], hyp_d[ok]
    dist = np.abs(Ps @ hyp_n.T + hyp_d)                          # sample x hypotheses
    agree = np.abs(Ns @ hyp_n.T) >= cos_normal
    score = np.count_nonzero((dist <= Ts[:, None]) & agree, axis=0)
    best = int(np.argmax(score))
    n, d = hyp_n[best], float(hyp_d[best])

    def inliers(n, d):
        return (np.abs(points @ n + d) <= threshold) & (np.abs(normals @ n) >= cos_normal)

    mask = inliers(n, d)
    for _ in range(config.refine_iterations):
        if np.count_nonzero(mask) < 3:
            break
        n, d = _fit_plane(points[mask], weights[mask])
        mask = inliers(n, d)
    fraction = np.count_nonzero(mask) / n_pts
    if fraction < config.min_floor_fraction:
        raise PerceptionError(
            f"no floor plane holds enough points: the best holds {fraction:.0%} of {n_pts} voxel "
            f"points, below min_floor_fraction {config.min_floor_fraction:.0%} (the thesis "
            "expects about 70 %); the camera may not see the floor, or lower min_floor_fraction")
    return Plane(n, d, int(np.count_nonzero(mask))), mask


def wall_points(points: np.ndarray, normals: np.ndarray, config: PipelineConfig) -> np.ndarray:
    """Points on the room's walls: within ``wall_band`` of a wall's plane with a normal within
    ``wall_normal_tolerance`` of the wall's. An obstacle against a wall shows the wall its
    hidden face only; its visible faces are parallel to the wall's normal (sides, top) or
    farther than the band (its front), so they stay."""
    x0, x1, y0, y1 = config.room_bounds
    cos_tol = math.cos(config.wall_normal_tolerance)
    band = config.wall_band
    out = np.zeros(len(points), dtype=bool)
    for axis, value in ((0, x0), (0, x1), (1, y0), (1, y1)):
        out |= (np.abs(points[:, axis] - value) <= band) & (np.abs(normals[:, axis]) >= cos_tol)
    return out


def crop_mask(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        m = (points[:, 0] >= lo[0]) & (points[:, 0] <= hi[0])
        m &= (points[:, 1] >= lo[1]) & (points[:, 1] <= hi[1])
        m &= (points[:, 2] >= lo[2]) & (points[:, 2] <= hi[2])
    return m


def run_pipeline(points_W, config: PipelineConfig, viewpoint_W: Optional[np.ndarray] = None, *,
                 cropped: bool = False, timings: Optional[dict] = None,
                 points_in: Optional[int] = None) -> PipelineResult:
    """Runs every stage on a cloud in World (N x 3, m); see docs/chapter6.md#stages.

    `viewpoint_W` is the camera's position (normals face it, thresholds grow with the range from
    it); None puts it far above the room (normals face up, thresholds do not grow). `cropped`
    says the points are already inside the crop box (the front end crops while it projects the
    depth image); `timings` and `points_in` carry that stage's time and count.
    """
    timings = dict(timings or {})
    clock = time.perf_counter
    t = clock()
    lo, hi = config.crop_box()
    if cropped and isinstance(points_W, tuple):
        P = points_W                                  # x, y, z columns from DepthProjector
        n_cropped = len(P[0])
    else:
        P = np.asarray(points_W, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3:
            raise DataError(f"extract_environment: points_W has shape {P.shape}; give N x 3 (m)")
        n_cropped = len(P)
    if not cropped:
        finite = np.all(np.isfinite(P), axis=1)
        n_in = int(np.count_nonzero(finite))
        if n_in == 0:
            raise PerceptionError("the frame has no valid depth: every pixel is invalid (too "
                                  "near, too far or no return); check the camera's pose and range")
        P = P[crop_mask(P, lo, hi) & finite]
        n_cropped = len(P)
        timings["crop"] = (clock() - t) * 1e3
    else:
        n_in = n_cropped if points_in is None else int(points_in)
        if n_in == 0:
            raise PerceptionError("the frame has no valid depth: every pixel is invalid (too "
                                  "near, too far or no return); check the camera's pose and range")
    if n_cropped < 3:
        raise PerceptionError(f"no points inside the room: {n_in} valid points, {n_cropped} "
                              f"inside the crop box {lo.round(3).tolist()} - "
                              f"{hi.round(3).tolist()}; check room_bounds and the camera's pose")
    t = clock()
    cloud = voxel_grid(P, config.voxel_size, lo, hi - lo, config.min_points_per_voxel)
    V = cloud.points
    timings["voxel"] = (clock() - t) * 1e3
    if len(V) < 3:
        raise PerceptionError(f"too few voxels ({len(V)}) for normals and a plane: {n_cropped} "
                              f"points in the room, min_points_per_voxel "
                              f"{config.min_points_per_voxel}; lower voxel_size or "
                              "min_points_per_voxel")
    t = clock()
    far_above = np.array([0.0, 0.0, 1e6])
    vp = far_above if viewpoint_W is None else np.asarray(viewpoint_W, dtype=float)
    block = block_neighbours(cloud, config.normal_reach)
    N, V_smooth = estimate_normals(cloud, vp, config.normal_reach, block, return_projected=True)
    timings["normals"] = (clock() - t) * 1e3
    t = clock()
    if viewpoint_W is None:
        threshold = np.full(len(V), config.floor_threshold)
    else:
        r2 = np.einsum("ni,ni->n", V - vp, V - vp)
        threshold = config.floor_threshold + config.floor_threshold_range2 * r2
    rng = np.random.default_rng(config.seed)
    floor, floor_mask = ransac_floor(V, N, threshold, config, rng, cloud.counts)
    timings["floor"] = (clock() - t) * 1e3
    t = clock()
    height = floor.signed_distance(V) * (1.0 if floor.normal[2] >= 0 else -1.0)
    labels = np.full(len(V), REJECTED, dtype=np.int8)
    labels[floor_mask] = FLOOR
    walls = wall_points(V, N, config)
    labels[walls & ~floor_mask] = WALL
    candidates = np.flatnonzero(~floor_mask & ~walls & (height > threshold))
    clusters = euclidean_clusters(V[candidates], config.cluster_tolerance,
                                  config.min_cluster_size, config.max_cluster_size)
    timings["cluster"] = (clock() - t) * 1e3
    t = clock()
    kept, fit_points = [], []
    dropped_low = 0
    member = np.full(len(V) + 1, -1, dtype=np.int64)      # index len(V): block's empty slot
    for c_index, c in enumerate(clusters):
        member[candidates[c]] = c_index
    for c_index, c in enumerate(clusters):
        idx = candidates[c]
        if height[idx].max() < config.min_obstacle_height:
            dropped_low += 1
            continue
        # Box fit on the points with enough neighbours of their own cluster in their block:
        # a lone voxel at a cluster's rim is a noise outlier and would stretch the box.
        support = np.count_nonzero(member[block[:, idx]] == c_index, axis=0) - 1
        core = idx[support >= config.min_box_support]
        kept.append(idx)
        fit_points.append(core if len(core) >= 3 else idx)
    boxes = [fit_box(V_smooth[idx], floor, "", config.top_percentile) for idx in fit_points]
    order = sorted(range(len(boxes)), key=lambda k: (round(float(boxes[k].center[0]), 6),
                                                     round(float(boxes[k].center[1]), 6)))
    cluster_of = np.full(len(V), -1, dtype=np.int64)
    obstacles = []
    for rank, k in enumerate(order):
        obstacles.append(dataclasses.replace(boxes[k], id=f"obstacle_{rank}"))
        labels[kept[k]] = OBSTACLE
        cluster_of[kept[k]] = rank
    b = config.room_bounds
    env = Environment(floor=floor, obstacles=tuple(obstacles), bounds=(b[0], b[1], b[2], b[3]))
    timings["boxes"] = (clock() - t) * 1e3
    stats = {
        "points_in": n_in, "points_cropped": n_cropped, "voxels": len(V),
        "floor_inliers": floor.inliers, "floor_fraction": floor.inliers / len(V),
        "obstacle_candidates": len(candidates), "clusters": len(clusters),
        "clusters_kept": len(kept), "clusters_dropped_low": dropped_low,
    }
    return PipelineResult(env, V, N, labels, cluster_of, timings, stats)


def extract_environment(points_W, config: Optional[PipelineConfig] = None, *,
                        viewpoint_W: Optional[np.ndarray] = None) -> Environment:
    """The floor plane and obstacle boxes seen in a cloud (N x 3, World, m).

    See `run_pipeline`; raises PerceptionError for a frame with no valid point, no floor plane
    holding enough inliers, and the like.
    """
    config = (config or PipelineConfig()).validate()
    return run_pipeline(points_W, config, viewpoint_W).environment
