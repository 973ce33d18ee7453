"""How many Gaussians: Binary Merging (the thesis' choice, 4.2.1) and the BIC baseline.

``fit_behaviour_dynamics(trajectories, dims, method="bm" | "bic", seed=...)`` fits one
behaviour's stable GMR dynamics (``gmr.GmrDynamics``); ``binary_merging`` merges neighbouring
Gaussians (moment matching, Bhattacharyya ranking) while the velocity error stays within a
tolerance of the largest model's; ``select_by_bic`` keeps the least BIC of K = 1..max;
``compare_bm_bic`` reports both (and the unconstrained BIC GMR) on one behaviour.

Derivations and findings: docs/chapter4.md#gmr
"""

import logging
import time

import numpy as np

from hoap_drake.errors import ConfigError
from hoap_drake.learning.door.gmr import (
    GmrDynamics,
    _check_samples,
    _model,
    _stack,
    behaviour_data,
    convergence_rate,
    fit_gmm,
    reproduction_error,
    stabilise,
    velocity_error,
)

__all__ = ["METHODS", "binary_merging", "select_by_bic", "fit_behaviour_dynamics",
           "compare_bm_bic"]

_log = logging.getLogger(__name__)

#: How ``fit_behaviour_dynamics`` chooses the number of Gaussians.
METHODS = ("bm", "bic")


def _neighbour_pairs(labels_per_trial) -> set[tuple[int, int]]:
    pairs = set()
    for lab in labels_per_trial:
        change = np.flatnonzero(lab[1:] != lab[:-1])
        for i in change:
            a, b = int(lab[i]), int(lab[i + 1])
            pairs.add((min(a, b), max(a, b)))
    return pairs


def _bhattacharyya(m1, S1, m2, S2) -> float:
    S = 0.5 * (S1 + S2)
    dm = m1 - m2
    _, ld = np.linalg.slogdet(S)
    _, l1 = np.linalg.slogdet(S1)
    _, l2 = np.linalg.slogdet(S2)
    return float(0.125 * dm @ np.linalg.solve(S, dm) + 0.5 * (ld - 0.5 * (l1 + l2)))


def _merge(w, mu, S, i, j):
    wi, wj = w[i], w[j]
    wn = wi + wj
    m = (wi * mu[i] + wj * mu[j]) / wn
    di, dj = mu[i] - m, mu[j] - m
    Sn = (wi * (S[i] + np.outer(di, di)) + wj * (S[j] + np.outer(dj, dj))) / wn
    keep = [k for k in range(w.size) if k not in (i, j)]
    return (np.append(w[keep], wn), np.vstack([mu[keep], m]), np.concatenate([S[keep], Sn[None]]))


def binary_merging(trajectories, dims, *, seed: int, max_components: int = 12,
                   accuracy_tol: float = 0.02, max_tries: int = 3, refine_iter: int = 15,
                   stability_margin: float = 0.05) -> GmrDynamics:
    """Binary Merging (module docstring): the fewest Gaussians, by pairwise moment-matched
    merges of neighbours, that keep the stabilised model within ``accuracy_tol`` of the
    normalised velocity error of the ``max_components`` model."""
    t0 = time.perf_counter()
    trials, idx, names = behaviour_data(trajectories, dims)
    X, V = _stack(trials)
    Z = np.hstack([X, V])
    K0 = int(max_components)
    if K0 < 1:
        raise ConfigError(f"binary_merging: max_components must be >= 1, got {max_components}")
    if not accuracy_tol >= 0:
        raise ConfigError(f"binary_merging: accuracy_tol must be >= 0, got {accuracy_tol}")
    where = f"binary_merging ({', '.join(names) if names else idx})"
    w, mu, S, gm = fit_gmm(Z, K0, seed=seed, where=where)
    model = stabilise(_model(w, mu, S, idx, names, "bm"), X, V, margin=stability_margin)
    e0 = velocity_error(model, X, V)
    threshold = e0 + float(accuracy_tol)
    history = [{"K": K0, "error": e0}]
    bounds = np.cumsum([0] + [x.shape[0] for x, _, _ in trials])
    rejected = 0
    while w.size > 1:
        labels = gm.predict(Z)
        pairs = _neighbour_pairs([labels[a:b] for a, b in zip(bounds[:-1], bounds[1:])])
        if not pairs:
            pairs = {(i, j) for i in range(w.size) for j in range(i + 1, w.size)}
        ranked = sorted(pairs, key=lambda p: _bhattacharyya(mu[p[0]], S[p[0]], mu[p[1]], S[p[1]]))
        accepted = None
        for i, j in ranked[:int(max_tries)]:
            init = _merge(w, mu, S, i, j)
            wn, mun, Sn, gmn = fit_gmm(Z, w.size - 1, seed=seed, max_iter=int(refine_iter),
                                       init=(init[0] / init[0].sum(), init[1], init[2]),
                                       where=where)
            cand = stabilise(_model(wn, mun, Sn, idx, names, "bm"), X, V,
                             margin=stability_margin)
            err = velocity_error(cand, X, V)
            if err <= threshold and cand.is_stable():
                accepted = (wn, mun, Sn, gmn, cand, err)
                break
            rejected += 1
        if accepted is None:
            break
        w, mu, S, gm, model, err = accepted
        history.append({"K": int(w.size), "error": err})
        _log.debug("%s: merged to K = %d (error %.4f, threshold %.4f)", where, w.size, err,
                   threshold)
    model.info.update({"method": "bm", "K_start": K0, "error_start": e0,
                       "error_threshold": threshold, "error": velocity_error(model, X, V),
                       "merges": history, "rejected_merges": rejected,
                       "fit_wall_time_s": time.perf_counter() - t0})
    _log.info("%s: Binary Merging kept %d of %d Gaussians", where, model.n_components, K0)
    return model


def select_by_bic(trajectories, dims, *, seed: int, max_components: int = 12,
                  stable: bool = True, stability_margin: float = 0.05) -> GmrDynamics:
    """K = 1 .. ``max_components`` by k-means + EM; the least BIC wins (then ``stabilise``)."""
    t0 = time.perf_counter()
    trials, idx, names = behaviour_data(trajectories, dims)
    X, V = _stack(trials)
    Z = np.hstack([X, V])
    Kmax = int(max_components)
    if Kmax < 1:
        raise ConfigError(f"select_by_bic: max_components must be >= 1, got {max_components}")
    where = f"select_by_bic ({', '.join(names) if names else idx})"
    _check_samples(Z.shape[0], Kmax, X.shape[1], where)
    best, bics = None, []
    for K in range(1, Kmax + 1):
        w, mu, S, gm = fit_gmm(Z, K, seed=seed, where=where)
        bics.append(float(gm.bic(Z)))
        if best is None or bics[-1] < best[0]:
            best = (bics[-1], w, mu, S)
    _, w, mu, S = best
    model = _model(w, mu, S, idx, names, "bic")
    if stable:
        model = stabilise(model, X, V, margin=stability_margin)
    model.info.update({"method": "bic", "bic": bics, "stable": bool(stable),
                       "error": velocity_error(model, X, V),
                       "fit_wall_time_s": time.perf_counter() - t0})
    return model


def fit_behaviour_dynamics(trajectories, dims, *, method: str = "bm", seed: int,
                           max_components: int = 12, **options) -> GmrDynamics:
    """One behaviour's GMR dynamics. ``trajectories``: ``[(t, xi, xi_dot), ...]`` per trial (as
    ``segmentation.behaviour_trajectories`` gives, frame D); ``dims``: the components to model
    (names of ``STATE_NAMES`` or column indices); ``method``: ``"bm"`` or ``"bic"``;
    ``options``: passed to ``binary_merging`` / ``select_by_bic``."""
    if method == "bm":
        return binary_merging(trajectories, dims, seed=seed, max_components=max_components,
                              **options)
    if method == "bic":
        return select_by_bic(trajectories, dims, seed=seed, max_components=max_components,
                             **options)
    raise ConfigError(f"fit_behaviour_dynamics: method = {method!r}; expected one of {METHODS}")


def compare_bm_bic(trajectories, dims, *, seed: int, max_components: int = 12,
                   n_new_starts: int = 50, dt: float = 0.02, t_max: float = 30.0,
                   tol: float = 0.01, **bm_options) -> dict:
    """BM against BIC (stabilised) and the unconstrained BIC GMR, on one behaviour's trials.

    For each: ``K``, ``velocity_error`` (normalised), ``reproduction`` (``reproduction_error``),
    ``new_starts`` (``convergence_rate``), ``stable`` (the sufficient conditions hold) and
    ``fit_wall_time_s``.
    """
    trajectories = list(trajectories)
    trials, idx, _ = behaviour_data(trajectories, dims)
    X, V = _stack(trials)
    report = {}
    t0 = time.perf_counter()
    bm = binary_merging(trajectories, dims, seed=seed, max_components=max_components,
                        **bm_options)
    t_bm = time.perf_counter() - t0
    t0 = time.perf_counter()
    raw = select_by_bic(trajectories, dims, seed=seed, max_components=max_components,
                        stable=False)
    t_bic = time.perf_counter() - t0
    t0 = time.perf_counter()
    margin = bm_options.get("stability_margin", 0.05)
    bic = stabilise(raw, X, V, margin=margin)
    t_stab = time.perf_counter() - t0
    for name, model, wall in (("bm", bm, t_bm), ("bic", bic, t_bic + t_stab),
                              ("bic_unconstrained", raw, t_bic)):
        report[name] = {
            "K": model.n_components,
            "velocity_error": velocity_error(model, X, V),
            "reproduction": reproduction_error(model, trajectories, dt=dt, t_max=t_max, tol=tol),
            "new_starts": convergence_rate(model, trajectories, n_starts=n_new_starts, seed=seed,
                                           dt=dt, t_max=t_max, tol=tol),
            "stable": model.is_stable(),
            "fit_wall_time_s": wall,
        }
    return report
