"""Reduced (mass-concentrated) models of HOAP-3, thesis 2.2.2-2.2.3: n-link inverted pendulums.

- Triple inverted pendulum (eq. 2.20-2.47) and its sagittal ZMP (eq. 2.55): ``triple_pendulum_*``,
  ``TriplePendulumParams``, ``HOAP3_TRIPLE_PENDULUM`` (table 3.1).
- Double inverted pendulum (eq. 2.11-2.19): ``double_pendulum_*``, ``DoublePendulumParams``.
- Angle / torque conversions between absolute link angles and relative joints; the chain cores
  that ``robot.reduced_systems`` wraps as Drake systems (the 3D-LIPM: ``robot.lipm``).

Angles are absolute, from the vertical, positive forward; torques are eq. 2.34's generalised
forces Q (``*_joint_torques`` gives the relative-joint motor torques). Public functions take
``(n,)`` or ``(N, n)`` and return the same rank; bad shapes or non-finite values raise
``DataError``. SI units: m, kg, rad, s, N m.
Derivations and findings: docs/chapter2.md#reduced-models
"""

from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np

from hoap_drake.errors import DataError, ModelError

__all__ = [
    "GRAVITY",
    "TriplePendulumParams",
    "DoublePendulumParams",
    "HOAP3_TRIPLE_PENDULUM",
    "absolute_to_relative_angles",
    "relative_to_absolute_angles",
    "generalized_forces_to_joint_torques",
    "joint_torques_to_generalized_forces",
    "triple_pendulum_positions",
    "triple_pendulum_mass_matrix",
    "triple_pendulum_coriolis",
    "triple_pendulum_gravity",
    "triple_pendulum_inverse_dynamics",
    "triple_pendulum_joint_torques",
    "triple_pendulum_forward_dynamics",
    "triple_pendulum_zmp",
    "double_pendulum_positions",
    "double_pendulum_mass_matrix",
    "double_pendulum_coriolis",
    "double_pendulum_gravity",
    "double_pendulum_inverse_dynamics",
    "double_pendulum_joint_torques",
    "double_pendulum_forward_dynamics",
    "double_pendulum_zmp",
]

#: Gravity acceleration used by the thesis' models, m/s^2.
GRAVITY = 9.81


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------
def _check_positive_values(owner: str, field: str, values, n: int, unit: str, example: str):
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(
            f"{owner}.{field}: expected {n} positive finite numbers in {unit}, got {values!r}; "
            f"pass e.g. {example}"
        ) from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise ModelError(
            f"{owner}.{field}: expected {n} positive finite numbers in {unit}, got {values!r}; "
            f"pass e.g. {example}"
        )
    return tuple(float(v) for v in arr)


def _check_gravity(owner: str, gravity) -> float:
    try:
        g = float(gravity)
    except (TypeError, ValueError):
        g = float("nan")
    if not math.isfinite(g) or g <= 0:
        raise ModelError(
            f"{owner}.gravity: expected a positive finite acceleration in m/s^2, got "
            f"{gravity!r}; pass e.g. 9.81"
        )
    return g


@dataclass(frozen=True)
class TriplePendulumParams:
    """Triple inverted pendulum (thesis 2.2.3, fig. 2.3): link lengths (m), tip masses (kg).

    Link 1 is the shank (ankle to knee), link 2 the thigh (knee to hip), link 3 the trunk (hip
    upwards). ``gravity`` is in m/s^2. Raises ``ModelError`` unless each field holds three
    positive finite values.
    """

    lengths: tuple[float, float, float]
    masses: tuple[float, float, float]
    gravity: float = GRAVITY

    def __post_init__(self):
        name = type(self).__name__
        object.__setattr__(
            self, "lengths",
            _check_positive_values(name, "lengths", self.lengths, 3, "m", "(0.168, 0.260, 0.264)"),
        )
        object.__setattr__(
            self, "masses",
            _check_positive_values(name, "masses", self.masses, 3, "kg", "(0.505, 0.500, 3.900)"),
        )
        object.__setattr__(self, "gravity", _check_gravity(name, self.gravity))


@dataclass(frozen=True)
class DoublePendulumParams:
    """Double inverted pendulum (thesis 2.2.2, fig. 2.2): link lengths (m), tip masses (kg).

    ``m1`` sits at the hip (tip of the leg, length ``l1``), ``m2`` at the COM (tip of the
    chest link, length ``l2``). Raises ``ModelError`` unless each field holds two positive
    finite values.
    """

    lengths: tuple[float, float]
    masses: tuple[float, float]
    gravity: float = GRAVITY

    def __post_init__(self):
        name = type(self).__name__
        object.__setattr__(
            self, "lengths",
            _check_positive_values(name, "lengths", self.lengths, 2, "m", "(0.43, 0.25)"),
        )
        object.__setattr__(
            self, "masses",
            _check_positive_values(name, "masses", self.masses, 2, "kg", "(1.0, 3.9)"),
        )
        object.__setattr__(self, "gravity", _check_gravity(name, self.gravity))


#: HOAP-3's identified 3-link model (thesis table 3.1, unrounded values of the identification
#: run documented with the stand-up recording; table 3.1 prints 0.167/0.260/0.264 m and
#: 505/500/3900 g). These are effective values fitted to the measured ZMP, not a mass budget.
HOAP3_TRIPLE_PENDULUM = TriplePendulumParams(
    lengths=(0.16774, 0.26040, 0.26427),
    masses=(0.50542, 0.50006, 3.90057),
)


def _check_params(params, expected_type):
    if not isinstance(params, expected_type):
        raise ModelError(
            f"params: expected a {expected_type.__name__}, got {type(params).__name__}; "
            f"build one with {expected_type.__name__}(lengths=..., masses=...)"
        )
    return (np.asarray(params.lengths, dtype=float), np.asarray(params.masses, dtype=float),
            float(params.gravity))


# --------------------------------------------------------------------------------------------
# Input validation
# --------------------------------------------------------------------------------------------
def _as_batch(name: str, value, n: int):
    """Return ``(array (N, n) float, was_single)`` or raise DataError."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(
            f"{name}: expected a numeric array of shape ({n},) or (N, {n}), got "
            f"{type(value).__name__}; pass a float array"
        ) from None
    if arr.ndim == 1 and arr.shape[0] == n:
        single = True
        arr = arr[None, :]
    elif arr.ndim == 2 and arr.shape[1] == n and arr.shape[0] >= 1:
        single = False
    else:
        raise DataError(
            f"{name}: expected shape ({n},) or (N, {n}), got {arr.shape}; "
            f"pass one row per sample with {n} columns"
        )
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise DataError(
            f"{name}: non-finite value (NaN or inf) in row {bad}; clean or interpolate the "
            f"input before calling"
        )
    return arr, single


def _as_batches(n: int, **arrays):
    """Validate several same-length batches; returns (list of arrays, was_single)."""
    out = []
    singles = []
    for name, value in arrays.items():
        arr, single = _as_batch(name, value, n)
        out.append(arr)
        singles.append(single)
    lengths = {name: a.shape[0] for name, a in zip(arrays, out)}
    if len(set(lengths.values())) != 1 or len(set(singles)) != 1:
        shapes = ", ".join(
            f"{name} {np.shape(value)}" for name, value in arrays.items()
        )
        raise DataError(
            f"mismatched inputs: {shapes}; pass arrays with the same number of rows "
            f"(all (N, {n}) or all ({n},))"
        )
    return out, singles[0]


def _restore(result, single: bool):
    return result[0] if single else result


# --------------------------------------------------------------------------------------------
# Coordinates: absolute link angles <-> relative joint angles
# --------------------------------------------------------------------------------------------
def _absolute_to_relative(q_abs):
    q_rel = np.array(q_abs, copy=True)
    q_rel[..., 1:] = q_abs[..., 1:] - q_abs[..., :-1]
    return q_rel


def _relative_to_absolute(q_rel):
    return np.cumsum(q_rel, axis=-1)


def _forces_to_joint_torques(forces):
    # u_i = sum_{j >= i} Q_j (virtual work with q_abs = S^-1 q_rel, S^-1 lower-triangular ones).
    return np.cumsum(forces[..., ::-1], axis=-1)[..., ::-1]


def _joint_torques_to_forces(torques):
    forces = np.array(torques, copy=True)
    forces[..., :-1] = torques[..., :-1] - torques[..., 1:]
    return forces


def _as_any_chain(name: str, value):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(
            f"{name}: expected a numeric array of shape (n,) or (N, n), got "
            f"{type(value).__name__}; pass a float array"
        ) from None
    if arr.ndim not in (1, 2) or arr.shape[-1] < 1:
        raise DataError(
            f"{name}: expected shape (n,) or (N, n), got {arr.shape}; pass one row per sample"
        )
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{name}: non-finite value (NaN or inf); clean the input first")
    return arr


def absolute_to_relative_angles(q_abs) -> np.ndarray:
    """Absolute link angles (from the vertical) -> relative joint angles, ``q_rel = S q_abs``.

    ``q_rel[0] = q_abs[0]`` (ankle), ``q_rel[i] = q_abs[i] - q_abs[i-1]`` (knee, hip). Works on
    the last axis of an ``(n,)`` or ``(N, n)`` array; the same matrix ``S`` maps velocities
    and accelerations.
    """
    return _absolute_to_relative(_as_any_chain("q_abs", q_abs))


def relative_to_absolute_angles(q_rel) -> np.ndarray:
    """Relative joint angles -> absolute link angles, ``q_abs = S^-1 q_rel`` (cumulative sum)."""
    return _relative_to_absolute(_as_any_chain("q_rel", q_rel))


def generalized_forces_to_joint_torques(forces) -> np.ndarray:
    """Generalised forces of eq. 2.34 (conjugate to absolute angles) -> relative-joint torques.

    ``u = S^-T Q``, i.e. ``u_i = sum_{j>=i} Q_j``: the torque the motor of joint ``i`` (ankle,
    knee, hip) applies on link ``i``, positive in the direction of increasing ``q``.
    """
    return _forces_to_joint_torques(_as_any_chain("forces", forces))


def joint_torques_to_generalized_forces(torques) -> np.ndarray:
    """Relative-joint torques -> generalised forces of eq. 2.34: ``Q_i = u_i - u_{i+1}``."""
    return _joint_torques_to_forces(_as_any_chain("torques", torques))


# --------------------------------------------------------------------------------------------
# Numerical cores of an n-link chain of point masses at link tips (any scalar type)
# --------------------------------------------------------------------------------------------
def _tail_masses(masses: np.ndarray) -> np.ndarray:
    """``M_i = sum_{k>=i} m_k``: the mass carried beyond joint ``i``."""
    return np.cumsum(masses[::-1])[::-1]


def _coupling(lengths: np.ndarray, masses: np.ndarray) -> np.ndarray:
    """``K_ij = (sum_{k >= max(i, j)} m_k) l_i l_j``, the constant factor of h_ij and c_ij."""
    n = len(lengths)
    tail = _tail_masses(masses)
    idx = np.arange(n)
    return tail[np.maximum.outer(idx, idx)] * np.outer(lengths, lengths)


def _chain_mass_matrix(lengths, masses, q):
    """``h_ij = K_ij cos(q_i - q_j)`` (eq. 2.36-2.41 for n = 3, eq. 2.18-2.19 for n = 2)."""
    diff = q[..., :, None] - q[..., None, :]
    return _coupling(lengths, masses) * np.cos(diff)


def _chain_coriolis(lengths, masses, q, qd):
    """``(C qd)_i = sum_j K_ij sin(q_i - q_j) qd_j^2`` (eq. 2.35, 2.42-2.44: c_ij = -K_ij
    sin(q_j - q_i), zero diagonal)."""
    diff = q[..., :, None] - q[..., None, :]
    terms = _coupling(lengths, masses) * np.sin(diff) * (qd * qd)[..., None, :]
    return terms.sum(axis=-1)


def _chain_gravity(lengths, masses, gravity, q):
    """``g_i = -g l_i (sum_{k>=i} m_k) sin q_i`` (eq. 2.45-2.47)."""
    return -gravity * lengths * _tail_masses(masses) * np.sin(q)


def _chain_inverse_dynamics(lengths, masses, gravity, q, qd, qdd):
    """``Q = H qdd + C(q, qd) qd + G`` (eq. 2.34)."""
    h = _chain_mass_matrix(lengths, masses, q)
    return ((h * qdd[..., None, :]).sum(axis=-1)
            + _chain_coriolis(lengths, masses, q, qd)
            + _chain_gravity(lengths, masses, gravity, q))


def _solve_spd(h, b):
    """Solve ``h x = b`` for symmetric positive-definite ``h`` (..., n, n).

    Float inputs use LAPACK; object arrays (AutoDiffXd, Expression) use an LDL^T elimination
    written with elementwise operations only, so it works for any Drake scalar type.
    """
    if h.dtype != object and b.dtype != object:
        return np.linalg.solve(h, b[..., None])[..., 0]
    n = h.shape[-1]
    lower = [[None] * n for _ in range(n)]
    diag = [None] * n
    for j in range(n):
        d = h[..., j, j]
        for k in range(j):
            d = d - lower[j][k] * lower[j][k] * diag[k]
        diag[j] = d
        for i in range(j + 1, n):
            s = h[..., i, j]
            for k in range(j):
                s = s - lower[i][k] * lower[j][k] * diag[k]
            lower[i][j] = s / d
    y = [None] * n
    for i in range(n):
        s = b[..., i]
        for k in range(i):
            s = s - lower[i][k] * y[k]
        y[i] = s
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i] / diag[i]
        for k in range(i + 1, n):
            s = s - lower[k][i] * x[k]
        x[i] = s
    return np.stack([np.asarray(v, dtype=object) for v in x], axis=-1)


def _chain_forward_dynamics(lengths, masses, gravity, q, qd, forces):
    """``qdd = H^-1 (Q - C qd - G)`` (eq. 2.34 solved for the accelerations, eq. 5.14)."""
    h = _chain_mass_matrix(lengths, masses, q)
    rhs = (forces - _chain_coriolis(lengths, masses, q, qd)
           - _chain_gravity(lengths, masses, gravity, q))
    return _solve_spd(h, rhs)


def _chain_tip_kinematics(lengths, q, qd, qdd):
    """Tip positions and accelerations, eq. 2.20-2.29 differentiated once more."""
    s = np.sin(q)
    c = np.cos(q)
    x = np.cumsum(lengths * s, axis=-1)
    z = np.cumsum(lengths * c, axis=-1)
    xdd = np.cumsum(lengths * (c * qdd - s * qd * qd), axis=-1)
    zdd = np.cumsum(lengths * (-s * qdd - c * qd * qd), axis=-1)
    return x, z, xdd, zdd


def _chain_zmp(lengths, masses, gravity, q, qd, qdd):
    """Sagittal ZMP of the point masses (eq. 2.55 without the inertia term), m from the ankle."""
    x, z, xdd, zdd = _chain_tip_kinematics(lengths, q, qd, qdd)
    vertical = masses * (zdd + gravity)
    num = (x * vertical - masses * z * xdd).sum(axis=-1)
    return num / vertical.sum(axis=-1)


# --------------------------------------------------------------------------------------------
# Public functions: triple pendulum
# --------------------------------------------------------------------------------------------
def triple_pendulum_positions(params: TriplePendulumParams, q):
    """Tip positions ``(x, z)`` of the three masses (eq. 2.20-2.29), each ``(N, 3)`` in m.

    ``q`` is ``(3,)`` or ``(N, 3)`` absolute link angles (rad); tip ``i`` is mass ``m_i``.
    """
    lengths, _, _ = _check_params(params, TriplePendulumParams)
    (q,), single = _as_batches(3, q=q)
    x, z, _, _ = _chain_tip_kinematics(lengths, q, np.zeros_like(q), np.zeros_like(q))
    return _restore(x, single), _restore(z, single)


def triple_pendulum_mass_matrix(params: TriplePendulumParams, q) -> np.ndarray:
    """Inertia matrix ``H(q)`` of eq. 2.34 (entries eq. 2.36-2.41), ``(N, 3, 3)`` in kg m^2."""
    lengths, masses, _ = _check_params(params, TriplePendulumParams)
    (q,), single = _as_batches(3, q=q)
    return _restore(_chain_mass_matrix(lengths, masses, q), single)


def triple_pendulum_coriolis(params: TriplePendulumParams, q, qd) -> np.ndarray:
    """Velocity term ``C(q, qd) qd`` of eq. 2.34-2.35 (c_ij of eq. 2.42-2.44), ``(N, 3)`` N m."""
    lengths, masses, _ = _check_params(params, TriplePendulumParams)
    (q, qd), single = _as_batches(3, q=q, qd=qd)
    return _restore(_chain_coriolis(lengths, masses, q, qd), single)


def triple_pendulum_gravity(params: TriplePendulumParams, q) -> np.ndarray:
    """Gravity term ``G(q)`` of eq. 2.34 (eq. 2.45-2.47), ``(N, 3)`` in N m."""
    lengths, masses, gravity = _check_params(params, TriplePendulumParams)
    (q,), single = _as_batches(3, q=q)
    return _restore(_chain_gravity(lengths, masses, gravity, q), single)


def triple_pendulum_inverse_dynamics(params: TriplePendulumParams, q, qd, qdd) -> np.ndarray:
    """Torques ``tau = H qdd + C qd + G`` exactly as thesis eq. 2.34, ``(N, 3)`` in N m.

    Generalised forces conjugate to the *absolute* link angles, the reading the thesis uses
    (docs/chapter2.md#which-torque-the-thesis-reports); ``triple_pendulum_joint_torques``
    gives the relative-joint motor torques.
    """
    lengths, masses, gravity = _check_params(params, TriplePendulumParams)
    (q, qd, qdd), single = _as_batches(3, q=q, qd=qd, qdd=qdd)
    return _restore(_chain_inverse_dynamics(lengths, masses, gravity, q, qd, qdd), single)


def triple_pendulum_joint_torques(params: TriplePendulumParams, q, qd, qdd) -> np.ndarray:
    """Motor torques of the relative ankle / knee / hip joints, ``(N, 3)`` in N m.

    ``u_i = sum_{j>=i} tau_j`` with ``tau`` from ``triple_pendulum_inverse_dynamics``
    (virtual work between absolute and relative angles). This is what a MultibodyPlant with
    revolute joints reports for the same motion.
    """
    return generalized_forces_to_joint_torques(
        triple_pendulum_inverse_dynamics(params, q, qd, qdd)
    )


def triple_pendulum_forward_dynamics(params: TriplePendulumParams, q, qd, tau) -> np.ndarray:
    """Accelerations ``qdd = H^-1 (tau - C qd - G)``, ``(N, 3)`` in rad/s^2.

    ``tau`` is in the reading of eq. 2.34 (as returned by ``triple_pendulum_inverse_dynamics``);
    convert motor torques with ``joint_torques_to_generalized_forces`` first.
    """
    lengths, masses, gravity = _check_params(params, TriplePendulumParams)
    (q, qd, tau), single = _as_batches(3, q=q, qd=qd, tau=tau)
    return _restore(_chain_forward_dynamics(lengths, masses, gravity, q, qd, tau), single)


def triple_pendulum_zmp(params: TriplePendulumParams, q, qd, qdd) -> np.ndarray:
    """Sagittal ZMP relative to the ankle, eq. 2.55 over the three point masses, ``(N,)`` in m.

    ``x_zmp = sum m_i (x_i (zdd_i + g) - z_i xdd_i) / sum m_i (zdd_i + g)``; point masses have
    no rotational inertia, so the ``I alpha`` term of eq. 2.55 is zero.
    """
    lengths, masses, gravity = _check_params(params, TriplePendulumParams)
    (q, qd, qdd), single = _as_batches(3, q=q, qd=qd, qdd=qdd)
    return _restore(_chain_zmp(lengths, masses, gravity, q, qd, qdd), single)


# --------------------------------------------------------------------------------------------
# Public functions: double pendulum (eq. 2.11-2.19)
# --------------------------------------------------------------------------------------------
def double_pendulum_positions(params: DoublePendulumParams, q):
    """Positions ``(x, z)`` of the hip mass and the COM mass (eq. 2.11-2.14), each ``(N, 2)``."""
    lengths, _, _ = _check_params(params, DoublePendulumParams)
    (q,), single = _as_batches(2, q=q)
    x, z, _, _ = _chain_tip_kinematics(lengths, q, np.zeros_like(q), np.zeros_like(q))
    return _restore(x, single), _restore(z, single)


def double_pendulum_mass_matrix(params: DoublePendulumParams, q) -> np.ndarray:
    """Inertia matrix of eq. 2.18-2.19: ``[[(m1+m2) l1^2, m2 l1 l2 cos(q1-q2)], [., m2 l2^2]]``."""
    lengths, masses, _ = _check_params(params, DoublePendulumParams)
    (q,), single = _as_batches(2, q=q)
    return _restore(_chain_mass_matrix(lengths, masses, q), single)


def double_pendulum_coriolis(params: DoublePendulumParams, q, qd) -> np.ndarray:
    """Velocity terms of eq. 2.18-2.19: ``(m2 l1 l2 qd2^2 sin(q1-q2), -m2 l1 l2 qd1^2 sin(q1-q2))``."""
    lengths, masses, _ = _check_params(params, DoublePendulumParams)
    (q, qd), single = _as_batches(2, q=q, qd=qd)
    return _restore(_chain_coriolis(lengths, masses, q, qd), single)


def double_pendulum_gravity(params: DoublePendulumParams, q) -> np.ndarray:
    """Gravity terms of eq. 2.18-2.19: ``(-(m1+m2) g l1 sin q1, -m2 g l2 sin q2)``.

    Follows eq. 2.19, not the sign printed in eq. 2.17
    (docs/chapter2.md#double-pendulum-erratum).
    """
    lengths, masses, gravity = _check_params(params, DoublePendulumParams)
    (q,), single = _as_batches(2, q=q)
    return _restore(_chain_gravity(lengths, masses, gravity, q), single)


def double_pendulum_inverse_dynamics(params: DoublePendulumParams, q, qd, qdd) -> np.ndarray:
    """Torques ``(tau1, tau2)`` of eq. 2.18-2.19, ``(N, 2)`` in N m.

    Like the triple pendulum, these are conjugate to the absolute angles (the thesis'
    reading); ``double_pendulum_joint_torques`` gives the relative ankle / hip motor torques.
    """
    lengths, masses, gravity = _check_params(params, DoublePendulumParams)
    (q, qd, qdd), single = _as_batches(2, q=q, qd=qd, qdd=qdd)
    return _restore(_chain_inverse_dynamics(lengths, masses, gravity, q, qd, qdd), single)


def double_pendulum_joint_torques(params: DoublePendulumParams, q, qd, qdd) -> np.ndarray:
    """Relative ankle / hip motor torques ``(tau1 + tau2, tau2)``, ``(N, 2)`` in N m."""
    return generalized_forces_to_joint_torques(
        double_pendulum_inverse_dynamics(params, q, qd, qdd)
    )


def double_pendulum_forward_dynamics(params: DoublePendulumParams, q, qd, tau) -> np.ndarray:
    """Accelerations from eq. 2.18-2.19 solved for ``qdd``, ``(N, 2)`` in rad/s^2."""
    lengths, masses, gravity = _check_params(params, DoublePendulumParams)
    (q, qd, tau), single = _as_batches(2, q=q, qd=qd, tau=tau)
    return _restore(_chain_forward_dynamics(lengths, masses, gravity, q, qd, tau), single)


def double_pendulum_zmp(params: DoublePendulumParams, q, qd, qdd) -> np.ndarray:
    """Sagittal ZMP of the two point masses (eq. 2.55), m from the ankle, ``(N,)``."""
    lengths, masses, gravity = _check_params(params, DoublePendulumParams)
    (q, qd, qdd), single = _as_batches(2, q=q, qd=qd, qdd=qdd)
    return _restore(_chain_zmp(lengths, masses, gravity, q, qd, qdd), single)

