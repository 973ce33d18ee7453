"""Benchmarks of chapter 4 for ``hoap-drake bench`` (medians of ``repeats`` runs).

- ``gmr_prediction``: GMR (eq. 4.6-4.7) cost per query, in one vectorised batch of 10,000 and
  one query at a time (`bench_gmr`); beside it the `gmr` PyPI package
  on the same model when it is installed (an optional peer, not needed to run).
- ``behaviour_selector``: the `BehaviourSelector` system's cost per output evaluation inside a
  diagram, and the numpy core alone (`bench_selector`).
- ``door_learn``: the whole `learn_door` (generate the 9 x 10 synthetic trials, load and
  smooth them, segment, fit the GMMs by Binary Merging and by BIC, the selector, the human
  profile, imitation and innovation) at the shipped settings.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

__all__ = ["run_benchmarks", "table_rows", "bench_gmr", "bench_selector"]


def _median_of(runs: list[dict], key: str) -> float:
    return float(statistics.median(r[key] for r in runs))


def bench_gmr(*, seed: int = 0, n_queries: int = 10000, repeats: int = 5) -> dict:
    """GMR prediction cost: microseconds per query in one vectorised batch of ``n_queries`` and
    for one query per call, on a BM model of ``synthetic_point_to_point`` data; and, when the
    optional ``gmr`` package is importable, its prediction of the same model (cost and max abs
    difference)."""
    from hoap_drake.learning.door.gmm_selection import binary_merging
    from hoap_drake.learning.door.gmr import synthetic_point_to_point

    data = synthetic_point_to_point(seed)
    model = binary_merging(data, (0, 1), seed=seed, max_components=8)
    rng = np.random.default_rng(seed)
    Xq = rng.uniform([-0.2, -0.5], [1.2, 0.8], (int(n_queries), 2))
    batch = []
    for _ in range(int(repeats)):
        t0 = time.perf_counter()
        ours = model.predict(Xq)
        batch.append(time.perf_counter() - t0)
    n_single = 500
    t0 = time.perf_counter()
    for i in range(n_single):
        model.predict(Xq[i])
    single = (time.perf_counter() - t0) / n_single
    out = {"K": model.n_components, "n_queries": int(n_queries),
           "batch_us_per_query": 1e6 * float(np.median(batch)) / n_queries,
           "single_us_per_query": 1e6 * single}
    try:
        import gmr as gmr_pkg  # the optional peer (extra [bench])
    except ImportError:
        out["gmr_package"] = "not importable (optional peer, extra [bench])"
        return out
    peer = gmr_pkg.GMM(n_components=model.n_components, priors=model.priors, means=model.means,
                       covariances=model.covariances)
    d = model.d
    t0 = time.perf_counter()
    theirs = peer.predict(np.arange(d), Xq)
    out["gmr_package"] = {"batch_us_per_query": 1e6 * (time.perf_counter() - t0) / n_queries,
                          "max_abs_difference": float(np.max(np.abs(theirs - ours)))}
    return out


def bench_selector(selector=None, *, n_evals: int = 2000,
                   seed: int = 0) -> dict:
    """Cost of the selector inside a diagram (ConstantVectorSource -> BehaviourSelector):
    microseconds per ``Eval`` of each output after a change of the source value (so the cache
    cannot answer), and of ``SelectorMatrix.probabilities`` on one state. Without ``selector``,
    a random matrix (the cost does not depend on its values)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from hoap_drake.learning.door.plan import BEHAVIOURS, STATE_NAMES
    from hoap_drake.learning.door.selector import (
        DEFAULT_SUBSTATES,
        AddBehaviourSelector,
        SelectorMatrix,
    )

    rng = np.random.default_rng(seed)
    if selector is None:
        mat = rng.random((len(STATE_NAMES), DEFAULT_SUBSTATES, len(BEHAVIOURS))) + 0.1
        selector = SelectorMatrix(-np.ones(6), np.ones(6), mat / mat.sum(axis=2, keepdims=True))
    builder = DiagramBuilder()
    sel = AddBehaviourSelector(builder, selector)
    src = builder.AddSystem(ConstantVectorSource(np.zeros(len(STATE_NAMES))))
    builder.Connect(src.get_output_port(), sel.GetInputPort("state"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    src_ctx = src.GetMyMutableContextFromRoot(context)
    sel_ctx = sel.GetMyContextFromRoot(context)
    states = rng.uniform(-1.2, 1.2, (int(n_evals), len(STATE_NAMES)))
    out = {}
    for port in ("behaviour", "probabilities"):
        p = sel.GetOutputPort(port)
        t0 = time.perf_counter()
        for x in states:
            src.get_mutable_source_value(src_ctx).SetFromVector(x)
            p.Eval(sel_ctx)
        out[f"{port}_eval_us"] = 1e6 * (time.perf_counter() - t0) / len(states)
    t0 = time.perf_counter()
    for x in states:
        selector.probabilities(x)
    out["probabilities_numpy_us"] = 1e6 * (time.perf_counter() - t0) / len(states)
    t0 = time.perf_counter()
    selector.probabilities(states)
    out["probabilities_batch_us_per_state"] = 1e6 * (time.perf_counter() - t0) / len(states)
    return out


def run_benchmarks(repeats: int = 3) -> dict:
    """The figures of the module docstring."""
    from hoap_drake.learning.door.config import DoorLearnConfig
    from hoap_drake.learning.door.learn import learn_door

    gmr_runs = [bench_gmr() for _ in range(repeats)]
    gmr = {"K": gmr_runs[0]["K"], "n_queries": gmr_runs[0]["n_queries"],
           "batch_us_per_query": _median_of(gmr_runs, "batch_us_per_query"),
           "single_us_per_query": _median_of(gmr_runs, "single_us_per_query"),
           "gmr_package": gmr_runs[-1]["gmr_package"]}
    sel_runs = [bench_selector() for _ in range(repeats)]
    selector = {k: _median_of(sel_runs, k) for k in sel_runs[0]
                if isinstance(sel_runs[0][k], (int, float))}
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        learn_door(None, DoorLearnConfig(), quiet=True)
        walls.append(time.perf_counter() - t0)
    return {"gmr_prediction": gmr, "behaviour_selector": selector,
            "door_learn": {"median_s": float(statistics.median(walls)), "runs_s": walls}}


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    """``(name, median with unit, ratio or "")`` rows for the README table."""
    rows = []
    g = results.get("gmr_prediction")
    if g:
        peer = g.get("gmr_package")
        ratio = (f"{g['batch_us_per_query'] / peer['batch_us_per_query']:.2f}x gmr package"
                 if isinstance(peer, dict) else "gmr package not installed")
        rows.append((f"GMR prediction per query, batch of {g['n_queries']} (K = {g['K']})",
                     f"{g['batch_us_per_query']:.2f} us", ratio))
        rows.append(("  one query at a time", f"{g['single_us_per_query']:.1f} us", ""))
    s = results.get("behaviour_selector")
    if s:
        rows.append(("behaviour selector: `probabilities` Eval in a diagram",
                     f"{s['probabilities_eval_us']:.1f} us",
                     f"numpy core {s['probabilities_numpy_us']:.1f} us"))
    d = results.get("door_learn")
    if d:
        rows.append(("door learn, whole (9 x 10 synthetic trials, BM + BIC, DE)",
                     f"{d['median_s']:.1f} s", ""))
    return rows
