"""The COM path in the shipped room: free, footstep-ready, deterministic; OMPL cross-check."""


import numpy as np
import pytest

from hoap_drake.planning.com_path import (
    PathConfig,
    free_space,
    path_clearance,
    plan_com_path,
    plan_com_path_detailed,
)
from hoap_drake.walking.footstep_plans import plan_along_path
from hoap_drake.walking.footsteps import GaitConfig


def _query(s):
    p = s.task.planner
    return dict(robot_radius=p.robot_radius, margin=p.margin, max_iterations=p.max_iterations,
                config=p.path)


@pytest.mark.parametrize("seed", range(4))
def test_path_in_the_shipped_room(shipped, seed):
    s, perceived, true_env = shipped
    p = s.task.planner
    r = plan_com_path_detailed(perceived, p.start_xy, p.goal_xy, seed=seed, **_query(s))
    R = p.robot_radius + p.margin
    assert np.allclose(r.path[0], p.start_xy) and np.allclose(r.path[-1], p.goal_xy)
    # Clear of the perceived boxes by R, and of the true ones by the robot's radius at least.
    assert r.clearance_min >= R - 1e-3
    true_space = free_space(true_env, p.robot_radius, 0.0)
    assert path_clearance(true_space, r.path) >= p.robot_radius
    # Footstep-ready: spacing, rounded corners no tighter than step_length / max_step_yaw.
    gaps = np.linalg.norm(np.diff(r.path, axis=0), axis=1)
    assert gaps.max() <= p.path.spacing + 1e-9
    gait = GaitConfig()
    assert r.curvature_max <= gait.max_step_yaw / gait.step_length + 1e-6
    # Shortcutting helps: the final path is no longer than the raw RRT's.
    raw = np.linalg.norm(np.diff(r.rrt_path, axis=0), axis=1).sum()
    assert r.length <= raw + 1e-9
    # The walking team's footstep planner accepts it (it validates its plan and raises).
    plan = plan_along_path(r.path, gait)
    assert plan.n_steps > r.length / gait.max_step_length


def test_same_seed_same_path(shipped):
    s, perceived, _ = shipped
    p = s.task.planner
    a = plan_com_path(perceived, p.start_xy, p.goal_xy, seed=3, **_query(s))
    b = plan_com_path(perceived, p.start_xy, p.goal_xy, seed=3, **_query(s))
    assert np.array_equal(a, b)


def test_no_rounding_leaves_the_shortcut_corners(shipped):
    s, perceived, _ = shipped
    p = s.task.planner
    r = plan_com_path_detailed(perceived, p.start_xy, p.goal_xy, seed=0,
                               robot_radius=p.robot_radius, margin=p.margin,
                               config=PathConfig(corner_radius=0.0))
    assert r.curvature_max == 0.0
    assert r.sharp_corners == len(r.shortcut) - 2


def test_ompl_rrtconnect_solves_the_same_queries(shipped):
    pytest.importorskip("ompl", reason="OMPL is optional (the [bench] extra: pip install ompl)")
    from hoap_drake.planning.ompl_check import ompl_plan

    s, perceived, _ = shipped
    p = s.task.planner
    space = free_space(perceived, p.robot_radius, p.margin)
    queries = [(p.start_xy, p.goal_xy), ((-0.5, 0.9), (1.1, -0.9)), ((1.2, -1.0), (-0.6, 0.8))]
    for k, (start, goal) in enumerate(queries):
        ours = plan_com_path_detailed(perceived, start, goal, seed=k, **_query(s))
        theirs = ompl_plan(space, start, goal, seed=k, step=p.path.step)
        assert theirs["length_m"] > 0 and len(theirs["path"]) >= 2
        assert np.allclose(theirs["path"][0], start) and np.allclose(theirs["path"][-1], goal)
        # Both find paths of the same order: neither more than 40 % longer than the other.
        ratio = ours.length / theirs["length_m"]
        assert 1 / 1.4 < ratio < 1.4, (k, ours.length, theirs["length_m"])
        # OMPL's sampled motion checks agree with our exact ones to within a millimetre.
        assert theirs["clearance_min_m"] >= space.radius - 1e-3
