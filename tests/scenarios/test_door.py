"""The door scenario (thesis 4.3, fig. 4.10) on the diagram's outputs: HOAP-3 walks to the
door, grasps the knob, walks backwards pulling it open with the arm passive, releases it and
stays up; the door ends open wide enough for the robot to pass; the grasp constraint held; every
joint stayed under the manual's peak torque; the online behaviour selector followed the task.

Independent references: the door angle from the hinge joint (the plant's state) against the
angle the thesis computes from the hand position (eq. 4.20-4.22, `door_angle_from_hand`), and
the clear width from the panel's geometry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hoap_drake.errors import ConfigError
from hoap_drake.learning.door.config import DoorLearnConfig
from hoap_drake.learning.door.robot import robot_body, robot_door
from hoap_drake.learning.door.plan import BEHAVIOURS
from hoap_drake.learning.door.rewards import door_angle_from_hand
from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
from hoap_drake.scenarios.runner import run_scenario


@pytest.fixture(scope="module")
def door_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("door")
    scenario = load_scenario(shipped_scenarios()["door"])
    summary = run_scenario(scenario, "door", out, record=False)
    logs = dict(np.load(out / "logs.npz"))
    return summary, logs


def test_opens_the_door_wide_enough_and_stays_up(door_run):
    summary, _ = door_run
    m = summary["metrics"]
    assert summary["success"], summary["failure"]
    assert not m["fell"]
    assert m["grasped"] and m["grasp_distance_m"] <= 0.015
    door, width = robot_door(), robot_body(DoorLearnConfig()).width
    clear = door.width * math.sin(math.radians(m["door_angle_final_deg"])) - door.thickness
    assert clear >= width + 0.02, f"clear width {clear:.3f} m for a {width:.3f} m robot"
    assert m["door_angle_final_deg"] >= m["door_pass_angle_deg"]


def test_grasp_held_and_joints_under_peak_torques(door_run):
    summary, _ = door_run
    m = summary["metrics"]
    assert m["hand_knob_max_distance_m"] < 0.005
    assert m["peak_torque_ratio_max"] < 1.0, (m["peak_torque_ratio_max_joint"],
                                              m["peak_torque_ratio_max"])
    assert m["cop_margin_min_m"] > 0.0


def test_door_angle_matches_the_hand_estimate_while_grasped(door_run):
    summary, logs = door_run
    m = summary["metrics"]
    t = logs["t"]
    held = (t > m["grasp_time_s"] + 0.1) & (t < m["release_time_s"] - 0.1)
    alpha = logs["door_state"][held, 0]
    estimate = door_angle_from_hand(logs["hand_position"][held], robot_door())
    assert np.max(np.abs(estimate - alpha)) < math.radians(1.0)


def test_online_selector_follows_the_task(door_run):
    """The selector alone goes back and forth between neighbouring behaviours; its temporal
    model (the HMM forward filter) selects the executed sequence, every run of it, and agrees
    with the executed behaviour on more samples."""
    summary, logs = door_run
    m = summary["metrics"]
    assert m["behaviour_sequence_raw"] == list(BEHAVIOURS)      # every run, no minimum length
    assert m["behaviour_sequence"] == list(BEHAVIOURS)
    raw = m["behaviour_sequence_unfiltered"]
    assert raw[0] == "approach" and raw[-1] == "release"
    it = iter(raw)
    assert all(b in it for b in BEHAVIOURS)  # the four behaviours appear in order
    assert m["selector_agreement_unfiltered"] > 0.75
    assert m["selector_agreement"] > m["selector_agreement_unfiltered"] + 0.03
    p = logs["behaviour_probabilities"]
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(logs["behaviour_belief"].sum(axis=1), 1.0, atol=1e-9)
    # The selected behaviour is the belief's argmax, and it never goes back.
    selected = logs["behaviour_selected"][:, 0]
    np.testing.assert_array_equal(selected, np.argmax(logs["behaviour_belief"], axis=1))
    assert np.all(np.diff(selected) >= 0)
    np.testing.assert_array_equal(logs["behaviour_selected_unfiltered"][:, 0],
                                  np.argmax(p, axis=1))


def _door_yaml(tmp_path, **door):
    text = shipped_scenarios()["door"].read_text()
    for key, value in door.items():
        text = text.replace(f"  {key}: ", f"  {key}: {value} #", 1)
    path = tmp_path / "door.yaml"
    path.write_text(text)
    return path


def test_bad_door_sections_are_named(tmp_path):
    with pytest.raises(ConfigError, match="task.plan_source 'sideways'"):
        load_scenario(_door_yaml(tmp_path, plan_source="sideways"))
    with pytest.raises(ConfigError, match="task.plan .* is not a file"):
        load_scenario(_door_yaml(tmp_path, plan='"/nonexistent/plan.json"'))
    with pytest.raises(ConfigError, match=r"task.release_settle = 0.0: must be a finite number in \(0, 60\] s"):
        load_scenario(_door_yaml(tmp_path, release_settle="0.0"))
    with pytest.raises(ConfigError, match="task.pull_arm 'limp' must be 'passive' or"):
        load_scenario(_door_yaml(tmp_path, pull_arm="limp"))


def test_reward_means_per_episode_keep_eq_4_10(door_run):
    summary, _ = door_run
    m = summary["metrics"]
    imi, inn = m["imitation_reward_mean"], m["innovation_reward_mean"]
    assert set(imi) == set(inn) == set(BEHAVIOURS)
    for b in BEHAVIOURS:
        a, n = np.array(imi[b]["episodes"]), np.array(inn[b]["episodes"])
        assert len(a) == len(n) >= 1
        assert np.all(n >= a - 1e-9), b  # each episode's innovation mean >= the imitation's
    assert sum(inn[b]["mean"] for b in BEHAVIOURS) > sum(imi[b]["mean"] for b in BEHAVIOURS)


def _grasp_rig(offset):
    """The door scene's plant in a diagram with the grasp constraint, the robot placed so that
    its grasp point is `offset` (m, World) from the knob's centre; (plant, root, DoorGrasp)."""
    from pydrake.math import RigidTransform
    from pydrake.systems.framework import DiagramBuilder

    from hoap_drake.robot.hoap3 import BASE_BODY, GRASP_POINT_H, hand_link_name
    from hoap_drake.scenarios.door import AddGraspConstraint, DoorGrasp
    from hoap_drake.scenarios.door_control import DoorTimeline
    from hoap_drake.scenarios.station import AddPlantFromDirectives

    scenario = load_scenario(shipped_scenarios()["door"])
    ids = []
    builder = DiagramBuilder()
    plant, _, _ = AddPlantFromDirectives(
        builder, scenario.plant_config, scenario.directives,
        before_finalize=lambda p: ids.append(AddGraspConstraint(p, "hoap3", "door")))
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    ctx = plant.GetMyMutableContextFromRoot(root)
    robot = plant.GetModelInstanceByName("hoap3")
    hand = plant.GetBodyByName(hand_link_name("R"), robot).body_frame()
    knob = plant.GetFrameByName("knob", plant.GetModelInstanceByName("door"))
    p_hand = plant.CalcPointsPositions(ctx, hand, GRASP_POINT_H[:, None], plant.world_frame())[:, 0]
    p_knob = knob.CalcPoseInWorld(ctx).translation()
    base = plant.GetBodyByName(BASE_BODY, robot)
    X = plant.GetFreeBodyPose(ctx, base)
    plant.SetFreeBodyPose(ctx, base, RigidTransform(X.rotation(),
                                                    X.translation() + p_knob - p_hand + offset))
    timeline = DoorTimeline(0.0, 1.0, 1.0, 3.0, 5.0, 1.0, 7.0, 0.5)
    grasp = DoorGrasp(plant, ids[0], hand, knob, timeline, 0.015)
    grasp.initialize(ctx)
    return plant, root, ids[0], grasp


def test_grasp_switches_on_at_the_knob_and_off_at_the_release():
    plant, root, cid, grasp = _grasp_rig(np.array([0.0, 0.005, 0.0]))
    ctx = plant.GetMyContextFromRoot(root)
    assert not plant.GetConstraintActiveStatus(ctx, cid)
    root.SetTime(1.5)  # before the end of the reach
    assert grasp(root) is None and not plant.GetConstraintActiveStatus(ctx, cid)
    root.SetTime(2.0)  # the grasp time
    assert grasp(root) is None and plant.GetConstraintActiveStatus(ctx, cid)
    assert grasp.grasp_distance == pytest.approx(0.005, abs=1e-9)
    root.SetTime(5.0)  # the release
    assert grasp(root) is None and not plant.GetConstraintActiveStatus(ctx, cid)
    assert grasp.release_time == 5.0


def test_a_hand_off_the_knob_fails_the_run_with_the_distance():
    _, root, _, grasp = _grasp_rig(np.array([0.0, 0.03, 0.0]))
    root.SetTime(2.0)
    message = grasp(root)
    assert message is not None and message.startswith("missed the knob at t = 2.000 s")
    assert "30.0 mm" in message and "15.0 mm" in message


def test_executed_motion_is_scored_like_the_plan(door_run):
    """The simulated states of each executed behaviour scored with the learning's rewards
    (eq. 4.15-4.18): every behaviour scored, each mean a reward in (0, 1]."""
    summary, _ = door_run
    executed = summary["metrics"]["executed_reward_mean"]
    assert set(executed) == set(BEHAVIOURS)
    assert all(0.0 < v <= 1.0 for v in executed.values()), executed


def test_door_matches_its_baseline(door_run, baselines):
    """The shipped door run's metrics equal the stored baseline (tests/baselines/door.json)."""
    summary, _ = door_run
    base = baselines.load_baseline("door")
    assert (summary["success"], summary["failure"]) == (base["success"], base["failure"])
    assert baselines.differences(base["metrics"], baselines.strip_timings(summary["metrics"])) == []
