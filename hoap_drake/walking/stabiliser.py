"""The walking stabiliser: capture-point (DCM) feedback on the estimated COM, between the COM
planner and the whole-body IK.

The planner's COM (x_r, v_r, a_r per horizontal axis, thesis eq. 2.64-2.75) is open loop.
With omega = sqrt(g / zc), the divergent component of motion (the LIPM's capture point) is
xi = x + v / omega; it obeys xi' = omega (xi - p) for the ZMP p (eq. 2.66 rewritten), so the
ZMP that drives the measured DCM error e_xi = xi - xi_r to zero at rate k is

    p_d = p_r + (1 + k / omega) e_xi,        p_r = x_r - a_r / omega^2  (the planned ZMP),

clamped into the planned support polygon shrunk by `zmp_margin` (the ZMP can be nowhere
else). HOAP-3 is position controlled: the ZMP is commanded through the COM the IK is asked for.
The LIPM's COM acceleration for p_d at the measured COM is omega^2 (x - p_d); the stabiliser
integrates the difference from the plan's, Delta'' = omega^2 (e - (p_d - p_r)) with
e = x - x_r, into an offset Delta added to the planner's COM (position, velocity, acceleration).
With the COM tracking its command (x = x_r + Delta + d for a drift d) and no clamp, this is
Delta'' + (omega + k) Delta' + omega k Delta = -omega k d: poles -omega and -k, Delta -> -d.

The estimate lags the plant by the sensors' and estimator's samples; the reference it is
compared with is delayed by `latency_samples` to match.

Why this design, and what it measures: docs/balance.md#stabiliser
"""


import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from hoap_drake.errors import require_number
from hoap_drake.robot.sensors import SensorConfig

GRAVITY = 9.81


@dataclasses.dataclass
class StabiliserConfig:
    """The walk's feedback layer (docs/balance.md).

    Attributes:
      enabled: close the loop (sensors -> estimator -> DCM feedback into the IK's COM). Off,
        the walk is today's open-loop walk exactly.
      estimate: with ``enabled`` off, still add the sensors and the estimator (logged, not fed
        back), to compare the estimate with the plant.
      dcm_gain: k, the DCM error's convergence rate, 1/s.
      zmp_margin: the commanded ZMP stays this far inside the support polygon, m.
      max_offset: the largest COM offset the stabiliser may command, m (per axis).
      latency_samples: the estimate's lag behind the plan, in planner samples.
      sensors: the sensors' sampling and noise.
    """

    enabled: bool = False
    estimate: bool = False
    dcm_gain: float = 4.0
    zmp_margin: float = 0.005
    max_offset: float = 0.03
    latency_samples: int = 3
    sensors: SensorConfig = dataclasses.field(default_factory=SensorConfig)

    def validate(self, where: str = "stabiliser") -> "StabiliserConfig":
        require_number(self.dcm_gain, f"{where}.dcm_gain", 0.0, 100.0, unit="1/s")
        require_number(self.zmp_margin, f"{where}.zmp_margin", 0.0, 0.03, unit="m")
        require_number(self.max_offset, f"{where}.max_offset", 0.0, 0.1, unit="m")
        require_number(self.latency_samples, f"{where}.latency_samples", 0, 20, integer=True)
        self.sensors.validate(f"{where}.sensors")
        return self


def clamp_to_halfplanes(p_from: np.ndarray, p_to: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The point of the segment p_from -> p_to farthest along it that satisfies every row
    (a_x, a_y, b): a . p <= b; p_from itself when it violates one (it is kept, not moved)."""
    a, b = rows[:, :2], rows[:, 2]
    d = p_to - p_from
    slack = b - a @ p_from
    if np.any(slack < 0):
        return p_from.copy()
    rate = a @ d
    with np.errstate(divide="ignore", invalid="ignore"):
        limits = np.where(rate > 1e-12, slack / rate, np.inf)
    return p_from + min(1.0, float(np.min(limits))) * d


def dcm_feedback(x, v, x_r, v_r, a_r, omega: float, k: float, rows) -> tuple:
    """One step of the law of the module docstring for both axes: (p_d clamped (2,), the
    offset's acceleration (2,), the DCM error (2,)). `rows`: the support's half-planes."""
    e = x - x_r
    e_xi = e + (v - v_r) / omega
    p_r = x_r - a_r / omega ** 2
    p_d = clamp_to_halfplanes(p_r, p_r + (1.0 + k / omega) * e_xi, rows)
    return p_d, omega ** 2 * (e - (p_d - p_r)), e_xi


class DcmStabiliser(LeafSystem):
    """The capture-point stabiliser of the module docstring, updated every T.

    .. pydrake_system::

        name: DcmStabiliser
        input_ports:
        - com_state_planned
        - com_estimate
        - com_velocity_estimate
        output_ports:
        - com_state
        - zmp_desired
        - dcm_error
        - com_offset

    Input ports:
      com_state_planned (6): the planner's COM (x, y) m, (xd, yd) m/s, (xdd, ydd) m/s^2.
      com_estimate (3), com_velocity_estimate (3): the estimator's p_WCom (m) and v_WCom (m/s).

    Output ports:
      com_state (6): the planner's COM plus the stabiliser's offset, for the IK.
      zmp_desired (2): the clamped ZMP the feedback asks for, m.
      dcm_error (2): xi - xi_r, m.
      com_offset (2): Delta, m.

    Args:
      support: (K, M, 3) the plan's support half-planes at the planner's samples.
      T: the update period, s; zc: the COM height, m.
    """

    def __init__(self, support: np.ndarray, T: float, zc: float, config: StabiliserConfig):
        super().__init__()
        config.validate()
        self._support = np.asarray(support, dtype=float)
        self._K = len(self._support)
        self._T = T
        self._omega = math.sqrt(GRAVITY / zc)
        self._cfg = config
        L = config.latency_samples + 1
        self._L = L
        # State: [Delta (2), Delta' (2), Delta'' (2), p_d (2), e_xi (2), history of the plan
        # (L x 6, newest first)].
        self._n0 = 10
        self._state = self.DeclareDiscreteState(np.zeros(self._n0 + 6 * L))
        self._plan_in = self.DeclareVectorInputPort("com_state_planned", 6)
        self._com_in = self.DeclareVectorInputPort("com_estimate", 3)
        self._vel_in = self.DeclareVectorInputPort("com_velocity_estimate", 3)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialise)
        self.DeclarePeriodicDiscreteUpdateEvent(T, 0.0, self._update)
        self.DeclareVectorOutputPort("com_state", 6, self._calc_com,
                                     prerequisites_of_calc={self.all_sources_ticket()})
        ticket = {self.discrete_state_ticket(self._state)}
        for name, sl in (("zmp_desired", slice(6, 8)), ("dcm_error", slice(8, 10)),
                         ("com_offset", slice(0, 2))):
            self.DeclareVectorOutputPort(
                name, 2, lambda c, o, sl=sl: o.SetFromVector(c.get_discrete_state(0).get_value()[sl]),
                prerequisites_of_calc=ticket)

    def _initialise(self, context, discrete_state):
        s = self._plan_in.Eval(context)
        x = np.zeros(self._n0 + 6 * self._L)
        x[6:8] = s[0:2]
        x[self._n0:] = np.tile(s, self._L)
        discrete_state.get_mutable_vector(0).SetFromVector(x)
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        T, cfg = self._T, self._cfg
        x = context.get_discrete_state(0).get_value().copy()
        s = self._plan_in.Eval(context)
        history = np.r_[s, x[self._n0:-6]]
        old = history[-6:]  # the plan at the estimate's time
        k = min(int(round(context.get_time() / T)), self._K - 1)
        com = self._com_in.Eval(context)[:2]
        vel = self._vel_in.Eval(context)[:2]
        # e = x - x_r against the plan alone: the offset enters through the measured COM.
        p_d, acc, e_xi = dcm_feedback(com, vel, old[0:2], old[2:4], old[4:6], self._omega,
                                      cfg.dcm_gain, self._support[k])
        d_acc = acc
        d_vel = x[2:4] + d_acc * T
        d_pos = np.clip(x[0:2] + d_vel * T, -cfg.max_offset, cfg.max_offset)
        d_vel = np.where(np.abs(d_pos) >= cfg.max_offset, 0.0, d_vel)
        x[0:2], x[2:4], x[4:6] = d_pos, d_vel, d_acc
        x[6:8], x[8:10] = p_d, e_xi
        x[self._n0:] = history
        discrete_state.get_mutable_vector(0).SetFromVector(x)
        return EventStatus.Succeeded()

    def _calc_com(self, context, output: BasicVector):
        x = context.get_discrete_state(0).get_value()
        s = self._plan_in.Eval(context)
        output.SetFromVector(s + np.r_[x[0:2], x[2:4], x[4:6]])


def AddDcmStabiliser(builder, support, T: float, zc: float, config: StabiliserConfig, *,
                     name: str = "hoap3.stabiliser") -> DcmStabiliser:
    """Adds a DcmStabiliser (connect its inputs and ``com_state`` yourself)."""
    system = builder.AddSystem(DcmStabiliser(support, T, zc, config))
    system.set_name(name)
    return system
