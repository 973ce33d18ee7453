"""Benchmark table formatting (the timed runs are `hoap-drake bench`)."""

import pytest

from hoap_drake.bench.standup import run_benchmarks, table_rows


def test_table_rows_format():
    rows = table_rows({
        "standup_imitation_innovation": {"median_s": 8.04, "goal_s": 10.0},
        "standup_fitness": {"population": 24, "vectorised_median_s": 0.12,
                            "loop_median_s": 2.4, "ratio": 20.0},
        "identification": {"median_s": 3.2},
    })
    assert rows[0][1] == "8.0 s" and rows[1][2].startswith("20.0x") and rows[2][1] == "3.2 s"
    assert all(len(r) == 3 and all(isinstance(c, str) for c in r) for r in rows)
    assert table_rows({"identification": {"skipped": "no data"}})[0][1] == "skipped"


@pytest.mark.slow
def test_run_benchmarks_once():
    res = run_benchmarks(1)
    assert res["standup_fitness"]["ratio"] > 1
