"""The `walk` and `walk_curve` scenarios: HOAP-3 walks in the contact simulation.

Checked on the diagram's logged outputs: no fall, every step landed, the travel, the CoP in the
support polygon, the torques under the manual's peaks, the COM and ZMP consistent with the plan.
"""

import numpy as np
import pytest

from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
from hoap_drake.scenarios.runner import run_scenario


def _run(name, tmp_path_factory, method=None):
    scenario = load_scenario(shipped_scenarios()[name])
    if method is not None:
        scenario.task.planner.method = method
    out = tmp_path_factory.mktemp(f"{name}_{method or 'default'}")
    summary = run_scenario(scenario, name, out, record=False)
    return summary, dict(np.load(out / "logs.npz")), out


@pytest.fixture(scope="module", params=["preview", "mpc"])
def straight(request, tmp_path_factory):
    return _run("walk", tmp_path_factory, request.param)


@pytest.fixture(scope="module")
def curve(tmp_path_factory):
    return _run("walk_curve", tmp_path_factory)


def test_walks_twelve_steps_without_falling(straight):
    summary, _, _ = straight
    m = summary["metrics"]
    assert summary["success"], summary["failure"]
    assert m["steps_planned"] == 12
    assert m["steps_taken"] == m["footsteps_within_10mm"] == m["steps_due"] == 12
    assert m["distance_ratio"] >= 0.9
    assert m["planned_distance_m"] == pytest.approx(0.44)
    assert abs(m["heading_drift_rad"]) < 0.05


def test_cop_stays_in_the_support_polygon(straight):
    summary, logs, _ = straight
    m = summary["metrics"]
    assert m["fraction_cop_inside"] >= 0.99
    assert m["cop_margin_min_m"] >= 0.010
    # The CoP from contact results and the multibody ZMP of the simulated motion agree.
    settled = logs["t"] >= 0.5
    assert np.all(np.hypot(*(logs["zmp_W"][settled] - logs["cop_W"][settled]).T) < 0.002)


def test_torques_stay_under_the_manuals_peaks(straight):
    m = straight[0]["metrics"]
    assert m["peak_torque_ratio_max"] < 1.0
    assert m["feedforward_peak_torque_ratio_max"] < 1.0
    # The pitch joints of the legs carry the load (thesis 2.3.4): knee torques are substantial.
    assert m["feedforward_peak_torque_ratio"]["RLEG_JOINT4"] > 0.2


def test_the_simulated_com_follows_the_plan(straight):
    m = straight[0]["metrics"]
    assert m["com_tracking_max_error_m"] < 0.005


def test_preview_com_matches_drakes_zmp_planner(straight):
    """Same ZMP reference and weights: Kajita's preview servo and Drake's closed-form LQR."""
    c = straight[0]["metrics"]["zmp_planner_comparison"]
    assert c["com_max_diff_m"] < 0.001
    assert c["preview_zmp_max_error_m"] < 0.005 and c["drake_zmp_max_error_m"] < 0.005


def test_walk_outputs(straight):
    summary, _, out = straight
    for plot in ("com_zmp.png", "footsteps.png", "leg_torques.png"):
        assert f"plots/{plot}" in summary["plots"]
        assert (out / "plots" / plot).stat().st_size > 1000


def test_walks_a_curved_path(curve):
    summary, logs, _ = curve
    m = summary["metrics"]
    assert summary["success"], summary["failure"]
    assert m["footsteps_within_10mm"] == m["steps_taken"] == m["steps_planned"] > 12
    assert m["distance_ratio"] >= 0.9
    assert m["fraction_cop_inside"] >= 0.99
    assert abs(m["heading_drift_rad"]) < 0.05
    # It turned: the pelvis ends facing +y (a quarter turn to the left).
    qw, qz = logs["state"][-1, 0], logs["state"][-1, 3]
    assert 2 * np.arctan2(qz, qw) == pytest.approx(np.pi / 2, abs=0.05)


def test_walks_match_their_baselines(straight, curve, baselines, request):
    """The shipped walks' metrics equal the stored baselines (tests/baselines/)."""
    if request.node.callspec.params["straight"] != "preview":
        pytest.skip("the baseline is the shipped walk's, with the preview planner")
    for (summary, _, _), name in ((straight, "walk"), (curve, "walk_curve")):
        base = baselines.load_baseline(name)
        assert (summary["success"], summary["failure"]) == (base["success"], base["failure"])
        assert baselines.differences(base["metrics"],
                                     baselines.strip_timings(summary["metrics"])) == []
