"""The free space's exact distances and motion tests, against brute-force sampling."""

import math

import numpy as np
import pytest

from hoap_drake.errors import DataError
from hoap_drake.planning.free_space import FreeSpace

BOUNDS = (-1.5, 1.5, -1.2, 1.2)
BOXES = [("a", (0.0, 0.0), 0.4, (0.25, 0.15)), ("b", (0.9, 0.6), -0.7, (0.1, 0.2)),
         ("c", (-0.8, -0.6), 0.0, (0.12, 0.12))]


def _dense_rect_distance(p, centre, yaw, half, n=400):
    """Distance from p to a rectangle by sampling its boundary (and 0 inside)."""
    c, s = math.cos(yaw), math.sin(yaw)
    q = np.array([[c, s], [-s, c]]) @ (np.asarray(p) - centre)
    if abs(q[0]) <= half[0] and abs(q[1]) <= half[1]:
        return 0.0
    t = np.linspace(-1, 1, n)
    edge = np.vstack([np.column_stack([t * half[0], np.full(n, s_ * half[1])]) for s_ in (-1, 1)]
                     + [np.column_stack([np.full(n, s_ * half[0]), t * half[1]]) for s_ in (-1, 1)])
    return float(np.linalg.norm(edge - q, axis=1).min())


@pytest.fixture(scope="module")
def space():
    return FreeSpace(BOXES, BOUNDS, radius=0.15, resolution=0.02)


def test_point_distances_match_sampling(space):
    rng = np.random.default_rng(1)
    P = rng.uniform([-1.5, -1.2], [1.5, 1.2], size=(200, 2))
    D = space.obstacle_distances(P)
    for k, (_, c, yaw, h) in enumerate(BOXES):
        ref = np.array([_dense_rect_distance(p, np.array(c), yaw, h) for p in P])
        outside = ref > 0
        assert np.allclose(D[outside, k], ref[outside], atol=2e-3)
        assert np.all(D[~outside, k] <= 0)


def test_segment_distance_matches_sampling(space):
    rng = np.random.default_rng(2)
    for _ in range(150):
        a, b = rng.uniform([-1.4, -1.1], [1.4, 1.1], size=(2, 2))
        t = np.linspace(0, 1, 2000)[:, None]
        pts = a + t * (b - a)
        ref = max(0.0, float(space.obstacle_distances(pts).min()))
        assert space.segment_obstacle_distance(a, b) == pytest.approx(ref, abs=2e-3)


def test_point_and_segment_queries_are_exact(space):
    """The grid only accelerates: the answers equal the exact tests, also near the border."""
    rng = np.random.default_rng(3)
    R = space.radius
    for _ in range(400):
        q = rng.uniform([-1.5, -1.2], [1.5, 1.2])
        exact = float(space.clearance(q[None])[0]) >= R and space._inside_room(q, R)
        assert space.point_free(q) == exact
    disagreements = 0
    for _ in range(300):
        a = rng.uniform([-1.4, -1.1], [1.4, 1.1])
        b = a + rng.normal(0, 0.3, 2)
        pts = a + np.linspace(0, 1, 3000)[:, None] * (b - a)
        exact = bool(space.clearance(pts).min() >= R) and space._inside_room(a, R) \
            and space._inside_room(b, R)
        disagreements += space.segment_free(a, b) != exact
    # Sampling the reference every ~0.2 mm can miss a sub-millimetre graze; allow one.
    assert disagreements <= 1


def test_nearest_names_the_obstacle_and_the_wall(space):
    assert space.nearest((0.0, 0.0))[0] == "a"
    name, d = space.nearest((1.45, 0.0))
    assert name == "the wall at x = 1.5" and d == pytest.approx(0.05)


def test_bad_free_space():
    with pytest.raises(DataError, match="radius"):
        FreeSpace(BOXES, BOUNDS, radius=0.0)
    with pytest.raises(DataError, match="no room bounds"):
        FreeSpace(BOXES, None, radius=0.1)
