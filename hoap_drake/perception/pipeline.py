"""The perception pipeline of thesis 6.2, as plain numpy / scipy (no Drake systems here).

points in World -> crop to the room -> voxel grid (6.2.2) -> normals by PCA oriented to the
viewpoint (eq. 6.1-6.3) -> RANSAC floor plane (6.2.3, eq. 6.4) -> Euclidean clustering of the
rest (6.2.4, algorithm 4) -> a box per obstacle. `extract_environment(points_W, config)` returns
the `Environment`; `run_pipeline` also returns the intermediate clouds, labels, counts and the
time of each stage.

Stages
------
- Crop: the room's interior (``room_bounds`` shrunk by ``wall_margin``) between ``crop_z``; the
  room is known (the camera is installed in it), so walls, the door and whatever is seen over
  the walls are cut here rather than perceived. What is left near a wall loses at most
  ``wall_margin`` of its extent.
- Voxel grid: every point is replaced, with the others in its cube of side ``voxel_size``, by
  their centroid (PCL's VoxelGrid). The cubes are aligned with the crop box's corner; the
  centroids come from per-cube sums over a dense grid (``numpy.bincount``), O(N).
- Normals: the covariance of each voxel point's ``normal_neighbours`` nearest neighbours
  (eq. 6.1); the normal is the eigenvector of the smallest eigenvalue (eq. 6.3), flipped so that
  n . (v_p - p) > 0 (eq. 6.2) for the viewpoint v_p (the camera).
- Floor: RANSAC over planes through three random points (eq. 6.4), among those tilted at most
  ``floor_max_tilt`` from World +z (the camera's pose is known, so "up" is); a point is an
  inlier when it lies within the threshold of the plane *and* its normal is within
  ``floor_normal_tolerance`` of the plane's (PCL's normal-plane model: an obstacle's side face
  near the floor is not floor). The threshold grows with range like the depth noise:
  ``floor_threshold + floor_threshold_range2 * r^2``. The best plane is refit by least squares
  (PCA) to its inliers twice. The thesis expects about 70 % of the points on the floor;
  `PerceptionError` when fewer than ``min_floor_fraction`` are.
- Obstacles: the points more than the threshold above the floor, clustered with
  ``cluster_tolerance`` (algorithm 4); clusters of fewer than ``min_cluster_size`` points or
  lower than ``min_obstacle_height`` above the floor are dropped (noise, not obstacles).
- Boxes: `hoap_drake.perception.boxes.fit_box`.

Obstacles are numbered ``obstacle_0`` ... in order of their centre's x then y.
"""

import dataclasses
import math
import time
from typing import Optional

import numpy as np
from scipy.spatial import cKDTree

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.perception.boxes import fit_box
from hoap_drake.perception.clustering import euclidean_clusters
from hoap_drake.perception.environment import Environment, Plane

#: Point labels in `PipelineResult.labels`.
FLOOR, OBSTACLE, REJECTED = 0, 1, 2


class PerceptionError(DataError):
    """A frame the front end cannot turn into an environment (empty, no floor, ...)."""


@dataclasses.dataclass
class PipelineConfig:
    """Parameters of the pipeline (SI units, radians); see the module docstring."""

    room_bounds: list[float] = dataclasses.field(default_factory=lambda: [-1.5, 1.5, -1.2, 1.2])
    wall_margin: float = 0.03
    crop_z: list[float] = dataclasses.field(default_factory=lambda: [-0.2, 1.0])
    voxel_size: float = 0.03
    normal_neighbours: int = 12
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
        positive = ("voxel_size", "floor_threshold", "cluster_tolerance", "floor_normal_tolerance")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"{where}.{name} must be > 0, got {getattr(self, name)}")
        if not 0.001 <= self.voxel_size <= 0.2:
            raise ConfigError(f"{where}.voxel_size {self.voxel_size} m is outside [0.001, 0.2] "
                              "(the thesis shows 0.005-0.08 m)")
        for name in ("normal_neighbours", "ransac_iterations", "ransac_sample"):
            if getattr(self, name) < 3:
                raise ConfigError(f"{where}.{name} must be >= 3, got {getattr(self, name)}")
        if not 0 < self.floor_max_tilt < math.pi / 2:
            raise ConfigError(f"{where}.floor_max_tilt must be in (0, pi/2) rad")
        if not 0 < self.min_floor_fraction <= 1:
            raise ConfigError(f"{where}.min_floor_fraction must be in (0, 1]")
        if not 1 <= self.min_cluster_size <= self.max_cluster_size:
            raise ConfigError(f"{where}: need 1 <= min_cluster_size <= max_cluster_size")
        if self.min_obstacle_height < 0 or self.floor_threshold_range2 < 0:
            raise ConfigError(f"{where}: min_obstacle_height and floor_threshold_range2 must be "
                              ">= 0")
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
      labels: per voxel point, FLOOR, OBSTACLE or REJECTED (neither: below the floor, beside it,
        or in a dropped cluster).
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


def crop(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    keep = np.all((points >= lo) & (points <= hi), axis=1)
    return points[keep]


def voxel_grid(points: np.ndarray, leaf: float, origin: np.ndarray,
               extent: np.ndarray) -> np.ndarray:
    """Centroids of the points in each occupied cube of side `leaf` (cubes from `origin`)."""
    dims = np.maximum(np.ceil(extent / leaf).astype(np.int64), 1)
    idx = np.minimum(((points - origin) / leaf).astype(np.int64), dims - 1)
    key = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
    size = int(np.prod(dims))
    if size > 50_000_000:
        raise ConfigError(f"voxel grid of {dims.tolist()} cells is too large: raise voxel_size or "
                          "shrink the crop box")
    counts = np.bincount(key, minlength=size)
    occupied = np.flatnonzero(counts)
    out = np.empty((len(occupied), 3))
    for k in range(3):
        out[:, k] = np.bincount(key, weights=points[:, k], minlength=size)[occupied]
    return out / counts[occupied][:, None]


def estimate_normals(points: np.ndarray, k: int, viewpoint: np.ndarray,
                     tree: Optional[cKDTree] = None) -> np.ndarray:
    """Unit normals by PCA of the k nearest neighbours (eq. 6.1, 6.3), facing `viewpoint` (6.2)."""
    n = len(points)
    k = min(k, n)
    tree = tree if tree is not None else cKDTree(points)
    _, nbr = tree.query(points, k=k)
    nbr = nbr.reshape(n, k)
    Q = points[nbr]                                  # n x k x 3
    Q = Q - Q.mean(axis=1, keepdims=True)
    C = np.einsum("nki,nkj->nij", Q, Q) / k          # eq. 6.1
    _, vecs = np.linalg.eigh(C)                      # ascending eigenvalues
    normals = vecs[:, :, 0]                          # eq. 6.3: the smallest one's eigenvector
    flip = np.einsum("ni,ni->n", normals, viewpoint - points) < 0
    normals[flip] *= -1.0                            # eq. 6.2
    return normals


def _plane_through(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (H x 3, z >= 0) and offsets (H,) of the planes through H point triples."""
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    norm = np.linalg.norm(n, axis=1)
    norm[norm == 0] = np.inf
    n = n / norm[:, None]
    n[n[:, 2] < 0] *= -1.0
    return n, -np.einsum("hi,hi->h", n, p[:, 0])


def _fit_plane(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane (unit normal with z >= 0, offset) through points."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    n = vt[-1]
    if n[2] < 0:
        n = -n
    return n, -float(n @ c)


def ransac_floor(points: np.ndarray, normals: np.ndarray, threshold: np.ndarray,
                 config: PipelineConfig, rng: np.random.Generator) -> tuple[Plane, np.ndarray]:
    """The floor plane and its inlier mask (module docstring). PerceptionError if none."""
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
        n, d = _fit_plane(points[mask])
        mask = inliers(n, d)
    fraction = np.count_nonzero(mask) / n_pts
    if fraction < config.min_floor_fraction:
        raise PerceptionError(
            f"no floor plane holds enough points: the best holds {fraction:.0%} of {n_pts} voxel "
            f"points, below min_floor_fraction {config.min_floor_fraction:.0%} (the thesis "
            "expects about 70 %); the camera may not see the floor, or lower min_floor_fraction")
    return Plane(n, d, int(np.count_nonzero(mask))), mask


def run_pipeline(points_W, config: PipelineConfig,
                 viewpoint_W: Optional[np.ndarray] = None) -> PipelineResult:
    """Runs every stage on a cloud in World (N x 3, m); see the module docstring.

    `viewpoint_W` is the camera's position (normals face it, thresholds grow with the range from
    it); None puts it far above the room (normals face up, thresholds do not grow).
    """
    timings = {}
    clock = time.perf_counter
    t0 = clock()
    P = np.asarray(points_W, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise DataError(f"extract_environment: points_W has shape {P.shape}; give N x 3 (m)")
    P = P[np.all(np.isfinite(P), axis=1)]
    n_in = len(P)
    if n_in == 0:
        raise PerceptionError("the frame has no valid depth: every pixel is invalid (too near, "
                              "too far or no return); check the camera's pose and range")
    lo, hi = config.crop_box()
    P = crop(P, lo, hi)
    timings["crop"] = (clock() - t0) * 1e3
    if len(P) < 3:
        raise PerceptionError(f"no points inside the room: {n_in} valid points, {len(P)} inside "
                              f"the crop box {lo.round(3).tolist()} - {hi.round(3).tolist()}; "
                              "check room_bounds and the camera's pose")
    t = clock()
    V = voxel_grid(P, config.voxel_size, lo, hi - lo)
    timings["voxel"] = (clock() - t) * 1e3
    if len(V) < max(config.normal_neighbours, 3):
        raise PerceptionError(f"too few voxels ({len(V)}) for normals of "
                              f"{config.normal_neighbours} neighbours; lower voxel_size")
    t = clock()
    far_above = np.array([0.0, 0.0, 1e6])
    vp = far_above if viewpoint_W is None else np.asarray(viewpoint_W, dtype=float)
    tree = cKDTree(V)
    N = estimate_normals(V, config.normal_neighbours, vp, tree)
    timings["normals"] = (clock() - t) * 1e3
    t = clock()
    if viewpoint_W is None:
        threshold = np.full(len(V), config.floor_threshold)
    else:
        r2 = np.einsum("ni,ni->n", V - vp, V - vp)
        threshold = config.floor_threshold + config.floor_threshold_range2 * r2
    rng = np.random.default_rng(config.seed)
    floor, floor_mask = ransac_floor(V, N, threshold, config, rng)
    timings["floor"] = (clock() - t) * 1e3
    t = clock()
    height = floor.signed_distance(V) * (1.0 if floor.normal[2] >= 0 else -1.0)
    labels = np.full(len(V), REJECTED, dtype=np.int8)
    labels[floor_mask] = FLOOR
    candidates = np.flatnonzero(~floor_mask & (height > threshold))
    clusters = euclidean_clusters(V[candidates], config.cluster_tolerance,
                                  config.min_cluster_size, config.max_cluster_size)
    timings["cluster"] = (clock() - t) * 1e3
    t = clock()
    kept = []
    dropped_low = 0
    for c in clusters:
        idx = candidates[c]
        if height[idx].max() < config.min_obstacle_height:
            dropped_low += 1
            continue
        kept.append(idx)
    boxes = [fit_box(V[idx], floor, "") for idx in kept]
    order = sorted(range(len(boxes)), key=lambda k: (round(boxes[k].center[0], 6),
                                                     round(boxes[k].center[1], 6)))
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
        "points_in": n_in, "points_cropped": len(P), "voxels": len(V),
        "floor_inliers": floor.inliers, "floor_fraction": floor.inliers / len(V),
        "obstacle_candidates": len(candidates), "clusters": len(clusters),
        "clusters_kept": len(kept), "clusters_dropped_low": dropped_low,
        "clusters_dropped_small": None,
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
