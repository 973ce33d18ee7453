"""Reward Transition Probability Matrix (thesis 3.2.2, algorithm 1, eq. 3.5-3.13, 3.30-3.31).

``transition_matrix(profiles)`` (algorithm 1), ``predict_distribution`` /
``expected_next_reward`` / ``predict_reward`` (eq. 3.10-3.13), ``rtpm_error`` (eq.
3.30-3.31); ``reward_bins``, ``bin_index``.

Derivations and findings: docs/chapter3.md#rtpm
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from hoap_drake.errors import ConfigError, DataError

__all__ = [
    "DEFAULT_BINS",
    "reward_bins",
    "bin_index",
    "transition_matrix",
    "predict_distribution",
    "expected_next_reward",
    "predict_reward",
    "rtpm_error",
]

DEFAULT_BINS = 35


def reward_bins(n_bins: int = DEFAULT_BINS, value_range=(0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """Bin edges ``(N + 1,)`` and centres ``(N,)`` over ``value_range`` (algorithm 1, step 1)."""
    n = int(n_bins)
    if n < 2:
        raise ConfigError(f"n_bins: expected at least 2 bins, got {n_bins}")
    lo, hi = float(value_range[0]), float(value_range[1])
    if not lo < hi:
        raise ConfigError(f"value_range: expected lower < upper, got {value_range}")
    edges = np.linspace(lo, hi, n + 1)
    return edges, 0.5 * (edges[:-1] + edges[1:])


def bin_index(r, edges: np.ndarray) -> np.ndarray:
    """Bin of each reward value (values at or beyond the range go to the end bins)."""
    r = np.asarray(r, dtype=float)
    n = edges.size - 1
    idx = np.floor((r - edges[0]) / (edges[-1] - edges[0]) * n).astype(int)
    return np.clip(idx, 0, n - 1)


def _profiles(profiles) -> list[np.ndarray]:
    if isinstance(profiles, np.ndarray):
        profiles = [profiles] if profiles.ndim == 1 else list(profiles)
    out = []
    for i, p in enumerate(profiles):
        arr = np.asarray(p, dtype=float)
        if arr.ndim != 1 or arr.size < 2:
            raise DataError(
                f"reward profile {i}: expected a 1-D profile of at least 2 samples, got shape "
                f"{arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise DataError(f"reward profile {i}: non-finite reward; score the trial again")
        out.append(arr)
    if not out:
        raise DataError("transition_matrix: no reward profiles given")
    return out


def transition_matrix(profiles: Iterable | np.ndarray, n_bins: int = DEFAULT_BINS,
                      value_range=(0.0, 1.0), *, return_counts: bool = False):
    """The RTPM of algorithm 1 from reward profiles (a list of 1-D arrays, or ``(M, K)``).

    Returns the row-stochastic ``(N, N)`` matrix (empty rows as self-loops), and the raw counts
    too if ``return_counts``.
    """
    edges, _ = reward_bins(n_bins, value_range)
    n = edges.size - 1
    counts = np.zeros((n, n))
    for p in _profiles(profiles):
        b = bin_index(p, edges)
        np.add.at(counts, (b[:-1], b[1:]), 1.0)
    totals = counts.sum(axis=1)
    T = np.zeros_like(counts)
    seen = totals > 0
    T[seen] = counts[seen] / totals[seen, None]
    T[~seen, :] = 0.0
    T[np.flatnonzero(~seen), np.flatnonzero(~seen)] = 1.0
    return (T, counts) if return_counts else T


def _check_stochastic(T) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.ndim != 2 or T.shape[0] != T.shape[1] or T.shape[0] < 2:
        raise DataError(f"transition matrix: expected a square (N, N) array, got {T.shape}")
    if np.any(T < -1e-12) or not np.allclose(T.sum(axis=1), 1.0, atol=1e-9):
        raise DataError("transition matrix: rows must be probability distributions (sum 1)")
    return T


def predict_distribution(T, p0, steps: int) -> np.ndarray:
    """``P(k + n) = P(k) T^n`` (eq. 3.9-3.12) for a distribution ``p0`` ``(N,)`` or ``(M, N)``."""
    T = _check_stochastic(T)
    p = np.asarray(p0, dtype=float)
    if p.shape[-1] != T.shape[0]:
        raise DataError(f"p0: expected {T.shape[0]} states, got {p.shape[-1]}")
    return p @ np.linalg.matrix_power(T, int(steps))


def expected_next_reward(T, centres, steps: int = 1) -> np.ndarray:
    """``(T^n c)_i``: the reward expected ``n`` steps after being in bin ``i`` (eq. 3.13)."""
    T = _check_stochastic(T)
    return np.linalg.matrix_power(T, int(steps)) @ np.asarray(centres, dtype=float)


def predict_reward(T, r, *, steps: int = 1, value_range=(0.0, 1.0)) -> np.ndarray:
    """Predicted reward ``r_hat(k + n) = E[P(k) T^n]`` from the reward's own bin at ``k``.

    ``r`` is ``(..., K)``; returns ``(..., K)`` with the first ``n`` entries NaN (nothing
    predicts them).
    """
    T = _check_stochastic(T)
    n = int(steps)
    if n < 1:
        raise ConfigError(f"steps: expected a positive horizon, got {steps}")
    edges, centres = reward_bins(T.shape[0], value_range)
    nxt = expected_next_reward(T, centres, n)
    r = np.asarray(r, dtype=float)
    out = np.full(r.shape, np.nan)
    out[..., n:] = nxt[bin_index(r[..., :-n], edges)]
    return out


def rtpm_error(T1, T2, rows=None) -> tuple[float, float]:
    """``(e, P_e)`` of eq. 3.30-3.31: RMS cell difference and ``e / N`` (a fraction).

    ``rows`` (a boolean mask or indices) restricts the RMS to those rows' cells, e.g. the
    reward levels both sets of trials visited (rows neither visited are identical self-loops,
    rows only one visited compare a measured row with a self-loop); ``P_e`` stays ``e / N``.
    """
    a = _check_stochastic(T1)
    b = _check_stochastic(T2)
    if a.shape != b.shape:
        raise DataError(f"rtpm_error: matrices differ in size, {a.shape} vs {b.shape}")
    n = a.shape[0]
    if rows is not None:
        a, b = a[rows], b[rows]
        if a.size == 0:
            raise DataError("rtpm_error: no rows selected")
    e = float(np.sqrt(np.mean((a - b) ** 2)))
    return e, e / n
