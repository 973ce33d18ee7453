"""The fractional experiment's tuning repeated over DE seeds (`seed_study`, the
``hoap-drake fractional-seeds`` command): per controller and seed, the overloaded runs' verdicts
and the regions' mass margins. The thesis' verdict came from one DE run per controller.
"""

import logging

import numpy as np

from hoap_drake.control.experiment import (
    KINDS,
    FractionalTask,
    loop_task,
    loop_tasks,
    frozen_spectral_radii,
    mass_margin,
    prepare,
    tune_all,
)
from hoap_drake.control.parallel import make_map, progress_map

log = logging.getLogger(__name__)


def seed_study(config: FractionalTask, seeds: list[int], *, quiet: bool = True,
               nonlinear: bool = True) -> dict:
    """Tune with each seed and record, per controller, the overloaded runs' verdicts and the
    region mass margins. Returns ``{"seeds": [...], "per_seed": [...], "summary": {...}}``."""
    mapper = make_map(config.parallel.map, config.parallel.workers)
    per_seed = []
    for s in seeds:
        setup = prepare(config, seed=s)
        tuned = tune_all(setup, mapper, quiet)
        gains = {kind: [r.gains for r in tuned[kind]] for kind in KINDS}
        entry = {"seed": int(s), "nominal_ise": {k: [r.ise for r in tuned[k]] for k in KINDS},
                 "orders": [[r.gains.lam, r.gains.mu] for r in tuned["fopid"]]}
        entry["mass_margin_kg"] = {
            kind: [round(mass_margin(setup, g, p, config.stability.mass_margin_step,
                                     config.stability.mass_margin_max), 6)
                   for g, p in zip(gains[kind], setup.points)] for kind in KINDS}
        entry["frozen_overloaded_stable"] = {
            kind: [bool(r < 1.0) for r in frozen_spectral_radii(setup, gains[kind],
                                                                 setup.overloaded)]
            for kind in KINDS}
        if nonlinear:
            cases = [(f"{kind} overloaded", kind, setup.overloaded) for kind in KINDS]
            runs_ = progress_map(mapper, loop_task, loop_tasks(setup, gains, cases, False),
                                 desc="overloaded runs", quiet=quiet)
            entry["overloaded_run"] = {kind: r for kind, r in zip(KINDS, runs_)}
        per_seed.append(entry)
        log.info("seed %d: %s", s, entry["mass_margin_kg"])
    added = float(np.mean(config.load.added_mass))
    summary = {}
    for kind in KINDS:
        margins = [m for e in per_seed for m in e["mass_margin_kg"][kind]]
        summary[kind] = {
            "regions_with_margin_at_least_load": int(sum(m >= added for m in margins)),
            "regions": len(margins),
            "median_mass_margin_kg": float(np.median(margins)),
            "frozen_overloaded_stable_regions": int(sum(
                v for e in per_seed for v in e["frozen_overloaded_stable"][kind])),
        }
        if nonlinear:
            summary[kind]["overloaded_runs_stable"] = int(sum(
                e["overloaded_run"][kind]["stable"] for e in per_seed))
            summary[kind]["runs"] = len(per_seed)
    return {"seeds": [int(s) for s in seeds], "load_kg": list(config.load.added_mass),
            "per_seed": per_seed, "summary": summary}
