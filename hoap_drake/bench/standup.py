"""Benchmarks of chapter 3 for ``hoap-drake bench`` (medians of ``repeats`` runs).

- ``standup_imitation_innovation``: imitation (eq. 3.14, DE 24 x 35) then innovation (eq.
  3.16, DE 24 x 30) on the human template of a small synthetic set (2 participants x 5
  trials; the template's size does not enter the fitness), no NLP refinement: the chapter's
  core, goal 10 s on 2 cores.
- ``standup_fitness``: one population of 24 via points simulated and scored at once (the
  vectorised fitness) against the same 24 one candidate at a time, in the same run: the ratio.
- ``identification``: the DE identification of the 3-link model from the real recording
  (population 15, 300 generations), when the recording is present.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

__all__ = ["run_benchmarks", "table_rows"]

_POP = 24


def _template():
    from hoap_drake.learning.demos.synthetic_standup import (
        TABLE_3_2,
        SyntheticConfig,
        synthetic_demonstrations,
    )
    from hoap_drake.learning.standup.template import human_template

    # The synthetic set in memory, as its C3D files would be read (no temporary folder).
    return human_template(synthetic_demonstrations(
        SyntheticConfig(participants=TABLE_3_2[:2], trials_per_participant=5, seed=0)))


def _imitation_innovation(template) -> dict:
    from hoap_drake.learning.standup.problems import StandupEvaluator
    from hoap_drake.learning.standup.standup import LearnConfig, solve_imitation, solve_innovation

    cfg = LearnConfig()
    ev = StandupEvaluator()
    t0 = time.perf_counter()
    im = solve_imitation(ev, template.T_poly, budget=cfg.imitation_de, seed=0)
    inn = solve_innovation(ev, im, budget=cfg.innovation_de, seed=0)
    return {"wall_s": time.perf_counter() - t0, "imitation_mean_reward": im.mean_reward,
            "innovation_mean_reward": inn.mean_reward}


def _fitness(template) -> tuple[float, float]:
    from hoap_drake.learning.standup.problems import StandupEvaluator, imitation_program
    from hoap_drake.optim.de import evaluate_population, program_bounds

    rng = np.random.default_rng(0)
    ev = StandupEvaluator()
    prog, _ = imitation_program(ev, template.T_poly)
    lo, hi = program_bounds(prog)
    X = lo + rng.random((_POP, 3)) * (hi - lo)
    t0 = time.perf_counter()
    evaluate_population(prog, X)
    vectorised = time.perf_counter() - t0
    ev2 = StandupEvaluator()
    prog2, _ = imitation_program(ev2, template.T_poly)
    t0 = time.perf_counter()
    for row in X:
        evaluate_population(prog2, row[None, :])
    loop = time.perf_counter() - t0
    return vectorised, loop


def run_benchmarks(repeats: int = 3) -> dict:
    """Run the chapter-3 benchmarks ``repeats`` times; medians, samples and ratios."""
    from hoap_drake.robot.recording import shared_standup_dir

    repeats = max(1, int(repeats))
    template = _template()
    whole = [_imitation_innovation(template) for _ in range(repeats)]
    fit = [_fitness(template) for _ in range(repeats)]
    results = {
        "standup_imitation_innovation": {
            "median_s": statistics.median(w["wall_s"] for w in whole),
            "samples_s": [w["wall_s"] for w in whole],
            "goal_s": 10.0,
            "imitation_mean_reward": whole[0]["imitation_mean_reward"],
            "innovation_mean_reward": whole[0]["innovation_mean_reward"],
        },
        "standup_fitness": {
            "population": _POP,
            "vectorised_median_s": statistics.median(v for v, _ in fit),
            "loop_median_s": statistics.median(l for _, l in fit),
            "ratio": statistics.median(l / v for v, l in fit),
        },
    }
    if shared_standup_dir().is_dir():
        from hoap_drake.learning.standup.identification import identify_hoap3

        walls = []
        for _ in range(repeats):
            res = identify_hoap3(seed=0)
            walls.append(res.wall_time_s)
        results["identification"] = {"median_s": statistics.median(walls), "samples_s": walls,
                                     "zmp_mae_m": res.zmp_mae_m}
    else:
        results["identification"] = {"skipped": f"recording not found at {shared_standup_dir()}"}
    return results


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    """``(name, median with unit, ratio or "")`` rows for the README table."""
    rows = []
    w = results.get("standup_imitation_innovation")
    if w:
        rows.append(("standup: imitation + innovation (DE 24x35 + 24x30)",
                     f"{w['median_s']:.1f} s", f"goal <= {w['goal_s']:.0f} s"))
    f = results.get("standup_fitness")
    if f:
        rows.append((f"standup fitness: population of {f['population']}, vectorised",
                     f"{1000 * f['vectorised_median_s']:.0f} ms",
                     f"{f['ratio']:.1f}x vs one at a time ({1000 * f['loop_median_s']:.0f} ms)"))
    i = results.get("identification")
    if i and "median_s" in i:
        rows.append(("identification of the 3-link model (DE 15x300)", f"{i['median_s']:.1f} s",
                     ""))
    elif i:
        rows.append(("identification of the 3-link model", "skipped", i.get("skipped", "")))
    return rows
