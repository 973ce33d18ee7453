"""Chapter 2.4's benchmarks (`hoap_drake.bench.dance`) on a few frames and a short dance, and the
table's rows."""

import math

import pytest

from hoap_drake.bench import CHAPTER_BENCHMARKS, dance


def test_retarget_costs_are_medians_per_frame():
    r = dance.retarget_costs(frames=20)
    assert r["frames"] == 20
    assert 0 < r["pinv_s"] < 1.0 and 0 < r["qp_s"] < 1.0


def test_the_short_dance_and_its_bare_replay_run():
    s = dance.dance_scenario(["task.primitive=b_opening", "simulation_duration=0.2",
                              "record=false"])
    project, bare = dance.walk_rtfs(s)
    assert project > 0 and bare > 0 and math.isfinite(project / bare)


def test_table_rows_and_registration():
    assert "hoap_drake.bench.dance" in CHAPTER_BENCHMARKS
    results = {"median": {"pinv_s": 4e-4, "qp_s": 1.2e-3, "dance_rtf": 0.5,
                          "dance_bare_plant_rtf": 1.0},
               "ratios": {"qp_over_pinv": 3.0, "dance_over_bare": 0.5}}
    rows = dance.table_rows(results)
    assert rows[0][1] == "0.40 ms" and rows[1][2] == "3.0" and rows[3][1] == "0.50x"
    assert all(len(r) == 3 for r in rows)
    with pytest.raises(KeyError):
        dance.table_rows({"median": {}, "ratios": {}})
