"""Vectorised numpy simulations of controller + linearised plant: what the tuner evaluates.

``simulate_linear_loop`` closes a batch of ``P`` candidate controllers (``ControllerBatch``)
around one region's linearisation (``OperatingPoint``, eq. 5.15) discretised exactly (zero-order
hold) at the controller period, with the sampled-data semantics of
``hoap_drake.control.controllers``, and returns a ``LinearLoopResult`` (ISE, divergence, and
optionally errors and torques). ``tests/control`` checks it against the same loop as a Drake
diagram.

Derivations and findings: docs/chapter5.md#closed-loop-simulation
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg

from hoap_drake.control.controllers import ApproximationConfig, FopidGains, operator_state_space
from hoap_drake.errors import ModelError

__all__ = [
    "ControllerBatch",
    "controller_batch",
    "discretize_plant",
    "LinearLoopResult",
    "simulate_linear_loop",
    "closed_loop_matrices",
    "spectral_radius",
    "equilibrium_input",
]


@dataclasses.dataclass(frozen=True, eq=False)
class ControllerBatch:
    """``P`` MIMO controllers of one structure.

    Attributes:
      kp, ki, kd: (P, n, n) gains.
      aI, bI, cI, dI: the integral operator per candidate, (P, m, m), (P, m), (P, m), (P,).
      aD, bD, cD, dD: the derivative operator, likewise with its own size.
    """

    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    aI: np.ndarray
    bI: np.ndarray
    cI: np.ndarray
    dI: np.ndarray
    aD: np.ndarray
    bD: np.ndarray
    cD: np.ndarray
    dD: np.ndarray

    @property
    def size(self) -> int:
        return self.kp.shape[0]

    @property
    def n(self) -> int:
        return self.kp.shape[1]


def _stack_operators(alphas, approximation: ApproximationConfig, dt: float):
    ops = [operator_state_space(float(a), approximation, dt) for a in alphas]
    m = {o.n_states for o in ops}
    if len(m) != 1:
        raise ModelError("controller batch: the candidates' operators differ in size; batch "
                         "integer and fractional orders separately")
    a = np.stack([o.A for o in ops])
    b = np.stack([o.B[:, 0] for o in ops])
    c = np.stack([o.C[0] for o in ops])
    d = np.array([o.D[0, 0] for o in ops])
    return a, b, c, d


def controller_batch(gains: list[FopidGains], approximation: ApproximationConfig,
                     dt: float) -> ControllerBatch:
    """Stack candidate gains and their operators (``operator_state_space``, cached)."""
    if not gains:
        raise ModelError("controller batch: no candidates")
    kp = np.stack([g.kp for g in gains])
    ki = np.stack([g.ki for g in gains])
    kd = np.stack([g.kd for g in gains])
    aI, bI, cI, dI = _stack_operators([-g.lam for g in gains], approximation, dt)
    aD, bD, cD, dD = _stack_operators([g.mu for g in gains], approximation, dt)
    return ControllerBatch(kp, ki, kd, aI, bI, cI, dI, aD, bD, cD, dD)


def discretize_plant(A: np.ndarray, B: np.ndarray, dt: float):
    """Zero-order-hold discretisation ``(Ad, Bd)`` of ``x' = A x + B u`` (exact for a held
    input), from the exponential of ``[[A, B], [0, 0]] dt``."""
    nx, nu = B.shape
    m = np.zeros((nx + nu, nx + nu))
    m[:nx, :nx] = A
    m[:nx, nx:] = B
    e = scipy.linalg.expm(m * dt)
    return e[:nx, :nx], e[:nx, nx:]


@dataclasses.dataclass(frozen=True, eq=False)
class LinearLoopResult:
    """Result of ``simulate_linear_loop``.

    Attributes:
      ise: (P,) integral of the squared tracking error summed over joints, rad^2 s.
      diverged: (P,) the state left ``divergence_bound`` (then its ISE is inf).
      errors: (P, K, n) tracking errors, rad, when requested (else None).
      torques: (P, K, n) torque deviations ``u~``, N m, when requested (else None).
    """

    ise: np.ndarray
    diverged: np.ndarray
    errors: np.ndarray | None = None
    torques: np.ndarray | None = None


def simulate_linear_loop(Ad: np.ndarray, Bd: np.ndarray, batch: ControllerBatch,
                         reference: np.ndarray, x_init: np.ndarray, u_init: np.ndarray,
                         dt: float, *, divergence_bound: float = 10.0,
                         keep_signals: bool = False) -> LinearLoopResult:
    """Simulate all candidates of ``batch`` on the discrete linear plant ``(Ad, Bd)``.

    Args:
      Ad, Bd: (2n, 2n), (2n, n) the discretised plant in deviation coordinates.
      batch: the candidate controllers (P of them).
      reference: (K, n) reference angles in deviation coordinates, rad, one per sample.
      x_init: (2n,) initial deviation state; u_init: (n,) torque deviation at t = 0 (the
        controller output is ``u_init + C(z) e``), N m.
      divergence_bound: |x~| above this (rad or rad/s) counts as diverged.
    """
    P, n = batch.size, batch.n
    K = reference.shape[0]
    x = np.tile(np.asarray(x_init, dtype=float), (P, 1))
    mI = batch.aI.shape[1]
    mD = batch.aD.shape[1]
    zI = np.zeros((P, n, mI))
    zD = np.zeros((P, n, mD))
    ise = np.zeros(P)
    diverged = np.zeros(P, dtype=bool)
    errors = np.empty((P, K, n)) if keep_signals else None
    torques = np.empty((P, K, n)) if keep_signals else None
    AdT = Ad.T
    BdT = Bd.T
    aIT = np.swapaxes(batch.aI, 1, 2)
    aDT = np.swapaxes(batch.aD, 1, 2)
    dI = batch.dI[:, None]
    dD = batch.dD[:, None]
    bI = batch.bI[:, None, :]
    bD = batch.bD[:, None, :]
    cI = batch.cI[:, None, :]
    cD = batch.cD[:, None, :]
    kpT = np.swapaxes(batch.kp, 1, 2)
    kiT = np.swapaxes(batch.ki, 1, 2)
    kdT = np.swapaxes(batch.kd, 1, 2)
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(K):
            e = reference[k][None, :] - x[:, 0::2]
            vI = (zI * cI).sum(axis=2) + dI * e
            vD = (zD * cD).sum(axis=2) + dD * e
            u = (u_init[None, :] + np.matmul(e[:, None, :], kpT)[:, 0]
                 + np.matmul(vI[:, None, :], kiT)[:, 0] + np.matmul(vD[:, None, :], kdT)[:, 0])
            ise += (e * e).sum(axis=1) * dt
            if keep_signals:
                errors[:, k] = e
                torques[:, k] = u
            zI = np.matmul(zI, aIT) + bI * e[:, :, None]
            zD = np.matmul(zD, aDT) + bD * e[:, :, None]
            x = x @ AdT + u @ BdT
            if k % 50 == 49:
                bad = ~np.all(np.abs(x) < divergence_bound, axis=1)
                if np.any(bad):
                    diverged |= bad
                    x[bad] = 0.0
                    zI[bad] = 0.0
                    zD[bad] = 0.0
    bad = ~np.all(np.isfinite(x) & (np.abs(x) < divergence_bound), axis=1)
    diverged |= bad
    ise = np.where(diverged, np.inf, ise)
    return LinearLoopResult(ise, diverged, errors, torques)


def _kron_eye(n: int, a: np.ndarray) -> np.ndarray:
    """Batched ``I_n (x) a`` for ``a`` of shape (P, r, c) -> (P, n r, n c)."""
    P, r, c = a.shape
    out = np.zeros((P, n, r, n, c))
    for i in range(n):
        out[:, i, :, i, :] = a
    return out.reshape(P, n * r, n * c)


def closed_loop_matrices(Ad: np.ndarray, Bd: np.ndarray, batch: ControllerBatch) -> np.ndarray:
    """(P, N, N) one-step matrices of the loops of ``simulate_linear_loop`` (reference zero).

    With ``S`` picking the angles out of ``x~``: ``x+ = (Ad - Bd Dc S) x + Bd Cc z``,
    ``z+ = -Bc S x + Ac z``; the loop is asymptotically stable iff the spectral radius is
    below 1.
    """
    P, n = batch.size, batch.n
    nx = Ad.shape[0]
    S = np.zeros((n, nx))
    S[np.arange(n), 2 * np.arange(n)] = 1.0
    Ac_I = _kron_eye(n, batch.aI)
    Ac_D = _kron_eye(n, batch.aD)
    Bc_I = _kron_eye(n, batch.bI[:, :, None])
    Bc_D = _kron_eye(n, batch.bD[:, :, None])
    Cc_I = np.matmul(batch.ki, _kron_eye(n, batch.cI[:, None, :]))
    Cc_D = np.matmul(batch.kd, _kron_eye(n, batch.cD[:, None, :]))
    Dc = batch.kp + batch.dI[:, None, None] * batch.ki + batch.dD[:, None, None] * batch.kd
    nI, nD = Ac_I.shape[1], Ac_D.shape[1]
    N = nx + nI + nD
    M = np.zeros((P, N, N))
    M[:, :nx, :nx] = Ad[None] - Bd[None] @ Dc @ S[None]
    M[:, :nx, nx:nx + nI] = Bd[None] @ Cc_I
    M[:, :nx, nx + nI:] = Bd[None] @ Cc_D
    M[:, nx:nx + nI, :nx] = -Bc_I @ S[None]
    M[:, nx:nx + nI, nx:nx + nI] = Ac_I
    M[:, nx + nI:, :nx] = -Bc_D @ S[None]
    M[:, nx + nI:, nx + nI:] = Ac_D
    return M


def spectral_radius(M: np.ndarray) -> np.ndarray:
    """(P,) largest eigenvalue modulus of each (N, N) matrix (inf where not finite)."""
    finite = np.all(np.isfinite(M), axis=(1, 2))
    out = np.full(M.shape[0], np.inf)
    if np.any(finite):
        out[finite] = np.abs(np.linalg.eigvals(M[finite])).max(axis=1)
    return out


def equilibrium_input(A: np.ndarray, B: np.ndarray, x_init: np.ndarray) -> np.ndarray:
    """The torque deviation that holds the linear plant still at ``x_init``'s angles:
    solves the acceleration rows ``A[1::2] x + B[1::2] u = 0`` for ``u`` (velocities zeroed)."""
    x = np.array(x_init, dtype=float)
    x[1::2] = 0.0
    return np.linalg.solve(B[1::2], -(A[1::2] @ x))

