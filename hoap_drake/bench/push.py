"""Push recovery for ``hoap-drake bench push``: the largest 0.1 s push HOAP-3 survives.

For each case the `walk` scenario (its gait, its seed) is pushed once on ``BODY_LINK`` (the
trunk, at its frame's origin) by an impulse J over 0.1 s (`hoap_drake.scenarios.disturbances`),
and J is bisected between a push it survives and one it falls from (the fall monitor of the
station: trunk below 0.15 m or tilted beyond 45 degrees, over the whole run):

- ``standing``: in double support, 0.5 s into a 2 s initial hold (the walk follows);
- ``single``: at mid single support of the first step (the left foot standing, the right in
  the air: +y pushes over the stance sole's outboard edge);
- ``double``: in the middle of the second step's double support;

each ``lateral`` (+y, towards the left) and ``forward`` (+x), with the stabiliser off (today's
open-loop walk) and on (`hoap_drake.walking.stabiliser`). Beside each: the linear inverted
pendulum's bound for the same support, the impulse that puts the capture point
xi = x + v / omega on the planned support polygon's edge along the push, from the planned COM
state at the push (an impulse taken as instantaneous): J = m (omega (d_edge - x0) - v0).

The runs are deterministic (the scenario's seed, noise included), so one run per impulse; the
bisection starts at the LIPM bound, grows its bracket by `GROWTH` while the robot survives,
and stops at `TOLERANCE`; a run ends `AFTER_PUSH` after the push. Runs go on two processes
(`hoap_drake.parallel`).
"""

import math

import numpy as np

from hoap_drake.parallel import make_executor

__all__ = ["CASES", "DIRECTIONS", "run_benchmarks", "table_rows", "survives", "lipm_bound"]

#: Push duration, s.
PUSH_DURATION = 0.1
#: The bisection's resolution, N s.
TOLERANCE = 0.15
#: Above the largest impulse, bisection grows its bracket by this factor; it starts from the
#: LIPM bound (rounded to TOLERANCE) and gives up at MAX_HI, N s.
GROWTH = 1.5
MAX_HI = 16.0
#: A run ends this long after the push (every fall seen came within 1.6 s), s.
AFTER_PUSH = 2.0
DIRECTIONS = {"lateral": (0.0, 1.0), "forward": (1.0, 0.0)}
CASES = ("standing", "single", "double")
STANDING_HOLD = 2.0


def _case_setup(case: str):
    """(overrides of the walk scenario, push time) for a case."""
    from hoap_drake.scenarios.config import load_scenario, shipped_scenarios

    gait = load_scenario(shipped_scenarios()["walk"]).task.gait
    ds = gait.step_time * gait.double_support_fraction
    if case == "standing":
        hold = STANDING_HOLD
        n, t = 2, 0.5
    elif case == "single":
        hold, n = gait.initial_hold, 4
        t = hold + ds + (gait.step_time - ds) / 2
    elif case == "double":
        hold, n = gait.initial_hold, 4
        t = hold + gait.step_time + ds / 2
    else:
        raise ValueError(f"unknown push case {case!r}; one of {CASES}")
    duration = hold + n * gait.step_time + ds + gait.final_hold + 0.01
    return [f"task.n_steps={n}", f"task.gait.initial_hold={hold}",
            f"simulation_duration={duration:.3f}", "record=false"], t


def push_scenario(case: str, direction: str, impulse: float, stabiliser: bool, *,
                  extra=()):
    """The walk scenario of `case` with one push of `impulse` N s along `direction`."""
    from hoap_drake.scenarios.config import (
        apply_overrides,
        load_scenario,
        shipped_scenarios,
        validate_scenario,
    )
    from hoap_drake.scenarios.disturbances import push

    overrides, t = _case_setup(case)
    overrides.append(f"task.stabiliser.enabled={'true' if stabiliser else 'false'}")
    scenario = apply_overrides(load_scenario(shipped_scenarios()["walk"]),
                               overrides + list(extra))
    ux, uy = DIRECTIONS[direction]
    if impulse > 0:
        scenario.disturbances = [push(t, [impulse * ux, impulse * uy, 0.0],
                                      duration=PUSH_DURATION)]
    validate_scenario(scenario, f"push {case} {direction}")
    # Validated with the whole plan; run until AFTER_PUSH past the push.
    scenario.simulation_duration = min(scenario.simulation_duration, t + AFTER_PUSH)
    return scenario


def survives(job) -> tuple:
    """(job, the failure or None) of one pushed run; job = (case, direction, impulse,
    stabiliser, extra overrides)."""
    from hoap_drake.scenarios.runner import simulate

    case, direction, impulse, stabiliser, extra = job
    handles, _, _ = simulate(push_scenario(case, direction, impulse, stabiliser, extra=extra))
    return job, handles.monitor.failure


def lipm_bound(case: str, direction: str) -> dict:
    """The LIPM capture-point bound of the module docstring for `case` and `direction`."""
    from hoap_drake.scenarios.config import apply_overrides, load_scenario, shipped_scenarios
    from hoap_drake.scenarios.walk import walk_plan
    from hoap_drake.walking.preview import preview_com
    from hoap_drake.walking.support import phase_support_polygon, zmp_reference
    from hoap_drake.robot.dynamics import MakeHoap3DynamicsPlant
    from hoap_drake.robot.hoap3 import standing_com_height

    overrides, t = _case_setup(case)
    scenario = apply_overrides(load_scenario(shipped_scenarios()["walk"]), overrides)
    cfg = scenario.task.planner
    plan = walk_plan(scenario)
    plant, model = MakeHoap3DynamicsPlant()
    mass = plant.CalcTotalMass(plant.CreateDefaultContext(), [model])
    zc = cfg.zc if cfg.zc > 0 else standing_com_height(plant, model)
    omega = math.sqrt(9.81 / zc)
    _, ref = zmp_reference(plan, cfg.T)
    com = preview_com(ref, zc, cfg.T, cfg.preview_samples, Qe=cfg.Qe, R=cfg.R)
    k = int(round(t / cfg.T))
    x0, v0 = com.com[k], com.com_vel[k]
    phase = next(p for p in plan.phases() if p.t0 <= t < p.t1)
    polygon = phase_support_polygon(phase)
    u = np.array(DIRECTIONS[direction])
    # The edge along u from x0: the largest s with x0 + s u inside the polygon.
    a = np.roll(polygon, -1, axis=0) - polygon
    n = np.c_[a[:, 1], -a[:, 0]] / np.linalg.norm(a, axis=1)[:, None]  # outward (CCW)
    b = np.sum(n * polygon, axis=1)
    rate = n @ u
    s = float(np.min(np.where(rate > 1e-12, (b - n @ x0) / np.where(rate > 1e-12, rate, 1), np.inf)))
    bound = mass * (omega * s - float(v0 @ u))
    return {"bound_N_s": bound, "edge_distance_m": s, "com_velocity_m_s": float(v0 @ u),
            "mass_kg": mass, "omega_1_s": omega, "support": phase.kind}


def _bisect(executor, cases, start: dict) -> dict:
    """The largest survived impulse of every (case, direction, stabiliser), bisected together:
    each round runs one impulse of each unfinished bracket on the executor, the first at
    `start[key]`."""
    brackets = {key: [0.0, None] for key in cases}  # survived, fell
    history = {key: [] for key in cases}
    trial = dict(start)
    while True:
        pending = [key for key, (lo, hi) in brackets.items()
                   if hi is None or hi - lo > TOLERANCE]
        pending = [key for key in pending if not (brackets[key][1] is None
                                                  and trial[key] > MAX_HI)]
        if not pending:
            break
        jobs = [(key[0], key[1], trial[key], key[2], ()) for key in pending]
        for _, result in executor.submit_all(survives, jobs):
            if isinstance(result, BaseException):
                raise result
            (case, direction, impulse, stabiliser, _), failure = result
            key = (case, direction, stabiliser)
            history[key].append((impulse, failure))
            print(f"push {case} {direction} stabiliser {'on' if stabiliser else 'off'} "
                  f"{impulse:.2f} N s: {failure or 'stood'}", flush=True)
            if failure is None:
                brackets[key][0] = impulse
            else:
                brackets[key][1] = impulse
            lo, hi = brackets[key]
            trial[key] = GROWTH * lo if hi is None else 0.5 * (lo + hi)
    return {key: {"survived_N_s": lo, "fell_N_s": hi,
                  "runs": [[j, f] for j, f in history[key]]}
            for key, (lo, hi) in brackets.items()}


def run_benchmarks(repeats: int = 1, cases=CASES, directions=tuple(DIRECTIONS),
                   workers: int = 2) -> dict:
    """The push table of the module docstring. `repeats` is ignored (the runs are
    deterministic)."""
    keys = [(c, d, s) for c in cases for d in directions for s in (False, True)]
    bounds = {(c, d): lipm_bound(c, d) for c in cases for d in directions}
    start = {(c, d, s): max(TOLERANCE, round(bounds[(c, d)]["bound_N_s"] / TOLERANCE) * TOLERANCE)
             for c, d, s in keys}
    with make_executor("processes", workers) as executor:
        found = _bisect(executor, keys, start)
    rows = []
    for c in cases:
        for d in directions:
            bound = bounds[(c, d)]
            rows.append({"case": c, "direction": d, "lipm": bound,
                         "off": found[(c, d, False)], "on": found[(c, d, True)]})
    return {"tolerance_N_s": TOLERANCE, "push_duration_s": PUSH_DURATION, "rows": rows}


def table_rows(results: dict) -> list:
    """(name, 'off / on N s', 'LIPM bound') per case and direction."""
    out = []
    for r in results["rows"]:
        out.append((f"push {r['case']} {r['direction']} (stabiliser off / on)",
                    f"{r['off']['survived_N_s']:.2f} / {r['on']['survived_N_s']:.2f} N s",
                    f"LIPM {r['lipm']['bound_N_s']:.2f} N s"))
    return out
