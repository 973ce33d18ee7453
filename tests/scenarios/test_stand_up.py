"""`stand_up`: HOAP-3 stands up from a chair in contact, replaying the real robot's stand-up."""

import numpy as np
import pytest

from hoap_drake.robot.recording import shared_standup_dir
from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
from hoap_drake.scenarios.runner import run_scenario

needs_recording = pytest.mark.skipif(
    not (shared_standup_dir() / "levantate_sinRs.csv").is_file(),
    reason=f"the real stand-up recording is not in {shared_standup_dir()} "
           "(set HOAP_DRAKE_STANDUP_DIR to its folder)")


@pytest.fixture(scope="module")
def stand_up(tmp_path_factory):
    out = tmp_path_factory.mktemp("stand_up")
    summary = run_scenario(load_scenario(shipped_scenarios()["stand_up"]), "stand_up", out,
                           record=False)
    return summary, dict(np.load(out / "logs.npz"))


@needs_recording
def test_starts_seated_on_the_chair(stand_up):
    summary, logs = stand_up
    mg = summary["metrics"]["total_mass_kg"] * 9.81
    early = (logs["t"] > 0.2) & (logs["t"] < 0.9)
    # Seated: the seat carries part of the weight, the feet the rest, and together all of it.
    seat = logs["other_normal_force"][early, 0]
    assert np.all(seat > 0.2 * mg)
    assert np.allclose((seat + logs["normal_force"][early, 0]) / mg, 1.0, atol=0.02)


@needs_recording
def test_stands_up_and_ends_standing(stand_up):
    summary, logs = stand_up
    m = summary["metrics"]
    assert summary["success"], summary["failure"]
    assert m["stood_up"]
    assert m["seat_off_time_s"] is not None and 1.0 < m["seat_off_time_s"] < 2.0
    assert m["final_torso_height_m"] == pytest.approx(m["final_posture_torso_height_m"], abs=0.01)
    assert m["final_torso_tilt_deg"] < 10.0
    assert logs["other_normal_force"][-1, 0] == pytest.approx(0.0, abs=1e-6)


@needs_recording
def test_cop_inside_and_torques_under_peaks_after_seat_off(stand_up):
    m = stand_up[0]["metrics"]
    assert m["cop_margin_min_after_seat_off_m"] > 0.0
    assert m["peak_torque_ratio_max"] < 1.0
    # The simulated CoP against the 3-link model's ZMP and the real robot's measured ZMP: both
    # reported; the full model's CoP sits within a few centimetres of either.
    assert m["model_zmp_vs_cop_mae_m"] < 0.03
    assert m["recorded_zmp_vs_cop_mae_m"] < 0.03


def test_both_learned_stand_ups_use_the_same_robust_learning_setup():
    """One learning setup for both trajectories: the identified model's reward, the constraints
    on it and on table 3.1's model at once (thesis eq. 3.15, 3.17 on both models)."""
    im = load_scenario(shipped_scenarios()["stand_up_imitation"]).task
    inn = load_scenario(shipped_scenarios()["stand_up_innovation"]).task
    assert (im.trajectory, inn.trajectory) == ("imitation", "innovation")
    assert im.learning_model == inn.learning_model == "robust"
    assert im.zmp_margin == inn.zmp_margin
    assert im.learned_dir == inn.learned_dir == ""  # both learned at build time, same seed
    assert load_scenario(shipped_scenarios()["stand_up_imitation"]).random_seed == \
        load_scenario(shipped_scenarios()["stand_up_innovation"]).random_seed


def test_bad_learning_setup_is_rejected(tmp_path):
    from hoap_drake.errors import ConfigError

    text = shipped_scenarios()["stand_up_innovation"].read_text()
    for field, bad, match in (("learning_model: robust", "learning_model: both",
                               "task.learning_model 'both' must be"),
                              ("zmp_margin: 0.0", "zmp_margin: 0.06",
                               r"task.zmp_margin = 0.06: must be a finite number in \[0, 0.054\) m")):
        assert field in text
        path = tmp_path / "bad.yaml"
        path.write_text(text.replace(field, bad))
        with pytest.raises(ConfigError, match=match):
            load_scenario(path)


@pytest.fixture(scope="module")
def imitation(tmp_path_factory):
    """The imitation trajectory learned (at build time) from the synthetic demonstrations."""
    out = tmp_path_factory.mktemp("stand_up_imitation")
    scenario = load_scenario(shipped_scenarios()["stand_up_imitation"])
    return run_scenario(scenario, "stand_up_imitation", out, record=False)


@pytest.fixture(scope="module")
def innovation(tmp_path_factory):
    """The innovation, learned in the same setup (the same process reuses the learning)."""
    out = tmp_path_factory.mktemp("stand_up_innovation")
    scenario = load_scenario(shipped_scenarios()["stand_up_innovation"])
    return run_scenario(scenario, "stand_up_innovation", out, record=False)


@needs_recording
def test_the_learned_imitation_stands_hoap3_up(imitation):
    m = imitation["metrics"]
    assert imitation["success"], imitation["failure"]
    assert m["stood_up"]
    assert m["cop_margin_min_after_seat_off_m"] > 0.0
    assert m["peak_torque_ratio_max"] < 1.0
    # The reward of eq. 3.26, on the 3-link model of the command and on the simulated robot.
    assert 0.0 < m["reward_mean_commanded"] < 1.0
    assert 0.0 < m["reward_mean_simulated"] < 1.0


@needs_recording
def test_the_innovation_learned_in_the_same_setup_stands_hoap3_up(innovation):
    """Thesis 3.4.1 applied to the simulated robot: identify its 3-link model from the replayed
    recording, learn the innovation on it (constraints also on table 3.1's model); HOAP-3 then
    stands up along it."""
    m = innovation["metrics"]
    assert innovation["success"], innovation["failure"]
    assert m["stood_up"]
    assert m["cop_margin_min_after_seat_off_m"] > 0.0
    assert m["peak_torque_ratio_max"] < 1.0
    # The identified model predicts the simulated robot's CoP better than table 3.1 does for
    # the recording's replay (17.7 mm there).
    assert m["model_zmp_vs_cop_mae_m"] < 0.0177


@needs_recording
def test_imitation_and_innovation_stand_up_in_one_setup(imitation, innovation):
    """Both trajectories, one learning setup, both standing; the innovation's reward exceeds the
    imitation's (thesis 3.5), on the command and on the simulated robot."""
    for run in (imitation, innovation):
        m = run["metrics"]
        assert run["success"] and m["stood_up"], run["failure"]
        assert m["final_torso_height_m"] == pytest.approx(m["final_posture_torso_height_m"],
                                                          abs=0.01)
        assert m["final_torso_tilt_deg"] < 10.0
        assert m["seat_off_time_s"] is not None
        assert m["cop_margin_min_after_seat_off_m"] > 0.0
        assert m["peak_torque_ratio_max"] < 1.0
        assert m["model_zmp_vs_cop_mae_m"] < 0.0177
        ident = m["learning_model"]
        assert ident["setup"] == "robust"
        assert ident["zmp_mae_m"] < ident["table_3_1_zmp_mae_m"]
    assert imitation["metrics"]["learning_model"] == innovation["metrics"]["learning_model"]
    im, inn = imitation["metrics"], innovation["metrics"]
    assert inn["reward_mean_commanded"] > im["reward_mean_commanded"]
    assert inn["reward_mean_simulated"] > im["reward_mean_simulated"]
