"""The walking stabiliser: capture-point (DCM) feedback on the estimated COM, between the COM
planner and the whole-body IK, and step adjustment where the capture point leaves the support.

With omega = sqrt(g / zc), the divergent component of motion (the LIPM's capture point) is
xi = x + v / omega and obeys xi' = omega (xi - p) for the ZMP p (thesis eq. 2.66 rewritten).
The planner's COM (x_r, v_r, a_r per horizontal axis, eq. 2.64-2.75) is open loop; the
stabiliser compares the estimate with it (delayed by `latency_samples`, the estimate's lag):
e_xi = xi - xi_r.

1. DCM feedback into the COM. The ZMP that makes e_xi decay at rate k is
   p_d = p_r + (1 + k / omega) e_xi, clamped into the planned support polygon shrunk by
   `zmp_margin` (output ``zmp_desired``, logged). HOAP-3 is position controlled: the
   stabiliser acts through the COM the IK is asked for, an offset Delta added to the plan's
   COM that follows -K e_xi (K = `com_gain`) through a first-order lag of `time_constant`,
   bounded by `max_offset` and `max_offset_rate`, the DCM error low-passed first
   (`dcm_filter`: the velocity estimate differences encoder counts). K > 0 pulls the COM
   against the error; but accelerating the COM back needs the ZMP further towards the push,
   on the sole's edge, which tips the foot. K < 0 (the default, -1) lets the COM give way along
   the error by as much, so the ZMP stays back, the soles flat and the support whole; neither
   changes the capture point's own divergence once the ZMP is on an edge (xi - edge grows as
   exp(omega t) whatever the body does: docs/balance.md#what-a-zmp-cannot-do).
2. Step adjustment (`step_adjustment`, off by default). Once in single support the capture
   point leaves the stance sole, the LIPM predicts the DCM error at touch-down,
   e_td = e_xi exp(omega tau) with tau the time to touch-down (at most `prediction_horizon`:
   the robot is no LIPM, and the exponential magnifies the estimate's millimetres); the
   landing footstep and every later one are moved by e_td (where the foot must land to stand
   over the capture point) when that changes it by more than `step_threshold`, bounded by
   `max_step_shift` (and inwards by `max_inward_shift`, so the feet do not collide), until
   `freeze_time` before touch-down. The shifts are an output (``footstep_shifts``) that the
   planner and the walking controller re-plan from.

Why this design, and what it measures: docs/balance.md#stabiliser
"""

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from hoap_drake.errors import require_number
from hoap_drake.robot.sensors import SensorConfig
from hoap_drake.walking.footsteps import FootstepPlan, sample_times, _phase_indices

GRAVITY = 9.81


@dataclasses.dataclass
class StabiliserConfig:
    """The walk's feedback layer (docs/balance.md).

    Attributes:
      enabled: close the loop (sensors -> estimator -> DCM feedback into the IK's COM, step
        adjustment). Off, the walk is today's open-loop walk exactly.
      estimate: with ``enabled`` off, still add the sensors and the estimator (logged, not fed
        back), to compare the estimate with the plant.
      dcm_gain: k, the rate the desired ZMP asks the DCM error to decay at, 1/s.
      com_gain: K, the COM offset per metre of DCM error (-K e_xi): positive pulls the COM
        against the error, negative (the default, -1) lets it give way along it, which the push
        table measured as the better of the two (docs/balance.md).
      time_constant: the COM offset's first-order lag, s.
      max_offset_rate: the COM offset's largest rate, m/s.
      dcm_filter: the time constant of the low-pass on the DCM error, s.
      zmp_margin: the desired ZMP stays this far inside the support polygon, m.
      max_offset: the largest COM offset, m (per axis).
      step_adjustment: move the landing footsteps with the capture point (off by default: it
        lowered every pushed walk measured, docs/balance.md).
      step_threshold: the predicted miss at touch-down that moves a footstep, m.
      max_step_shift: the largest footstep shift [forward, lateral], m.
      max_inward_shift: the largest shift of a foot towards the other, m.
      freeze_time: no footstep change this close to its touch-down, s.
      prediction_horizon: the longest time the DCM error is extrapolated over, s.
      latency_samples: the estimate's lag behind the plan, in planner samples.
      sensors: the sensors' sampling and noise.
    """

    enabled: bool = False
    estimate: bool = False
    dcm_gain: float = 4.0
    com_gain: float = -0.5
    time_constant: float = 0.1
    max_offset_rate: float = 0.1
    dcm_filter: float = 0.02
    zmp_margin: float = 0.005
    max_offset: float = 0.02
    step_adjustment: bool = False
    step_threshold: float = 0.015
    max_step_shift: list[float] = dataclasses.field(default_factory=lambda: [0.04, 0.05])
    max_inward_shift: float = 0.01
    freeze_time: float = 0.12
    prediction_horizon: float = 0.2
    latency_samples: int = 3
    sensors: SensorConfig = dataclasses.field(default_factory=SensorConfig)

    def validate(self, where: str = "stabiliser") -> "StabiliserConfig":
        require_number(self.dcm_gain, f"{where}.dcm_gain", 0.0, 100.0, unit="1/s")
        require_number(self.com_gain, f"{where}.com_gain", -5.0, 20.0,
                       why="negative: the COM gives way along the DCM error")
        require_number(self.time_constant, f"{where}.time_constant", 0.0, 2.0, lo_open=True,
                       unit="s")
        require_number(self.max_offset_rate, f"{where}.max_offset_rate", 0.0, 1.0, unit="m/s")
        require_number(self.dcm_filter, f"{where}.dcm_filter", 0.0, 1.0, unit="s")
        require_number(self.zmp_margin, f"{where}.zmp_margin", 0.0, 0.03, unit="m")
        require_number(self.max_offset, f"{where}.max_offset", 0.0, 0.1, unit="m")
        require_number(self.step_threshold, f"{where}.step_threshold", 0.0, 0.1, unit="m")
        if len(self.max_step_shift) != 2:
            from hoap_drake.errors import ConfigError
            raise ConfigError(f"{where}.max_step_shift must be [forward, lateral] in m, got "
                              f"{self.max_step_shift}")
        for i, v in enumerate(self.max_step_shift):
            require_number(v, f"{where}.max_step_shift[{i}]", 0.0, 0.1, unit="m")
        require_number(self.max_inward_shift, f"{where}.max_inward_shift", 0.0, 0.05, unit="m")
        require_number(self.freeze_time, f"{where}.freeze_time", 0.0, 1.0, unit="s")
        require_number(self.prediction_horizon, f"{where}.prediction_horizon", 0.0, 1.0,
                       unit="s")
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
    """The ZMP feedback of the module docstring for both axes: (p_d clamped (2,), the LIPM's
    COM acceleration difference omega^2 (e - (p_d - p_r)) (2,), the DCM error (2,))."""
    e = x - x_r
    e_xi = e + (v - v_r) / omega
    p_r = x_r - a_r / omega ** 2
    p_d = clamp_to_halfplanes(p_r, p_r + (1.0 + k / omega) * e_xi, rows)
    return p_d, omega ** 2 * (e - (p_d - p_r)), e_xi


def step_shift(e_xi, omega: float, time_to_touchdown: float, landing_side: str,
               forward_W, config: StabiliserConfig) -> np.ndarray:
    """The shift (2,) of a landing footstep for the DCM error e_xi now (the LIPM's prediction
    at touch-down, bounded along the walk's `forward_W` heading and across it; inwards, towards
    the stance foot, by ``max_inward_shift``)."""
    e_td = np.asarray(e_xi, float) * math.exp(omega * max(time_to_touchdown, 0.0))
    f = np.asarray(forward_W, float) / np.linalg.norm(forward_W)
    left = np.array([-f[1], f[0]])
    along, across = float(e_td @ f), float(e_td @ left)
    fwd, lat = config.max_step_shift
    along = float(np.clip(along, -fwd, fwd))
    # Inwards is towards -left for the left foot, +left for the right one.
    lo, hi = (-config.max_inward_shift, lat) if landing_side == "L" else \
        (-lat, config.max_inward_shift)
    across = float(np.clip(across, lo, hi))
    return along * f + across * left


def shifted_plan(plan: FootstepPlan, shifts: np.ndarray) -> FootstepPlan:
    """`plan` with footstep j moved by shifts[j] (N x 2), m."""
    steps = [dataclasses.replace(f, x=f.x + float(d[0]), y=f.y + float(d[1]))
             for f, d in zip(plan.steps, np.asarray(shifts).reshape(-1, 2))]
    return dataclasses.replace(plan, steps=steps)


class DcmStabiliser(LeafSystem):
    """The stabiliser of the module docstring, updated every T.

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
        - footstep_shifts

    Input ports:
      com_state_planned (6): the planner's COM (x, y) m, (xd, yd) m/s, (xdd, ydd) m/s^2.
      com_estimate (3), com_velocity_estimate (3): the estimator's p_WCom (m) and v_WCom (m/s).

    Output ports:
      com_state (6): the planner's COM plus the stabiliser's offset (and its rate), for the IK.
      zmp_desired (2): the clamped ZMP the feedback asks for, m.
      dcm_error (2): xi - xi_r, m.
      com_offset (2): Delta, m.
      footstep_shifts (2 N): the shift (x, y) of each of the plan's N footsteps, m.

    Args:
      plan: the footstep plan (a `FootstepPlan`; the step adjustment needs one).
      support: (K, M, 3) the plan's support half-planes at the planner's samples.
      T: the update period, s; zc: the COM height, m.
    """

    def __init__(self, plan, support: np.ndarray, T: float, zc: float,
                 config: StabiliserConfig):
        super().__init__()
        config.validate()
        self._support = np.asarray(support, dtype=float)
        self._K = len(self._support)
        self._T = T
        self._omega = math.sqrt(GRAVITY / zc)
        self._cfg = config
        self._L = config.latency_samples + 1
        self._steps = isinstance(plan, FootstepPlan) and config.step_adjustment
        self._N = len(plan.steps) if isinstance(plan, FootstepPlan) else 0
        # Per sample: the single-support phase's landing footstep index (-1 elsewhere), its
        # touch-down time, the landing side, and the walk's heading there.
        t = sample_times(plan, T)
        self._landing = np.full(len(t), -1, dtype=int)
        self._touchdown = np.zeros(len(t))
        self._side = [""] * len(t)
        self._heading = np.tile([1.0, 0.0], (len(t), 1))
        if self._steps:
            phases = plan.phases()
            idx = _phase_indices(phases, t)
            for k, ph in enumerate(phases):
                if ph.kind != "single" or ph.swing_to is None:
                    continue
                j = ph.step + 2  # footstep index of the landing foot
                m = np.flatnonzero(idx == k)
                self._landing[m] = j
                self._touchdown[m] = ph.t1
                for i in m:
                    self._side[i] = ph.swing
                d = ph.swing_to.xy - ph.swing_from.xy
                yaw = ph.swing_to.yaw
                self._heading[m] = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-6 else \
                    [math.cos(yaw), math.sin(yaw)]
        # State: [Delta (2), Delta' (2), p_d (2), e_xi (2), shifts (2N), the plan's history
        # (L x 6, newest first)].
        self._i_shift = slice(8, 8 + 2 * self._N)
        self._n0 = 8 + 2 * self._N
        self._state = self.DeclareDiscreteState(np.zeros(self._n0 + 6 * self._L))
        self._plan_in = self.DeclareVectorInputPort("com_state_planned", 6)
        self._com_in = self.DeclareVectorInputPort("com_estimate", 3)
        self._vel_in = self.DeclareVectorInputPort("com_velocity_estimate", 3)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialise)
        self.DeclarePeriodicDiscreteUpdateEvent(T, 0.0, self._update)
        self.DeclareVectorOutputPort("com_state", 6, self._calc_com,
                                     prerequisites_of_calc={self.all_sources_ticket()})
        ticket = {self.discrete_state_ticket(self._state)}
        for name, sl in (("zmp_desired", slice(4, 6)), ("dcm_error", slice(6, 8)),
                         ("com_offset", slice(0, 2)), ("footstep_shifts", self._i_shift)):
            self.DeclareVectorOutputPort(
                name, sl.stop - sl.start,
                lambda c, o, sl=sl: o.SetFromVector(c.get_discrete_state(0).get_value()[sl]),
                prerequisites_of_calc=ticket)

    @property
    def num_footsteps(self) -> int:
        return self._N

    def _initialise(self, context, discrete_state):
        s = self._plan_in.Eval(context)
        x = np.zeros(self._n0 + 6 * self._L)
        x[4:6] = s[0:2]
        x[self._n0:] = np.tile(s, self._L)
        discrete_state.get_mutable_vector(0).SetFromVector(x)
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        T, cfg = self._T, self._cfg
        x = context.get_discrete_state(0).get_value().copy()
        s = self._plan_in.Eval(context)
        history = np.r_[s, x[self._n0:-6]]
        old = history[-6:]  # the plan at the estimate's time
        t = context.get_time()
        k = min(int(round(t / T)), self._K - 1)
        com = self._com_in.Eval(context)[:2]
        vel = self._vel_in.Eval(context)[:2]
        p_d, _, e_xi = dcm_feedback(com, vel, old[0:2], old[2:4], old[4:6], self._omega,
                                    cfg.dcm_gain, self._support[k])
        # The DCM error low-passed (the velocity estimate differentiates encoder counts).
        e_xi = x[6:8] + (T / (T + cfg.dcm_filter)) * (e_xi - x[6:8])
        target = np.clip(-cfg.com_gain * e_xi, -cfg.max_offset, cfg.max_offset)
        step = (T / cfg.time_constant) * (target - x[0:2])
        step = np.clip(step, -cfg.max_offset_rate * T, cfg.max_offset_rate * T)
        x[2:4] = step / T
        x[0:2] = x[0:2] + step
        x[4:6], x[6:8] = p_d, e_xi
        j = self._landing[k]
        if self._steps and j >= 0:
            remaining = self._touchdown[k] - t
            shifts = x[self._i_shift].reshape(-1, 2).copy()
            own = shifts[j] - shifts[j - 1]
            # The capture point now (the plan's at the estimate's time plus the error).
            xi = old[0:2] + old[2:4] / self._omega + e_xi
            rows = self._support[k]
            outside = bool(np.any(rows[:, :2] @ xi > rows[:, 2]))
            if remaining > cfg.freeze_time and (outside or np.any(own != 0)):
                lag = (self._L - 1) * T
                horizon = min(remaining + lag, cfg.prediction_horizon)
                shift = step_shift(e_xi, self._omega, horizon, self._side[k],
                                   self._heading[k], cfg)
                # Footstep j takes the shift on top of the stance footstep's (j - 1) own, and
                # every later footstep with it; a change beyond the threshold re-plans.
                if np.linalg.norm(shift - own) > cfg.step_threshold:
                    shifts[j:] = shifts[j - 1] + shift
                    x[self._i_shift] = shifts.ravel()
        x[self._n0:] = history
        discrete_state.get_mutable_vector(0).SetFromVector(x)
        return EventStatus.Succeeded()

    def _calc_com(self, context, output: BasicVector):
        x = context.get_discrete_state(0).get_value()
        s = self._plan_in.Eval(context)
        output.SetFromVector(s + np.r_[x[0:2], x[2:4], 0.0, 0.0])


def AddDcmStabiliser(builder, plan, support, T: float, zc: float, config: StabiliserConfig, *,
                     name: str = "hoap3.stabiliser") -> DcmStabiliser:
    """Adds a DcmStabiliser (connect its inputs and ``com_state`` yourself)."""
    system = builder.AddSystem(DcmStabiliser(plan, support, T, zc, config))
    system.set_name(name)
    return system
