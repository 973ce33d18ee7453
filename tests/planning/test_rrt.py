"""RRT-Connect (algorithms 5-8): statuses, determinism, failure statistics, bad queries."""

import math

import numpy as np
import pytest

from hoap_drake.environment import Environment, Obstacle, Plane
from hoap_drake.planning.com_path import plan_com_path, plan_com_path_detailed
from hoap_drake.planning.free_space import FreeSpace
from hoap_drake.planning.rrt import ADVANCED, REACHED, TRAPPED, PlanningError, Tree, connect, extend, rrt_connect

BOUNDS = (-1.5, 1.5, -1.2, 1.2)


def box(name, x, y, sx, sy, yaw=0.0, h=0.3):
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return Obstacle(name, np.array([x, y, h / 2]), np.array([sx, sy, h]), R, np.zeros(3),
                    np.ones(3))


def env(*obstacles):
    return Environment(Plane([0, 0, 1], 0.0), obstacles, BOUNDS)


def test_extend_statuses():
    space = FreeSpace([("w", (0.0, 0.0), 0.0, (0.05, 1.0))], BOUNDS, 0.1)
    tree = Tree(np.array([-1.0, 0.0]))
    assert extend(tree, np.array([-0.9, 0.0]), 0.2, space.segment_free)[0] == REACHED
    assert extend(tree, np.array([-0.3, 0.0]), 0.2, space.segment_free)[0] == ADVANCED
    # Up to the wall (its inflated face at x = -0.15), then trapped.
    assert connect(tree, np.array([1.0, 0.0]), 0.2, space.segment_free)[0] == TRAPPED
    assert tree.nodes[:tree.n, 0].max() <= -0.15


def test_rrt_connect_path_is_free_and_deterministic():
    e = env(box("o0", 0.0, 0.0, 0.4, 1.6), box("o1", 0.8, 0.5, 0.3, 0.3, 0.5))
    a = plan_com_path(e, (-1.0, 0.0), (1.2, 0.0), seed=7)
    b = plan_com_path(e, (-1.0, 0.0), (1.2, 0.0), seed=7)
    c = plan_com_path(e, (-1.0, 0.0), (1.2, 0.0), seed=8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    space = FreeSpace([(o.id, o.center[:2], o.yaw, o.size[:2] / 2) for o in e.obstacles],
                      BOUNDS, 0.0965 + 0.05)
    for p in (a, c):
        assert np.allclose(p[0], (-1.0, 0.0)) and np.allclose(p[-1], (1.2, 0.0))
        assert all(space.segment_free(u, v, space.radius - 1e-6) for u, v in zip(p[:-1], p[1:]))


def test_direct_path_when_nothing_is_in_the_way():
    r = plan_com_path_detailed(env(), (-1.0, 0.0), (1.0, 0.5))
    assert r.stats["direct"] and r.stats["iterations"] == 0
    assert r.length == pytest.approx(math.hypot(2.0, 0.5))


def test_no_path_reports_statistics():
    # A wall across the room: the goal is unreachable.
    wall = box("wall", 0.0, 0.0, 0.1, 2.4)
    with pytest.raises(PlanningError, match=r"no path in 200 iterations.*closest approach") as e:
        plan_com_path(env(wall), (-1.0, 0.0), (1.0, 0.0), max_iterations=200)
    stats = e.value.stats
    assert stats["iterations"] == 200 and stats["start_tree"] > 1 and stats["goal_tree"] > 1
    assert stats["closest_approach_m"] >= 0.1 + 2 * (0.0965 + 0.05) - 1e-9


@pytest.mark.parametrize("where, match", [
    ((0.0, 0.0), r"start \(0.000, 0.000\) lies inside obstacle o0"),
    ((0.0, 0.3), r"start \(0.000, 0.300\) is 0.100 m from o0, needs 0.147 m"),
    ((-1.45, 0.0), r"is 0.050 m from the wall at x = -1.5"),
    ((5.0, 0.0), "outside the room"),
])
def test_start_in_collision_names_what(where, match):
    with pytest.raises(PlanningError, match=match):
        plan_com_path(env(box("o0", 0.0, 0.0, 0.4, 0.4)), where, (1.0, 1.0))


def test_goal_in_collision_names_the_obstacle():
    with pytest.raises(PlanningError, match="goal .* inside obstacle o1"):
        plan_com_path(env(box("o0", 0.0, 0.0, 0.4, 0.4), box("o1", 1.0, 0.5, 0.2, 0.2)),
                      (-1.0, 0.0), (1.0, 0.5))


def test_bad_arguments():
    with pytest.raises(PlanningError, match="finite"):
        plan_com_path(env(), (math.nan, 0.0), (1.0, 0.0))
    with pytest.raises(PlanningError, match="max_iterations"):
        rrt_connect(np.zeros(2), np.ones(2), lambda rng: np.zeros(2), lambda a, b: False,
                    step=0.1, max_iterations=0, rng=np.random.default_rng(0))
