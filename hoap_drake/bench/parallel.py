"""The executors' benchmarks (`hoap_drake.parallel`, issue 15), measured in one round:

- overhead per task: a map of 200 trivial plain-array tasks (a dot product of 16 numbers)
  through each executor, started and warmed beforehand, in microseconds per task (the serial
  figure is the task itself);
- throughput of a sweep of 16 short `standing` runs (0.3 s simulated each, seeds 0-15, no
  recording, each written to a temporary folder as a sweep's run is): serial, ``processes``
  with 2 workers and a Dask ``LocalCluster`` of 2 workers, as ratios to serial; "warm": the
  workers have each done a standing run before (Drake imported and loaded); "cold": from
  creating the executor (its start and the workers' first import of Drake included);
- one DE generation of the stand-up learning: a population of 24 new via points simulated and
  scored (`StandupEvaluator`, the robust setup's two models) with the population's rows split
  over the workers (`parallel.map_rows`), median of 3 populations after a warm-up one; and,
  serially, the same simulation of 1 via point against 24 (what splitting could gain);
- the stand-up hypothesis test's runs (6 independent imitations of perturbed postures, DE
  12 x 12, `hypothesis_test`) on each executor: the learning's independent DE runs;
- the stand-up imitation + innovation (DE 24 x 35 + 24 x 30, the robust setup: the reward of
  the 3-link model identified on the simulated HOAP-3, the constraints on it and on table
  3.1's), goal <= 10 s: serially, its best executor (the innovation needs the imitation's
  answer, and a population gains nothing from being split: the row above);
- the door learning's DE (`door_de_generations`, default `DoorLearnConfig`): runs, generations
  and milliseconds per generation, against the executors' overhead per task.

The machine has 2 cores (shared with whatever else runs) and the main process runs the
scheduler and the collection too: the ratios are of this machine.
"""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time

import numpy as np

__all__ = ["run_benchmarks", "table_rows", "standing_run", "trivial_task"]

N_TRIVIAL = 200
N_RUNS = 16
RUN_DURATION_S = 0.3
KINDS = ("serial", "processes", "dask")
#: Population of one stand-up DE generation, and the populations timed.
DE_POPULATION = 24
DE_GENERATIONS_TIMED = 3
#: The hypothesis test's runs timed, and their DE budget (LearnConfig.hypothesis_de).
N_HYPOTHESIS = 6
HYPOTHESIS_DE = (12, 12)
#: The 3-link model identified on the simulated HOAP-3 (`stand_up.identify_simulated_hoap3`,
#: as the `stand_up_imitation` baseline records it): the robust setup's reward model. Fixed
#: here so that the benchmark needs neither the recording nor the replay.
IDENTIFIED_LENGTHS_M = (0.08606849828263594, 0.09280306783401038, 0.49997353743816364)
IDENTIFIED_MASSES_KG = (1.0698432427452749, 10.656619704774997, 1.972348982084249)


def trivial_task(x: np.ndarray) -> float:
    """A plain-array task that costs next to nothing."""
    return float(np.dot(x, x))


def standing_run(seed: int) -> bool:
    """One short `standing` run (the sweep's work for one grid point), in a worker; success."""
    from hoap_drake.scenarios.config import (
        Scenario,
        apply_overrides,
        load_typed_file,
        resolve_scenario,
        validate_scenario,
    )
    from hoap_drake.scenarios.runner import run_scenario

    name, path = resolve_scenario("standing")
    scenario = apply_overrides(load_typed_file(path, Scenario),
                               [f"simulation_duration={RUN_DURATION_S}", f"random_seed={seed}"])
    validate_scenario(scenario, str(path))
    out = tempfile.mkdtemp(prefix="hoap_bench_parallel_")
    try:
        return bool(run_scenario(scenario, name, out, quiet=True, record=False)["success"])
    finally:
        shutil.rmtree(out, ignore_errors=True)


def robust_robot():
    """The robust learning setup (`StandUpTask.learning_model: robust`)."""
    from hoap_drake.learning.standup.problems import RobotStandup
    from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, TriplePendulumParams

    return RobotStandup(params=TriplePendulumParams(lengths=IDENTIFIED_LENGTHS_M,
                                                    masses=IDENTIFIED_MASSES_KG),
                        constraint_models=(HOAP3_TRIPLE_PENDULUM,))


def _populations(robot, count: int) -> list[np.ndarray]:
    lo, hi = robot.via_box()
    rng = np.random.default_rng(0)
    return [lo + rng.random((DE_POPULATION, 3)) * (hi - lo) for _ in range(count)]


def _de_generation(executor) -> float:
    """Median wall time of evaluating a new population of via points on `executor`."""
    from hoap_drake.learning.standup.problems import StandupEvaluator

    ev = StandupEvaluator(robust_robot(), executor=executor)
    warm, *timed = _populations(ev.robot, 1 + DE_GENERATIONS_TIMED)
    ev.evaluate(warm)   # the workers build their evaluator (and import) once
    walls = []
    for X in timed:
        t = time.perf_counter()
        ev.evaluate(X)
        walls.append(time.perf_counter() - t)
    return statistics.median(walls)


def _rows_cost() -> tuple[float, float]:
    """Serial medians of simulating 1 and 24 via points (s)."""
    from hoap_drake.learning.standup.problems import StandupEvaluator

    ev = StandupEvaluator(robust_robot())
    one, many = [], []
    for X in _populations(ev.robot, DE_GENERATIONS_TIMED):
        t = time.perf_counter()
        ev._evaluate(X[:1])
        one.append(time.perf_counter() - t)
        t = time.perf_counter()
        ev._evaluate(X)
        many.append(time.perf_counter() - t)
    return statistics.median(one), statistics.median(many)


def hypothesis_runs(executor=None) -> tuple[float, list]:
    """Wall time of `N_HYPOTHESIS` hypothesis stand-ups on `executor`, and their via points."""
    from hoap_drake.bench.standup import _template
    from hoap_drake.learning.standup.standup import hypothesis_test

    template = _template()
    t = time.perf_counter()
    res = hypothesis_test(template, robust_robot(), runs=N_HYPOTHESIS, budget=HYPOTHESIS_DE,
                          seed=0, executor=executor)
    return time.perf_counter() - t, [p[1].tolist() for p in res.postures]


def imitation_innovation(executor=None) -> dict:
    """The stand-up imitation + innovation in the robust setup on `executor`: wall time and
    the via points (equal whichever executor)."""
    from hoap_drake.bench.standup import _template
    from hoap_drake.learning.standup.problems import StandupEvaluator
    from hoap_drake.learning.standup.standup import LearnConfig, solve_imitation, solve_innovation

    template = _template()
    cfg = LearnConfig()
    t0 = time.perf_counter()
    ev = StandupEvaluator(robust_robot(), executor=executor)
    im = solve_imitation(ev, template.T_poly, budget=cfg.imitation_de, seed=0)
    inn = solve_innovation(ev, im, budget=cfg.innovation_de, seed=0)
    return {"wall_s": time.perf_counter() - t0, "imitation_q_via": im.q_via.tolist(),
            "innovation_q_via": inn.q_via.tolist()}


def door_de_generations() -> dict:
    """The door learning's DE runs counted and timed (``solve_de`` wrapped in its module)."""
    from hoap_drake.learning.door import search
    from hoap_drake.learning.door.config import DoorLearnConfig
    from hoap_drake.learning.door.learn import learn_door

    real = search.solve_de
    stats = {"runs": 0, "generations": 0, "de_s": 0.0}

    def counted(prog, options):
        res = real(prog, options)
        stats["runs"] += 1
        stats["generations"] += res.generations + 1   # and the initial population
        stats["de_s"] += res.wall_time_s
        return res

    search.solve_de = counted
    try:
        learn_door(None, DoorLearnConfig())
    finally:
        search.solve_de = real
    stats["ms_per_generation"] = 1000.0 * stats["de_s"] / stats["generations"]
    return stats


def _one_round() -> dict:
    from hoap_drake.parallel import make_executor

    xs = [np.full(16, float(i)) for i in range(N_TRIVIAL)]
    seeds = list(range(N_RUNS))
    out = {}
    for kind in KINDS:
        workers = None if kind == "serial" else 2
        start = time.perf_counter()
        with make_executor(kind, workers) as ex:
            cold_runs = ex(standing_run, seeds)
            cold = time.perf_counter() - start
            ex(trivial_task, xs[:8])
            t = time.perf_counter()
            values = ex(trivial_task, xs)
            per_task = (time.perf_counter() - t) / N_TRIVIAL
            t = time.perf_counter()
            warm_runs = ex(standing_run, seeds)
            warm = time.perf_counter() - t
            generation = _de_generation(ex)
            hypothesis, via = hypothesis_runs(None if kind == "serial" else ex)
        assert values == [trivial_task(x) for x in xs]
        assert cold_runs == warm_runs
        out[kind] = {"task_us": per_task * 1e6, "runs_cold_s": cold, "runs_warm_s": warm,
                     "runs_succeeded": sum(warm_runs), "de_generation_s": generation,
                     "hypothesis_s": hypothesis, "hypothesis_via": via}
    assert out["dask"]["hypothesis_via"] == out["serial"]["hypothesis_via"]
    assert out["processes"]["hypothesis_via"] == out["serial"]["hypothesis_via"]
    one, many = _rows_cost()
    out["rows"] = {"one_s": one, "many_s": many}
    out["learning"] = {"serial_s": imitation_innovation()["wall_s"]}
    out["door"] = door_de_generations()
    return out


def run_benchmarks(repeats: int = 3) -> dict:
    """Medians of ``repeats`` rounds; each round measures every executor (ratios within it)."""
    repeats = max(1, int(repeats))
    rounds = [_one_round() for _ in range(repeats)]
    results = {"repeats": repeats, "n_trivial": N_TRIVIAL, "n_runs": N_RUNS,
               "run_duration_s": RUN_DURATION_S, "de_population": DE_POPULATION,
               "n_hypothesis": N_HYPOTHESIS, "hypothesis_de": list(HYPOTHESIS_DE)}
    keys = ("task_us", "runs_cold_s", "runs_warm_s", "de_generation_s", "hypothesis_s")
    for kind in KINDS:
        for key in keys:
            results[f"{kind}_{key}"] = statistics.median(r[kind][key] for r in rounds)
        results[f"{kind}_runs_succeeded"] = min(r[kind]["runs_succeeded"] for r in rounds)
        for key in keys[1:]:
            results[f"{kind}_{key.replace('_s', '')}_speedup"] = statistics.median(
                r["serial"][key] / r[kind][key] for r in rounds)
    results["rows_one_s"] = statistics.median(r["rows"]["one_s"] for r in rounds)
    results["rows_many_s"] = statistics.median(r["rows"]["many_s"] for r in rounds)
    results["learning_serial_s"] = statistics.median(r["learning"]["serial_s"] for r in rounds)
    results["learning_goal_s"] = 10.0
    results["door_de_runs"] = rounds[0]["door"]["runs"]
    results["door_de_generations"] = rounds[0]["door"]["generations"]
    results["door_de_ms_per_generation"] = statistics.median(
        r["door"]["ms_per_generation"] for r in rounds)
    return results


_LABELS = (("serial", "serial"), ("processes", "processes (2)"),
           ("dask", "Dask LocalCluster (2)"))


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    """(name, median value with unit, ratio or "") rows for the README table."""
    r = results
    rows = []
    for kind, label in _LABELS:
        rows.append((f"executor overhead per plain-array task, {label}",
                     f"{r[f'{kind}_task_us']:.0f} us", "(goal <= 5 ms)" if kind == "dask"
                     else ""))
    for kind, label in _LABELS:
        rows.append((f"sweep of {r['n_runs']} standing runs of {r['run_duration_s']:g} s, "
                     f"{label}, warm", f"{r[f'{kind}_runs_warm_s']:.2f} s",
                     f"{r[f'{kind}_runs_warm_speedup']:.2f}x serial"
                     + (" (goal >= 1.7x)" if kind == "dask" else "")))
        rows.append((f"the same, {label}, cold (executor start included)",
                     f"{r[f'{kind}_runs_cold_s']:.2f} s",
                     f"{r[f'{kind}_runs_cold_speedup']:.2f}x serial"))
    for kind, label in _LABELS:
        rows.append((f"one stand-up DE generation ({r['de_population']} via points, robust), "
                     f"split over {label}", f"{1000 * r[f'{kind}_de_generation_s']:.0f} ms",
                     f"{r[f'{kind}_de_generation_speedup']:.2f}x serial"))
    rows.append(("stand-up simulation of 1 via point (robust), serial",
                 f"{1000 * r['rows_one_s']:.0f} ms",
                 f"{r['rows_one_s'] / r['rows_many_s']:.2f} of {r['de_population']} via points' "
                 f"{1000 * r['rows_many_s']:.0f} ms"))
    for kind, label in _LABELS:
        rows.append((f"stand-up hypothesis test, {r['n_hypothesis']} runs (DE "
                     f"{r['hypothesis_de'][0]}x{r['hypothesis_de'][1]}), {label}",
                     f"{r[f'{kind}_hypothesis_s']:.1f} s",
                     f"{r[f'{kind}_hypothesis_speedup']:.2f}x serial"))
    rows.append(("stand-up imitation + innovation (robust, DE 24x35 + 24x30), serial (its best)",
                 f"{r['learning_serial_s']:.1f} s", f"goal <= {r['learning_goal_s']:.0f} s"))
    if "door_de_ms_per_generation" in r:
        rows.append((f"door learning DE, per generation ({r['door_de_runs']} runs, "
                     f"{r['door_de_generations']} generations), serial",
                     f"{r['door_de_ms_per_generation']:.1f} ms",
                     "below the executors' overhead per task: kept in one process"))
    return rows
