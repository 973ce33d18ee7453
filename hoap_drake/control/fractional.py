"""Fractional operators (thesis 5.2, eq. 5.1-5.3) and their rational approximations.

- Grünwald-Letnikov derivative / integral of sampled signals with the short-memory principle
  (eq. 5.1): ``gl_weights``, ``gl_derivative`` (any real ``|alpha| <= 2``).
- Rational approximations of ``s^alpha`` (eq. 5.3, ``0 < |alpha| < 1``), stable and minimum
  phase: ``oustaloup``, ``fit_frequency_response`` (the thesis' ``invfreqs`` approach; the
  ``levy_fit`` variant only for comparison), ``approximate`` (build, measure with
  ``approximation_error``, refuse with ``ModelError`` if poor).
- Discretisation and realisation: ``tustin``, ``zpk_to_cascade`` (first-order sections, well
  conditioned); Drake systems ``ApproximationSystem`` and ``gl_fir_state_space``.

Frequencies in rad/s, times in s.

Derivations and findings: docs/chapter5.md#fractional-operators
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.optimize
import scipy.signal
from pydrake.systems.primitives import LinearSystem

from hoap_drake.errors import DataError, ModelError

__all__ = [
    "MAX_APPROX_ORDER",
    "gl_weights",
    "gl_derivative",
    "check_order",
    "check_band",
    "oustaloup",
    "fit_frequency_response",
    "levy_fit",
    "ApproximationError",
    "approximation_error",
    "Approximation",
    "approximate",
    "frequency_response",
    "tustin",
    "DiscreteStateSpace",
    "zpk_to_cascade",
    "ApproximationSystem",
    "gl_fir_state_space",
    "discrete_frequency_response",
]

#: Largest supported order (number of zero/pole pairs) of a rational approximation.
MAX_APPROX_ORDER = 30
#: Largest |alpha| of the Grünwald-Letnikov operator.
MAX_GL_ORDER = 2.0


# --------------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------------
def _finite_float(name: str, value, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not math.isfinite(v):
        raise ModelError(f"{name}: expected {what}, got {value!r}")
    return v


def check_order(alpha, *, name: str = "alpha", allow_integer: bool = False) -> float:
    """``alpha`` as a float if ``0 < |alpha| < 1`` (or ``|alpha| == 1`` when
    ``allow_integer``); ``ModelError`` otherwise."""
    a = _finite_float(name, alpha, "a finite fractional order")
    upper_ok = abs(a) <= 1.0 if allow_integer else abs(a) < 1.0
    if a == 0.0 or not upper_ok:
        rng = "0 < |alpha| <= 1" if allow_integer else "0 < |alpha| < 1"
        raise ModelError(
            f"{name} = {a}: order outside the supported range {rng}; split larger orders into "
            f"an integer power of s (exact) times a fractional one"
        )
    return a


def check_band(w_lo, w_hi) -> tuple[float, float]:
    """``(w_lo, w_hi)`` as floats if ``0 < w_lo < w_hi`` (rad/s); ``ModelError`` otherwise."""
    lo = _finite_float("w_lo", w_lo, "a positive frequency in rad/s")
    hi = _finite_float("w_hi", w_hi, "a positive frequency in rad/s")
    if lo <= 0 or hi <= lo:
        raise ModelError(
            f"band [w_lo, w_hi] = [{lo:g}, {hi:g}] rad/s: need 0 < w_lo < w_hi; e.g. "
            f"[0.1, 1000] for 4 decades"
        )
    return lo, hi


def _check_approx_order(order) -> int:
    try:
        n = int(order)
    except (TypeError, ValueError):
        n = -1
    if n != order or not 1 <= n <= MAX_APPROX_ORDER:
        raise ModelError(
            f"order = {order!r}: expected an integer number of zero/pole pairs in "
            f"[1, {MAX_APPROX_ORDER}]; the thesis used 8"
        )
    return n


# --------------------------------------------------------------------------------------------
# Grünwald-Letnikov (eq. 5.1)
# --------------------------------------------------------------------------------------------
def gl_weights(alpha: float, n: int) -> np.ndarray:
    """The first ``n`` Grünwald-Letnikov weights ``w_j = (-1)^j binom(alpha, j)`` of eq. 5.1.

    Computed by the recursion ``w_0 = 1``, ``w_j = w_{j-1} (1 - (alpha + 1) / j)``, which is
    exact in exact arithmetic and stable in floating point.
    """
    a = _finite_float("alpha", alpha, "a finite order")
    n = int(n)
    if n < 1:
        raise ModelError(f"n = {n}: need at least one Grünwald-Letnikov weight")
    j = np.arange(1, n, dtype=float)
    w = np.empty(n)
    w[0] = 1.0
    w[1:] = np.cumprod(1.0 - (a + 1.0) / j)
    return w


def gl_derivative(samples, alpha: float, h: float, memory: float | None = None) -> np.ndarray:
    """Grünwald-Letnikov fractional derivative (``alpha > 0``) or integral (``alpha < 0``).

    Eq. 5.1 at step ``h``, lower terminal the first sample, error O(h) for smooth ``f``
    (docs/chapter5.md#short-memory-gl-operator).

    Args:
        samples: ``(N,)`` or ``(N, k)`` array sampled every ``h`` (time along axis 0).
        alpha: order, ``|alpha| <= 2`` (0 returns the samples).
        h: sample period, s.
        memory: the short-memory principle (Podlubny): only the last ``memory`` seconds of the
            signal enter the sum; ``None`` keeps the whole history (the exact eq. 5.1 sum).

    Returns:
        An array of the shape of ``samples``.
    """
    a = _finite_float("alpha", alpha, "a finite order")
    if abs(a) > MAX_GL_ORDER:
        raise ModelError(
            f"alpha = {a}: Grünwald-Letnikov order outside the supported range |alpha| <= "
            f"{MAX_GL_ORDER:g}"
        )
    h = _finite_float("h", h, "a positive sample period in s")
    if h <= 0:
        raise ModelError(f"h = {h}: expected a positive sample period in s")
    try:
        f = np.asarray(samples, dtype=float)
    except (TypeError, ValueError):
        raise DataError(
            f"samples: expected a numeric array, got {type(samples).__name__}"
        ) from None
    if f.ndim not in (1, 2) or f.shape[0] < 1:
        raise DataError(f"samples: expected shape (N,) or (N, k), got {f.shape}")
    if not np.all(np.isfinite(f)):
        raise DataError("samples: non-finite value (NaN or inf); clean the signal first")
    n = f.shape[0]
    if memory is None:
        taps = n
    else:
        m = _finite_float("memory", memory, "a positive memory length in s (or None)")
        if m <= 0:
            raise ModelError(f"memory = {m}: expected a positive memory length in s, or None")
        taps = min(n, int(round(m / h)) + 1)
    if a == 0.0:
        return f.copy()
    w = gl_weights(a, taps)
    shape = (taps,) + (1,) * (f.ndim - 1)
    if taps * n > 4_000_000:
        # Long full-memory sums: FFT convolution, truncated to the causal part.
        y = scipy.signal.oaconvolve(f, w.reshape(shape), mode="full", axes=0)[:n]
    else:
        y = scipy.signal.lfilter(w, [1.0], f, axis=0)
    return y * h ** (-a)


# --------------------------------------------------------------------------------------------
# Rational approximations of s^alpha
# --------------------------------------------------------------------------------------------
def oustaloup(alpha: float, w_lo: float, w_hi: float, order: int = 8) -> scipy.signal.ZerosPolesGain:
    """Oustaloup's recursive approximation of ``s^alpha`` over ``[w_lo, w_hi]`` rad/s.

    ``G(s) = K prod_{k=1}^{n} (s + w'_k) / (s + w_k)``, the CRONE placement for any number of
    zero/pole pairs, ``|G| = w_c^alpha`` at ``w_c = sqrt(w_lo w_hi)``; stable and minimum phase
    for either sign of ``alpha`` (docs/chapter5.md#rational-approximations).

    Raises ``ModelError`` unless ``0 < |alpha| < 1``, ``0 < w_lo < w_hi`` and ``order`` is an
    integer in ``[1, MAX_APPROX_ORDER]``.
    """
    a = check_order(alpha)
    lo, hi = check_band(w_lo, w_hi)
    n = _check_approx_order(order)
    k = np.arange(1, n + 1, dtype=float)
    ratio = hi / lo
    zeros = -lo * ratio ** ((k - 0.5 - 0.5 * a) / n)
    poles = -lo * ratio ** ((k - 0.5 + 0.5 * a) / n)
    wc = math.sqrt(lo * hi)
    unit = scipy.signal.ZerosPolesGain(zeros, poles, 1.0)
    gain = wc ** a / abs(frequency_response(unit, np.array([wc]))[0])
    return scipy.signal.ZerosPolesGain(zeros, poles, gain)


def frequency_response(zpk: scipy.signal.ZerosPolesGain, w) -> np.ndarray:
    """``H(j w)`` of a continuous zpk at frequencies ``w`` (rad/s), evaluated factor by factor
    (no polynomial expansion, so it stays accurate for high orders)."""
    s = 1j * np.asarray(w, dtype=float)
    h = np.full(s.shape, complex(zpk.gain))
    for z in np.atleast_1d(zpk.zeros):
        h = h * (s - z)
    for p in np.atleast_1d(zpk.poles):
        h = h / (s - p)
    return h


def _band_grid(lo: float, hi: float, n_points: int) -> np.ndarray:
    return np.logspace(math.log10(lo), math.log10(hi), int(n_points))


def fit_frequency_response(alpha: float, w_lo: float, w_hi: float, order: int = 8, *,
                           n_points: int = 200, method: str = "log") -> scipy.signal.ZerosPolesGain:
    """Least-squares fit of a rational ``H(s)`` of ``order`` zero/pole pairs to ``(j w)^alpha``.

    ``n_points`` log-spaced frequencies span ``[w_lo, w_hi]`` rad/s. ``method="log"`` (default)
    fits zeros, poles and gain on a log scale from Oustaloup's start, stable and minimum phase
    by construction; ``method="levy"``: see ``levy_fit`` (returns only the zpk; may be
    unstable). Details: docs/chapter5.md#rational-approximations.

    Raises ``ModelError`` for an order or band outside the supported range, or if the fit does
    not converge.
    """
    a = check_order(alpha)
    lo, hi = check_band(w_lo, w_hi)
    n = _check_approx_order(order)
    if method == "levy":
        return levy_fit(a, lo, hi, n, n_points=n_points)[0]
    if method != "log":
        raise ModelError(f"method = {method!r}: expected 'log' or 'levy'")
    w = _band_grid(lo, hi, n_points)
    s = 1j * w
    target = a * np.log(s)
    start = oustaloup(a, lo, hi, n)
    theta0 = np.concatenate([[math.log(start.gain)], np.log(-start.zeros), np.log(-start.poles)])

    def split(theta):
        return theta[0], np.exp(theta[1:n + 1]), np.exp(theta[n + 1:])

    def residual(theta):
        log_k, zw, pw = split(theta)
        r = (log_k + np.log(s[:, None] + zw[None, :]).sum(axis=1)
             - np.log(s[:, None] + pw[None, :]).sum(axis=1) - target)
        return np.concatenate([r.real, r.imag])

    def jacobian(theta):
        _, zw, pw = split(theta)
        jz = zw[None, :] / (s[:, None] + zw[None, :])
        jp = -pw[None, :] / (s[:, None] + pw[None, :])
        j = np.concatenate([np.ones((w.size, 1), dtype=complex), jz, jp], axis=1)
        return np.concatenate([j.real, j.imag], axis=0)

    # Zeros and poles stay within 3 decades of the band (beyond, a pair barely matters and an
    # unbounded step can overflow exp when alpha nears +-1 and pairs almost cancel).
    lo_b, hi_b = math.log(lo) - 3 * math.log(10), math.log(hi) + 3 * math.log(10)
    lower = np.concatenate([[-np.inf], np.full(2 * n, lo_b)])
    upper = np.concatenate([[np.inf], np.full(2 * n, hi_b)])
    theta0 = np.clip(theta0, lower + 1e-9, upper - 1e-9)
    result = scipy.optimize.least_squares(residual, theta0, jac=jacobian, method="trf",
                                          bounds=(lower, upper), xtol=1e-12, ftol=1e-12,
                                          gtol=1e-12, max_nfev=2000)
    if not result.success or not np.all(np.isfinite(result.x)):
        raise ModelError(
            f"fit_frequency_response(alpha={a}, [{lo:g}, {hi:g}] rad/s, order {n}): the "
            f"least-squares fit did not converge ({result.message}); try Oustaloup or another "
            f"order"
        )
    log_k, zw, pw = split(result.x)
    return scipy.signal.ZerosPolesGain(-zw, -pw, math.exp(log_k))


def levy_fit(alpha: float, w_lo: float, w_hi: float, order: int = 8, *, n_points: int = 200):
    """``invfreqs``' equation-error fit (Levy 1959): ``min sum |B(jw) - (jw)^alpha A(jw)|^2``.

    ``B`` and ``A`` are polynomials of degree ``order`` (``A`` monic) in ``s / w_c``, ``w_c =
    sqrt(w_lo w_hi)`` (the frequency is normalised to make it as well conditioned as it gets).
    Returns ``(zpk, info)`` with ``info = {"condition": cond of the least-squares matrix,
    "stable": all poles in the open left half-plane, "minimum_phase": same for the zeros}``.
    This is the linear first step of MATLAB's ``invfreqs``; it is here for comparison only.
    """
    a = check_order(alpha)
    lo, hi = check_band(w_lo, w_hi)
    n = _check_approx_order(order)
    wc = math.sqrt(lo * hi)
    w = _band_grid(lo, hi, n_points)
    s = 1j * w / wc
    h = (1j * w) ** a
    powers = s[:, None] ** np.arange(n + 1)[None, :]
    # Unknowns: b_0..b_n, a_0..a_{n-1}; a_n = 1.  B(s) - h A(s) = 0  ->  [P, -h P'] x = h s^n.
    m = np.concatenate([powers, -h[:, None] * powers[:, :n]], axis=1)
    rhs = h * powers[:, n]
    mr = np.concatenate([m.real, m.imag], axis=0)
    rr = np.concatenate([rhs.real, rhs.imag])
    x, *_ = np.linalg.lstsq(mr, rr, rcond=None)
    b = x[:n + 1][::-1]
    den = np.concatenate([[1.0], x[n + 1:][::-1]])
    zeros = np.roots(b) * wc
    poles = np.roots(den) * wc
    # B(s/wc) / A(s/wc) = b_n prod(s/wc - z') / prod(s/wc - p') = b_n prod(s - z) / prod(s - p)
    # (both of degree n, A monic), so the gain is b_n.
    gain = b[0]
    zpk = scipy.signal.ZerosPolesGain(zeros, poles, gain)
    info = {
        "condition": float(np.linalg.cond(mr)),
        "stable": bool(np.all(poles.real < 0)),
        "minimum_phase": bool(np.all(zeros.real < 0)),
    }
    return zpk, info


# --------------------------------------------------------------------------------------------
# Errors against the exact operator
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ApproximationError:
    """How far an approximation of ``s^alpha`` is from ``(j w)^alpha`` inside its band.

    Attributes:
        max_magnitude_db: largest |magnitude error|, dB.
        max_phase_deg: largest |phase error|, degrees.
        slope_db_per_decade: least-squares slope of the magnitude over log10 w (ideal
            20 alpha).
        mean_phase_deg: mean phase (ideal 90 alpha).
        w_lo, w_hi: the band the errors were measured over, rad/s.
    """

    max_magnitude_db: float
    max_phase_deg: float
    slope_db_per_decade: float
    mean_phase_deg: float
    w_lo: float
    w_hi: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def approximation_error(response_fn, alpha: float, w_lo: float, w_hi: float, *,
                        n_points: int = 400) -> ApproximationError:
    """Errors of an approximation against ``(j w)^alpha`` over ``[w_lo, w_hi]`` rad/s.

    ``response_fn`` is a continuous ``ZerosPolesGain`` or a callable ``w -> H(j w)`` (e.g.
    ``discrete_frequency_response`` of a discretised filter).
    """
    a = _finite_float("alpha", alpha, "a finite order")
    lo, hi = check_band(w_lo, w_hi)
    w = _band_grid(lo, hi, n_points)
    if isinstance(response_fn, scipy.signal.ZerosPolesGain):
        h = frequency_response(response_fn, w)
    else:
        h = np.asarray(response_fn(w), dtype=complex)
    mag_db = 20.0 * np.log10(np.abs(h))
    phase_deg = np.degrees(np.unwrap(np.angle(h)))
    # Unwrap can land a multiple of 360 away from the ideal band; bring the mean next to it.
    ideal_phase = 90.0 * a
    phase_deg -= 360.0 * np.round((phase_deg.mean() - ideal_phase) / 360.0)
    ideal_db = 20.0 * a * np.log10(w)
    slope = float(np.polyfit(np.log10(w), mag_db, 1)[0])
    return ApproximationError(
        max_magnitude_db=float(np.max(np.abs(mag_db - ideal_db))),
        max_phase_deg=float(np.max(np.abs(phase_deg - ideal_phase))),
        slope_db_per_decade=slope,
        mean_phase_deg=float(phase_deg.mean()),
        w_lo=lo,
        w_hi=hi,
    )


@dataclasses.dataclass(frozen=True)
class Approximation:
    """A checked rational approximation of ``s^alpha``.

    Attributes:
        alpha: the order approximated.
        method: ``"oustaloup"`` or ``"fit"``.
        zpk: the continuous approximation.
        error: its errors over the band of interest (``ApproximationError``).
    """

    alpha: float
    method: str
    zpk: scipy.signal.ZerosPolesGain
    error: ApproximationError


#: Default refusal thresholds of ``approximate``: dB and degrees over the band of interest.
DEFAULT_MAX_MAGNITUDE_DB = 1.5
DEFAULT_MAX_PHASE_DEG = 6.0


#: Oustaloup's filter band extends this many decades beyond the band of interest on each side
#: (its phase is off by up to ``45 |alpha|`` degrees at its own band edges; one decade of margin
#: brings that under 5 degrees at order 8, measured in tests/control/test_fractional.py).
OUSTALOUP_MARGIN_DECADES = 1.0


def approximate(alpha: float, w_lo: float, w_hi: float, order: int = 8, *,
                method: str = "oustaloup", max_magnitude_db: float = DEFAULT_MAX_MAGNITUDE_DB,
                max_phase_deg: float = DEFAULT_MAX_PHASE_DEG,
                margin_decades: float = OUSTALOUP_MARGIN_DECADES) -> Approximation:
    """Build an approximation of ``s^alpha`` on ``[w_lo, w_hi]`` and refuse it if it is poor.

    ``method`` is ``"oustaloup"`` (its filter band widened by ``margin_decades`` on each side
    of the band of interest) or ``"fit"`` (``fit_frequency_response``, method "log", fitted
    over the band of interest itself). The errors are measured over ``[w_lo, w_hi]``; if the
    magnitude error exceeds ``max_magnitude_db`` or the phase error ``max_phase_deg``,
    ``ModelError`` reports both and suggests a higher order or a narrower band.
    """
    w_lo, w_hi = check_band(w_lo, w_hi)
    if method == "oustaloup":
        widen = 10.0 ** _finite_float("margin_decades", margin_decades, "a number of decades")
        zpk = oustaloup(alpha, w_lo / widen, w_hi * widen, order)
    elif method == "fit":
        zpk = fit_frequency_response(alpha, w_lo, w_hi, order)
    else:
        raise ModelError(f"method = {method!r}: expected 'oustaloup' or 'fit'")
    err = approximation_error(zpk, alpha, w_lo, w_hi)
    if err.max_magnitude_db > max_magnitude_db or err.max_phase_deg > max_phase_deg:
        raise ModelError(
            f"{method} approximation of s^{float(alpha):g} on [{float(w_lo):g}, "
            f"{float(w_hi):g}] rad/s with order {order} is poor: magnitude error "
            f"{err.max_magnitude_db:.2f} dB (limit {max_magnitude_db:g}), phase error "
            f"{err.max_phase_deg:.2f} deg (limit {max_phase_deg:g}); raise the order or "
            f"narrow the band"
        )
    return Approximation(float(alpha), method, zpk, err)


# --------------------------------------------------------------------------------------------
# Discretisation and realisations
# --------------------------------------------------------------------------------------------
def tustin(zpk: scipy.signal.ZerosPolesGain, dt: float, *, prewarp: float | None = None):
    """Bilinear (Tustin) transform of a continuous zpk, sample period ``dt`` (s).

    ``s = c (z - 1) / (z + 1)`` with ``c = 2 / dt``, or ``c = w_p / tan(w_p dt / 2)`` when
    prewarped at ``w_p`` rad/s (then the discrete response equals the continuous one exactly at
    ``w_p``; useful when a band edge approaches the Nyquist frequency ``pi / dt``). Each finite
    root ``r`` maps to ``(c + r) / (c - r)``; a strictly proper zpk gets zeros at ``z = -1``
    for its excess poles. Returns a discrete ``ZerosPolesGain`` (``dt`` set).
    """
    dt = _finite_float("dt", dt, "a positive sample period in s")
    if dt <= 0:
        raise ModelError(f"dt = {dt}: expected a positive sample period in s")
    if prewarp is None:
        c = 2.0 / dt
    else:
        wp = _finite_float("prewarp", prewarp, "a positive frequency in rad/s")
        if not 0 < wp < math.pi / dt:
            raise ModelError(
                f"prewarp = {wp:g} rad/s: must lie in (0, pi / dt) = (0, {math.pi / dt:g})"
            )
        c = wp / math.tan(wp * dt / 2.0)
    zeros = np.atleast_1d(np.asarray(zpk.zeros, dtype=complex))
    poles = np.atleast_1d(np.asarray(zpk.poles, dtype=complex))
    if zeros.size > poles.size:
        raise ModelError(
            f"tustin: improper transfer function ({zeros.size} zeros, {poles.size} poles); "
            f"band-limit it first"
        )
    if np.any(np.isclose(poles, c)) or np.any(np.isclose(zeros, c)):
        raise ModelError("tustin: a root sits at s = 2/dt, which the bilinear map sends to infinity")
    zd = (c + zeros) / (c - zeros)
    pd = (c + poles) / (c - poles)
    gain = complex(zpk.gain) * np.prod(c - zeros) / np.prod(c - poles)
    zd = np.concatenate([zd, -np.ones(poles.size - zeros.size)])
    gain = gain.real if abs(gain.imag) <= 1e-9 * abs(gain) else gain
    zd = _real_if_close(zd)
    pd = _real_if_close(pd)
    return scipy.signal.ZerosPolesGain(zd, pd, float(np.real(gain)), dt=dt)


def _real_if_close(x: np.ndarray) -> np.ndarray:
    if np.all(np.abs(np.imag(x)) <= 1e-12 * np.maximum(1.0, np.abs(x))):
        return np.real(x).astype(float)
    return x


@dataclasses.dataclass(frozen=True)
class DiscreteStateSpace:
    """``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``; ``dt`` s (None: continuous,
    ``xdot = A x + B u``)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | None

    @property
    def n_states(self) -> int:
        return self.A.shape[0]


def zpk_to_cascade(zpk: scipy.signal.ZerosPolesGain) -> DiscreteStateSpace:
    """A SISO zpk with as many (real) zeros as poles as a cascade of first-order sections.

    Continuous (``x = s``) or discrete (``zpk.dt`` set). ``A`` is lower triangular with the poles
    on its diagonal: exact poles and good conditioning whatever their spread
    (docs/chapter5.md#discretisation-and-realisation).
    """
    zeros = np.atleast_1d(np.asarray(zpk.zeros))
    poles = np.atleast_1d(np.asarray(zpk.poles))
    if np.iscomplexobj(zeros) or np.iscomplexobj(poles):
        raise ModelError("zpk_to_cascade: complex zeros or poles; only real sections are supported")
    zeros = zeros.astype(float)
    poles = poles.astype(float)
    dt = getattr(zpk, "dt", None)
    n = poles.size
    if zeros.size != n:
        raise ModelError(
            f"zpk_to_cascade: {zeros.size} zeros and {n} poles; a biproper transfer function "
            f"(equal numbers) is expected"
        )
    gain = float(zpk.gain)
    if n == 0:
        return DiscreteStateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)),
                                  np.array([[gain]]), dt)
    zeros, poles = _pair_roots(zeros, poles)
    g = np.full(n, abs(gain) ** (1.0 / n))
    g[0] *= math.copysign(1.0, gain)
    residue = g * (poles - zeros)
    b = np.sqrt(np.abs(residue))
    b[b == 0.0] = 1.0
    c = residue / b
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    C = np.zeros((1, n))
    # Section k input u_k = y_{k-1}; y_k = c_k xi_k + g_k u_k.
    # Track u_k as a row vector over the states (coef) plus a feedthrough from the input (dcoef).
    coef = np.zeros(n)
    dcoef = 1.0
    for k in range(n):
        A[k, :] = b[k] * coef
        A[k, k] += poles[k]
        B[k, 0] = b[k] * dcoef
        coef = g[k] * coef
        coef[k] += c[k]
        dcoef = g[k] * dcoef
    C[0, :] = coef
    D = np.array([[dcoef]])
    return DiscreteStateSpace(A, B, C, D, dt)


def _pair_roots(zeros: np.ndarray, poles: np.ndarray):
    """Sort both by magnitude so neighbouring zeros and poles share a section."""
    return zeros[np.argsort(np.abs(zeros))], poles[np.argsort(np.abs(poles))]


def ApproximationSystem(zpk: scipy.signal.ZerosPolesGain, time_period: float | None = None, *,
                        prewarp: float | None = None) -> LinearSystem:
    """A Drake ``LinearSystem`` (one input, one output) realising an approximation of
    ``s^alpha``.

    ``time_period=None`` gives the continuous system ``xdot = A x + B u``; a positive
    ``time_period`` (s) gives the Tustin-discretised one (``tustin``, optionally prewarped),
    ``x[k+1] = A x[k] + B u[k]``. Both are first-order cascades (``zpk_to_cascade``) and have
    direct feedthrough (``D != 0``), as ``s^alpha`` approximations do.
    """
    if time_period is None:
        ss = zpk_to_cascade(zpk)
        return LinearSystem(ss.A, ss.B, ss.C, ss.D)
    ss = zpk_to_cascade(tustin(zpk, time_period, prewarp=prewarp))
    return LinearSystem(ss.A, ss.B, ss.C, ss.D, time_period)


def gl_fir_state_space(alpha: float, dt: float, taps: int) -> DiscreteStateSpace:
    """The short-memory Grünwald-Letnikov operator as a discrete FIR state space.

    ``y[k] = dt^-alpha sum_{j=0}^{taps-1} w_j u[k-j]`` (eq. 5.1 at step ``dt`` with a memory of
    ``taps - 1`` samples), realised by a shift register of the last ``taps - 1`` inputs.
    """
    a = _finite_float("alpha", alpha, "a finite order")
    if a == 0 or abs(a) > MAX_GL_ORDER:
        raise ModelError(f"alpha = {a}: Grünwald-Letnikov order must satisfy 0 < |alpha| <= 2")
    dt = _finite_float("dt", dt, "a positive sample period in s")
    if dt <= 0:
        raise ModelError(f"dt = {dt}: expected a positive sample period in s")
    taps = int(taps)
    if taps < 2:
        raise ModelError(f"taps = {taps}: a Grünwald-Letnikov filter needs at least 2 taps")
    w = gl_weights(a, taps) * dt ** (-a)
    m = taps - 1
    A = np.eye(m, k=-1)
    B = np.zeros((m, 1))
    B[0, 0] = 1.0
    C = w[1:].reshape(1, m)
    D = np.array([[w[0]]])
    return DiscreteStateSpace(A, B, C, D, dt)


def discrete_frequency_response(ss: DiscreteStateSpace, w) -> np.ndarray:
    """``H(e^{j w dt})`` of a SISO discrete state space at ``w`` rad/s (``C (zI - A)^-1 B +
    D``)."""
    if ss.dt is None:
        raise ModelError("discrete_frequency_response: the state space is continuous (dt None)")
    w = np.asarray(w, dtype=float)
    z = np.exp(1j * w * ss.dt)
    n = ss.n_states
    out = np.empty(w.shape, dtype=complex)
    eye = np.eye(n)
    for i, zi in enumerate(z.flat):
        if n:
            x = np.linalg.solve(zi * eye - ss.A, ss.B[:, 0])
            out.flat[i] = ss.C[0] @ x + ss.D[0, 0]
        else:
            out.flat[i] = ss.D[0, 0]
    return out
