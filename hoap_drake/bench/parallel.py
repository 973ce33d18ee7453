"""The executors' benchmarks (`hoap_drake.parallel`, issue 15), measured in one run:

- overhead per task: a map of 200 trivial plain-array tasks (a dot product of 16 numbers)
  through each executor, started and warmed beforehand, in microseconds per task (the serial
  figure is the task itself);
- throughput of 8 short `standing` runs (0.3 s simulated each, seeds 0-7, no recording, each
  written to a temporary folder as a sweep's run is): serial, ``processes`` with 2 workers and a
  Dask ``LocalCluster`` of 2 workers, as ratios to serial; "warm": the workers have each done
  one standing run before (Drake imported and loaded); "cold": from creating the executor (its
  start and the workers' first import of Drake included), as a one-off sweep pays it.

The machine has 2 cores and the main process runs the scheduler and the collection too: the
ratios are of this machine.
"""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time

import numpy as np

__all__ = ["run_benchmarks", "table_rows", "standing_run", "trivial_task"]

N_TRIVIAL = 200
N_RUNS = 8
RUN_DURATION_S = 0.3
KINDS = ("serial", "processes", "dask")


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
        assert values == [trivial_task(x) for x in xs]
        assert cold_runs == warm_runs
        out[kind] = {"task_us": per_task * 1e6, "runs_cold_s": cold, "runs_warm_s": warm,
                     "runs_succeeded": sum(warm_runs)}
    return out


def run_benchmarks(repeats: int = 3) -> dict:
    """Medians of ``repeats`` rounds; each round measures every executor (ratios within it)."""
    repeats = max(1, int(repeats))
    rounds = [_one_round() for _ in range(repeats)]
    results = {"repeats": repeats, "n_trivial": N_TRIVIAL, "n_runs": N_RUNS,
               "run_duration_s": RUN_DURATION_S}
    for kind in KINDS:
        for key in ("task_us", "runs_cold_s", "runs_warm_s"):
            results[f"{kind}_{key}"] = statistics.median(r[kind][key] for r in rounds)
        results[f"{kind}_runs_succeeded"] = min(r[kind]["runs_succeeded"] for r in rounds)
        for key in ("runs_cold_s", "runs_warm_s"):
            results[f"{kind}_{key.replace('_s', '')}_speedup"] = statistics.median(
                r["serial"][key] / r[kind][key] for r in rounds)
    return results


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    """(name, median value with unit, ratio or "") rows for the README table."""
    r = results
    rows = []
    for kind, label in (("serial", "serial"), ("processes", "processes (2)"),
                        ("dask", "Dask LocalCluster (2)")):
        rows.append((f"executor overhead per plain-array task, {label}",
                     f"{r[f'{kind}_task_us']:.0f} us", "(goal <= 5 ms)" if kind == "dask"
                     else ""))
    for kind, label in (("serial", "serial"), ("processes", "processes (2)"),
                        ("dask", "Dask LocalCluster (2)")):
        rows.append((f"{r['n_runs']} standing runs of {r['run_duration_s']:g} s, {label}, warm",
                     f"{r[f'{kind}_runs_warm_s']:.2f} s",
                     f"{r[f'{kind}_runs_warm_speedup']:.2f}x serial"))
        rows.append((f"the same, {label}, cold (executor start included)",
                     f"{r[f'{kind}_runs_cold_s']:.2f} s",
                     f"{r[f'{kind}_runs_cold_speedup']:.2f}x serial"))
    return rows
