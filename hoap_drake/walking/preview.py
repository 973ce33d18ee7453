"""Cart-table preview control of the ZMP (thesis 2.3.3, eq. 2.64-2.75; Kajita et al. 2003).

- `cart_table_model`: the discrete cart-table model (eq. 2.71-2.72), COM jerk held over T,
  ZMP ``p = C x`` with ``C = (1, 0, -zc/g)`` (the printed slips of eq. 2.69-2.72 corrected).
- `preview_gains`: Katayama's preview-servo gains ``Gi, Gx, Gp`` (cost eq. 2.74, law eq. 2.75).
- `PreviewController`: the servo one sample at a time, both axes (what a LeafSystem wraps).
- `preview_com`: the same servo over a whole reference at once (closed form), a
  ``PreviewResult``.

Start and end a reference with a hold of about one preview window. SI units: m, s; jerk in
m/s^3.

Derivations and findings: docs/chapter2.md#preview-control
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.signal import lfilter

from hoap_drake.errors import DataError, ModelError

__all__ = [
    "PreviewResult",
    "PreviewController",
    "cart_table_model",
    "preview_gains",
    "preview_com",
]


# --------------------------------------------------------------------------------------------
# Parameter checks (shared with mpc.py and drake_reference.py)
# --------------------------------------------------------------------------------------------
def _positive(name: str, value, unit: str, example: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not math.isfinite(v) or v <= 0:
        raise ModelError(
            f"{name}: expected a positive finite value in {unit}, got {value!r}; "
            f"pass e.g. {example}"
        )
    return v


def _nonnegative(name: str, value, example: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not math.isfinite(v) or v < 0:
        raise ModelError(
            f"{name}: expected a non-negative finite weight, got {value!r}; pass e.g. {example}"
        )
    return v


def _positive_int(name: str, value, example: str) -> int:
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 1
    if not ok:
        raise ModelError(
            f"{name}: expected a positive integer number of samples, got {value!r}; "
            f"pass e.g. {example}"
        )
    return int(value)


def _state_weight(Qx) -> np.ndarray:
    """Qx as a symmetric PSD 3x3 matrix (a scalar means Qx * I)."""
    try:
        q = np.asarray(Qx, dtype=float)
    except (TypeError, ValueError):
        q = np.full(1, np.nan)
    if q.ndim == 0:
        q = float(q) * np.eye(3)
    if q.shape != (3, 3) or not np.all(np.isfinite(q)):
        raise ModelError(
            f"Qx: expected a non-negative scalar or a symmetric 3x3 matrix weighting the "
            f"incremental state (dx, dxd, dxdd), got {Qx!r}; pass e.g. 0.0"
        )
    if not np.allclose(q, q.T) or np.linalg.eigvalsh(0.5 * (q + q.T)).min() < -1e-12:
        raise ModelError(
            f"Qx: expected a symmetric positive semi-definite matrix, got {Qx!r}; "
            f"pass e.g. 0.0 or numpy.diag([0, 0, 0])"
        )
    return 0.5 * (q + q.T)


def _check_samples(name: str, value, ncols: int, T: float, *, rows: int | None = None,
                   shape_hint: str | None = None, t0: float = 0.0,
                   relative: bool = False) -> np.ndarray:
    """A finite float array (K, ncols) (or (rows, ncols)); errors name sample index and time.

    Row k is at time ``t0 + k T``; with ``relative`` the time is said to be after now.
    """
    hint = shape_hint or f"(K, {ncols})"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(
            f"{name}: expected a numeric array of shape {hint}, got {type(value).__name__}; "
            f"pass a float array with one row per sample"
        ) from None
    if arr.ndim != 2 or arr.shape[1] != ncols or arr.shape[0] < 1 or (
        rows is not None and arr.shape[0] != rows
    ):
        raise DataError(
            f"{name}: expected shape {hint}, got {arr.shape}; pass one row per sample "
            f"(columns x, y in m)"
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        k = int(np.argwhere(bad)[0][0])
        when = f"{t0 + k * T:.3f} s after now" if relative else f"t = {t0 + k * T:.3f} s"
        raise DataError(
            f"{name}: non-finite value (NaN or inf) at sample {k} ({when}); clean or "
            f"interpolate the reference before calling"
        )
    return arr


def _check_state(name: str, value, *, rows: int = 3, t: float = 0.0) -> np.ndarray:
    hint = "(3, 2): rows position, velocity, acceleration; columns x, y" if rows == 3 else \
        f"({rows}, 2)"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(
            f"{name}: expected a numeric COM state of shape {hint}, got "
            f"{type(value).__name__}; pass a float array"
        ) from None
    if arr.shape != (rows, 2):
        raise DataError(f"{name}: expected a COM state of shape {hint}, got {arr.shape}; "
                        f"pass e.g. numpy.zeros(({rows}, 2))")
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{name}: non-finite value (NaN or inf) in the COM state at t = "
                        f"{t:.3f} s; pass a finite state")
    return arr


# --------------------------------------------------------------------------------------------
# Model and gains
# --------------------------------------------------------------------------------------------
def cart_table_model(zc: float, T: float, g: float = 9.81):
    """Discrete cart-table model (eq. 2.71-2.72, slips corrected) for one axis.

    State ``(x, xd, xdd)`` (m, m/s, m/s^2), input the COM jerk (m/s^3) held over ``T`` s.
    Returns ``(A (3, 3), B (3,), C (3,))`` with ``x_{k+1} = A x_k + B u_k`` and ZMP
    ``p_k = C x_k``, ``C = (1, 0, -zc/g)`` (eq. 2.64; eq. 2.69 prints ``+zc/g``, a slip).
    Raises ``ModelError`` for a nonpositive ``zc``, ``T`` or ``g``.
    """
    zc = _positive("zc (COM height)", zc, "m", "0.30")
    T = _positive("T (sample period)", T, "s", "0.005")
    g = _positive("g (gravity)", g, "m/s^2", "9.81")
    A = np.array([[1.0, T, T * T / 2.0], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([T ** 3 / 6.0, T * T / 2.0, T])
    C = np.array([1.0, 0.0, -zc / g])
    return A, B, C


def preview_gains(zc: float, T: float, N: int, Qe: float = 1.0, R: float = 1e-6, Qx=0.0,
                  g: float = 9.81):
    """Preview-servo gains of the cart-table model (Katayama 1985, Kajita 2003; eq. 2.74-2.75).

    Returns ``(Gi, Gx (3,), Gp (N,))`` for the control law
    ``u_k = -Gi sum_{i<=k} e_i - Gx x_k - sum_{j=1..N} Gp[j-1] p_ref(k+j)`` with
    ``e_i = C x_i - p_ref(i)``. ``Qe`` weights the ZMP error, ``R`` the jerk increment and
    ``Qx`` (a scalar or 3x3) the state increment. Kajita's check values:
    docs/chapter2.md#the-servo. Raises ``ModelError`` for bad parameters.
    """
    A, B, C = cart_table_model(zc, T, g)
    N = _positive_int("N (preview samples)", N, "320 (1.6 s at T = 5 ms)")
    Qe = _positive("Qe (ZMP error weight)", Qe, "1/m^2", "1.0")
    R = _positive("R (jerk weight)", R, "s^6/m^2", "1e-6")
    Qx = _state_weight(Qx)
    At = np.zeros((4, 4))
    At[0, 0] = 1.0
    At[0, 1:] = C @ A
    At[1:, 1:] = A
    Bt = np.concatenate(([C @ B], B))[:, None]
    Qt = np.zeros((4, 4))
    Qt[0, 0] = Qe
    Qt[1:, 1:] = Qx
    try:
        P = scipy.linalg.solve_discrete_are(At, Bt, Qt, np.array([[R]]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ModelError(
            f"preview_gains: the Riccati equation has no stabilising solution for zc = {zc} m, "
            f"T = {T} s, Qe = {Qe}, R = {R} ({exc}); use a larger R or a smaller T"
        ) from None
    denom = float(R + Bt[:, 0] @ P @ Bt[:, 0])
    K = (Bt[:, 0] @ P @ At) / denom
    Ac = At - Bt @ K[None, :]
    Gp = np.empty(N)
    v = P[:, 0].copy()                      # (Ac')^(j-1) P I, I = (1, 0, 0, 0)
    for j in range(N):
        Gp[j] = -(Bt[:, 0] @ v) / denom
        v = Ac.T @ v
    return float(K[0]), K[1:].copy(), Gp


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------
@dataclass
class PreviewResult:
    """A COM trajectory sampled every ``T``: each field is ``(K, 2)`` (columns x, y), SI units.

    ``com`` (m), ``com_vel`` (m/s), ``com_acc`` (m/s^2), ``zmp`` the model ZMP
    ``com - zc/g com_acc`` (m), ``jerk`` the COM jerk applied from sample k to k+1 (m/s^3).
    """

    com: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    zmp: np.ndarray
    jerk: np.ndarray


# --------------------------------------------------------------------------------------------
# The stepping controller
# --------------------------------------------------------------------------------------------
class PreviewController:
    """The preview servo, one sample at a time, both axes at once (what a LeafSystem wraps).

    ``step(x, e_sum, zmp_ref_window)`` takes

    - ``x``: the COM state at sample k, shape ``(3, 2)``: rows position (m), velocity (m/s),
      acceleration (m/s^2); columns x, y;
    - ``e_sum``: the sum of the ZMP errors of the samples *before* k, shape ``(2,)`` (m);
      zero at the start;
    - ``zmp_ref_window``: ``p_ref(k), p_ref(k+1), ..., p_ref(k+N)``, shape ``(N+1, 2)`` (m):
      the current reference followed by the ``N`` preview samples;

    and returns ``(x_next (3, 2), e_sum_next (2,), jerk (2,))``: the state at k+1, the error
    sum including sample k (feed it back at the next step) and the jerk applied over
    [kT, (k+1)T]. ``zmp(x)`` gives the model ZMP ``C x``. Parameters as ``preview_gains``.
    """

    def __init__(self, zc: float, T: float, N: int, Qe: float = 1.0, R: float = 1e-6,
                 Qx=0.0, g: float = 9.81):
        self.A, self.B, self.C = cart_table_model(zc, T, g)
        self.Gi, self.Gx, self.Gp = preview_gains(zc, T, N, Qe, R, Qx, g)
        self.zc, self.T, self.N, self.g = float(zc), float(T), int(N), float(g)

    def zmp(self, x) -> np.ndarray:
        """Model ZMP ``C x`` (2,) of a COM state ``x`` (3, 2)."""
        return self.C @ np.asarray(x, dtype=float)

    def step(self, x, e_sum, zmp_ref_window):
        """One servo step; see the class docstring. Raises ``DataError`` on bad shapes or NaN."""
        x = _check_state("x (COM state)", x)
        try:
            e = np.asarray(e_sum, dtype=float)
        except (TypeError, ValueError):
            e = np.full(1, np.nan)
        if e.shape != (2,) or not np.all(np.isfinite(e)):
            raise DataError(
                f"e_sum: expected the two finite ZMP error sums (x, y) in m, got {e_sum!r}; "
                f"pass numpy.zeros(2) at the first step"
            )
        window = _check_samples("zmp_ref_window", zmp_ref_window, 2, self.T, rows=self.N + 1,
                                shape_hint=f"({self.N + 1}, 2) = p_ref(k..k+N)", relative=True)
        return self._step(x, e, window)

    def _step(self, x, e_sum, window):
        """The step math, unchecked (shared by ``step`` and ``preview_com``)."""
        e_next = e_sum + (self.C @ x - window[0])
        u = -self.Gi * e_next - self.Gx @ x - self.Gp @ window[1:]
        x_next = self.A @ x + np.outer(self.B, u)
        return x_next, e_next, u


def _initial_state(x0, zmp0: np.ndarray) -> np.ndarray:
    if x0 is None:
        x = np.zeros((3, 2))
        x[0] = zmp0
        return x
    return _check_state("x0 (initial COM state)", x0).copy()


def _states_to_result(states: np.ndarray, jerk: np.ndarray, C: np.ndarray) -> PreviewResult:
    """``states`` (K, 3, 2) -> PreviewResult."""
    return PreviewResult(
        com=states[:, 0, :].copy(),
        com_vel=states[:, 1, :].copy(),
        com_acc=states[:, 2, :].copy(),
        zmp=C @ states,                     # the same product as PreviewController.zmp
        jerk=jerk,
    )


def _closed_loop(ctrl: PreviewController, ref: np.ndarray, padded: np.ndarray, x0: np.ndarray):
    """The servo of ``PreviewController._step`` run over the whole reference at once.

    A linear recursion in the state and error sum, run in the eigenbasis of its matrix as four
    first-order ``lfilter`` recursions (docs/chapter2.md#closed-form-run-over-a-whole-reference).
    Returns (states (K, 3, 2), jerk (K, 2)).
    """
    A, B, C = ctrl.A, ctrl.B, ctrl.C
    Gi, Gx, Gp = ctrl.Gi, ctrl.Gx, ctrl.Gp
    K, N = ref.shape[0], ctrl.N
    f = -np.stack([np.correlate(padded[1:K + N, a], Gp, mode="valid") for a in range(2)], axis=1)
    w = Gi * ref + f  # (K, 2)
    Ks = np.r_[-(Gi * C + Gx), -Gi]  # u_k = Ks . s_k + w_k
    M = np.zeros((4, 4))
    M[:3, :3] = A - np.outer(B, Gi * C + Gx)
    M[:3, 3] = -B * Gi
    M[3, :3] = C
    M[3, 3] = 1.0
    lam, V = np.linalg.eig(M)
    Vinv = np.linalg.inv(V)
    Bw = Vinv @ np.r_[B, 0.0]
    Br = Vinv @ np.array([0.0, 0.0, 0.0, -1.0])
    s0 = np.vstack([x0, np.zeros((1, 2))])  # (4, 2)
    q0 = Vinv @ s0
    k = np.arange(K)
    q = np.empty((K, 4, 2), dtype=complex)
    for i in range(4):  # four modes, both axes
        g = Bw[i] * w + Br[i] * ref  # (K, 2)
        forced = lfilter([0.0, 1.0], [1.0, -lam[i]], g, axis=0)
        q[:, i, :] = forced + np.power(lam[i], k)[:, None] * q0[i][None, :]
    S = np.matmul(V, q).real  # (K, 4, 2)
    jerk = np.matmul(Ks, S) + w
    return S[:, :3, :].copy(), jerk


def preview_com(zmp_ref, zc: float, T: float, N: int, *, Qe: float = 1.0, R: float = 1e-6,
                Qx=0.0, g: float = 9.81, x0=None) -> PreviewResult:
    """COM trajectory that tracks ``zmp_ref`` (K, 2) with the cart-table preview servo.

    ``zmp_ref`` is sampled every ``T`` s from t = 0; beyond its last sample it is held at the
    last value. ``x0`` is the initial COM state (3, 2) (rows position, velocity,
    acceleration); by default the COM is at rest over ``zmp_ref[0]``. Returns a
    ``PreviewResult`` with K samples (sample k is the state at t = kT; ``jerk[k]`` is the
    jerk applied over [kT, (k+1)T]). Raises ``DataError`` for a bad reference or state and
    ``ModelError`` for bad parameters.
    """
    ctrl = PreviewController(zc, T, N, Qe, R, Qx, g)
    ref = _check_samples("zmp_ref", zmp_ref, 2, ctrl.T)
    padded = np.concatenate((ref, np.repeat(ref[-1:], ctrl.N, axis=0)))
    x = _initial_state(x0, ref[0])
    states, jerk = _closed_loop(ctrl, ref, padded, x)
    return _states_to_result(states, jerk, ctrl.C)
