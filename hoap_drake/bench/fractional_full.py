"""Issue 16 (fractional control on the full HOAP-3) benchmarks for ``hoap-drake bench``.

- ``step_ms_{pd,pid,fopid}``: wall time per 1 ms plant step of the chair stand-up (the tuning
  runs' holds, 0.3 s seated and 1 s standing) with the in-plant PD, the decentralised PID
  and the PI^lambda D^mu (the scenario's start gains, ``sims/fractional_full.yaml``'s
  approximation) on the six leg pitch joints; the ratio is over the PD run's;
- ``tuning_s_per_candidate_{serial,processes}``: the full-plant fitness of 4 PID candidates
  (2 chair stand-ups each: nominal and +1 kg per link), wall seconds per candidate, serially
  and on the project's process executor with 2 workers (pool warmed first).

Every ratio is between runs of the same round; the figures are medians over the rounds.
"""

from __future__ import annotations

import statistics
import time

__all__ = ["run_benchmarks", "table_rows"]


def _task():
    from hoap_drake.scenarios.config import load_scenario, resolve_scenario

    return load_scenario(resolve_scenario("fractional_full")[1]).task


def _controllers(c):
    from hoap_drake.control.robust_tuning import decentralised_gains
    from hoap_drake.scenarios import fractional_full as ff

    return {"pd": ff.ControllerSpec("pd"),
            "pid": ff.ControllerSpec("pid", (decentralised_gains(ff._x0(c, "pid"), "pid"),)),
            "fopid": ff.ControllerSpec("fopid", (decentralised_gains(ff._x0(c, "fopid"),
                                                                     "fopid"),))}


def step_cost(kind: str) -> float:
    """Wall seconds per plant step (1 ms) of the tuning-length chair stand-up under ``kind``."""
    from hoap_drake.scenarios import fractional_full as ff

    c = _task()
    r = ff.run_case(ff._case(c, c.stand_up, _controllers(c)[kind], ff.Load(), tuning=True))
    return r["wall_time_s"] / (r["sim_time_s"] / c.time_step)


def tuning_cost(executor_kind: str, n_candidates: int = 4) -> float:
    """Wall seconds per full-plant candidate (its 2 loads) on ``executor_kind``."""
    import numpy as np

    from hoap_drake.control.robust_tuning import decentralised_gains
    from hoap_drake.parallel.executor import make_executor
    from hoap_drake.scenarios import fractional_full as ff

    c = _task()
    rng = np.random.default_rng(0)
    x0 = np.array(ff._x0(c, "pid"))
    cases = [ff._case(c, c.stand_up, ff.ControllerSpec("pid", (decentralised_gains(
        x0 * rng.uniform(0.7, 1.3, x0.size), "pid"),)), ff.Load(per_link=m), tuning=True)
        for _ in range(n_candidates) for m in c.full_cases]
    with make_executor(executor_kind, 2 if executor_kind != "serial" else None) as executor:
        if executor_kind != "serial":
            executor(ff.run_case, cases[:2])  # start and warm the pool
        start = time.perf_counter()
        executor(ff.run_case, cases)
        return (time.perf_counter() - start) / n_candidates


def run_benchmarks(repeats: int = 3) -> dict:
    """Each round runs the three step costs and both tunings; ratios are within a round, the
    figures medians over ``repeats`` rounds."""
    repeats = max(1, int(repeats))
    rounds = []
    for _ in range(repeats):
        r = {k: step_cost(k) for k in ("pd", "pid", "fopid")}
        r["serial"] = tuning_cost("serial")
        r["processes"] = tuning_cost("processes")
        rounds.append(r)

    def med(fn):
        return statistics.median(fn(r) for r in rounds)

    return {**{f"step_ms_{k}": med(lambda r, k=k: r[k]) * 1e3 for k in ("pd", "pid", "fopid")},
            "pid_over_pd": med(lambda r: r["pid"] / r["pd"]),
            "fopid_over_pd": med(lambda r: r["fopid"] / r["pd"]),
            "tuning_s_per_candidate_serial": med(lambda r: r["serial"]),
            "tuning_s_per_candidate_processes": med(lambda r: r["processes"]),
            "tuning_processes_speedup": med(lambda r: r["serial"] / r["processes"]),
            "repeats": repeats}


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    r = results
    return [
        ("full HOAP-3 chair stand-up step, in-plant PD", f"{r['step_ms_pd']:.3f} ms", ""),
        ("  ... PID on the six leg pitch joints (LinearSystem)", f"{r['step_ms_pid']:.3f} ms",
         f"{r['pid_over_pd']:.2f}x the PD run"),
        ("  ... PI^lambda D^mu on the six leg pitch joints", f"{r['step_ms_fopid']:.3f} ms",
         f"{r['fopid_over_pd']:.2f}x the PD run"),
        ("full-plant DE fitness per candidate (2 stand-ups), serial",
         f"{r['tuning_s_per_candidate_serial']:.2f} s", ""),
        ("  ... on the process executor, 2 workers",
         f"{r['tuning_s_per_candidate_processes']:.2f} s",
         f"{r['tuning_processes_speedup']:.2f}x serial"),
    ]
