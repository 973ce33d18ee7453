"""Chapter 2's walking benchmarks (`hoap_drake.bench.walking`) on a short walk, `bench_ik`, and
the table's rows."""

import math

import pytest

from hoap_drake.bench import walking
from hoap_drake.scenarios.config import apply_overrides, load_scenario, shipped_scenarios


@pytest.fixture(scope="module")
def short_walk():
    walk = load_scenario(shipped_scenarios()["walk"])
    return apply_overrides(walk, ["task.n_steps=1", "simulation_duration=0.2"])


def test_walk_and_bare_replay_run(short_walk):
    project, bare = walking.walk_rtfs(short_walk)
    assert project > 0 and bare > 0


def test_feedback_rtfs_run_all_three(short_walk):
    rtfs = walking.feedback_rtfs(short_walk, n_steps=1, duration=0.2)
    assert set(rtfs) == {"open_loop", "estimate", "stabiliser"}
    assert all(v > 0 for v in rtfs.values())


def test_planner_costs(short_walk):
    costs = walking.planner_costs(short_walk)
    for key in ("preview_plan_s", "drake_zmp_planner_s", "mpc_step_s"):
        assert costs[key] > 0
    assert costs["samples"] > 100


def test_bench_ik_reports_medians():
    r = walking.bench_ik(n=20, drake_n=2)
    for key in ("leg_ik_s", "leg_ik_batch_s_per_sample", "whole_body_s", "drake_ik_s",
                "drake_ik_points_s"):
        assert r[key] > 0 and math.isfinite(r[key])
    assert r["drake_vs_analytic_max_abs_q_points"] < 1e-6
    assert r["whole_body_mean_iterations"] <= 5
    assert r["samples"] == 20 and r["drake_samples"] == 2


def test_table_rows():
    med = {"walk_rtf": 0.5, "walk_bare_plant_rtf": 1.0, "preview_plan_s": 0.01,
           "drake_zmp_planner_s": 0.02, "mpc_step_s": 0.002, "ik_leg_s": 2e-5,
           "ik_whole_body_s": 1.4e-4, "ik_drake_s": 3e-3, "walk4_rtf": 0.8,
           "walk4_estimate_rtf": 0.4, "walk4_stabiliser_rtf": 0.2}
    ratios = {"walk_over_bare": 0.5, "preview_over_drake_zmp_planner": 0.5,
              "drake_ik_over_whole_body_ik": 21.4, "estimate_over_open_loop": 0.5,
              "stabiliser_over_open_loop": 0.25}
    rows = walking.table_rows({"repeats": 1, "median": med, "ratios": ratios})
    assert len(rows) == 11
    assert all(len(r) == 3 and all(isinstance(c, str) for c in r) for r in rows)
    assert rows[1][1:] == ("0.50x", "0.50") and rows[7][1:] == ("3.00 ms", "21.4")
    assert rows[-1][1:] == ("0.20x", "0.25")
