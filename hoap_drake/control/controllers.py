"""MIMO PID and PI^lambda D^mu controllers (thesis eq. 5.17) as discrete state-space systems.

``u = Kp e + Ki I^lambda e + Kd D^mu e`` (N m) per joint error ``e = q_ref - q`` (rad), 3 x 3
gain matrices, each error channel through the same SISO operators (``lambda = mu = 1``: the
integer-order PID; fractional orders via ``hoap_drake.control.fractional``, Tustin at the
controller's period).

- ``ApproximationConfig``, ``FopidGains``; ``controller_state_space``, ``sampled_form``,
  ``incremental_form``.
- ``FractionalPidController`` (Drake ``LinearSystem``; ports ``reference``, ``state`` ->
  ``torque``), sampled and held, no direct feedthrough; ``PyFractionalPidController``, the
  same in Python.

We read mu > 0 (the thesis' 0.432). No ``from __future__ import annotations`` (YAML loading).

Derivations and findings: docs/chapter5.md#controllers
"""

import dataclasses
import functools
import math
import typing

import numpy as np
import scipy.signal
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import AffineSystem, LinearSystem, Multiplexer

from hoap_drake.control import fractional as fr
from hoap_drake.errors import ModelError

__all__ = [
    "ApproximationConfig",
    "FopidGains",
    "check_gain_matrix",
    "check_controller_order",
    "rational_approximation",
    "operator_state_space",
    "controller_state_space",
    "incremental_form",
    "sampled_form",
    "error_input_matrix",
    "FractionalPidController",
    "MimoPidController",
    "PyFractionalPidController",
    "AddFractionalPidController",
]

APPROXIMATION_METHODS = ("oustaloup", "fit", "gl")


@dataclasses.dataclass
class ApproximationConfig:
    """How the fractional operators of a PI^lambda D^mu are made rational and discrete.

    Attributes:
      method: ``oustaloup`` (Oustaloup's filter, band widened by ``margin_decades``), ``fit``
        (least-squares fit of the frequency response over the band, the thesis' ``invfreqs``
        approach) or ``gl`` (short-memory Grünwald-Letnikov FIR of ``gl_taps`` taps).
      w_lo, w_hi: the band of interest, rad/s. ``w_hi`` is also the corner of the integer-order
        PID's band-limited derivative.
      order: zero/pole pairs of a rational approximation (the thesis: 8).
      gl_taps: taps of the Grünwald-Letnikov FIR.
      margin_decades: Oustaloup's band extends this far beyond ``[w_lo, w_hi]``.
      max_magnitude_db, max_phase_deg: refuse a rational approximation whose continuous error
        over the band exceeds these.
      prewarp: Tustin prewarping frequency, rad/s, or null for plain Tustin (the default; see
        docs/chapter5.md#tustin-prewarping).
    """

    method: str = "fit"
    w_lo: float = 0.1
    w_hi: float = 1000.0
    order: int = 8
    gl_taps: int = 64
    margin_decades: float = fr.OUSTALOUP_MARGIN_DECADES
    max_magnitude_db: float = fr.DEFAULT_MAX_MAGNITUDE_DB
    max_phase_deg: float = fr.DEFAULT_MAX_PHASE_DEG
    prewarp: typing.Optional[float] = None

    def validate(self, where: str = "approximation") -> None:
        """ModelError naming ``where`` if a field is out of range."""
        if self.method not in APPROXIMATION_METHODS:
            raise ModelError(f"{where}.method: {self.method!r} is not one of "
                             f"{', '.join(APPROXIMATION_METHODS)}")
        try:
            fr.check_band(self.w_lo, self.w_hi)
        except ModelError as e:
            raise ModelError(f"{where}: {e}") from None
        if not isinstance(self.order, int) or not 1 <= self.order <= fr.MAX_APPROX_ORDER:
            raise ModelError(f"{where}.order: expected an integer in [1, {fr.MAX_APPROX_ORDER}], "
                             f"got {self.order!r}")
        if not isinstance(self.gl_taps, int) or self.gl_taps < 2:
            raise ModelError(f"{where}.gl_taps: expected an integer >= 2, got {self.gl_taps!r}")
        if not self.max_magnitude_db > 0 or not self.max_phase_deg > 0:
            raise ModelError(f"{where}: max_magnitude_db and max_phase_deg must be positive")

    def key(self) -> tuple:
        return dataclasses.astuple(self)


# --------------------------------------------------------------------------------------------
# Gains
# --------------------------------------------------------------------------------------------
def check_gain_matrix(name: str, value, n: int | None = None) -> np.ndarray:
    """``value`` as a finite ``(n, n)`` float array (``n`` from the value if None), or
    ModelError naming ``name`` and the shape found."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name}: expected a square matrix of numbers, got {value!r}") from None
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] < 1:
        want = f"({n}, {n})" if n else "(n, n)"
        raise ModelError(f"{name}: gain matrix of shape {arr.shape}, expected {want}; give one "
                         f"row per joint, one column per joint error")
    if n is not None and arr.shape != (n, n):
        raise ModelError(f"{name}: gain matrix of shape {arr.shape}, expected ({n}, {n}) to match "
                         f"the other gains")
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"{name}: non-finite gain (NaN or inf)")
    return arr


def check_controller_order(name: str, value) -> float:
    """A PI^lambda D^mu order: ``0 < value <= 1`` (1 is the integer-order term)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not math.isfinite(v) or not 0.0 < v <= 1.0:
        raise ModelError(f"{name} = {value!r}: order outside the supported range (0, 1]; "
                         f"1 gives the integer-order PID term")
    return v


@dataclasses.dataclass(frozen=True, eq=False)
class FopidGains:
    """Gains of a MIMO PI^lambda D^mu (eq. 5.17): ``u = Kp e + Ki I^lambda e + Kd D^mu e``.

    Attributes:
      kp: (n, n) proportional gains, N m / rad.
      ki: (n, n) integral gains, N m / (rad s^lambda).
      kd: (n, n) derivative gains, N m s^mu / rad.
      lam: integral order lambda in (0, 1] (1: the PID's integrator).
      mu: derivative order mu in (0, 1] (1: the PID's derivative).
    """

    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    lam: float = 1.0
    mu: float = 1.0

    def __post_init__(self):
        kp = check_gain_matrix("kp", self.kp)
        n = kp.shape[0]
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "ki", check_gain_matrix("ki", self.ki, n))
        object.__setattr__(self, "kd", check_gain_matrix("kd", self.kd, n))
        object.__setattr__(self, "lam", check_controller_order("lambda", self.lam))
        object.__setattr__(self, "mu", check_controller_order("mu", self.mu))

    @classmethod
    def pid(cls, kp, ki, kd) -> "FopidGains":
        """The integer-order MIMO PID (lambda = mu = 1)."""
        return cls(kp, ki, kd, 1.0, 1.0)

    @property
    def n(self) -> int:
        return self.kp.shape[0]

    @property
    def is_integer_order(self) -> bool:
        return self.lam == 1.0 and self.mu == 1.0

    def as_dict(self) -> dict:
        return {"kp": self.kp.tolist(), "ki": self.ki.tolist(), "kd": self.kd.tolist(),
                "lambda": self.lam, "mu": self.mu}

    @classmethod
    def from_dict(cls, d: dict) -> "FopidGains":
        return cls(d["kp"], d["ki"], d["kd"], d.get("lambda", 1.0), d.get("mu", 1.0))


# --------------------------------------------------------------------------------------------
# State spaces
# --------------------------------------------------------------------------------------------
def _integer_operator_zpk(alpha: float, w_hi: float) -> scipy.signal.ZerosPolesGain:
    if alpha == -1.0:
        return scipy.signal.ZerosPolesGain([], [0.0], 1.0)
    if alpha == 1.0:
        return scipy.signal.ZerosPolesGain([0.0], [-w_hi], w_hi)
    raise ModelError(f"alpha = {alpha}: only -1 and 1 are integer operators here")


@functools.lru_cache(maxsize=4096)
def _approximation_cached(alpha: float, method: str, config_key: tuple, checked: bool):
    cfg = ApproximationConfig(*config_key)
    limits = ((cfg.max_magnitude_db, cfg.max_phase_deg) if checked else (math.inf, math.inf))
    return fr.approximate(alpha, cfg.w_lo, cfg.w_hi, cfg.order, method=method,
                          max_magnitude_db=limits[0], max_phase_deg=limits[1],
                          margin_decades=cfg.margin_decades)


def rational_approximation(alpha: float, approximation: ApproximationConfig,
                           method: str | None = None, *, checked: bool = True) -> fr.Approximation:
    """The (cached) continuous approximation of ``s^alpha`` with ``approximation``'s band and
    order, by ``method`` (default: the config's; ``oustaloup`` or ``fit``). ``checked=False``
    skips the refusal thresholds (for reports and plots of poor approximations)."""
    return _approximation_cached(float(alpha), method or approximation.method,
                                 approximation.key(), checked)


@functools.lru_cache(maxsize=4096)
def _operator_cached(alpha: float, config_key: tuple, dt: float) -> fr.DiscreteStateSpace:
    cfg = ApproximationConfig(*config_key)
    if abs(alpha) == 1.0:
        zpk = _integer_operator_zpk(alpha, cfg.w_hi)
        return fr.zpk_to_cascade(fr.tustin(zpk, dt, prewarp=cfg.prewarp))
    if cfg.method == "gl":
        return fr.gl_fir_state_space(alpha, dt, cfg.gl_taps)
    approx = _approximation_cached(alpha, cfg.method, config_key, True)
    return fr.zpk_to_cascade(fr.tustin(approx.zpk, dt, prewarp=cfg.prewarp))


def operator_state_space(alpha: float, approximation: ApproximationConfig,
                         dt: float) -> fr.DiscreteStateSpace:
    """The discrete SISO realisation of ``s^alpha`` a controller uses (cached).

    ``alpha = -1``: Tustin integrator (``dt/2 (z + 1)/(z - 1)``); ``alpha = 1``: Tustin of
    ``w_hi s / (s + w_hi)``; fractional ``0 < |alpha| < 1``: the configured approximation.
    """
    approximation.validate()
    if not dt > 0:
        raise ModelError(f"dt = {dt}: the controller period must be positive, s")
    return _operator_cached(float(alpha), approximation.key(), float(dt))


def controller_state_space(gains: FopidGains, approximation: ApproximationConfig,
                           dt: float) -> fr.DiscreteStateSpace:
    """The MIMO controller ``e (n) -> u (n)`` as one discrete state space.

    States: the integral filters of the n channels, then their derivative filters
    (channel-major: ``[zI_1, ..., zI_n, zD_1, ..., zD_n]``). With ``(aI, bI, cI, dI)`` and
    ``(aD, bD, cD, dD)`` the SISO operators: ``A = blkdiag(I_n (x) aI, I_n (x) aD)``,
    ``B = [I_n (x) bI; I_n (x) bD]``, ``C = [Ki (I_n (x) cI), Kd (I_n (x) cD)]``,
    ``D = Kp + dI Ki + dD Kd``.
    """
    n = gains.n
    oi = operator_state_space(-gains.lam, approximation, dt)
    od = operator_state_space(gains.mu, approximation, dt)
    eye = np.eye(n)
    A = _blkdiag(np.kron(eye, oi.A), np.kron(eye, od.A))
    B = np.vstack([np.kron(eye, oi.B), np.kron(eye, od.B)])
    C = np.hstack([gains.ki @ np.kron(eye, oi.C), gains.kd @ np.kron(eye, od.C)])
    D = gains.kp + oi.D[0, 0] * gains.ki + od.D[0, 0] * gains.kd
    return fr.DiscreteStateSpace(A, B, C, D, dt)


def _blkdiag(*blocks) -> np.ndarray:
    rows = sum(b.shape[0] for b in blocks)
    cols = sum(b.shape[1] for b in blocks)
    out = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        out[r:r + b.shape[0], c:c + b.shape[1]] = b
        r += b.shape[0]
        c += b.shape[1]
    return out


def incremental_form(ss: fr.DiscreteStateSpace) -> fr.DiscreteStateSpace:
    """The velocity form: input ``e_k``, output ``du_k = C(z) (e_k - e_{k-1})``.

    An extra state holds ``e_{k-1}``. Summing ``du`` gives back ``C(z) e`` (for zero initial
    states); switching between controllers in this form and summing the active one's ``du``
    never steps the command (Åström and Hägglund's bumpless transfer).
    """
    n_in = ss.B.shape[1]
    nz = ss.n_states
    A = _blkdiag(ss.A, np.zeros((n_in, n_in)))
    A[:nz, nz:] = -ss.B
    B = np.vstack([ss.B, np.eye(n_in)])
    C = np.hstack([ss.C, -ss.D])
    return fr.DiscreteStateSpace(A, B, C, ss.D.copy(), ss.dt)


def sampled_form(ss: fr.DiscreteStateSpace) -> fr.DiscreteStateSpace:
    """``[z; u_held]`` realisation, no direct feedthrough
    (docs/chapter5.md#sampled-data-semantics).

    ``A_s = [[A, 0], [C, 0]]``, ``B_s = [B; D]``, ``C_s = [0, I]``, ``D_s = 0``: after the
    update at ``t_k`` the output is ``C z_k + D e_k``, held until ``t_{k+1}``.
    """
    nz = ss.n_states
    ny = ss.C.shape[0]
    A = _blkdiag(ss.A, np.zeros((ny, ny)))
    A[nz:, :nz] = ss.C
    B = np.vstack([ss.B, ss.D])
    C = np.hstack([np.zeros((ny, nz)), np.eye(ny)])
    return fr.DiscreteStateSpace(A, B, C, np.zeros((ny, ss.B.shape[1])), ss.dt)


def error_input_matrix(n: int) -> np.ndarray:
    """``E`` with ``e = E [q_ref; x]``, ``x = (q1, q1dot, ..., qn, qndot)``: ``(n, 3n)``."""
    E = np.zeros((n, 3 * n))
    E[:, :n] = np.eye(n)
    for i in range(n):
        E[i, n + 2 * i] = -1.0
    return E


# --------------------------------------------------------------------------------------------
# Drake systems
# --------------------------------------------------------------------------------------------
def _ports_doc(n: int) -> str:
    return (f"reference ({n}, rad), state ({2 * n}: rad, rad/s), torque ({n}, N m)")


class FractionalPidController(Diagram):
    """A MIMO PI^lambda D^mu (or PID) as one discrete Drake ``LinearSystem`` (C++ in the loop).

    .. pydrake_system::

        name: FractionalPidController
        input_ports:
        - reference
        - state
        output_ports:
        - torque

    - ``reference`` (n, rad): desired joint angles ``q_ref`` (for the triple pendulum the
      absolute link angles of eq. 5.7-5.12).
    - ``state`` (2n; rad, rad/s): the measured state ``x = (q1, q1dot, ..., qn, qndot)`` in the
      layout of ``TriplePendulumPlant``'s ``state`` output (eq. 5.7-5.12); only the angles are
      used (the derivative acts on the error, as in eq. 5.17).
    - ``torque`` (n, N m): ``u_offset + Kp e + Ki I^lambda e + Kd D^mu e`` with ``e = q_ref -
      q``, sampled at ``time_period`` and held (no direct feedthrough; see
      docs/chapter5.md#sampled-data-semantics). For the triple pendulum this is the generalised
      force of eq. 2.34.

    Inside: a ``Multiplexer`` of the two inputs and an ``AffineSystem`` (a ``LinearSystem``
    when ``u_offset`` is zero) with ``time_period``, in sampled form. ``u_offset`` is the
    operating-point torque ``u0`` of eq. 5.15 (N m, default zero).
    """

    def __init__(self, gains: FopidGains, approximation: ApproximationConfig | None = None,
                 time_period: float = 1e-3, u_offset=None):
        Diagram.__init__(self)
        if not isinstance(gains, FopidGains):
            raise ModelError(f"gains: expected FopidGains, got {type(gains).__name__}")
        approximation = approximation or ApproximationConfig()
        n = gains.n
        self._gains = gains
        self._approximation = approximation
        self._ss = controller_state_space(gains, approximation, time_period)
        sampled = sampled_form(self._ss)
        E = error_input_matrix(n)
        offset = np.zeros(n) if u_offset is None else np.asarray(u_offset, dtype=float)
        if offset.shape != (n,) or not np.all(np.isfinite(offset)):
            raise ModelError(f"u_offset: expected {n} finite torques in N m, got {u_offset!r}")
        builder = DiagramBuilder()
        mux = builder.AddSystem(Multiplexer([n, 2 * n]))
        mux.set_name("mux")
        B = sampled.B @ E
        D = np.zeros((n, 3 * n))
        if np.any(offset):
            law = AffineSystem(sampled.A, B, np.zeros(sampled.n_states), sampled.C, D, offset,
                               time_period)
        else:
            law = LinearSystem(sampled.A, B, sampled.C, D, time_period)
        law.set_name("control_law")
        builder.AddSystem(law)
        builder.Connect(mux.get_output_port(), law.get_input_port())
        builder.ExportInput(mux.get_input_port(0), "reference")
        builder.ExportInput(mux.get_input_port(1), "state")
        builder.ExportOutput(law.get_output_port(), "torque")
        builder.BuildInto(self)
        self.set_name("fractional_pid")
        self._law = law
        self._offset = offset

    def gains(self) -> FopidGains:
        return self._gains

    def state_space(self) -> fr.DiscreteStateSpace:
        """The controller ``e -> u`` (positional form, before ``sampled_form``)."""
        return self._ss

    def SetHeldTorque(self, context, u) -> None:
        """Set the torque held before the first sample (``u_{-1}``), N m, in ``context`` (this
        diagram's context or a root context)."""
        ctx = self._law.GetMyMutableContextFromRoot(context)
        x = ctx.get_mutable_discrete_state(0).CopyToVector()
        x[self._ss.n_states:] = np.asarray(u, dtype=float) - self._offset
        ctx.SetDiscreteState(0, x)


def MimoPidController(kp, ki, kd, approximation: ApproximationConfig | None = None,
                      time_period: float = 1e-3, u_offset=None) -> FractionalPidController:
    """The integer-order MIMO PID (lambda = mu = 1) as a ``FractionalPidController``."""
    return FractionalPidController(FopidGains.pid(kp, ki, kd), approximation, time_period,
                                   u_offset)


def AddFractionalPidController(builder: DiagramBuilder, gains: FopidGains,
                               approximation: ApproximationConfig | None = None,
                               time_period: float = 1e-3, u_offset=None,
                               name: str = "fractional_pid") -> FractionalPidController:
    """Add a ``FractionalPidController`` named ``name`` to ``builder`` and return it."""
    system = builder.AddSystem(FractionalPidController(gains, approximation, time_period,
                                                       u_offset))
    system.set_name(name)
    return system


class PyFractionalPidController(LeafSystem):
    """The same controller as ``FractionalPidController`` written as a Python LeafSystem.

    Same ports, units and sampled semantics (periodic discrete update ``s <- A s + B [q_ref;
    x]``, output ``C s + u_offset``). It exists to measure what a Python controller costs per
    step against the C++ ``LinearSystem`` (``hoap_drake.bench.control``) and to check the two
    agree (tests/control/test_controllers.py).
    """

    def __init__(self, gains: FopidGains, approximation: ApproximationConfig | None = None,
                 time_period: float = 1e-3, u_offset=None):
        LeafSystem.__init__(self)
        approximation = approximation or ApproximationConfig()
        n = gains.n
        ss = controller_state_space(gains, approximation, time_period)
        sampled = sampled_form(ss)
        self._A = sampled.A
        self._B = sampled.B @ error_input_matrix(n)
        self._nz = ss.n_states
        self._offset = np.zeros(n) if u_offset is None else np.asarray(u_offset, dtype=float)
        self._n = n
        self.DeclareVectorInputPort("reference", n)
        self.DeclareVectorInputPort("state", 2 * n)
        self._xd = self.DeclareDiscreteState(sampled.n_states)
        self.DeclarePeriodicDiscreteUpdateEvent(time_period, 0.0, self._update)
        self.DeclareVectorOutputPort("torque", BasicVector(n), self._output,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._xd).get_value()
        inp = np.concatenate([self.get_input_port(0).Eval(context),
                              self.get_input_port(1).Eval(context)])
        discrete_state.get_mutable_vector(self._xd).set_value(self._A @ s + self._B @ inp)

    def _output(self, context, output):
        s = context.get_discrete_state(self._xd).get_value()
        output.SetFromVector(s[self._nz:] + self._offset)
