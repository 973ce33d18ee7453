"""The whole task (thesis 6.5) from an order: the plan, the perceived room, the path, the run.

Independent references: the perceived boxes against the scene's true boxes (`true_obstacles`
of the directives' models), the path's clearance measured against those true boxes, the
robot's own state for the sequencer's end conditions, the hinge joint for the door.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from hoap_drake.errors import ConfigError
from hoap_drake.scenarios import whole_task
from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
from hoap_drake.scenarios.runner import RunOptions, prepare_context, run_scenario


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(shipped_scenarios()["whole_task"])


@pytest.fixture(scope="module")
def prepared(scenario):
    return whole_task.prepare(scenario, prepare_context(RunOptions()))


def _with(scenario, **fields):
    s = copy.deepcopy(scenario)
    s.task = dataclasses.replace(s.task, **fields)
    return s


def test_the_order_becomes_stand_up_walk_open(prepared):
    assert [s.label() for s in prepared.plan.skills] == ["stand_up", "walk_to(door)",
                                                          "open_door"]
    # The walk's goal is the door plan's approach pose (the door is at the world's origin).
    goal = prepared.plan.skills[1].arguments["goal_pose"]
    start = prepared.door.plan["approach"].com()[0]
    np.testing.assert_allclose(goal, start, atol=1e-9)


def test_the_room_is_perceived_not_read(prepared):
    room = prepared.perception
    stats = room.stats
    from hoap_drake.perception.ground_truth import compare_boxes

    # Every true obstacle taller than the front end's threshold is found; each but the chair
    # within the perception scenario's 3 cm target. The chair's seat is hidden under the
    # seated robot (its pixels masked): only its backrest is seen (docs/whole_task.md).
    assert stats["boxes_found"] == stats["boxes_true"], stats
    target = whole_task.PerceptionTask().targets
    acc = compare_boxes(room.environment.obstacles, room.truth, target.match_gate_m)
    errors = {m[0]: m[2] for m in acc.matches}
    assert set(errors) == {o.id for o in room.truth}
    assert max(e for k, e in errors.items() if k != "chair") < target.box_center_m, errors
    # The robot's own pixels were masked (it sits in view of the camera).
    assert stats["robot_pixels_masked"] > 500
    perceived = {tuple(np.round(o.center, 6)) for o in room.environment.obstacles}
    true = {tuple(np.round(o.center, 6)) for o in room.truth}
    assert not perceived & true, "the environment must come from the depth image"


def test_path_keeps_clear_of_the_true_obstacles(prepared, scenario):
    from hoap_drake.environment import Environment, Plane
    from hoap_drake.planning.com_path import free_space, path_clearance

    path = prepared.path
    np.testing.assert_allclose(path[0], scenario.robot.initial_xy)
    goal = prepared.plan.skills[1].arguments["goal_pose"]
    np.testing.assert_allclose(path[-1], goal[:2], atol=1e-6)
    others = [o for o in prepared.perception.truth if o.id != "chair"]
    space = free_space(Environment(Plane(np.array([0.0, 0.0, 1.0]), 0.0), tuple(others),
                       prepared.perception.environment.bounds), 1e-9, 0.0)
    required = prepared.path_stats["robot_radius_m"] + prepared.path_stats["margin_m"]
    # Clearance beyond the first segment (which leaves the chair straight ahead).
    assert path_clearance(space, path[1:]) >= required - 0.01
    # The walk turns where the path turns, and ends facing the door's approach yaw.
    final = prepared.walk_plan.final_feet()
    yaw = np.mean([f.yaw for f in final])
    assert abs(math.remainder(yaw - goal[2], 2 * math.pi)) < 1e-6
    mid = np.mean([[f.x, f.y] for f in final], axis=0)
    np.testing.assert_allclose(mid, goal[:2], atol=0.01)


def test_an_order_for_part_of_the_task_plans_only_that(scenario):
    for text, labels in (("please get up and go to the door", ["stand_up", "walk_to(door)"]),
                         ("stand up", ["stand_up"])):
        s = _with(scenario, order=text)
        room = whole_task.perceive_room(s, s.task.perception, prepare_context(RunOptions()))
        plan = whole_task._plan_order(s, room.environment, None)
        assert [k.label() for k in plan.skills] == labels


def test_refusals_and_bad_input(scenario, tmp_path):
    # A word the grammar does not know: at load, naming it.
    from hoap_drake.cli.scenarios import load_with_overrides

    with pytest.raises(ConfigError, match="unknown word 'jump'"):
        load_with_overrides("whole_task", sets=["task.order=jump to the door"])
    # An object the room lacks: the planner's reason.
    s = _with(scenario, order="open the window")
    room = whole_task.perceive_room(s, s.task.perception, prepare_context(RunOptions()))
    with pytest.raises(ConfigError, match="window"):
        whole_task._plan_order(s, room.environment, None)
    # A start that is not the chair.
    with pytest.raises(ConfigError, match="seated"):
        whole_task.validate(_with(scenario, start_posture="standing_by_door"), "task")


def test_a_closed_passage_is_a_named_planning_failure(scenario, prepared):
    from hoap_drake.environment import Obstacle

    env = prepared.perception.environment
    goal = np.array(prepared.plan.skills[1].arguments["goal_pose"], dtype=float)
    c, size = np.array([-0.2, 1.25, 0.15]), np.array([2.6, 0.1, 0.3])
    wall = Obstacle("wall", c, size, np.eye(3), c - size / 2, c + size / 2)
    closed = dataclasses.replace(env, obstacles=env.obstacles + (wall,))
    with pytest.raises(whole_task.PlanningFailure, match=r"walk_to\(door\): no COM path.*"
                                                         r"iterations"):
        whole_task._walk_path(scenario, closed, goal, 5.0)


def test_stand_up_order_runs_and_the_sequencer_ends_it(scenario, tmp_path):
    s = _with(scenario, order="stand up")
    s.simulation_duration = 7.0
    summary = run_scenario(s, "whole_task", tmp_path, record=False)
    m = summary["metrics"]
    assert summary["success"], summary["failure"]
    assert [r["name"] for r in m["skills"]] == ["stand_up"]
    row = m["skills"][0]
    assert row["success"] and row["t_end_s"] >= row["t_planned_end_s"] - 1e-9
    assert m["stand_up"]["stood_up"] and not m["fell"]
    assert m["task_success"]


@pytest.mark.slow
def test_whole_task_succeeds(scenario, tmp_path):
    summary = run_scenario(scenario, "whole_task", tmp_path, record=False)
    m = summary["metrics"]
    assert summary["success"], summary["failure"]
    assert m["task_success"] and not m["fell"]
    assert [r["name"] for r in m["skills"]] == ["stand_up", "walk_to(door)", "open_door"]
    assert all(r["success"] for r in m["skills"])
    assert m["door_angle_final_deg"] >= m["door"]["door_pass_angle_deg"]
    assert m["path_clearance_min_m"] >= m["path_clearance_required_m"] - 0.01
    assert m["door"]["peak_torque_ratio_max"] < 1.0


def test_cli_order_errors(capsys):
    from hoap_drake.cli import main

    assert main(["run", "whole_task", "--order", "jump to the door", "--no-record"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown word 'jump'" in err[0]
    assert main(["run", "walk", "--order", "open the door"]) == 2
    assert "takes no order" in capsys.readouterr().err
    assert main(["run", "walk", "--layouts", "2"]) == 2
    assert "not a whole task" in capsys.readouterr().err
