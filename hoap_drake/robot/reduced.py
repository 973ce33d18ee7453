"""Reduced (mass-concentrated) models of HOAP-3: thesis sections 2.2 and 2.3.

- 3D inverted pendulum (eq. 2.7-2.10) and the 3D-LIPM (eq. 2.57-2.65): ``inverted_pendulum_3d_*``,
  ``lipm_*``.
- Double inverted pendulum (eq. 2.11-2.19): ``double_pendulum_*``.
- Triple inverted pendulum (eq. 2.20-2.47) and its sagittal ZMP (eq. 2.55): ``triple_pendulum_*``.
- Angle / torque conversions between absolute link angles and relative joints.
- Drake systems ``TriplePendulumPlant``, ``DoublePendulumPlant``, ``LipmPlant`` (and ``Add*``),
  scalar-convertible so that ``Linearize`` works on them (eq. 5.15-5.16).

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
from pydrake.systems.framework import DiagramBuilder, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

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
    "inverted_pendulum_3d_position",
    "inverted_pendulum_3d_generalized_forces",
    "lipm_time_constant",
    "lipm_state",
    "lipm_acceleration",
    "lipm_zmp",
    "TriplePendulumPlant",
    "TriplePendulumPlant_",
    "DoublePendulumPlant",
    "DoublePendulumPlant_",
    "LipmPlant",
    "LipmPlant_",
    "AddTriplePendulum",
    "AddDoublePendulum",
    "AddLipm",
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


# --------------------------------------------------------------------------------------------
# 3D inverted pendulum (eq. 2.7-2.10) and 3D-LIPM (eq. 2.57-2.65)
# --------------------------------------------------------------------------------------------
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


# --------------------------------------------------------------------------------------------
# Drake systems
# --------------------------------------------------------------------------------------------
def _to_array(vector) -> np.ndarray:
    """A Drake vector (float or object) as a 1-D numpy array."""
    return np.asarray(vector).reshape(-1)


def _define_chain_plant(template_name: str, n: int, params_type, default_params):
    """Build the scalar-convertible plant template of an n-link pendulum."""

    @TemplateSystem.define(template_name)
    def _template(T):
        class Impl(LeafSystem_[T]):
            def _construct(self, params=default_params, converter=None):
                LeafSystem_[T].__init__(self, converter)
                lengths, masses, gravity = _check_params(params, params_type)
                self._params = params
                self._lengths = lengths
                self._masses = masses
                self._gravity = gravity
                # State x = (q1, q1dot, ..., qn, qndot), thesis eq. 5.7-5.12.
                self.DeclareContinuousState(2 * n)
                self.DeclareVectorInputPort("torque", n)
                self.DeclareVectorOutputPort(
                    "state", 2 * n, self._calc_state,
                    prerequisites_of_calc={self.all_state_ticket()},
                )
                self.DeclareVectorOutputPort(
                    "zmp", 1, self._calc_zmp,
                    prerequisites_of_calc={self.all_state_ticket(), self.all_input_ports_ticket()},
                )

            def _construct_copy(self, other, converter=None):
                Impl._construct(self, other._params, converter=converter)

            def params(self):
                """The pendulum parameters this plant was built with."""
                return self._params

            def _split_state(self, context):
                x = _to_array(context.get_continuous_state_vector().CopyToVector())
                return x[0::2], x[1::2]

            def _accelerations(self, context, q, qd):
                tau = _to_array(self.get_input_port(0).Eval(context))
                return _chain_forward_dynamics(
                    self._lengths, self._masses, self._gravity, q, qd, tau
                )

            def DoCalcTimeDerivatives(self, context, derivatives):
                q, qd = self._split_state(context)
                qdd = self._accelerations(context, q, qd)
                xdot = np.empty(2 * n, dtype=qdd.dtype)
                xdot[0::2] = qd
                xdot[1::2] = qdd
                derivatives.get_mutable_vector().SetFromVector(xdot)

            def _calc_state(self, context, output):
                output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

            def _calc_zmp(self, context, output):
                q, qd = self._split_state(context)
                qdd = self._accelerations(context, q, qd)
                zmp = _chain_zmp(self._lengths, self._masses, self._gravity, q, qd, qdd)
                output.SetFromVector(np.array([zmp], dtype=np.asarray(zmp).dtype))

        return Impl

    return _template


TriplePendulumPlant_ = _define_chain_plant(
    "TriplePendulumPlant_", 3, TriplePendulumParams, HOAP3_TRIPLE_PENDULUM
)
TriplePendulumPlant_.__doc__ = """Triple inverted pendulum of thesis 2.2.3 as a Drake system.

    .. pydrake_system::

        name: TriplePendulumPlant
        input_ports:
        - torque
        output_ports:
        - state
        - zmp

    - ``torque`` (3, N m): ``tau`` of eq. 2.34 / 5.4, the generalised forces conjugate to the
      absolute link angles (see ``triple_pendulum_inverse_dynamics``; convert motor torques
      with ``joint_torques_to_generalized_forces``).
    - ``state`` (6; rad, rad/s): ``x = (q1, q1dot, q2, q2dot, q3, q3dot)``, eq. 5.7-5.12,
      absolute angles from the vertical. No direct feedthrough.
    - ``zmp`` (1, m): sagittal ZMP relative to the ankle, eq. 2.55. It needs ``qdd``, hence
      the input: this port has direct feedthrough from ``torque`` (declared, so Drake detects
      an algebraic loop if a controller feeds this port straight back into ``torque``).

    Continuous state of size 6 with ``xdot = (qd, H^-1 (tau - C qd - G))`` (eq. 5.13-5.14).
    Scalar types float, AutoDiffXd and Expression, so ``Linearize`` gives eq. 5.15-5.16.
    Construct with ``TriplePendulumPlant(params=HOAP3_TRIPLE_PENDULUM)``.
    """
TriplePendulumPlant = TriplePendulumPlant_[None]

DoublePendulumPlant_ = _define_chain_plant(
    "DoublePendulumPlant_", 2, DoublePendulumParams,
    DoublePendulumParams(lengths=(0.43, 0.26), masses=(1.0, 3.9)),
)
DoublePendulumPlant_.__doc__ = """Double inverted pendulum of thesis 2.2.2 as a Drake system.

    .. pydrake_system::

        name: DoublePendulumPlant
        input_ports:
        - torque
        output_ports:
        - state
        - zmp

    - ``torque`` (2, N m): ``(tau1, tau2)`` of eq. 2.18-2.19 (conjugate to the absolute
      angles, as in the thesis; ``double_pendulum_joint_torques`` gives motor torques).
    - ``state`` (4; rad, rad/s): ``(q1, q1dot, q2, q2dot)``, absolute angles. No feedthrough.
    - ``zmp`` (1, m): sagittal ZMP from the ankle (eq. 2.55); direct feedthrough from
      ``torque``.

    Construct with ``DoublePendulumPlant(params)``, ``params`` a ``DoublePendulumParams``
    (the default is only a placeholder of HOAP-3's size: the thesis gives no values).
    """
DoublePendulumPlant = DoublePendulumPlant_[None]


@TemplateSystem.define("LipmPlant_")
def LipmPlant_(T):
    """3D linear inverted pendulum (thesis 2.3.2) driven by its ZMP.

    .. pydrake_system::

        name: LipmPlant
        input_ports:
        - zmp
        output_ports:
        - state

    - ``zmp`` (2, m): ZMP ``(px, py)`` on the floor.
    - ``state`` (4; m, m/s): ``(x, y, xd, yd)``, COM on the plane ``z = zc``. No feedthrough.

    Dynamics ``(xdd, ydd) = (g / zc) ((x, y) - (px, py))`` (eq. 2.62-2.65: the flat-plane
    LIPM, ``k_x = k_y = 0``, with the ankle torque expressed through the ZMP, ``tau_p = -m g
    px`` in eq. 2.60). Construct with ``LipmPlant(zc, gravity=9.81)``.
    """

    class Impl(LeafSystem_[T]):
        def _construct(self, zc=0.32, gravity=GRAVITY, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._zc = _check_height(zc, "LipmPlant.zc")
            self._gravity = _check_gravity("LipmPlant", gravity)
            self.DeclareContinuousState(2, 2, 0)
            self.DeclareVectorInputPort("zmp", 2)
            self.DeclareVectorOutputPort(
                "state", 4, self._calc_state, prerequisites_of_calc={self.all_state_ticket()}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._zc, other._gravity, converter=converter)

        def zc(self) -> float:
            """COM height in m."""
            return self._zc

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = _to_array(context.get_continuous_state_vector().CopyToVector())
            p = _to_array(self.get_input_port(0).Eval(context))
            acc = (self._gravity / self._zc) * (x[0:2] - p)
            xdot = np.empty(4, dtype=acc.dtype)
            xdot[0:2] = x[2:4]
            xdot[2:4] = acc
            derivatives.get_mutable_vector().SetFromVector(xdot)

        def _calc_state(self, context, output):
            output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

    return Impl


LipmPlant = LipmPlant_[None]


def AddTriplePendulum(builder: DiagramBuilder, params: TriplePendulumParams = HOAP3_TRIPLE_PENDULUM,
                      name: str = "triple_pendulum"):
    """Add a ``TriplePendulumPlant`` named ``name`` to ``builder`` and return it."""
    system = builder.AddSystem(TriplePendulumPlant(params))
    system.set_name(name)
    return system


def AddDoublePendulum(builder: DiagramBuilder, params: DoublePendulumParams,
                      name: str = "double_pendulum"):
    """Add a ``DoublePendulumPlant`` named ``name`` to ``builder`` and return it."""
    system = builder.AddSystem(DoublePendulumPlant(params))
    system.set_name(name)
    return system


def AddLipm(builder: DiagramBuilder, zc: float, gravity: float = GRAVITY, name: str = "lipm"):
    """Add a ``LipmPlant`` (COM height ``zc`` in m) named ``name`` to ``builder``; return it."""
    system = builder.AddSystem(LipmPlant(zc, gravity))
    system.set_name(name)
    return system

