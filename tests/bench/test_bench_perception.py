"""Chapter 6's benchmarks (`hoap_drake.bench.perception`) run and fill the table's rows."""

from hoap_drake.bench.perception import run_benchmarks, table_rows


def test_benchmarks_and_table():
    results = run_benchmarks(repeats=1)
    frame = results["perception_frame"]
    assert frame["frames"] >= 3 and frame["median_ms"] > 0
    assert abs(sum(frame["shares"].values()) - 1) < 1e-9
    assert results["rrt"]["queries"] >= 10 and results["rrt"]["median_ms"] > 0
    assert "ompl" in results
    rows = table_rows(results)
    assert all(len(r) == 3 and all(isinstance(c, str) for c in r) for r in rows)
    assert rows[0][1].endswith(" ms")
