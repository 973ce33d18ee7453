"""Chapter 4 benchmark table formatting (the timed runs are `hoap-drake bench`)."""

import pytest

from hoap_drake.bench.door import bench_selector, run_benchmarks, table_rows


def test_table_rows_format():
    rows = table_rows({
        "gmr_prediction": {"K": 6, "n_queries": 10000, "batch_us_per_query": 1.31,
                           "single_us_per_query": 32.0, "gmr_package": "not importable"},
        "behaviour_selector": {"probabilities_eval_us": 26.0, "probabilities_numpy_us": 21.0},
        "door_learn": {"median_s": 14.2},
    })
    assert rows[0][1] == "1.31 us" and rows[0][2] == "gmr package not installed"
    assert rows[2][1] == "26.0 us" and rows[3][1] == "14.2 s"
    assert all(len(r) == 3 and all(isinstance(c, str) for c in r) for r in rows)
    with_peer = table_rows({"gmr_prediction": {
        "K": 6, "n_queries": 10, "batch_us_per_query": 2.0, "single_us_per_query": 3.0,
        "gmr_package": {"batch_us_per_query": 4.0, "max_abs_difference": 0.0}}})
    assert with_peer[0][2] == "0.50x gmr package"


@pytest.mark.slow
def test_run_benchmarks_once():
    res = run_benchmarks(1)
    assert res["door_learn"]["median_s"] > 0
    assert res["gmr_prediction"]["batch_us_per_query"] < res["gmr_prediction"]["single_us_per_query"]


def test_bench_selector_reports_costs():
    res = bench_selector(n_evals=50)
    assert set(res) == {"behaviour_eval_us", "probabilities_eval_us", "probabilities_numpy_us",
                        "probabilities_batch_us_per_state"}
    assert all(v > 0 for v in res.values())
