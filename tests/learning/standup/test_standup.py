"""The chapter pipeline on a tiny budget, and the trajectories for the contact simulation."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.standup import standup as standup_module
from hoap_drake.learning.standup.problems import RobotStandup, sagittal_angles_of_posture
from hoap_drake.learning.standup.standup import (
    LearnConfig,
    learn_standup,
    motion_metrics,
    standup_trajectories,
    trajectories_from_via_points,
)
from hoap_drake.learning.demos.synthetic_standup import (
    TABLE_3_2,
    SyntheticConfig,
    synthetic_demonstrations,
)
from hoap_drake.robot.hoap3 import complete_posture, sagittal_posture

TINY = LearnConfig(seed=1, imitation_de=(10, 6), innovation_de=(8, 4), variants_de=(6, 2),
                   refine=False, hypothesis_runs=2, hypothesis_de=(6, 2))


@pytest.fixture(scope="module")
def learned():
    # In memory, the numbers its C3D files would give (tests/learning/demos proves it).
    demos = synthetic_demonstrations(SyntheticConfig(participants=TABLE_3_2[:2],
                                                     trials_per_participant=3, seed=2))
    return demos, learn_standup(demos, TINY)


def test_pipeline_shapes_and_invariants(learned):
    _, res = learned
    k = res.robot.timing.sample_times.size
    for sol in (res.imitation, res.innovation, res.kl, res.combined):
        assert sol.motion["r"].shape == (k,) and 0 <= sol.mean_reward <= 1
        assert sol.motion["q"].shape == (k, 3)
    # The innovation's DE starts from Delta q = 0, so its fitness can only improve on it.
    assert res.innovation.cost <= k + 1e-9
    np.testing.assert_allclose(res.innovation.q_via, res.imitation.q_via + res.innovation.delta)
    assert np.isnan(res.predicted[0]) and np.all(np.isfinite(res.predicted[1:]))
    hyp = res.hypothesis
    assert hyp.runs == 2 and hyp.T_robot.shape == (35, 35) and hyp.robot_e >= 0
    assert hyp.robot_pe == pytest.approx(hyp.robot_e / 35)
    assert hyp.group_e is None and "no trials" in hyp.group_note  # participants 1, 2 only
    m = motion_metrics(res.robot, res.imitation.motion)
    assert set(m) >= {"max_trunk_lean_deg", "zmp_to_middle_mm", "knee_torque_below_half_s"}


def test_trajectories_for_the_contact_simulation(learned):
    _, res = learned
    traj = trajectories_from_via_points({"imitation": res.imitation.q_via,
                                         "innovation": res.innovation.q_via})
    seated = sagittal_angles_of_posture("seated")
    standing = sagittal_angles_of_posture("standing")
    for name, (t, q) in traj.items():
        assert t[0] == 0 and t[-1] == pytest.approx(3.0) and q.shape == (t.size, 3)
        np.testing.assert_allclose(q[0], seated, atol=1e-12)
        np.testing.assert_allclose(q[-1], standing, atol=1e-12)
        for row in q:  # every sample is a valid HOAP-3 posture
            complete_posture(sagittal_posture(*row))
    t, q = trajectories_from_via_points({"x": res.imitation.q_via}, sample_period=0.002)["x"]
    assert t[1] == pytest.approx(0.002) and t.size == 1501


def test_trajectories_from_a_learn_folder(tmp_path, learned):
    from hoap_drake.io import write_npz_atomic

    _, res = learned
    arrays = {"t": res.robot.timing.sample_times}
    for sol in (res.imitation, res.innovation):
        arrays[f"{sol.name}_q_via"] = sol.q_via
        arrays[f"{sol.name}_q"] = sol.motion["q"]
    write_npz_atomic(tmp_path / "trajectories.npz", **arrays)
    desired = standup_trajectories(tmp_path)
    sim = standup_trajectories(tmp_path, which="simulated")
    assert set(desired) == set(sim) == {"imitation", "innovation"}
    np.testing.assert_allclose(sim["imitation"][1], res.imitation.motion["q"])
    with pytest.raises(DataError, match="trajectories.npz: not found"):
        standup_trajectories(tmp_path / "empty")
    with pytest.raises(ConfigError, match="which"):
        standup_trajectories(tmp_path, which="measured")


def test_learn_config_errors():
    with pytest.raises(ConfigError, match="imitation_de"):
        LearnConfig(imitation_de=(3, 1))
    with pytest.raises(ConfigError, match="sample period"):
        from hoap_drake.learning.standup.simulation import StandupTiming

        learn_standup(None, TINY, RobotStandup(timing=StandupTiming(output_every=1)))


def test_learning_from_scratch_hands_the_set_over_in_memory(no_temporary_files, monkeypatch,
                                                            assert_identical):
    """`standup_trajectories(None)` learns from the synthetic set without a temporary folder,
    on the set the C3D files would give (the learning itself is stubbed here; see the slow
    test below for the real one)."""
    seen = {}

    def fake_learn(demos, config, robot):
        seen.update(demos=demos, config=config)
        sol = SimpleNamespace(q_via=np.array([0.1, -0.8, 0.5]))
        return SimpleNamespace(imitation=sol, innovation=sol)

    monkeypatch.setattr(standup_module, "learn_standup", fake_learn)
    im, inn = standup_module._learned_via_points.__wrapped__(3, 2)
    assert_identical(seen["demos"], synthetic_demonstrations(
        SyntheticConfig(seed=3, trials_per_participant=2)))
    assert seen["config"].seed == 3 and seen["config"].hypothesis_runs == 0
    assert im == inn == (0.1, -0.8, 0.5)


@pytest.mark.slow
def test_standup_trajectories_learned_from_scratch(no_temporary_files):
    standup_module._learned_via_points.cache_clear()  # really learn, without temporary files
    traj = standup_trajectories(seed=0)
    for t, q in traj.values():
        assert q.shape == (t.size, 3)


def test_robust_learning_setup_is_checked_before_learning(tmp_path):
    """`standup_trajectories` builds its `RobotStandup` (constraint models, ZMP margin) first:
    a bad setting is a ConfigError, not a long learning run that fails at the end."""
    with pytest.raises(ConfigError, match=r"constraint_models\[0\]"):
        standup_trajectories(constraint_params=("table_3_1",))
    with pytest.raises(ConfigError, match="zmp_margin"):
        standup_trajectories(zmp_margin=0.2)


def test_pipeline_with_robust_constraints(learned):
    """learn_standup on a robot whose constraints hold on two 3-link models at once."""
    from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, TriplePendulumParams

    demos, _ = learned
    other = TriplePendulumParams(lengths=(0.0853, 0.2786, 0.3549), masses=(9.373, 1.355, 2.727))
    robot = RobotStandup(params=other, constraint_models=(HOAP3_TRIPLE_PENDULUM,))
    res = learn_standup(demos, dataclasses.replace(TINY, variants=False, hypothesis_runs=0), robot)
    for sol in (res.imitation, res.innovation):
        for params in (HOAP3_TRIPLE_PENDULUM, other):
            from hoap_drake.learning.standup.problems import StandupEvaluator

            out = StandupEvaluator(RobotStandup(params=params)).evaluate(sol.q_via)
            assert -0.040 <= out["zmp_min"][0] and out["zmp_max"][0] <= 0.068
            assert np.all(out["tau_max"][0] <= 9.0)
