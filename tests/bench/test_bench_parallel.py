"""The executors' benchmarks (`hoap_drake.bench.parallel`): the tasks, the table's rows (no
speed assertions)."""

import numpy as np
import pytest

from hoap_drake.bench import parallel as bench


def test_tasks_run_in_process():
    assert bench.trivial_task(np.array([1.0, 2.0])) == 5.0
    assert bench.standing_run(0) is True


def test_table_rows():
    fake = {"n_runs": 16, "run_duration_s": 0.3, "de_population": 24, "n_hypothesis": 6,
            "hypothesis_de": [12, 12], "rows_one_s": 0.5, "rows_many_s": 0.55,
            "learning_serial_s": 15.0, "learning_goal_s": 10.0}
    for kind in bench.KINDS:
        fake.update({f"{kind}_task_us": 100.0, f"{kind}_runs_cold_s": 9.0,
                     f"{kind}_runs_warm_s": 5.0, f"{kind}_runs_cold_speedup": 1.2,
                     f"{kind}_runs_warm_speedup": 2.0, f"{kind}_de_generation_s": 0.25,
                     f"{kind}_de_generation_speedup": 1.5, f"{kind}_hypothesis_s": 30.0,
                     f"{kind}_hypothesis_speedup": 1.8})
    rows = bench.table_rows(fake)
    assert len(rows) == 17
    assert all(len(row) == 3 and all(isinstance(c, str) for c in row) for row in rows)
    assert rows[0][1] == "100 us" and rows[3][2] == "2.00x serial"
    assert rows[11][1] == "250 ms" and rows[12][2] == "0.91 of 24 via points' 550 ms"
    assert rows[-2][2] == "1.80x serial"
    assert rows[-1][1:] == ("15.0 s", "goal <= 10 s")
    fake.update(door_de_runs=46, door_de_generations=1176, door_de_ms_per_generation=1.14)
    assert bench.table_rows(fake)[-1][1] == "1.1 ms"


def test_the_robust_setup_has_two_models():
    robot = bench.robust_robot()
    assert len(robot.models) == 2 and robot.params.lengths == bench.IDENTIFIED_LENGTHS_M


def test_listed_in_hoap_drake_bench():
    from hoap_drake.bench import CHAPTER_BENCHMARKS

    assert "hoap_drake.bench.parallel" in CHAPTER_BENCHMARKS


@pytest.mark.slow
def test_run_benchmarks():
    results = bench.run_benchmarks(repeats=1)
    assert all(results[f"{kind}_runs_succeeded"] == bench.N_RUNS for kind in bench.KINDS)
    assert len(bench.table_rows(results)) == 18
