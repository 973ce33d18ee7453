"""The pipeline's stages against independent references (numpy, Open3D, brute force), and its
errors on bad frames. Synthetic clouds: no rendering."""

import math

import numpy as np
import pytest

from hoap_drake.environment import Plane
from hoap_drake.errors import DataError
from hoap_drake.perception.boxes import fit_box, min_area_rectangle
from hoap_drake.perception.clustering import euclidean_clusters, euclidean_clusters_reference
from hoap_drake.perception.pipeline import (
    FLOOR,
    OBSTACLE,
    PerceptionError,
    PipelineConfig,
    estimate_normals,
    extract_environment,
    run_pipeline,
    smallest_eigenvectors,
    voxel_grid,
)

CAMERA = np.array([-1.45, 0.0, 2.2])


def _surface_box(rng, centre, size, yaw, density=40000):
    """Points on the top and four sides of a box standing on z = 0."""
    sx, sy, sz = size
    pts = []
    n = lambda area: max(1, int(area * density))  # noqa: E731
    top = rng.uniform(-0.5, 0.5, (n(sx * sy), 2)) * [sx, sy]
    pts.append(np.column_stack([top, np.full(len(top), sz)]))
    for axis, (a, b) in ((0, (sy, sz)), (1, (sx, sz))):
        for sign in (-1, 1):
            u = rng.uniform(0, 1, (n(a * b), 2)) * [a, b] - [a / 2, 0]
            p = np.zeros((len(u), 3))
            p[:, axis] = sign * size[axis] / 2
            p[:, 1 - axis] = u[:, 0]
            p[:, 2] = u[:, 1]
            pts.append(p)
    P = np.vstack(pts)
    c, s = math.cos(yaw), math.sin(yaw)
    P[:, :2] = P[:, :2] @ np.array([[c, -s], [s, c]]).T
    return P + [centre[0], centre[1], 0]


def synthetic_room(rng, noise=0.003, tilt=0.0, boxes=None):
    floor = np.column_stack([rng.uniform(-1.45, 1.45, 200000), rng.uniform(-1.15, 1.15, 200000),
                             np.zeros(200000)])
    boxes = boxes if boxes is not None else [((0.0, 0.0), (0.4, 0.3, 0.25), 0.3),
                                             ((0.8, -0.6), (0.2, 0.2, 0.08), -0.5)]
    P = np.vstack([floor] + [_surface_box(rng, *b) for b in boxes])
    P = P[~np.any([np.all(np.abs(((P[:, :2] - c) @ np.array(
        [[math.cos(y), -math.sin(y)], [math.sin(y), math.cos(y)]])) ) < np.array(s[:2]) / 2 - 1e-3,
        axis=1) & (P[:, 2] == 0) for c, s, y in boxes], axis=0)]
    P = P + rng.normal(0, noise, P.shape)
    if tilt:
        c, s = math.cos(tilt), math.sin(tilt)
        P = P @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]]).T
    return P, boxes


def test_voxel_grid_matches_a_unique_key_reference():
    rng = np.random.default_rng(0)
    P = rng.uniform(0, 1, (5000, 3))
    lo, hi = np.zeros(3), np.ones(3)
    cloud = voxel_grid(P, 0.1, lo, hi - lo, min_points=3)
    keys = np.minimum((P / 0.1).astype(int), 9)
    uniq, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    ref = np.array([P[inverse.ravel() == k].mean(0) for k in range(len(uniq)) if counts[k] >= 3])
    order = lambda a: a[np.lexsort(a.T)]  # noqa: E731
    assert np.allclose(order(cloud.points), order(ref))
    assert sorted(cloud.counts) == sorted(c for c in counts if c >= 3)


def test_voxel_grid_against_open3d():
    o3d = pytest.importorskip("open3d")
    rng = np.random.default_rng(1)
    P = rng.uniform(0, 1, (20000, 3))
    ours = voxel_grid(P, 0.05, np.zeros(3), np.ones(3)).points
    theirs = np.asarray(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
                        .voxel_down_sample(0.05).points)
    # Open3D aligns its grid to the cloud's bounds, not ours: the same number of cubes within
    # one layer, and the same centroid of centroids.
    assert abs(len(ours) - len(theirs)) <= 3 * 21 * 21
    assert np.allclose(ours.mean(0), theirs.mean(0), atol=0.01)


def test_smallest_eigenvectors_match_eigh():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(500, 3, 3))
    C = A @ A.transpose(0, 2, 1)
    v = smallest_eigenvectors(C)
    w, V = np.linalg.eigh(C)
    assert np.allclose(np.abs(np.einsum("ni,ni->n", v, V[:, :, 0])), 1.0, atol=1e-6)
    iso = smallest_eigenvectors(np.tile(np.eye(3), (2, 1, 1)))
    assert np.allclose(iso, [[0, 0, 1], [0, 0, 1]])


def test_normals_face_the_viewpoint_and_agree_with_open3d():
    rng = np.random.default_rng(3)
    # A unit sphere's surface, seen from outside: normals point out, towards the viewpoint.
    u = rng.normal(size=(20000, 3))
    P = u / np.linalg.norm(u, axis=1, keepdims=True)
    cloud = voxel_grid(P, 0.05, np.full(3, -1.1), np.full(3, 2.2))
    V = cloud.points
    view = np.array([0.0, 0.0, 10.0])
    N = estimate_normals(cloud, view)
    upper = V[:, 2] > 0.3
    radial = V / np.linalg.norm(V, axis=1, keepdims=True)
    cos = np.einsum("ni,ni->n", N, radial)
    assert np.all(cos[upper] > math.cos(math.radians(10)))          # eq. 6.2-6.3
    assert np.all(np.einsum("ni,ni->n", N, view - V) > 0)
    o3d = pytest.importorskip("open3d")
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(V))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(20))
    theirs = np.asarray(pc.normals)
    agree = np.abs(np.einsum("ni,ni->n", N, theirs))
    assert np.median(agree) > math.cos(math.radians(3))


def test_clustering_matches_algorithm_4():
    rng = np.random.default_rng(4)
    P = np.vstack([rng.normal(c, 0.03, (150, 3)) for c in ([0, 0, 0], [0.5, 0, 0], [0, 0.6, 0.2])]
                  + [rng.uniform(-1, 1, (40, 3))])
    fast = euclidean_clusters(P, 0.06, min_size=5)
    ref = euclidean_clusters_reference(P, 0.06, min_size=5)
    assert len(fast) == len(ref) >= 3
    assert all(np.array_equal(a, b) for a, b in zip(fast, ref))


def test_clustering_is_single_linkage_not_density():
    """A thin chain of points stays one cluster (Euclidean clustering joins any points closer
    than the tolerance); DBSCAN with min_points > 1 breaks it up or calls it noise."""
    chain = np.column_stack([np.arange(0, 1, 0.04), np.zeros(25), np.zeros(25)])
    blob = np.random.default_rng(5).normal([2, 0, 0], 0.02, (60, 3))
    P = np.vstack([chain, blob])
    clusters = euclidean_clusters(P, 0.05)
    assert len(clusters) == 2 and len(clusters[0]) == 25
    o3d = pytest.importorskip("open3d")
    labels = np.asarray(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
                        .cluster_dbscan(eps=0.05, min_points=4))
    assert np.all(labels[:25] == -1)        # density clustering: the chain is "noise"


@pytest.mark.parametrize("yaw", [0.0, 0.3, -0.7, 1.2])
def test_min_area_rectangle(yaw):
    rng = np.random.default_rng(6)
    uv = rng.uniform(-1, 1, (400, 2)) * [0.2, 0.1]
    c, s = math.cos(yaw), math.sin(yaw)
    uv = uv @ np.array([[c, -s], [s, c]]).T + [0.3, -0.2]
    centre, size, theta = min_area_rectangle(uv)
    assert np.allclose(centre, [0.3, -0.2], atol=0.01)
    assert -math.pi / 4 <= theta < math.pi / 4
    assert abs(math.remainder(theta - yaw, math.pi / 2)) < 0.03
    assert sorted(size) == pytest.approx(sorted([0.4, 0.2]), abs=0.01)


def test_fit_box_stands_on_a_tilted_floor():
    floor = Plane([0.0, math.sin(0.05), math.cos(0.05)], -0.01)
    rng = np.random.default_rng(7)
    P = _surface_box(rng, (0.0, 0.0), (0.3, 0.2, 0.15), 0.0)
    P[:, 2] += 0.01 / math.cos(0.05)
    c, s = math.cos(0.05), math.sin(0.05)
    P = P @ np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
    box = fit_box(P, floor, "b")
    assert box.size[2] == pytest.approx(0.15, abs=0.01)
    assert abs(box.rotation[:, 2] @ floor.normal) == pytest.approx(1.0)


def test_extract_environment_on_a_synthetic_room():
    rng = np.random.default_rng(8)
    P, boxes = synthetic_room(rng, tilt=math.radians(0.5))
    env = extract_environment(P, PipelineConfig(), viewpoint_W=CAMERA)
    assert math.degrees(math.acos(env.floor.normal[2])) == pytest.approx(0.5, abs=0.1)
    assert len(env.obstacles) == 2
    for o, (centre, size, yaw) in zip(sorted(env.obstacles, key=lambda o: o.center[0]), boxes):
        assert np.allclose(o.center[:2], centre, atol=0.02)
        assert np.allclose(sorted(o.size[:2]), sorted(size[:2]), atol=0.04)
        assert o.size[2] == pytest.approx(size[2], abs=0.03)


def test_floor_plane_agrees_with_open3d_segment_plane():
    o3d = pytest.importorskip("open3d")
    rng = np.random.default_rng(9)
    P, _ = synthetic_room(rng, tilt=math.radians(2.0))
    result = run_pipeline(P, PipelineConfig(), CAMERA)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(result.points))
    (a, b, c, d), _ = pc.segment_plane(0.01, 3, 200)
    n = np.array([a, b, c]) * np.sign(c)
    assert math.degrees(math.acos(min(1, abs(n @ result.environment.floor.normal)))) < 0.3
    assert result.stats["floor_fraction"] > 0.7          # the thesis' expectation
    assert np.count_nonzero(result.labels == OBSTACLE) > 0
    assert np.count_nonzero(result.labels == FLOOR) == result.environment.floor.inliers


def test_bad_frames():
    config = PipelineConfig()
    with pytest.raises(PerceptionError, match="no valid depth"):
        extract_environment(np.full((100, 3), np.nan), config)
    with pytest.raises(PerceptionError, match="no valid depth"):
        extract_environment(np.zeros((0, 3)), config)
    with pytest.raises(DataError, match="shape"):
        extract_environment(np.zeros((10, 2)), config)
    with pytest.raises(PerceptionError, match="no points inside the room"):
        extract_environment(np.full((100, 3), 9.0), config)
    # Only a wall in view: no plane near level holds enough points.
    rng = np.random.default_rng(10)
    wall = np.column_stack([np.full(20000, 1.0), rng.uniform(-1, 1, 20000),
                            rng.uniform(0, 0.9, 20000)])
    with pytest.raises(PerceptionError, match="no floor plane"):
        extract_environment(wall, PipelineConfig(room_bounds=[-1.5, 1.5, -1.2, 1.2]))
    # Clutter everywhere, a little floor: no plane holds min_floor_fraction of the points.
    clutter = rng.uniform([-1.4, -1.1, 0.05], [1.4, 1.1, 0.95], (60000, 3))
    floor = np.column_stack([rng.uniform(-0.3, 0.3, (5000, 2)), np.zeros(5000)])
    with pytest.raises(PerceptionError, match="no floor plane holds enough points.*70 %"):
        extract_environment(np.vstack([clutter, floor]), PipelineConfig(min_points_per_voxel=1),
                            viewpoint_W=CAMERA)
