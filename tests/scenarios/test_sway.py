"""The `sway` scenario: the hips move sideways and back; the multibody ZMP must match the CoP.

Run with both foot-contact variants of the model (hydroelastic sole boxes, corner points), so
the comparison of the two is a measured fact.
"""

import numpy as np
import pytest

from hoap_drake.scenarios.config import load_scenario, set_robot_model_file, shipped_scenarios
from hoap_drake.scenarios.runner import run_scenario

VARIANTS = {"hydroelastic": "package://hoap_drake/hoap3.urdf",
            "points": "package://hoap_drake/hoap3_point_feet.urdf"}


@pytest.fixture(scope="module", params=sorted(VARIANTS))
def sway_run(request, tmp_path_factory):
    scenario = load_scenario(shipped_scenarios()["sway"])
    set_robot_model_file(scenario, VARIANTS[request.param])
    out = tmp_path_factory.mktemp(f"sway_{request.param}")
    summary = run_scenario(scenario, "sway", out, record=False)
    return summary, dict(np.load(out / "logs.npz")), request.param


def test_sways_without_falling(sway_run):
    summary, _, _ = sway_run
    assert summary["success"], summary["failure"]
    assert summary["metrics"]["cop_margin_min_m"] >= 0.010


def test_hips_and_cop_really_move_sideways(sway_run):
    _, logs, _ = sway_run
    base_y = logs["state"][:, 5]  # base position (x, y, z) follows the quaternion
    # 0.21 m of leg at 0.1 rad of hip roll: about 21 mm either way.
    assert base_y.max() - base_y[0] == pytest.approx(0.021, abs=0.003)
    assert base_y[0] - base_y.min() == pytest.approx(0.021, abs=0.003)
    cop_y = logs["cop_W"][logs["t"] > 0.5, 1]
    assert cop_y.max() > 0.015 and cop_y.min() < -0.015


def test_multibody_zmp_matches_the_center_of_pressure_within_2_mm(sway_run):
    summary, logs, _ = sway_run
    settled = logs["t"] >= 0.5
    diff = np.linalg.norm(logs["zmp_W"][settled] - logs["cop_W"][settled], axis=1)
    assert np.all(diff < 0.002)
    assert summary["metrics"]["zmp_cop_max_diff_m"] == pytest.approx(diff.max())
