"""The 3D inverted pendulum (thesis 2.2.1, eq. 2.7-2.10) and the 3D-LIPM (2.3.2, eq. 2.57-2.65).

- ``inverted_pendulum_3d_position`` (eq. 2.7-2.9), ``inverted_pendulum_3d_generalized_forces``
  (eq. 2.10).
- ``lipm_time_constant``, ``lipm_state`` (closed form under a constant ZMP, eq. 2.62-2.65),
  ``lipm_acceleration``, ``lipm_zmp`` (cart-table ZMP, eq. 2.64-2.65).

The Drake system ``LipmPlant`` is in ``robot.reduced_systems``. Bad shapes or non-finite values
raise ``DataError``, bad heights / masses / gravity ``ModelError``. SI units: m, kg, rad, s.

Derivations and findings: docs/chapter2.md#lipm
"""

from __future__ import annotations

import math

import numpy as np

from hoap_drake.errors import DataError, ModelError
from hoap_drake.robot.reduced import GRAVITY, _as_batches, _check_gravity, _restore

__all__ = [
    "inverted_pendulum_3d_position",
    "inverted_pendulum_3d_generalized_forces",
    "lipm_time_constant",
    "lipm_state",
    "lipm_acceleration",
    "lipm_zmp",
]


def _ip3d_root(q):
    sr = np.sin(q[..., 0])
    sp = np.sin(q[..., 1])
    rad = 1.0 - sr * sr - sp * sp
    if np.any(rad <= 0):
        bad = int(np.argwhere(np.atleast_1d(rad) <= 0)[0][0])
        raise DataError(
            f"q: sin^2(theta_r) + sin^2(theta_p) >= 1 in row {bad}, the mass would be at or "
            f"below the ground (eq. 2.9); keep the pendulum above the support point"
        )
    return sr, sp, np.sqrt(rad)


def inverted_pendulum_3d_position(q) -> np.ndarray:
    """Mass position ``p = (x, y, z)`` from ``q = (theta_r, theta_p, r)`` (eq. 2.7-2.9).

    ``q`` is ``(3,)`` or ``(N, 3)`` (rad, rad, m); returns the same shape, in m.
    """
    (q,), single = _as_batches(3, q=q)
    sr, sp, root = _ip3d_root(q)
    r = q[:, 2]
    return _restore(np.stack([r * sp, -r * sr, r * root], axis=-1), single)


def inverted_pendulum_3d_generalized_forces(mass: float, q, pdd, gravity: float = GRAVITY):
    """``(tau_r, tau_p, f) = m J(q)^T (pdd + g e_z)`` for the 3D inverted pendulum (eq. 2.10).

    ``J = dp/dq`` from eq. 2.7-2.9 (three-entry gravity vector; on eq. 2.10 and 2.58 as printed
    see docs/chapter2.md#3d-inverted-pendulum-errata). ``q`` is ``(3,)`` or
    ``(N, 3)`` (rad, rad, m); ``pdd`` is the mass acceleration in m/s^2, same rank.
    """
    m = float(mass)
    if not math.isfinite(m) or m <= 0:
        raise ModelError(f"mass: expected a positive finite mass in kg, got {mass!r}")
    g = _check_gravity("inverted_pendulum_3d_generalized_forces", gravity)
    (q, pdd), single = _as_batches(3, q=q, pdd=pdd)
    sr, sp, root = _ip3d_root(q)
    cr = np.cos(q[:, 0])
    cp = np.cos(q[:, 1])
    r = q[:, 2]
    zero = np.zeros_like(r)
    # Rows of J^T: dp/dtheta_r, dp/dtheta_p, dp/dr.
    jt = np.stack([
        np.stack([zero, -r * cr, -r * cr * sr / root], axis=-1),
        np.stack([r * cp, zero, -r * cp * sp / root], axis=-1),
        np.stack([sp, -sr, root], axis=-1),
    ], axis=-2)
    acc = pdd + np.array([0.0, 0.0, g])
    return _restore(m * (jt * acc[:, None, :]).sum(axis=-1), single)


def _check_height(zc, where: str = "zc") -> float:
    try:
        z = float(zc)
    except (TypeError, ValueError):
        z = float("nan")
    if not math.isfinite(z) or z <= 0:
        raise ModelError(
            f"{where}: expected a positive finite COM height in m, got {zc!r}; the thesis "
            f"uses 0.32"
        )
    return z


def lipm_time_constant(zc: float, gravity: float = GRAVITY) -> float:
    """``Tc = sqrt(zc / g)`` in s, the LIPM time constant (eq. 2.62-2.63)."""
    return math.sqrt(_check_height(zc) / _check_gravity("lipm_time_constant", gravity))


def _as_finite(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{name}: expected numbers, got {type(value).__name__}") from None
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{name}: non-finite value (NaN or inf); pass finite numbers")
    return arr


def lipm_state(x0, xd0, zc: float, t, *, zmp=0.0, gravity: float = GRAVITY):
    """Closed-form 3D-LIPM motion under a constant ZMP (eq. 2.62-2.65), vectorised over ``t``.

    ``x(t) = p + (x0 - p) cosh(t/Tc) + Tc xd0 sinh(t/Tc)``, ``Tc = sqrt(zc/g)``; with ``p = 0``
    this is the solution of eq. 2.62-2.63. ``x0``, ``xd0`` and ``zmp`` are scalars or arrays
    of one shape ``D`` (e.g. ``(2,)`` for (x, y)), in m and m/s; ``t`` is a scalar or ``(N,)``
    in s. Returns ``(x, xd)``, each of shape ``t.shape + D``.
    """
    zc = _check_height(zc)
    g = _check_gravity("lipm_state", gravity)
    x0 = _as_finite("x0", x0)
    xd0 = _as_finite("xd0", xd0)
    p = _as_finite("zmp", zmp)
    t = _as_finite("t", t)
    if t.ndim > 1:
        raise DataError(f"t: expected a scalar or a 1-D array of times, got shape {t.shape}")
    try:
        shape = np.broadcast_shapes(x0.shape, xd0.shape, p.shape)
    except ValueError:
        raise DataError(
            f"mismatched inputs: x0 {x0.shape}, xd0 {xd0.shape}, zmp {p.shape}; pass arrays "
            f"of one shape (e.g. (2,) for x and y)"
        ) from None
    x0, xd0, p = (np.broadcast_to(a, shape) for a in (x0, xd0, p))
    tc = math.sqrt(zc / g)
    ch = np.cosh(t / tc).reshape(t.shape + (1,) * len(shape))
    sh = np.sinh(t / tc).reshape(t.shape + (1,) * len(shape))
    x = p + (x0 - p) * ch + tc * xd0 * sh
    xd = (x0 - p) / tc * sh + xd0 * ch
    return x, xd


def lipm_acceleration(x, zmp, zc: float, gravity: float = GRAVITY) -> np.ndarray:
    """COM acceleration of the LIPM driven by its ZMP: ``xdd = (g / zc) (x - p)``.

    Eq. 2.64-2.65 solved for ``xdd``; with ``p = 0`` it is eq. 2.62-2.63.
    """
    zc = _check_height(zc)
    g = _check_gravity("lipm_acceleration", gravity)
    x = _as_finite("x", x)
    p = _as_finite("zmp", zmp)
    try:
        return g / zc * (x - p)
    except ValueError:
        raise DataError(
            f"mismatched inputs: x {x.shape}, zmp {p.shape}; pass arrays of one shape"
        ) from None


def lipm_zmp(x, xdd, zc: float, gravity: float = GRAVITY) -> np.ndarray:
    """ZMP of the LIPM / cart-table, ``p = x - (zc / g) xdd`` (eq. 2.64-2.65), in m."""
    zc = _check_height(zc)
    g = _check_gravity("lipm_zmp", gravity)
    x = _as_finite("x", x)
    xdd = _as_finite("xdd", xdd)
    try:
        return x - zc / g * xdd
    except ValueError:
        raise DataError(
            f"mismatched inputs: x {x.shape}, xdd {xdd.shape}; pass arrays of one shape"
        ) from None

