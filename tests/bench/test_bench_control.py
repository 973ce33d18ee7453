"""Chapter 5's benchmarks (`hoap_drake.bench.control`): the step cost runs, the table's rows."""

import pytest

from hoap_drake.bench import control as bench


def test_controller_step_cost_and_table_rows():
    for kind in ("linear", "python", "scheduled"):
        assert bench.controller_step_cost(kind, steps=50) > 0
    with pytest.raises(ValueError):
        bench.controller_step_cost("nonsense", steps=1)
    fake = {"fopid_step_linear_system_us": 3.2, "fopid_step_python_leaf_us": 12.3,
            "fopid_python_over_linear": 3.8, "scheduled_step_us": 13.6,
            "de_generation_vectorised_s": 0.3, "de_generation_one_by_one_s": 9.0,
            "de_vectorised_speedup": 30.0, "de_region_tuning_10_generations_s": 2.5,
            "sweep_s_per_run_serial": 1.4,
            "sweep_s_per_run_pool2": 0.8, "sweep_pool2_speedup": 1.75, "repeats": 1}
    rows = bench.table_rows(fake)
    assert len(rows) == 6
    assert all(len(row) == 3 and all(isinstance(c, str) for c in row) for row in rows)
    assert rows[0][1] == "3.20 us"


def test_sweep_run_on_the_new_task_config():
    from hoap_drake.scenarios import fractional
    from hoap_drake.scenarios.config import Scenario, load_typed_file, shipped_scenarios

    missing = fractional.needs(load_typed_file(shipped_scenarios()["fractional"], Scenario))
    if missing:
        pytest.skip(f"the fractional reference {missing}")
    assert bench._sweep_runs(2, 1) > 0


@pytest.mark.slow
def test_run_benchmarks():
    results = bench.run_benchmarks(repeats=1)
    assert results["fopid_step_linear_system_us"] > 0
    assert len(bench.table_rows(results)) == 6
