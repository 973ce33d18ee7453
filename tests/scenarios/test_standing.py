"""The `standing` scenario, checked on the diagram's logged outputs."""

import json

import numpy as np
import pytest

from hoap_drake.robot.joints import JOINT_NAMES
from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
from hoap_drake.scenarios.runner import run_scenario

# Summary fields that measure the machine, not the simulation.
WALL_CLOCK_FIELDS = ("wall_time_s", "realtime_factor")


@pytest.fixture(scope="module")
def standing_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("standing")
    scenario = load_scenario(shipped_scenarios()["standing"])
    summary = run_scenario(scenario, "standing", out)
    return summary, out


def test_runs_for_five_seconds_without_falling(standing_run):
    summary, _ = standing_run
    assert summary["success"], summary["failure"]
    assert summary["failure"] is None
    assert summary["sim_time_s"] == pytest.approx(5.0)


def test_torso_height_holds_within_5_mm(standing_run):
    summary, out = standing_run
    assert summary["metrics"]["torso_height_drift_m"] < 0.005


def test_floor_carries_the_weight_within_one_percent(standing_run):
    summary, out = standing_run
    m = summary["metrics"]
    assert m["normal_force_ratio"] == pytest.approx(1.0, abs=0.01)
    # Independently of the summary: the logged force after settling, against m g.
    logs = np.load(out / "logs.npz")
    settled = logs["t"] >= 0.5
    mg = m["total_mass_kg"] * 9.81
    assert np.all(np.abs(logs["normal_force"][settled, 0] / mg - 1.0) < 0.01)


def test_cop_stays_inside_the_support_polygon_by_10_mm(standing_run):
    summary, out = standing_run
    assert summary["metrics"]["cop_margin_min_m"] >= 0.010
    # The CoP lies between the feet, near the sole's middle, in every logged sample after t = 0.
    logs = np.load(out / "logs.npz")
    cop = logs["cop_W"][logs["t"] > 0.002]
    assert np.all(np.abs(cop[:, 1]) < 0.03)
    assert np.all((cop[:, 0] > -0.040 + 0.010) & (cop[:, 0] < 0.068 - 0.010))


def test_torques_stay_under_the_manuals_peaks(standing_run):
    summary, _ = standing_run
    assert summary["metrics"]["peak_torque_ratio_max"] < 1.0


def test_outputs_are_written(standing_run):
    summary, out = standing_run
    html = (out / "recording.html").read_text()
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:500].lower()
    assert "meshcat" in html.lower()
    assert len(html) > 100_000  # self-contained: the viewer's scripts are inlined
    on_disk = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "seed", "sim_time_s", "wall_time_s", "realtime_factor", "success",
                "failure", "metrics"):
        assert key in on_disk
    for plot in summary["plots"]:
        assert (out / plot).stat().st_size > 1000
    logs = np.load(out / "logs.npz")
    assert logs["state"].shape[1] == 35 + 34
    assert sorted(logs["joint_names"]) == sorted(JOINT_NAMES)
    assert logs["net_actuation"].shape == (len(logs["t"]), 28)
    assert not list(out.glob(".*.tmp"))


def test_same_seed_gives_the_same_summary(standing_run, tmp_path):
    summary, _ = standing_run
    scenario = load_scenario(shipped_scenarios()["standing"])
    again = run_scenario(scenario, "standing", tmp_path, record=False)
    strip = lambda s: {k: v for k, v in s.items() if k not in WALL_CLOCK_FIELDS + ("plots",)}
    assert strip(json.loads(json.dumps(again))) == strip(json.loads(json.dumps(summary)))


def test_the_seed_matters(tmp_path):
    """The seed draws the initial joint perturbation: another seed, another initial state."""
    states = {}
    for seed in (0, 1):
        scenario = load_scenario(shipped_scenarios()["standing"])
        scenario.random_seed = seed
        scenario.simulation_duration = 0.1
        run_scenario(scenario, "standing", tmp_path / str(seed), record=False)
        states[seed] = np.load(tmp_path / str(seed) / "logs.npz")["state"][0]
    assert not np.array_equal(states[0], states[1])
    # The perturbation is of the order of the configured 0.002 rad.
    assert 1e-4 < np.max(np.abs(states[0][7:35] - states[1][7:35])) < 0.02


def test_multibody_zmp_equals_the_center_of_pressure_within_2_mm(standing_run):
    summary, out = standing_run
    logs = np.load(out / "logs.npz")
    settled = logs["t"] >= 0.5
    diff = np.linalg.norm(logs["zmp_W"][settled] - logs["cop_W"][settled], axis=1)
    assert np.all(diff < 0.002)
