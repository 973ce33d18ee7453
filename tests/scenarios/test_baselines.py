"""Every shipped scenario reproduces its baseline metrics (tests/baselines/), and a second run
with the same seed gives the same metrics exactly, but for wall times.

The cheap scenarios run twice here; the long ones (the walks and the door, whose runs the
walk and door test modules compare with their baselines once) and those that need the stand-up
recording run twice under ``-m slow``. Each run recomputes its prepare step (no cache), so the
learning is repeated too.
"""

import json

import pytest

from hoap_drake.cli import main
from hoap_drake.robot.recording import shared_standup_dir

CHEAP = ["standing", "sway", "perception"]
LONG = ["walk", "walk_curve", "door", "dance", "whole_task"]
NEED_RECORDING = ["stand_up", "stand_up_imitation", "stand_up_innovation", "fractional"]


def _run(baselines, name, out) -> dict:
    base = baselines.load_baseline(name)
    args = ["run", name, "--out", str(out), "--no-record", "--no-cache", "--quiet"]
    for override in base["overrides"]:
        args += ["--set", override]
    assert main(args) in (0, 1)
    return json.loads((out / "summary.json").read_text())


def _check(baselines, name, tmp_path):
    b = baselines
    base = b.load_baseline(name)
    first = _run(b, name, tmp_path / "first")
    second = _run(b, name, tmp_path / "second")
    assert b.differences(b.strip_timings(first["metrics"]), b.strip_timings(second["metrics"]),
                         exact=True) == []
    assert (first["success"], first["failure"]) == (second["success"], second["failure"])
    assert (first["success"], first["failure"]) == (base["success"], base["failure"])
    assert b.differences(base["metrics"], b.strip_timings(first["metrics"])) == []


@pytest.mark.parametrize("name", CHEAP)
def test_cheap_scenarios_repeat_and_match_their_baselines(baselines, name, tmp_path):
    _check(baselines, name, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("name", LONG + NEED_RECORDING)
def test_long_scenarios_repeat_and_match_their_baselines(baselines, name, tmp_path):
    if name in NEED_RECORDING and not (shared_standup_dir() / "levantate_sinRs.csv").is_file():
        pytest.skip(f"needs the real stand-up recording in {shared_standup_dir()}")
    _check(baselines, name, tmp_path)


def test_the_comparison_can_fail(baselines):
    differences = baselines.differences
    base = {"a": 1.0, "b": [1, 2], "c": {"d": "x"}}
    assert differences(base, {"a": 1.0 + 1e-12, "b": [1, 2], "c": {"d": "x"}}) == []
    assert differences(base, {"a": 1.001, "b": [1, 2], "c": {"d": "x"}}) == \
        ["metrics.a: expected 1.0, got 1.001"]
    assert differences(base, {"a": 1.0, "b": [1], "c": {"d": "y", "e": 1}}) == [
        "metrics.b: expected [1, 2], got [1]", "metrics.c.d: expected 'x', got 'y'",
        "metrics.c.e: not in the baseline"]
    assert differences({"a": 1.0}, {"a": 1.0 + 1e-12}, exact=True) != []
