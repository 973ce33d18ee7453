"""Gain scheduling over regions of the stand-up (thesis 5.3.1-5.3.2, eq. 5.15-5.16, fig. 5.3).

- ``linearize_triple_pendulum``, ``OperatingPoint``: Drake's ``Linearize`` of
  ``TriplePendulumPlant`` at each region's middle posture, held by ``u0 = G(q0)`` (an
  equilibrium, eq. 5.15); ``linearization_velocity_effect`` measures what the reference
  velocity would change.
- ``Schedule``: which region is active (``mode="time"`` or ``"state"`` with hysteresis).
- ``BumplessSwitch`` and ``GainScheduledController`` (Drake systems; ports ``reference``,
  ``state`` -> ``torque``, ``active_region``): every region's controller runs in incremental
  form and the switch sums the active one's increments, so a switch never steps the torque.

Derivations and findings: docs/chapter5.md#gain-scheduling
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LinearSystem, Linearize, Multiplexer

from hoap_drake.control.controllers import (
    ApproximationConfig,
    FopidGains,
    controller_state_space,
    error_input_matrix,
    incremental_form,
    sampled_form,
)
from hoap_drake.errors import ModelError
from hoap_drake.robot.reduced import (
    TriplePendulumParams,
    triple_pendulum_inverse_dynamics,
    triple_pendulum_mass_matrix,
)
from hoap_drake.robot.reduced_systems import TriplePendulumPlant

__all__ = [
    "OperatingPoint",
    "Schedule",
    "check_intervals",
    "equal_regions",
    "linearize_triple_pendulum",
    "linearization_velocity_effect",
    "operating_points",
    "BumplessSwitch",
    "GainScheduledController",
]

SWITCH_MODES = ("time", "state")


@dataclasses.dataclass(frozen=True, eq=False)
class OperatingPoint:
    """One region's linearisation (eq. 5.15-5.16).

    Attributes:
      t: time of the operating point on the reference, s.
      q0: (n,) posture, rad; ``x0 = (q0, 0)``.
      u0: (n,) holding torque ``G(q0)``, N m (eq. 2.34 reading).
      A: (2n, 2n), B: (2n, n): ``x~' = A x~ + B u~`` in the plant's state layout.
      H0: (n, n) mass matrix at q0, kg m^2 (used by the tuner's starting design).
    """

    t: float
    q0: np.ndarray
    u0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    H0: np.ndarray

    @property
    def x0(self) -> np.ndarray:
        x = np.zeros(2 * self.q0.size)
        x[0::2] = self.q0
        return x


def linearize_triple_pendulum(params: TriplePendulumParams, q0, qd0=None):
    """``(A, B, u0)`` of ``TriplePendulumPlant(params)`` at ``q = q0``, ``qd = qd0`` (default
    zero), via Drake's ``Linearize`` (eq. 5.15-5.16).

    With ``qd0`` zero, ``u0 = G(q0)`` and the point is an equilibrium (checked to 1e-9).
    With a nonzero ``qd0`` the torque ``u0 = C(q0, qd0) qd0 + G(q0)`` makes ``qdd = 0`` but
    ``q`` still moves, so the expansion has a drift ``(qd0, 0)`` that eq. 5.15 drops; no
    equilibrium check then (an infinite tolerance).
    """
    q0 = np.asarray(q0, dtype=float).reshape(-1)
    if q0.shape != (3,) or not np.all(np.isfinite(q0)):
        raise ModelError(f"q0: expected 3 finite angles in rad, got {q0!r}")
    qd0 = np.zeros(3) if qd0 is None else np.asarray(qd0, dtype=float).reshape(-1)
    plant = TriplePendulumPlant(params)
    context = plant.CreateDefaultContext()
    x0 = np.zeros(6)
    x0[0::2] = q0
    x0[1::2] = qd0
    context.SetContinuousState(x0)
    u0 = triple_pendulum_inverse_dynamics(params, q0, qd0, np.zeros(3))
    plant.get_input_port(0).FixValue(context, u0)
    tol = 1e-9 if not np.any(qd0) else math.inf  # the pybind takes no None
    lin = Linearize(plant, context, input_port_index=plant.get_input_port(0).get_index(),
                    output_port_index=plant.GetOutputPort("state").get_index(),
                    equilibrium_check_tolerance=tol)
    return np.array(lin.A()), np.array(lin.B()), u0


def linearization_velocity_effect(params: TriplePendulumParams, q0, qd0) -> float:
    """``max |A(q0, qd0) - A(q0, 0)|``: what linearising at the moving reference point instead
    of the held posture changes in ``A``."""
    a_moving, _, _ = linearize_triple_pendulum(params, q0, qd0)
    a_still, _, _ = linearize_triple_pendulum(params, q0)
    return float(np.max(np.abs(a_moving - a_still)))


def check_intervals(intervals, duration: float | None = None, where: str = "schedule"):
    """Region intervals ``[[t0, t1], [t1, t2], ...]`` -> boundaries ``(t0, t1, ..., tm)``.

    The intervals must follow each other without gaps or overlaps, start at 0 and (when
    ``duration`` is given) reach it; otherwise ModelError naming the two regions.
    """
    rows = [tuple(float(v) for v in iv) for iv in intervals]
    if not rows:
        raise ModelError(f"{where}: no regions; give at least one [start, end] interval in s")
    for k, row in enumerate(rows):
        if len(row) != 2 or not all(math.isfinite(v) for v in row) or not row[1] > row[0]:
            raise ModelError(f"{where}: region {k} is {list(row)}; expected [start, end] with "
                             f"end > start, s")
    if abs(rows[0][0]) > 1e-9:
        raise ModelError(f"{where}: region 0 starts at {rows[0][0]:g} s; the schedule must "
                         f"start at 0 s")
    for k in range(len(rows) - 1):
        end, start = rows[k][1], rows[k + 1][0]
        if start > end + 1e-9:
            raise ModelError(f"{where}: gap between region {k} (ends {end:g} s) and region "
                             f"{k + 1} (starts {start:g} s); make each region start where the "
                             f"previous one ends")
        if start < end - 1e-9:
            raise ModelError(f"{where}: region {k} (ends {end:g} s) overlaps region {k + 1} "
                             f"(starts {start:g} s); make each region start where the previous "
                             f"one ends")
    if duration is not None and rows[-1][1] < duration - 1e-9:
        raise ModelError(f"{where}: the last region ends at {rows[-1][1]:g} s, before the end "
                         f"of the motion at {duration:g} s; extend it")
    return tuple([rows[0][0]] + [r[1] for r in rows])


def equal_regions(duration: float, n_regions: int) -> list[list[float]]:
    """``n_regions`` equal intervals covering ``[0, duration]``."""
    edges = np.linspace(0.0, float(duration), int(n_regions) + 1)
    return [[float(a), float(b)] for a, b in zip(edges[:-1], edges[1:])]


def operating_points(params: TriplePendulumParams, reference, boundaries) -> list[OperatingPoint]:
    """One ``OperatingPoint`` per region, at the reference posture in its middle."""
    points = []
    for a, b in zip(boundaries[:-1], boundaries[1:]):
        t_mid = 0.5 * (a + b)
        q0 = reference.sample([t_mid])[0][0]
        A, B, u0 = linearize_triple_pendulum(params, q0)
        H0 = triple_pendulum_mass_matrix(params, q0)
        points.append(OperatingPoint(t_mid, q0, u0, A, B, H0))
    return points


@dataclasses.dataclass(frozen=True, eq=False)
class Schedule:
    """Which region is active.

    Attributes:
      boundaries: ``(t0 = 0, t1, ..., tm)`` s; region ``i`` is ``[t_i, t_{i+1})`` (the last
        one stays active after ``tm``).
      mode: ``time`` or ``state``.
      q_centres: (m, n) region postures (the operating points' ``q0``), rad, for ``state``.
      hysteresis: rad; in ``state`` mode a region takes over only when the measured posture
        is nearer its centre than the active one's by more than this.
    """

    boundaries: tuple
    mode: str = "time"
    q_centres: np.ndarray | None = None
    hysteresis: float = 0.0

    def __post_init__(self):
        b = tuple(float(v) for v in self.boundaries)
        check_intervals(list(zip(b[:-1], b[1:])))
        object.__setattr__(self, "boundaries", b)
        if self.mode not in SWITCH_MODES:
            raise ModelError(f"schedule.mode: {self.mode!r} is not one of "
                             f"{', '.join(SWITCH_MODES)}")
        if self.mode == "state":
            c = np.asarray(self.q_centres, dtype=float) if self.q_centres is not None else None
            if c is None or c.ndim != 2 or c.shape[0] != self.n_regions:
                raise ModelError(f"schedule: state mode needs one posture per region "
                                 f"({self.n_regions}), got {None if c is None else c.shape}")
            object.__setattr__(self, "q_centres", c)
        if not self.hysteresis >= 0:
            raise ModelError(f"schedule.hysteresis: must be >= 0 rad, got {self.hysteresis}")

    @property
    def n_regions(self) -> int:
        return len(self.boundaries) - 1

    def region_at_time(self, t: float) -> int:
        idx = int(np.searchsorted(self.boundaries, t, side="right")) - 1
        return min(max(idx, 0), self.n_regions - 1)

    def region_for_state(self, q, current: int) -> int:
        d = np.linalg.norm(self.q_centres - np.asarray(q)[None, :], axis=1)
        best = int(np.argmin(d))
        if best != current and d[best] < d[current] - self.hysteresis:
            return best
        return current

    def select(self, t: float, q, current: int) -> int:
        if self.mode == "time":
            return self.region_at_time(t)
        return self.region_for_state(q, current)


class BumplessSwitch(LeafSystem):
    """Sums the active region controller's increments into the torque command.

    .. pydrake_system::

        name: BumplessSwitch
        input_ports:
        - du_0
        - ...
        - du_{m-1}
        - state
        output_ports:
        - torque
        - active_region

    - ``du_i`` (n, N m): region ``i``'s increment (a controller in incremental, sampled form).
    - ``state`` (2n; rad, rad/s): the measured state, for ``mode="state"``.
    - ``torque`` (n, N m): ``acc + du_active``; direct feedthrough from ``du_*`` only (those
      come from state-only outputs, so there is no algebraic loop).
    - ``active_region`` (1): the active region's index.

    Discrete state ``[acc (n), active (1)]``, updated every ``time_period``: ``acc += du``
    of the region active over the last period, then the region is chosen anew from the time
    and the measured state.
    """

    def __init__(self, n: int, schedule: Schedule, time_period: float, u_initial=None):
        LeafSystem.__init__(self)
        self._n = n
        self._schedule = schedule
        m = schedule.n_regions
        self._du_ports = [self.DeclareVectorInputPort(f"du_{i}", n) for i in range(m)]
        self._state_port = self.DeclareVectorInputPort("state", 2 * n)
        u0 = np.zeros(n) if u_initial is None else np.asarray(u_initial, dtype=float)
        if u0.shape != (n,) or not np.all(np.isfinite(u0)):
            raise ModelError(f"u_initial: expected {n} finite torques in N m, got {u_initial!r}")
        self._xd = self.DeclareDiscreteState(np.concatenate([u0, [0.0]]))
        self._time_mode = schedule.mode == "time"
        self._starts = list(schedule.boundaries[:-1])
        self._n_regions = schedule.n_regions
        self.DeclarePeriodicDiscreteUpdateEvent(time_period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "torque", BasicVector(n), self._torque,
            prerequisites_of_calc={self.xd_ticket()} | {p.ticket() for p in self._du_ports})
        self.DeclareVectorOutputPort("active_region", BasicVector(1), self._active,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._xd).get_value()
        n = self._n
        active = int(s[n])
        out = s.copy()
        out[:n] += self._du_ports[active].Eval(context)
        if self._time_mode:
            t = context.get_time()
            new = active
            while new + 1 < self._n_regions and t >= self._starts[new + 1]:
                new += 1
            while new > 0 and t < self._starts[new]:
                new -= 1
        else:
            q = self._state_port.Eval(context)[0::2]
            new = self._schedule.region_for_state(q, active)
        out[n] = new
        discrete_state.get_mutable_vector(self._xd).SetFromVector(out)

    def _torque(self, context, output):
        s = context.get_discrete_state(self._xd).get_value()
        n = self._n
        output.SetFromVector(s[:n] + self._du_ports[int(s[n])].Eval(context))

    def _active(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._xd).get_value()[self._n:])

    def SetInitial(self, context, u_initial, region: int = 0) -> None:
        """Set the accumulated torque (N m) and the active region in ``context`` (this
        system's or a root context)."""
        ctx = self.GetMyMutableContextFromRoot(context)
        ctx.SetDiscreteState(0, np.concatenate([np.asarray(u_initial, dtype=float),
                                                [float(region)]]))


class GainScheduledController(Diagram):
    """Per-region PID or PI^lambda D^mu controllers with bumpless switching.

    .. pydrake_system::

        name: GainScheduledController
        input_ports:
        - reference
        - state
        output_ports:
        - torque
        - active_region

    Ports and units as ``FractionalPidController`` (``reference`` n rad, ``state`` 2n rad and
    rad/s, ``torque`` n N m) plus ``active_region`` (1). Inside: one ``Multiplexer`` and one
    discrete ``LinearSystem`` per region (C++; the region's controller in incremental, sampled
    form) feeding a ``BumplessSwitch`` (Python). ``u_initial`` is the torque at t = 0 (e.g.
    the nominal model's holding torque at the start posture), N m.
    """

    def __init__(self, gains: list[FopidGains], schedule: Schedule,
                 approximation: ApproximationConfig | None = None, time_period: float = 1e-3,
                 u_initial=None):
        Diagram.__init__(self)
        approximation = approximation or ApproximationConfig()
        if len(gains) != schedule.n_regions:
            raise ModelError(f"GainScheduledController: {len(gains)} controllers for "
                             f"{schedule.n_regions} regions; give one per region")
        n = gains[0].n
        if any(g.n != n for g in gains):
            raise ModelError("GainScheduledController: the region controllers differ in size")
        builder = DiagramBuilder()
        mux = builder.AddSystem(Multiplexer([n, 2 * n]))
        mux.set_name("mux")
        switch = builder.AddSystem(BumplessSwitch(n, schedule, time_period, u_initial))
        switch.set_name("bumpless_switch")
        E = error_input_matrix(n)
        self._laws = []
        for i, g in enumerate(gains):
            ss = sampled_form(incremental_form(controller_state_space(g, approximation,
                                                                      time_period)))
            law = builder.AddSystem(LinearSystem(ss.A, ss.B @ E, ss.C, np.zeros((n, 3 * n)),
                                                 time_period))
            law.set_name(f"region_{i}")
            builder.Connect(mux.get_output_port(), law.get_input_port())
            builder.Connect(law.get_output_port(), switch.get_input_port(i))
            self._laws.append(law)
        builder.ExportInput(mux.get_input_port(0), "reference")
        state_in = builder.ExportInput(mux.get_input_port(1), "state")
        builder.ConnectInput(state_in, switch.GetInputPort("state"))
        builder.ExportOutput(switch.GetOutputPort("torque"), "torque")
        builder.ExportOutput(switch.GetOutputPort("active_region"), "active_region")
        builder.BuildInto(self)
        self.set_name("gain_scheduled_controller")
        self._switch = switch
        self._schedule = schedule

    def switch(self) -> BumplessSwitch:
        return self._switch

    def schedule(self) -> Schedule:
        return self._schedule

    def SetInitial(self, context, u_initial, region: int | None = None) -> None:
        """Torque at t = 0 (N m) and the starting region (default: the schedule's at t = 0)."""
        if region is None:
            region = self._schedule.region_at_time(0.0) if self._schedule.mode == "time" else 0
        self._switch.SetInitial(context, u_initial, region)
