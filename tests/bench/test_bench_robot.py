"""Chapter 2's standing benchmarks (`hoap_drake.bench.robot`) on short runs, the table's rows,
and the aggregator (`hoap_drake.bench`) over mocked chapter results."""

import copy
import sys
import types

import pytest

from hoap_drake import bench
from hoap_drake.bench import robot
from hoap_drake.scenarios.config import set_robot_model_file


@pytest.fixture(scope="module")
def short_standing():
    scenario = robot._standing_scenario()
    scenario.simulation_duration = 0.05
    return scenario


def test_bare_plant_and_scenario_runs(short_standing):
    assert robot.bare_standing_rtf(short_standing) > 0
    assert robot.scenario_rtf(short_standing) > 0
    points = copy.deepcopy(short_standing)
    set_robot_model_file(points, "package://hoap_drake/hoap3_point_feet.urdf")
    assert robot.scenario_rtf(points) > 0


def test_recorded_scenario_run(short_standing):
    assert robot.scenario_rtf(short_standing, record=True) > 0


def test_triple_pendulum_cost():
    assert robot._triple_pendulum_cost(1000) > 0


FAKE_ROBOT = {"repeats": 1, "sim_duration_s": 3.0,
              "median": {"bare_plant_rtf": 2.0, "standing_rtf": 1.0,
                         "standing_recorded_rtf": 0.5, "standing_point_feet_rtf": 1.5,
                         "triple_pendulum_id_s_per_sample": 2.5e-8},
              "ratios": {"standing_over_bare": 0.5, "recorded_over_bare": 0.25,
                         "point_feet_over_bare": 0.75}}


def test_table_rows():
    rows = robot.table_rows(FAKE_ROBOT)
    assert len(rows) == 5
    assert all(len(r) == 3 and all(isinstance(c, str) for c in r) for r in rows)
    assert rows[0][1:] == ("2.00x", "1.00") and rows[1][2] == "0.50" and rows[4][1] == "25 ns"


# ---------------------------------------------------------------------------------------------
# the aggregator


def test_chapter_modules_have_the_interface():
    import importlib

    for name in bench.CHAPTER_BENCHMARKS:
        module = importlib.import_module(name)
        assert callable(module.run_benchmarks) and callable(module.table_rows), name


def test_aggregator_runs_chapters_and_prints_their_rows(monkeypatch, capsys):
    fake = types.ModuleType("hoap_drake_fake_chapter")
    fake.run_benchmarks = lambda repeats: {"value": 1.5 * repeats}
    fake.table_rows = lambda r: [("fake chapter figure", f"{r['value']:.1f} s", "2.0x")]
    monkeypatch.setitem(sys.modules, fake.__name__, fake)
    results = bench.run_benchmarks(2, quiet=False, modules=(fake.__name__,))
    assert results == {"repeats": 2, "chapters": {fake.__name__: {"value": 3.0}}}
    results["chapters"]["hoap_drake.bench.robot"] = FAKE_ROBOT
    rows = bench.table_rows(results)
    assert rows[0] == ("fake chapter figure", "3.0 s", "2.0x") and len(rows) == 6
    bench.print_table(results)
    out = capsys.readouterr().out
    assert "bench: hoap_drake_fake_chapter" in out and "median of 2 runs" in out
    assert "fake chapter figure" in out and "standing scenario, Meshcat recording" in out
    with pytest.raises(ValueError):
        bench.run_benchmarks(0)
