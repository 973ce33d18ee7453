"""The fractional task: loading, bad files, a tiny end-to-end run, the map."""

import json

import numpy as np
import pytest

from hoap_drake.control import experiment as ex
from hoap_drake.control.parallel import ProcessMap, make_map
from hoap_drake.errors import ConfigError
from hoap_drake.scenarios import fractional
from hoap_drake.scenarios.config import load_scenario, shipped_scenarios

SHIPPED = shipped_scenarios()["fractional"]
KNOTS = """  reference:
    duration: 1.2
    knot_times: [0.0, 0.4, 0.8, 1.2]
    knots_deg: [[27.54, -53.32, 11.52], [32.35, -40.52, 27.13], [32.38, -28.6, 23.02],
                [27.68, -17.6, -0.68]]
"""
TINY = """description: tiny
simulation_duration: 1.2
task: !FractionalTask
""" + KNOTS + """  approximation: {method: oustaloup}
  tuning: {maxiter: 2, popsize: 1}
  sweep: {enabled: true, added_mass: [0.0, 1.0], length_scale: [1.0]}
  parallel: {map: serial, workers: 1}
  full_robot: {enabled: false}
"""


def _write(tmp_path, text, name="frac.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _load(path):
    return load_scenario(path).task


def test_shipped_file_is_the_fractional_task_and_loads():
    scenario = load_scenario(SHIPPED)
    config = scenario.task
    assert isinstance(config, fractional.FractionalTask)
    assert scenario.simulation_duration == config.reference.duration
    assert config.tuning.maxiter == 50  # the thesis' budget
    assert config.reference.duration == 6.0 and config.reference.n_regions == 3
    assert config.load.added_mass == [1.0, 1.0, 1.0]
    assert "PID" in fractional.describe(scenario)


@pytest.mark.parametrize("text, message", [
    (TINY + "bogus: 1\n", r"frac.yaml, line \d+: .*bogus"),
    (TINY.replace("method: oustaloup", "method: crone"),
     r"frac.yaml: task: approximation.method: 'crone'"),
    (TINY.replace("method: oustaloup", "method: oustaloup, w_lo: 5.0, w_hi: 1.0"), "w_lo < w_hi"),
    (TINY + "  schedule: {mode: sometimes}\n", "schedule.mode"),
    (TINY + "  plant: {masses: [1.0, 2.0]}\n", "masses"),
    (TINY.replace("    duration: 1.2", "    duration: 1.2\n    regions: [[0, 0.4], [0.5, 1.2]]"),
     r"gap between region 0 \(ends 0.4 s\) and region 1 \(starts 0.5 s\)"),
    (TINY.replace("maxiter: 2", "maxiter: 0"), "tuning.maxiter"),
    (TINY.replace("popsize: 1}", "popsize: 1, lam_range: [0.2, 1.4]}"), "lam_range"),
    (TINY + "  time_step: 0.0\n", "time_step"),
])
def test_bad_files_name_the_file_and_the_field(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        _load(_write(tmp_path, text))


def test_tiny_run_writes_every_output(tmp_path):
    config = _load(_write(tmp_path, TINY))
    out = tmp_path / "out"
    summary = ex.run(config, "tiny", out, seed=5, quiet=True)
    assert summary["seed"] == 5
    assert summary["success"] is True and summary["failure"] is None
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["scenario"] == "tiny"
    m = on_disk["metrics"]
    for kind in ("pid", "fopid"):
        for load in ("nominal", "overloaded"):
            r = m["runs"][kind][load]
            assert len(r["rms_error_rad"]) == 3 and len(r["joint_stable"]) == 3
        assert len(m["tuning"][kind]) == 3
        assert len(m["mass_margin_kg"][kind]) == 3
        assert 0.0 <= m["sweep"][kind]["success_rate"] <= 1.0
    assert m["thesis_comparison"]["reproduced"] in (True, False)
    assert "spectral radius" in m["stability_criterion"]
    assert set(m["approximation_errors"]) and "levy" in next(iter(m["approximation_errors"].values()))
    plots = {p.name for p in (out / "plots").iterdir()}
    assert {"fig5_7_joint1.png", "fig5_8_joint2.png", "fig5_9_joint3.png", "bode_lambda.png",
            "bode_mu.png", "sweep.png", "de_convergence.png", "tracking_errors.png"} <= plots
    logs = np.load(out / "logs.npz")
    assert logs["fopid_overloaded_q"].shape[1] == 3
    # The same seed gives the same tuning.
    again = ex.tune_all(ex.prepare(config, seed=5))
    assert again["fopid"][0].gains.as_dict() == m["tuning"]["fopid"][0]["gains"]


def test_sweep_goes_through_any_map(tmp_path):
    config = _load(_write(tmp_path, TINY))
    setup = ex.prepare(config, seed=0)
    from hoap_drake.control.tuning import design_gains

    gains = {k: [design_gains(p, 20.0, k) for p in setup.points] for k in ex.KINDS}
    calls = []

    def recording_map(fn, items):  # what a Dask or Ray adapter looks like
        items = list(items)
        calls.append(len(items))
        return [fn(x) for x in items]

    result = ex.run_sweep(setup, gains, recording_map)
    assert calls == [4]
    assert result["n_runs"] == 4 and result["runs_per_s"] > 0
    assert result["pid"]["success_rate_by_mass"] == [1.0, 1.0]


def test_make_map_kinds():
    assert make_map("serial") is map
    assert isinstance(make_map("process", 2), ProcessMap)
    f = lambda fn, xs: list(map(fn, xs))  # noqa: E731
    assert make_map(f) is f
    with pytest.raises(ConfigError, match="map 'ray'"):
        make_map("ray")


def test_process_map_keeps_order():
    import math

    assert list(ProcessMap(2)(math.sqrt, [1.0, 4.0, 9.0])) == [1.0, 2.0, 3.0]


def test_duration_rescales_the_motion_and_its_regions(tmp_path):
    config = _load(_write(tmp_path, TINY))
    setup = ex.prepare(config, seed=0, duration=3.0)
    assert setup.reference.duration == pytest.approx(3.0)
    assert setup.boundaries == pytest.approx((0.0, 1.0, 2.0, 3.0))
    with pytest.raises(ConfigError, match="duration"):
        ex.prepare(config, seed=0, duration=-1.0)


def test_a_missing_robot_scenario_is_named_at_load(tmp_path):
    text = TINY.replace("  full_robot: {enabled: false}", "  full_robot: {enabled: true, scenario: sofa}")
    with pytest.raises(ConfigError, match=r"frac.yaml: task: the scenario 'sofa' it uses: "
                                          r"unknown scenario 'sofa'"):
        _load(_write(tmp_path, text))
