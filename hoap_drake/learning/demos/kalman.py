"""Kalman filter and Rauch-Tung-Striebel smoother for skeleton joint tracks (thesis 4.3.1).

``kalman_smooth(t, z, q=..., measurement_std=..., model="cv" | "ca")`` -> ``KalmanResult``
(filtered or RTS-smoothed positions and their derivatives, non-uniform steps allowed);
``transition`` gives the discretised model of one step.

Derivations and findings: docs/chapter4.md#kalman-smoothing
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hoap_drake.errors import ConfigError, DataError

__all__ = [
    "MODELS",
    "KalmanResult",
    "transition",
    "kalman_smooth",
]

#: Kinematic models: name -> state dimension.
MODELS = {"cv": 2, "ca": 3}


@dataclasses.dataclass
class KalmanResult:
    """Output of ``kalman_smooth``; arrays have the measurement's shape ``(N, ...)``.

    ``position``, ``velocity`` (and ``acceleration`` for the ``"ca"`` model, else None) are the
    smoothed estimates when ``smooth=True``, otherwise the forward-filtered ones;
    ``filtered_position`` / ``filtered_velocity`` are always the forward pass; ``position_std``
    the standard deviation of the returned position; ``gain`` ``(N, ..., n)`` the forward
    Kalman gain per step (zero where the measurement was missing).
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray | None
    filtered_position: np.ndarray
    filtered_velocity: np.ndarray
    position_std: np.ndarray
    gain: np.ndarray


def transition(dt: float | np.ndarray, q: float,
               model: str = "cv") -> tuple[np.ndarray, np.ndarray]:
    """``(F, Q)`` of the model over step(s) ``dt`` (see the module docstring); for an array
    ``dt`` of shape ``S`` the results have shape ``S + (n, n)``."""
    if model not in MODELS:
        raise ConfigError(f"kalman model {model!r}: expected one of {sorted(MODELS)}")
    dt = np.asarray(dt, dtype=float)
    one = np.ones_like(dt)
    zero = np.zeros_like(dt)
    if model == "cv":
        F = np.stack([np.stack([one, dt], -1), np.stack([zero, one], -1)], -2)
        Q = q * np.stack([np.stack([dt**3 / 3, dt**2 / 2], -1),
                          np.stack([dt**2 / 2, dt], -1)], -2)
    else:
        F = np.stack([np.stack([one, dt, dt**2 / 2], -1),
                      np.stack([zero, one, dt], -1),
                      np.stack([zero, zero, one], -1)], -2)
        Q = q * np.stack([np.stack([dt**5 / 20, dt**4 / 8, dt**3 / 6], -1),
                          np.stack([dt**4 / 8, dt**3 / 3, dt**2 / 2], -1),
                          np.stack([dt**3 / 6, dt**2 / 2, dt], -1)], -2)
    return F, Q


def _check(t, z, q, measurement_std, where):
    t = np.asarray(t, dtype=float)
    z = np.asarray(z, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise DataError(f"{where}: t has shape {t.shape}; give at least 2 sample times (s)")
    if z.shape[0] != t.size:
        raise DataError(f"{where}: {z.shape[0]} measurements for {t.size} times; "
                        "the first axis of z must be time")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(~(np.diff(t) > 0))[0]) + 1 if np.all(np.isfinite(t)) else -1
        raise DataError(f"{where}: times must be finite and strictly increasing"
                        + (f" (sample {k}, t = {t[k]:.4f} s)" if k >= 0 else ""))
    if not (np.isfinite(q) and q > 0):
        raise ConfigError(f"{where}: spectral density q = {q!r}; expected a positive number")
    zf = z.reshape(t.size, -1)
    try:
        r = np.broadcast_to(np.asarray(measurement_std, dtype=float), z.shape).reshape(zf.shape)
    except ValueError:
        raise ConfigError(f"{where}: measurement_std of shape {np.shape(measurement_std)} does "
                          f"not broadcast to the measurements' {z.shape}") from None
    if not (np.all(np.isfinite(r)) and np.all(r > 0)):
        raise ConfigError(f"{where}: measurement_std must be positive and finite (m)")
    no_data = ~np.any(np.isfinite(zf), axis=0)
    if np.any(no_data):
        raise DataError(f"{where}: track(s) {np.flatnonzero(no_data).tolist()} have no finite "
                        "measurement at all; drop them or fill them before filtering")
    return t, z, zf, r


def kalman_smooth(t, z, *, q: float, measurement_std, model: str = "cv", smooth: bool = True,
                  initial_position_std: float = 1.0, initial_velocity_std: float = 3.0,
                  initial_acceleration_std: float = 10.0,
                  where: str = "kalman_smooth") -> KalmanResult:
    """Filter (and by default RTS-smooth) the tracks ``z`` ``(N, ...)`` sampled at ``t`` ``(N,)``.

    ``q`` is the white acceleration (``"cv"``, m^2 s^-3) or jerk (``"ca"``, m^2 s^-5) spectral
    density; ``measurement_std`` (m) anything that broadcasts to ``z`` (a scalar, the trailing
    shape, or ``(N, ...)``). NaN
    measurements are missing (predict only). See the module docstring.
    """
    if model not in MODELS:
        raise ConfigError(f"{where}: model {model!r}; expected one of {sorted(MODELS)}")
    t, z, zf, r = _check(t, z, q, measurement_std, where)
    n = MODELS[model]
    N, M = zf.shape
    F, Q = transition(np.diff(t), q, model)  # (N-1, n, n)
    # Initial state: first finite measurement of each track.
    first = np.argmax(np.isfinite(zf), axis=0)
    x = np.zeros((M, n))
    x[:, 0] = zf[first, np.arange(M)]
    P = np.zeros((M, n, n))
    P[:, 0, 0] = initial_position_std**2
    P[:, 1, 1] = initial_velocity_std**2
    if n == 3:
        P[:, 2, 2] = initial_acceleration_std**2
    xf = np.empty((N, M, n))
    Pf = np.empty((N, M, n, n))
    xp = np.empty((N, M, n))
    Pp = np.empty((N, M, n, n))
    gain = np.zeros((N, M, n))
    for k in range(N):
        if k > 0:
            Fk = F[k - 1]
            x = x @ Fk.T
            P = Fk @ P @ Fk.T + Q[k - 1]
        xp[k], Pp[k] = x, P
        zk = zf[k]
        ok = np.isfinite(zk)
        if np.any(ok):
            S = P[:, 0, 0] + r[k] ** 2
            K = P[:, :, 0] / S[:, None]
            K[~ok] = 0.0
            innov = np.where(ok, zk - x[:, 0], 0.0)
            x = x + K * innov[:, None]
            P = P - K[:, :, None] * P[:, None, 0, :]
            P = 0.5 * (P + np.swapaxes(P, 1, 2))
            gain[k] = K
        xf[k], Pf[k] = x, P
    xs, Ps = xf, Pf
    if smooth:
        xs = np.empty_like(xf)
        Ps = np.empty_like(Pf)
        xs[-1], Ps[-1] = xf[-1], Pf[-1]
        for k in range(N - 2, -1, -1):
            # C = Pf F^T Pp^-1, via a solve with the symmetric Pp: C^T = Pp^-1 F Pf.
            C = np.swapaxes(np.linalg.solve(Pp[k + 1], F[k] @ Pf[k]), 1, 2)
            xs[k] = xf[k] + np.einsum("mij,mj->mi", C, xs[k + 1] - xp[k + 1])
            Ps[k] = Pf[k] + C @ (Ps[k + 1] - Pp[k + 1]) @ np.swapaxes(C, 1, 2)
    shape = z.shape
    return KalmanResult(
        t=t,
        position=xs[..., 0].reshape(shape),
        velocity=xs[..., 1].reshape(shape),
        acceleration=xs[..., 2].reshape(shape) if n == 3 else None,
        filtered_position=xf[..., 0].reshape(shape),
        filtered_velocity=xf[..., 1].reshape(shape),
        position_std=np.sqrt(np.maximum(Ps[..., 0, 0], 0.0)).reshape(shape),
        gain=gain.reshape(shape + (n,)),
    )
