"""Linear model-predictive control of the ZMP (Wieber 2006; thesis 2.3.3, last paragraph).

The cart-table model of `preview.cart_table_model`, with the ZMP *constrained* to the support
polygon (eq. 2.73) over a receding horizon: one QP for both axes, jerks as decisions.

- `LinearMpc`: the QP, built once as a ``MathematicalProgram`` and updated every step
  (Clarabel or OSQP).
- `mpc_com`: the receding-horizon run over a whole reference, optionally decimated
  (``mpc_period = r T``), an ``MpcResult``.

Support format (shared with ``walking.support``): ``support`` (K, M, 3), row
``(a_x, a_y, b)`` meaning ``a_x zmp_x + a_y zmp_y <= b``; padding rows ``(0, 0, 1)``. Keep the
horizon above about 4 sqrt(zc/g) (a warning is logged otherwise).

Derivations, solve times and findings: docs/chapter2.md#linear-mpc
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import (
    ClarabelSolver,
    MathematicalProgram,
    MathematicalProgramResult,
    OsqpSolver,
    SolutionResult,
    SolverOptions,
)

from hoap_drake.errors import DataError, ModelError
from hoap_drake.walking.preview import (
    PreviewResult,
    _check_samples,
    _check_state,
    _initial_state,
    _nonnegative,
    _positive,
    _positive_int,
    _states_to_result,
    cart_table_model,
)

__all__ = ["LinearMpc", "MpcResult", "mpc_com", "support_margin", "SOLVERS"]

_log = logging.getLogger(__name__)

#: Solvers by name.
SOLVERS = {"clarabel": ClarabelSolver, "osqp": OsqpSolver}

#: OSQP's tolerances: Drake's defaults left the ZMP 0.1 mm and the jerk 0.07 m/s^3 away from
#: Clarabel's optimum on a walking QP; 1e-6 agrees to 1e-10 m at about the same cost.
_OSQP_EPS = 1e-6

#: Horizons shorter than this many COM time constants sqrt(zc/g) can let the COM diverge
#: (measured at zc = 0.30 m: 0.5 s diverged, 0.6 s walked).
_MIN_HORIZON_TAU = 4.0

#: Tolerance (m) of the "reference inside the support" check.
_INSIDE_TOL = 1e-9

#: The objective is multiplied by this constant (as if the ZMP error were measured in cm), so
#: that it is O(1) against the solvers' absolute tolerances (Clarabel's gap tolerance is 1e-8;
#: unscaled, a 1e-6 jerk weight left the first jerk uncertain by a few m/s^3). The minimiser is
#: unchanged.
_COST_SCALE = 1e4


def _transition(t: float):
    """Exact cart-table transition over ``t`` s with constant jerk: (A(t) (3, 3), B(t) (3,))."""
    A = np.array([[1.0, t, t * t / 2.0], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    B = np.array([t ** 3 / 6.0, t * t / 2.0, t])
    return A, B


def _check_support(name: str, value, rows: int, M: int | None, T: float,
                   t0: float = 0.0) -> np.ndarray:
    """Half-planes (rows, M, 3), finite, padding (0, 0, b >= 0); row k is at t0 + k T."""
    hint = f"({rows}, M, 3)" if M is None else f"({rows}, {M}, 3)"
    try:
        s = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{name}: expected a numeric array of half-planes of shape {hint}, got "
                        f"{type(value).__name__}; pass rows (a_x, a_y, b) per sample") from None
    if s.ndim != 3 or s.shape[0] != rows or s.shape[2] != 3 or s.shape[1] < 1 or (
        M is not None and s.shape[1] != M
    ):
        raise DataError(f"{name}: expected shape {hint} (rows a_x, a_y, b meaning a_x zmp_x + "
                        f"a_y zmp_y <= b; padding rows 0, 0, 1), got {s.shape}; pad every "
                        f"sample to the same number of rows")
    bad = ~np.isfinite(s)
    if bad.any():
        k = int(np.argwhere(bad)[0][0])
        raise DataError(f"{name}: non-finite value (NaN or inf) at sample {k} (t = "
                        f"{t0 + k * T:.3f} s); pass finite half-planes (padding rows 0, 0, 1)")
    zero = np.all(s[:, :, :2] == 0.0, axis=2) & (s[:, :, 2] < 0.0)
    if zero.any():
        k, m = (int(v) for v in np.argwhere(zero)[0])
        raise DataError(f"{name}: row {m} of sample {k} (t = {t0 + k * T:.3f} s) reads 0 <= "
                        f"{s[k, m, 2]:g}, which no ZMP satisfies; pad unused rows with (0, 0, 1)")
    return s


def support_margin(zmp, support) -> np.ndarray:
    """Signed distance-like margin (K,) of ``zmp`` (K, 2) inside ``support`` (K, M, 3).

    For each sample the minimum over rows of ``(b - a . zmp) / |a|`` (padding rows ignored):
    positive inside, negative outside, in m for normalised or unnormalised rows.
    """
    z = np.asarray(zmp, dtype=float)
    s = np.asarray(support, dtype=float)
    norm = np.linalg.norm(s[:, :, :2], axis=2)
    slack = s[:, :, 2] - np.einsum("kmj,kj->km", s[:, :, :2], z)
    margin = np.where(norm > 0, slack / np.where(norm > 0, norm, 1.0), np.inf)
    return margin.min(axis=1)


def _finite_time(t0) -> float:
    try:
        t = float(t0)
    except (TypeError, ValueError):
        t = float("nan")
    if not math.isfinite(t):
        raise DataError(f"t0: expected the current time as a finite number of seconds, got "
                        f"{t0!r}; pass e.g. k * T")
    return t


class LinearMpc:
    """Wieber's jerk-input linear MPC with the ZMP constrained to support half-planes.

    ``LinearMpc(zc, T, horizon, *, substeps=1, weight_jerk=1e-6, weight_zmp=1.0,
    weight_vel=0.0, M=8, solver="clarabel", g=9.81)``: ``T`` is the MPC sample period (s, the
    jerk is held over it), ``horizon`` the number of periods, ``substeps`` the ZMP evaluation
    instants per period, ``M`` the half-plane rows per instant, ``solver`` "clarabel" or
    "osqp". The ``MathematicalProgram`` (``self.prog``) is built here, once.

    ``solve(x0, zmp_ref, support, *, t0=0.0) -> (jerk (horizon, 2), zmp (horizon*substeps, 2))``:
    ``x0`` the COM state (3, 2) now (rows position, velocity, acceleration; columns x, y);
    ``zmp_ref`` (horizon*substeps, 2) and ``support`` (horizon*substeps, M, 3) at the
    evaluation instants ``(n + 1) T / substeps`` after now; ``t0`` the current time (s), used
    in error messages. Returns the optimal jerks and the predicted ZMP at those instants.
    Raises ``DataError`` if the QP is infeasible (naming the time) or the inputs are malformed.
    """

    def __init__(self, zc: float, T: float, horizon: int, *, substeps: int = 1,
                 weight_jerk: float = 1e-6, weight_zmp: float = 1.0, weight_vel: float = 0.0,
                 M: int = 8, solver: str = "clarabel", g: float = 9.81):
        _, _, self.C = cart_table_model(zc, T, g)
        self.zc, self.T, self.g = float(zc), float(T), float(g)
        self.horizon = H = _positive_int("horizon (MPC periods)", horizon, "16")
        self.substeps = s = _positive_int("substeps (ZMP instants per period)", substeps, "1")
        self.M = _positive_int("M (half-plane rows per sample)", M, "8")
        self.weight_jerk = _positive("weight_jerk", weight_jerk, "s^6/m^2", "1e-6")
        self.weight_zmp = _positive("weight_zmp", weight_zmp, "1/m^2", "1.0")
        self.weight_vel = _nonnegative("weight_vel", weight_vel, "0.0")
        if not isinstance(solver, str) or solver.lower() not in SOLVERS:
            raise ModelError(f"solver: unknown QP solver {solver!r}; pass one of "
                             f"{sorted(SOLVERS)}")
        self.solver_name = solver.lower()
        self._solver = SOLVERS[self.solver_name]()
        if not self._solver.available() or not self._solver.enabled():
            raise ModelError(f"solver: {self.solver_name} is not available in this Drake "
                             f"build; pass solver='clarabel'")
        self._options = SolverOptions()
        if self.solver_name == "osqp":
            for name in ("eps_abs", "eps_rel"):
                self._options.SetOption(self._solver.solver_id(), name, _OSQP_EPS)
        min_horizon = _MIN_HORIZON_TAU * math.sqrt(self.zc / self.g)
        if H * self.T < min_horizon:
            _log.warning(
                "LinearMpc: a horizon of %.3f s is shorter than %.0f sqrt(zc/g) = %.3f s; the "
                "COM may diverge while the ZMP stays on the support edge", H * self.T,
                _MIN_HORIZON_TAU, min_horizon)
        self.n_eval = n = H * s

        # Prediction matrices (per axis): Z = Sz x0 + Pz u at t_n = (n+1) T / s; V = Sv x0 + Pv u
        # at the period ends.
        h = self.T / s
        self._Sz = np.empty((n, 3))
        self._Pz = np.zeros((n, H))
        _, B_T = _transition(self.T)
        for i in range(n):
            tau = (i + 1) * h
            p = i // s                                  # the period that contains t_n
            self._Sz[i] = self.C @ _transition(tau)[0]
            for m in range(p):
                self._Pz[i, m] = self.C @ _transition(tau - (m + 1) * self.T)[0] @ B_T
            self._Pz[i, p] = self.C @ _transition(tau - p * self.T)[1]
        e_v = np.array([0.0, 1.0, 0.0])
        self._Sv = np.empty((H, 3))
        self._Pv = np.zeros((H, H))
        for i in range(H):
            tau = (i + 1) * self.T
            self._Sv[i] = e_v @ _transition(tau)[0]
            for m in range(i + 1):
                self._Pv[i, m] = e_v @ _transition(tau - (m + 1) * self.T)[0] @ B_T

        self._wz = wz = _COST_SCALE * self.weight_zmp / s
        self._wv = wv = _COST_SCALE * self.weight_vel
        wj = _COST_SCALE * self.weight_jerk
        Q_axis = 2.0 * (wz * self._Pz.T @ self._Pz + wj * np.eye(H) + wv * self._Pv.T @ self._Pv)
        self._Q = np.kron(np.eye(2), Q_axis)

        # The program, built once.
        self.prog = MathematicalProgram()
        self.u = self.prog.NewContinuousVariables(2 * H, "jerk")
        self._cost = self.prog.AddQuadraticCost(self._Q, np.zeros(2 * H), self.u,
                                                is_convex=True)
        rows = n * self.M
        self._rows = rows
        self._constraint = self.prog.AddLinearConstraint(
            np.zeros((rows, 2 * H)), np.full(rows, -np.inf), np.ones(rows), self.u)
        self._result = MathematicalProgramResult()
        self._A = np.empty((rows, 2 * H))
        #: Wall time (s) of each ``solve`` call (update + solve + read-out).
        self.solve_times: list[float] = []

    # ----------------------------------------------------------------------------------------
    def solve(self, x0, zmp_ref, support, *, t0: float = 0.0):
        """Solve the QP for the current state; see the class docstring."""
        start = time.perf_counter()
        t0 = _finite_time(t0)
        x0 = _check_state("x0 (COM state)", x0, t=t0)
        h = self.T / self.substeps
        ref = _check_samples("zmp_ref", zmp_ref, 2, h, rows=self.n_eval, t0=t0 + h,
                             shape_hint=f"({self.n_eval}, 2) = horizon x substeps")
        sup = _check_support("support", support, self.n_eval, self.M, h, t0=t0 + h)
        jerk, zmp = self._solve(x0, ref, sup, t0)
        self.solve_times.append(time.perf_counter() - start)
        return jerk, zmp

    def _solve(self, x0, ref, sup, t0):
        H = self.horizon
        free = self._Sz @ x0                              # (n_eval, 2): ZMP with zero jerk
        b = 2.0 * self._wz * (self._Pz.T @ (free - ref))  # (H, 2)
        if self._wv > 0:
            b += 2.0 * self._wv * (self._Pv.T @ (self._Sv @ x0))
        self._cost.evaluator().UpdateCoefficients(self._Q, b.T.reshape(-1), 0.0, True)

        ax = sup[:, :, 0]                                 # (n_eval, M)
        ay = sup[:, :, 1]
        A = self._A.reshape(self.n_eval, self.M, 2 * H)
        np.multiply(ax[:, :, None], self._Pz[:, None, :], out=A[:, :, :H])
        np.multiply(ay[:, :, None], self._Pz[:, None, :], out=A[:, :, H:])
        ub = (sup[:, :, 2] - ax * free[:, None, 0] - ay * free[:, None, 1]).reshape(-1)
        used = (ax != 0.0).reshape(-1) | (ay != 0.0).reshape(-1)   # drop padding rows
        self._constraint.evaluator().UpdateCoefficients(
            self._A[used], np.full(int(used.sum()), -np.inf), ub[used])

        self._solver.Solve(self.prog, None, self._options, self._result)
        status = self._result.get_solution_result()
        if status != SolutionResult.kSolutionFound:
            if status in (SolutionResult.kInfeasibleConstraints,
                          SolutionResult.kInfeasibleOrUnbounded):
                raise DataError(
                    f"LinearMpc: no jerk keeps the ZMP inside the support polygons over the "
                    f"horizon starting at t = {t0:.3f} s ({self.solver_name}: {status.name}); "
                    f"give the reference a double-support phase (the hull of both soles) "
                    f"between disjoint soles, shorten the MPC period, or use substeps = 1"
                )
            other = "osqp" if self.solver_name == "clarabel" else "clarabel"
            raise DataError(
                f"LinearMpc: the {self.solver_name} QP failed at t = {t0:.3f} s "
                f"({status.name}), often a diverging COM: use a horizon of at least "
                f"{_MIN_HORIZON_TAU * math.sqrt(self.zc / self.g):.2f} s (now "
                f"{self.horizon * self.T:.2f} s), or try solver='{other}'"
            )
        u = self._result.GetSolution(self.u).reshape(2, H).T
        return u, free + self._Pz @ u


@dataclass
class MpcResult(PreviewResult):
    """A ``PreviewResult`` plus the wall time (s) of each MPC solve, ``solve_time_s`` (n,)."""

    solve_time_s: np.ndarray


def mpc_com(zmp_ref, support, zc: float, T: float, horizon: int, *, mpc_period=None,
            substeps=None, weight_jerk: float = 1e-6, weight_zmp: float = 1.0,
            weight_vel: float = 0.0, solver: str = "clarabel", g: float = 9.81,
            x0=None) -> MpcResult:
    """Receding-horizon MPC over a whole reference: apply the first jerk, shift, repeat.

    ``zmp_ref`` (K, 2) and ``support`` (K, M, 3) are sampled every ``T`` s from t = 0 and held
    at their last values beyond the end. ``horizon`` counts MPC periods of ``mpc_period`` s
    (default ``T``; otherwise an integer multiple ``r T``); ``substeps`` ZMP instants per
    period (default r: every sample of the horizon is tracked and constrained; it must
    divide r). Weights and ``solver`` as ``LinearMpc``. ``x0`` is the initial COM state (3, 2);
    by default at rest over ``zmp_ref[0]``. Returns an ``MpcResult`` with K samples at ``T``.
    Raises ``DataError`` if the reference leaves the support at some sample (naming it and
    its time), if the initial ZMP is outside the first support, or if a QP is infeasible.
    """
    T = _positive("T (sample period)", T, "s", "0.005")
    ref = _check_samples("zmp_ref", zmp_ref, 2, T)
    K = ref.shape[0]
    sup = _check_support("support", support, K, None, T)
    if mpc_period is None:
        r = 1
    else:
        period = _positive("mpc_period", mpc_period, "s", "0.05")
        r = int(round(period / T))
        if r < 1 or not math.isclose(r * T, period, rel_tol=1e-9, abs_tol=1e-12):
            raise ModelError(f"mpc_period: {mpc_period!r} s is not an integer multiple of "
                             f"T = {T} s; pass e.g. {10 * T:g}")
    if substeps is None:
        s = r
    else:
        s = _positive_int("substeps", substeps, f"{r}")
        if r % s:
            raise ModelError(f"substeps: {s} does not divide the {r} samples of one MPC period "
                             f"({r * T:g} s at T = {T:g} s); pass a divisor of {r}, e.g. {r}")

    margin = support_margin(ref, sup)
    outside = margin < -_INSIDE_TOL
    if outside.any():
        k = int(np.argmax(outside))
        raise DataError(
            f"zmp_ref: a ZMP reference outside the support polygon at sample {k} (t = "
            f"{k * T:.3f} s): ({ref[k, 0]:.4f}, {ref[k, 1]:.4f}) m is {-margin[k]:.4f} m "
            f"outside; move the reference inside the sole (or widen the support)"
        )

    mpc = LinearMpc(zc, r * T, horizon, substeps=s, weight_jerk=weight_jerk,
                    weight_zmp=weight_zmp, weight_vel=weight_vel, M=sup.shape[1],
                    solver=solver, g=g)
    A, B, C = cart_table_model(zc, T, g)
    x = _initial_state(x0, ref[0])
    m0 = support_margin((C @ x)[None, :], sup[:1])[0]
    if m0 < -_INSIDE_TOL:
        raise DataError(f"x0: the initial model ZMP ({(C @ x)[0]:.4f}, {(C @ x)[1]:.4f}) m lies "
                        f"{-m0:.4f} m outside the support at sample 0 (t = 0.000 s); start "
                        f"with the ZMP inside the first support polygon")

    stride = r // s                                       # fine samples between evaluations
    offsets = stride * np.arange(1, mpc.n_eval + 1)
    states = np.empty((K, 3, 2))
    jerk = np.empty((K, 2))
    times = []
    for k0 in range(0, K, r):
        idx = np.minimum(k0 + offsets, K - 1)
        start = time.perf_counter()
        u, _ = mpc._solve(x, ref[idx], sup[idx], k0 * T)
        times.append(time.perf_counter() - start)
        for k in range(k0, min(k0 + r, K)):
            states[k] = x
            jerk[k] = u[0]
            x = A @ x + np.outer(B, u[0])
    res = _states_to_result(states, jerk, C)
    return MpcResult(com=res.com, com_vel=res.com_vel, com_acc=res.com_acc, zmp=res.zmp,
                     jerk=res.jerk, solve_time_s=np.asarray(times))
