"""The robot's stand-up trajectory and its PD simulation, vectorised over a DE population.

Thesis 3.4.2, algorithm 2 steps 6-10: ``standup_spline`` (seated -> via point -> standing,
``StandupTiming``), ``simulate_pd`` (the triple pendulum under PD, ``PdGains``, batched) ->
``SimulatedMotion`` with its ZMP (eq. 2.55) and torques (eq. 2.34); ``simulate_with_drake``
checks it against Drake's own simulation; ``pd_static_equilibrium``, ``inverse_dynamics``.

Derivations and findings: docs/chapter3.md#stand-up-simulation
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.demos.chain import chain_torques, chain_zmp
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, TriplePendulumParams

__all__ = [
    "DEFAULT_KP",
    "DEFAULT_KD",
    "StandupTiming",
    "PdGains",
    "SimulatedMotion",
    "standup_spline",
    "pd_static_equilibrium",
    "simulate_pd",
    "simulate_with_drake",
]

DEFAULT_KP = (100.0, 100.0, 50.0)
DEFAULT_KD = (5.0, 5.0, 5.0)


@dataclasses.dataclass(frozen=True)
class StandupTiming:
    """Timing of a stand-up: spline knots, horizon, integration step, output period (s).

    ``t_via`` the via-point time, ``t_rise`` the end of the spline (standing reached),
    ``t_end`` the end of the simulation (standing held), ``dt`` the RK4 step and
    ``output_every`` steps between output samples. Knot times must be multiples of ``dt``.
    """

    t_via: float = 1.0
    t_rise: float = 2.0
    t_end: float = 3.0
    dt: float = 0.005
    output_every: int = 2

    def __post_init__(self):
        for name in ("t_via", "t_rise", "t_end", "dt"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"StandupTiming.{name}: expected a positive time in s, got {v!r}")
        if not self.t_via < self.t_rise <= self.t_end:
            raise ConfigError(
                f"StandupTiming: need 0 < t_via < t_rise <= t_end, got {self.t_via}, "
                f"{self.t_rise}, {self.t_end}"
            )
        if int(self.output_every) < 1:
            raise ConfigError("StandupTiming.output_every: expected a positive step count")
        for name in ("t_via", "t_rise", "t_end"):
            ratio = getattr(self, name) / self.dt
            if abs(ratio - round(ratio)) > 1e-9:
                raise ConfigError(
                    f"StandupTiming.{name} = {getattr(self, name)} s is not a multiple of dt = "
                    f"{self.dt} s; pick knot times on the integration grid"
                )
        steps = round(self.t_end / self.dt)
        if steps % int(self.output_every):
            raise ConfigError(
                f"StandupTiming: {steps} steps are not a multiple of output_every = "
                f"{self.output_every}"
            )

    @property
    def steps(self) -> int:
        return int(round(self.t_end / self.dt))

    @property
    def sample_period(self) -> float:
        return self.dt * int(self.output_every)

    @property
    def sample_times(self) -> np.ndarray:
        n = self.steps // int(self.output_every)
        return np.arange(n + 1) * self.sample_period


@dataclasses.dataclass(frozen=True)
class PdGains:
    """Diagonal PD gains on the absolute link angles: kp (N m/rad), kd (N m s/rad)."""

    kp: tuple[float, float, float] = DEFAULT_KP
    kd: tuple[float, float, float] = DEFAULT_KD

    def __post_init__(self):
        for name in ("kp", "kd"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise ConfigError(
                    f"PdGains.{name}: expected three positive gains, got {getattr(self, name)!r}"
                )
            object.__setattr__(self, name, tuple(float(v) for v in arr))


@dataclasses.dataclass
class SimulatedMotion:
    """A batch of simulated stand-ups, sampled every ``timing.sample_period``.

    Arrays have shape ``(S, K, 3)`` (``zmp``: ``(S, K)``): ``q, qd, qdd`` (rad, rad/s,
    rad/s^2), the desired ``q_des`` and ``qd_des``, the PD torque ``tau`` (N m, eq. 2.34
    reading; equal to the inverse dynamics of the simulated motion) and ``zmp`` (m from the
    ankle). ``t`` is ``(K,)``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    tau: np.ndarray
    zmp: np.ndarray


def _as_postures(name: str, value, count: int | None = None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise DataError(f"{name}: expected shape (3,) or (S, 3) in rad, got {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{name}: non-finite angle; pass finite link angles in rad")
    if count is not None and arr.shape[0] not in (1, count):
        raise DataError(f"{name}: expected 1 or {count} rows, got {arr.shape[0]}")
    return arr


def standup_spline(q_seated, q_via, q_standing, timing: StandupTiming, t) -> tuple[np.ndarray, np.ndarray]:
    """Desired angles and velocities ``(S, len(t), 3)`` of the clamped 3-knot spline + hold.

    ``q_seated``, ``q_via``, ``q_standing``: ``(3,)`` or ``(S, 3)`` absolute link angles, rad.
    """
    qv = _as_postures("q_via", q_via)
    s = qv.shape[0]
    q0 = np.broadcast_to(_as_postures("q_seated", q_seated, s), (s, 3))
    qf = np.broadcast_to(_as_postures("q_standing", q_standing, s), (s, 3))
    qm = np.broadcast_to(qv, (s, 3))
    t = np.asarray(t, dtype=float).reshape(-1)
    h1 = timing.t_via
    h2 = timing.t_rise - timing.t_via
    vm = (6.0 * (qf - qm) / h2**2 + 6.0 * (qm - q0) / h1**2) / (4.0 / h1 + 4.0 / h2)
    q = np.empty((s, t.size, 3))
    qd = np.empty((s, t.size, 3))
    first = t < h1
    second = (t >= h1) & (t < timing.t_rise)
    hold = t >= timing.t_rise
    for mask, pa, va, pb, vb, start, h in (
        (first, q0, 0.0 * q0, qm, vm, 0.0, h1),
        (second, qm, vm, qf, 0.0 * qf, h1, h2),
    ):
        if not np.any(mask):
            continue
        u = ((t[mask] - start) / h)[None, :, None]
        h00 = 2 * u**3 - 3 * u**2 + 1
        h10 = u**3 - 2 * u**2 + u
        h01 = -2 * u**3 + 3 * u**2
        h11 = u**3 - u**2
        d00 = (6 * u**2 - 6 * u) / h
        d10 = (3 * u**2 - 4 * u + 1)
        d01 = (-6 * u**2 + 6 * u) / h
        d11 = (3 * u**2 - 2 * u)
        pa_, va_, pb_, vb_ = (x[:, None, :] for x in (pa, va, pb, vb))
        q[:, mask] = h00 * pa_ + h10 * h * va_ + h01 * pb_ + h11 * h * vb_
        qd[:, mask] = d00 * pa_ + d10 * va_ + d01 * pb_ + d11 * vb_
    q[:, hold] = qf[:, None, :]
    qd[:, hold] = 0.0
    return q, qd


def _params_arrays(params: TriplePendulumParams):
    if not isinstance(params, TriplePendulumParams):
        raise ConfigError(f"params: expected a TriplePendulumParams, got {type(params).__name__}")
    l = np.asarray(params.lengths, dtype=float)
    m = np.asarray(params.masses, dtype=float)
    M = np.cumsum(m[::-1])[::-1]
    K = np.array([[M[max(i, j)] * l[i] * l[j] for j in range(3)] for i in range(3)])
    return l, m, M, K, float(params.gravity)


def _make_accel(params: TriplePendulumParams):
    """Closed-form ``qdd = H^-1 (tau - C qd - G)`` over a population, arrays (S, 3)."""
    l, _, M, K, g = _params_arrays(params)
    k11, k22, k33 = K[0, 0], K[1, 1], K[2, 2]
    k12, k13, k23 = K[0, 1], K[0, 2], K[1, 2]
    g1, g2, g3 = g * l * M  # G_i = -g l_i M_i sin q_i

    def accel(q, v, tau):
        s = np.sin(q)
        c = np.cos(q)
        s1, s2, s3 = s[:, 0], s[:, 1], s[:, 2]
        c1, c2, c3 = c[:, 0], c[:, 1], c[:, 2]
        c12 = c1 * c2 + s1 * s2
        c13 = c1 * c3 + s1 * s3
        c23 = c2 * c3 + s2 * s3
        s12 = s1 * c2 - c1 * s2
        s13 = s1 * c3 - c1 * s3
        s23 = s2 * c3 - c2 * s3
        w = v * v
        w1, w2, w3 = w[:, 0], w[:, 1], w[:, 2]
        r1 = tau[:, 0] - (k12 * s12 * w2 + k13 * s13 * w3) + g1 * s1
        r2 = tau[:, 1] - (-k12 * s12 * w1 + k23 * s23 * w3) + g2 * s2
        r3 = tau[:, 2] - (-k13 * s13 * w1 - k23 * s23 * w2) + g3 * s3
        b = k12 * c12
        cc = k13 * c13
        e = k23 * c23
        a11 = k22 * k33 - e * e
        a12 = cc * e - b * k33
        a13 = b * e - k22 * cc
        a22 = k11 * k33 - cc * cc
        a23 = b * cc - k11 * e
        a33 = k11 * k22 - b * b
        inv_det = 1.0 / (k11 * a11 + b * a12 + cc * a13)
        out = np.empty_like(q)
        out[:, 0] = (a11 * r1 + a12 * r2 + a13 * r3) * inv_det
        out[:, 1] = (a12 * r1 + a22 * r2 + a23 * r3) * inv_det
        out[:, 2] = (a13 * r1 + a23 * r2 + a33 * r3) * inv_det
        return out

    return accel


def pd_static_equilibrium(params: TriplePendulumParams, gains: PdGains, q_target,
                          iterations: int = 20) -> np.ndarray:
    """Posture ``q`` at rest under the PD: ``Kp (q_target - q) = G(q)``; ``(S, 3)``, rad.

    Newton's method from ``q_target`` (converges in a few steps for the gains here; raises
    ``ConfigError`` if it does not, e.g. gains too weak to hold the posture).
    """
    l, _, M, _, g = _params_arrays(params)
    kp = np.asarray(gains.kp)
    target = _as_postures("q_target", q_target)
    q = target.copy()
    for _ in range(iterations):
        # G_i(q) = -g l_i M_i sin q_i is diagonal in q.
        f = kp * (target - q) + g * l * M * np.sin(q)
        df = -kp + g * l * M * np.cos(q)
        step = f / df
        q = q - step
        if np.max(np.abs(step)) < 1e-14:
            return q
    if np.max(np.abs(f)) > 1e-9:
        raise ConfigError(
            f"PD gains kp = {gains.kp} cannot hold the posture {np.degrees(target[0]).round(1)} "
            f"deg at rest (no static equilibrium found); raise kp"
        )
    return q


def simulate_pd(q_seated, q_via, q_standing, *, params: TriplePendulumParams = HOAP3_TRIPLE_PENDULUM,
                gains: PdGains = PdGains(), timing: StandupTiming = StandupTiming(),
                start_at_equilibrium: bool = True) -> SimulatedMotion:
    """Simulate the PD-tracked spline of every via point in ``q_via`` ``(S, 3)`` at once.

    Returns a ``SimulatedMotion`` of ``S`` candidates. ``start_at_equilibrium`` starts from
    the PD's static equilibrium for ``q_seated`` (else exactly at ``q_seated``, at rest).
    """
    qv = _as_postures("q_via", q_via)
    s = qv.shape[0]
    accel = _make_accel(params)
    kp = np.asarray(gains.kp)
    kd = np.asarray(gains.kd)
    dt = timing.dt
    n = timing.steps
    half_times = np.arange(2 * n + 1) * (dt / 2.0)
    qd_all, vd_all = standup_spline(q_seated, qv, q_standing, timing, half_times)
    q0 = np.broadcast_to(_as_postures("q_seated", q_seated, s), (s, 3))
    q = pd_static_equilibrium(params, gains, q0) if start_at_equilibrium else q0.copy()
    q = np.array(np.broadcast_to(q, (s, 3)))
    v = np.zeros((s, 3))
    every = int(timing.output_every)
    k_out = n // every + 1
    out_q = np.empty((s, k_out, 3))
    out_v = np.empty((s, k_out, 3))
    out_a = np.empty((s, k_out, 3))
    out_tau = np.empty((s, k_out, 3))
    # (2n+1, S, 3) contiguous per time step.
    qd_all = np.ascontiguousarray(qd_all.transpose(1, 0, 2))
    vd_all = np.ascontiguousarray(vd_all.transpose(1, 0, 2))

    def record(j, q, v, tau, acc):
        out_q[:, j] = q
        out_v[:, j] = v
        out_tau[:, j] = tau
        out_a[:, j] = acc

    h = dt
    tau = kp * (qd_all[0] - q) + kd * (vd_all[0] - v)
    k1v = accel(q, v, tau)
    record(0, q, v, tau, k1v)
    for i in range(n):
        am, a1 = qd_all[2 * i + 1], qd_all[2 * i + 2]
        bm, b1 = vd_all[2 * i + 1], vd_all[2 * i + 2]
        k1q = v
        q2 = q + 0.5 * h * k1q
        v2 = v + 0.5 * h * k1v
        k2v = accel(q2, v2, kp * (am - q2) + kd * (bm - v2))
        k2q = v2
        q3 = q + 0.5 * h * k2q
        v3 = v + 0.5 * h * k2v
        k3v = accel(q3, v3, kp * (am - q3) + kd * (bm - v3))
        k3q = v3
        q4 = q + h * k3q
        v4 = v + h * k3v
        k4v = accel(q4, v4, kp * (a1 - q4) + kd * (b1 - v4))
        k4q = v4
        q = q + (h / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
        v = v + (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        # The next step's first stage is the state's acceleration: recorded as qdd.
        tau = kp * (a1 - q) + kd * (b1 - v)
        k1v = accel(q, v, tau)
        if (i + 1) % every == 0:
            record((i + 1) // every, q, v, tau, k1v)
    l = np.asarray(params.lengths)
    m = np.asarray(params.masses)
    zmp = chain_zmp(l, m, out_q, out_v, out_a, params.gravity)
    sample_idx = np.arange(k_out) * every * 2
    return SimulatedMotion(
        t=timing.sample_times,
        q=out_q,
        qd=out_v,
        qdd=out_a,
        q_des=qd_all[sample_idx].transpose(1, 0, 2),
        qd_des=vd_all[sample_idx].transpose(1, 0, 2),
        tau=out_tau,
        zmp=zmp,
    )


def inverse_dynamics(params: TriplePendulumParams, q, qd, qdd) -> np.ndarray:
    """Eq. 2.34 torques of a batch of motions ``(..., 3)`` (see ``chain.chain_torques``)."""
    return chain_torques(np.asarray(params.lengths), np.asarray(params.masses), q, qd, qdd,
                         params.gravity)


def simulate_with_drake(q_seated, q_via, q_standing, *,
                        params: TriplePendulumParams = HOAP3_TRIPLE_PENDULUM,
                        gains: PdGains = PdGains(), timing: StandupTiming = StandupTiming(),
                        accuracy: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """The same stand-up in a Drake Diagram, for checking ``simulate_pd``.

    ``TrajectorySource`` (Drake's clamped cubic ``CubicWithContinuousSecondDerivatives`` through the
    three knots, then a zero-order hold) -> ``PidController`` (kp, ki = 0, kd) ->
    ``TriplePendulumPlant``, the plant's interleaved state reordered to ``[q; qd]`` by a
    ``MatrixGain``. Integrated by Drake's RK5 with target ``accuracy``, started at the same
    initial state. Returns ``(t (K,), x (K, 6))`` at the sample times, ``x = [q; qd]``.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.controllers import PidController
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import MatrixGain, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from hoap_drake.robot.reduced_systems import AddTriplePendulum

    q0 = _as_postures("q_seated", q_seated)[0]
    qm = _as_postures("q_via", q_via)[0]
    qf = _as_postures("q_standing", q_standing)[0]
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, timing.t_via, timing.t_rise], np.column_stack([q0, qm, qf]),
        np.zeros(3), np.zeros(3))
    if timing.t_end > timing.t_rise:
        spline.ConcatenateInTime(PiecewisePolynomial.FirstOrderHold(
            [timing.t_rise, timing.t_end], np.column_stack([qf, qf])))
    builder = DiagramBuilder()
    plant = AddTriplePendulum(builder, params)
    source = builder.AddSystem(TrajectorySource(spline, output_derivative_order=1))
    pid = builder.AddSystem(PidController(np.asarray(gains.kp), np.zeros(3), np.asarray(gains.kd)))
    perm = np.zeros((6, 6))
    for i in range(3):
        perm[i, 2 * i] = 1.0
        perm[3 + i, 2 * i + 1] = 1.0
    reorder = builder.AddSystem(MatrixGain(perm))
    builder.Connect(plant.get_output_port(0), reorder.get_input_port())
    builder.Connect(reorder.get_output_port(), pid.get_input_port_estimated_state())
    builder.Connect(source.get_output_port(), pid.get_input_port_desired_state())
    builder.Connect(pid.get_output_port_control(), plant.get_input_port(0))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    from pydrake.systems.analysis import ResetIntegratorFromFlags
    ResetIntegratorFromFlags(simulator, "runge_kutta5", timing.dt)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(accuracy)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q_init = pd_static_equilibrium(params, gains, q0)[0]
    x0 = np.zeros(6)
    x0[0::2] = q_init
    plant_context.SetContinuousState(x0)
    t = timing.sample_times
    out = np.empty((t.size, 6))
    simulator.Initialize()
    for k, tk in enumerate(t):
        if tk > 0:
            simulator.AdvanceTo(float(tk))
        x = plant_context.get_continuous_state_vector().CopyToVector()
        out[k] = perm @ x
    return t, out
