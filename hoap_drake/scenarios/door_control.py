"""The door task's Drake systems: the task timeline, the arm's controller and the task state.

Thesis 4.3.4: the COM part of the plan walks (footsteps -> cart-table -> IK, the walking
systems), the hand part is followed by the arm's Jacobian IK, and during the pull-back the arm's
motors are off ("the hand can passively move along the plane of the door"). Here:

- `DoorTimeline`: when each behaviour runs, from the plan's two walks (approach, pull-back) and
  the hand's two motions (grasp, release).
- `DoorArmController`: the grasping arm's four DC joints. Before the grasp they hold the
  walking posture; in ``grasp`` the grasp point follows the plan's hand spline, carried from
  where the hand really is to where the knob really is (a smooth blend of the two offsets, so
  the plan's shape is kept while the end lands on the knob); in ``pull_back`` the arm is
  passive: its PD targets are the measured angles and rates and its feed-forward torque is 0,
  so the in-plant PD only damps (by about Kp h = 0.05 N m s / rad at the 1 ms step); in
  ``release`` the hand follows the plan's release motion from where it is, and then holds.
  The controller replaces the arm's entries of the walking controller's desired state and
  feed-forward, and tells the walking controller where the arm is (``upper_body_positions``)
  so its whole-body IK moves the COM over the feet with the arm out.
- `DoorTaskState`: the state xi = (x_com, y_com, theta_com, x_hand, y_hand, z_hand) of the
  robot in the door's frame D (= World here), for the behaviour selector and the logs.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from hoap_drake.errors import DataError
from hoap_drake.learning.door.plan import BEHAVIOURS, DoorPlan
from hoap_drake.mimic.arm import ArmDifferentialIK
from hoap_drake.robot.hoap3 import NJ, NQ, NV
#: Time constant of the first-order filter on the arm angles the walking controller's IK sees,
#: s: at the switches to and from the passive arm the commanded angles jump to the measured ones
#: (by the PD's sag), and unfiltered the IK's central differences turn that jump into a spike of
#: feed-forward torque on the legs and the waist.
UPPER_BODY_FILTER_TIME = 0.1
#: Time constant with which a holding arm's commanded rates decay to rest, s: the arm that was
#: passive (moving with the door) is brought to a stop over a few tenths of a second rather
#: than at once, which would ask the shoulder for more than its peak torque.
HOLD_STOP_TIME = 0.15
#: The arm during the pull-back: "passive" (the thesis: motors off, no feed-forward torque, the
#: PD following the measured state) or "compensated" (the same, but the walking controller's
#: inverse-dynamics torques for the arm kept: its weight carried by the shoulder, not the knob).
PULL_ARM_MODES = ("passive", "compensated")


@dataclasses.dataclass(frozen=True)
class DoorTimeline:
    """Start times of the four behaviours and the end of the task, s.

    approach [0, grasp); grasp [grasp, pull_back): the hand's reach ends at
    ``grasp + reach_duration``, when the grasp switches on; pull_back [pull_back, release), its
    last ``release_settle`` seconds standing with the arm holding its angles again (a passive
    arm sags under its weight and drags the door while the robot stands, so the door would be
    let go while still moving); release [release, end].
    """

    approach: float
    grasp: float
    reach_duration: float
    pull_back: float
    release: float
    release_duration: float
    end: float
    release_settle: float = 0.0

    def __post_init__(self):
        t = [self.approach, self.grasp, self.pull_back, self.release, self.end]
        if any(b < a for a, b in zip(t[:-1], t[1:])) or self.grasp + self.reach_duration > self.pull_back:
            raise DataError(f"DoorTimeline: behaviour times {t} (reach {self.reach_duration} s) "
                            "are not in order")

    @property
    def grasp_time(self) -> float:
        """When the hand should be on the knob and the grasp switches on, s."""
        return self.grasp + self.reach_duration

    def behaviour(self, t) -> np.ndarray:
        """The executed behaviour's index (0..3 into BEHAVIOURS) at times t."""
        starts = np.array([self.approach, self.grasp, self.pull_back, self.release])
        return np.clip(np.searchsorted(starts, np.asarray(t, dtype=float) + 1e-12, side="right") - 1,
                       0, 3)


def _smoothstep(s):
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


class DoorArmController(LeafSystem):
    """The grasping arm through the door task (module docstring).

    .. pydrake_system::

        name: DoorArmController
        input_ports:
        - robot_state
        - walking_desired_state
        - walking_feedforward
        output_ports:
        - desired_state
        - feedforward_torque
        - upper_body_positions
        - behaviour
        - hand_position
        - hand_target

    Input ports:
      robot_state (69): the robot's positions (35) and velocities (34), plant order.
      walking_desired_state (56): the walking controller's joint targets and rates.
      walking_feedforward (28): the walking controller's feed-forward torques, N m.

    Output ports:
      desired_state (56): the walking targets with the arm's four joints replaced, rad, rad/s.
      feedforward_torque (28): the walking feed-forward, 0 on the arm while it is passive.
      upper_body_positions (28): joint angles whose arm entries are the arm's, low-passed
        (`UPPER_BODY_FILTER_TIME`), for the walking controller's IK; the other entries are the
        walking posture's.
      behaviour (1): the executed behaviour, an index into BEHAVIOURS.
      hand_position (3): the measured grasp point in World, m.
      hand_target (3): the grasp point's target, m (the measured point while passive).

    Args:
      plan: the robot's DoorPlan (its grasp and release hand splines are used).
      timeline: the behaviours' times.
      knob_W: the knob's centre in World when the door is closed, m.
      upper_body: the walking posture's 28 joint angles (actuator order), rad.
      T: the update period, s.
      gain: the task-space error gain K of the differential IK, 1/s.
      pull_arm: the arm during the pull-back, one of `PULL_ARM_MODES`.
    """

    def __init__(self, plan: DoorPlan, timeline: DoorTimeline, knob_W, upper_body, *,
                 T: float = 0.005, gain: float = 10.0, pull_arm: str = "passive"):
        super().__init__()
        if pull_arm not in PULL_ARM_MODES:
            raise DataError(f"DoorArmController: pull_arm = {pull_arm!r}; expected one of "
                            f"{PULL_ARM_MODES}")
        self._zero_ff = pull_arm == "passive"
        self._ik = ArmDifferentialIK(plan.hand)
        self._arm = self._ik.actuator_indices
        self._timeline = timeline
        self._T, self._gain = float(T), float(gain)
        self._knob = np.asarray(knob_W, dtype=float)
        self._upper = np.asarray(upper_body, dtype=float).copy()
        if self._upper.shape != (NJ,):
            raise DataError(f"DoorArmController: upper_body has shape {self._upper.shape}; "
                            f"give the {NJ} joint angles in actuator order")
        self._reach = plan["grasp"].spline()
        self._reach_T = plan["grasp"].duration
        self._reach_end = self._reach(self._reach_T)[3:]
        self._reach_start = self._reach(0.0)[3:]
        self._release = plan["release"].spline()
        self._release_T = plan["release"].duration
        self._release_start = self._release(0.0)[3:]
        # Discrete state: [t_k, q_cmd (4), qd_cmd (4), p0 (3), passive, p_target (3), p_hand (3),
        # q_filtered (4)]
        self._i_q, self._i_qd, self._i_p0 = slice(1, 5), slice(5, 9), slice(9, 12)
        self._i_passive, self._i_target, self._i_hand = 12, slice(13, 16), slice(16, 19)
        self._i_qf = slice(19, 23)
        x0 = np.zeros(23)
        x0[self._i_q] = self._upper[self._arm]
        x0[self._i_qf] = self._upper[self._arm]
        x0[self._i_p0] = np.nan  # set at the first update of each hand motion
        self._state = self.DeclareDiscreteState(x0)
        self._robot = self.DeclareVectorInputPort("robot_state", NQ + NV)
        self._walk_x = self.DeclareVectorInputPort("walking_desired_state", 2 * NJ)
        self._walk_u = self.DeclareVectorInputPort("walking_feedforward", NJ)
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, 0.0, self._update)
        state_ticket = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort(
            "desired_state", 2 * NJ, self._calc_desired_state,
            prerequisites_of_calc={self.time_ticket(), self._walk_x.ticket(), *state_ticket})
        self.DeclareVectorOutputPort(
            "feedforward_torque", NJ, self._calc_feedforward,
            prerequisites_of_calc={self._walk_u.ticket(), *state_ticket})
        self.DeclareVectorOutputPort("upper_body_positions", NJ, self._calc_upper,
                                     prerequisites_of_calc=state_ticket)
        self.DeclareVectorOutputPort("behaviour", 1, self._calc_behaviour,
                                     prerequisites_of_calc={self.time_ticket()})
        self.DeclareVectorOutputPort("hand_position", 3, self._calc_hand,
                                     prerequisites_of_calc=state_ticket)
        self.DeclareVectorOutputPort("hand_target", 3, self._calc_target,
                                     prerequisites_of_calc=state_ticket)

    @property
    def arm_actuator_indices(self) -> np.ndarray:
        return self._arm.copy()

    def _target(self, t: float, x: np.ndarray, p_hand: np.ndarray):
        """(target, target rate, passive) at time t; sets p0 at a motion's first update."""
        tl = self._timeline
        b = int(tl.behaviour(t))
        if b == 0:
            return None, None, False
        if b == 2:
            if t >= tl.release - tl.release_settle:
                return None, None, False  # hold the angles the passive arm ended at
            return p_hand, np.zeros(3), True
        if b == 1:
            s = t - tl.grasp
            if np.isnan(x[self._i_p0][0]):
                x[self._i_p0] = p_hand
            p0 = x[self._i_p0]
            tau = min(s, self._reach_T)
            w = float(_smoothstep(tau / self._reach_T))
            dw = (6.0 * (tau / self._reach_T) * (1.0 - tau / self._reach_T) / self._reach_T
                  if s < self._reach_T else 0.0)
            d0 = p0 - self._reach_start
            d1 = self._knob - self._reach_end
            p = self._reach(tau)[3:] + (1.0 - w) * d0 + w * d1
            v = (self._reach(tau, 1)[3:] if s < self._reach_T else np.zeros(3)) + dw * (d1 - d0)
            return p, v, False
        # release: the plan's motion from where the hand is when the grasp opens
        s = t - tl.release
        if s < self._T - 1e-12:  # the release's first update (updates are T apart)
            x[self._i_p0] = p_hand
        tau = min(s, self._release_T)
        p = x[self._i_p0] + self._release(tau)[3:] - self._release_start
        v = self._release(tau, 1)[3:] if s < self._release_T else np.zeros(3)
        return p, v, False

    def _update(self, context, discrete_state):
        t = context.get_time()
        x = discrete_state.get_vector(0).CopyToVector()
        xr = self._robot.Eval(context)
        q_robot = xr[:NQ]
        p_hand = self._ik.hand_position(q_robot)
        p, v, passive = self._target(t, x, p_hand)
        if p is None:  # hold: the commanded rates decay to rest (from the passive arm's)
            qd = x[self._i_qd] * math.exp(-self._T / HOLD_STOP_TIME)
            q_next = np.clip(x[self._i_q] + qd * self._T, self._ik.lower, self._ik.upper)
            p = p_hand
        elif passive:
            q_next = q_robot[self._ik.position_indices]
            qd = xr[NQ:][self._ik.velocity_indices]
        else:
            q_next, qd, _ = self._ik.step(q_robot, x[self._i_q], p, v, self._T, self._gain)
        x[0] = t
        x[self._i_q] = q_next
        x[self._i_qd] = qd
        x[self._i_passive] = 1.0 if passive else 0.0
        x[self._i_target] = p
        x[self._i_hand] = p_hand
        x[self._i_qf] += min(1.0, self._T / UPPER_BODY_FILTER_TIME) * (q_next - x[self._i_qf])
        discrete_state.get_mutable_vector(0).SetFromVector(x)
        return EventStatus.Succeeded()

    def _calc_desired_state(self, context, output: BasicVector):
        x = context.get_discrete_state(0).get_value()
        out = self._walk_x.Eval(context).copy()
        dt = context.get_time() - x[0]
        if x[self._i_passive] > 0.5:
            dt = 0.0
        out[self._arm] = x[self._i_q] + x[self._i_qd] * dt
        out[NJ + self._arm] = x[self._i_qd]
        output.SetFromVector(out)

    def _calc_feedforward(self, context, output: BasicVector):
        x = context.get_discrete_state(0).get_value()
        u = self._walk_u.Eval(context).copy()
        if self._zero_ff and x[self._i_passive] > 0.5:
            u[self._arm] = 0.0
        output.SetFromVector(u)

    def _calc_upper(self, context, output: BasicVector):
        q = self._upper.copy()
        q[self._arm] = context.get_discrete_state(0).get_value()[self._i_qf]
        output.SetFromVector(q)

    def _calc_behaviour(self, context, output: BasicVector):
        output.SetAtIndex(0, float(self._timeline.behaviour(context.get_time())))

    def _calc_hand(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(0).get_value()[self._i_hand])

    def _calc_target(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(0).get_value()[self._i_target])


def AddDoorArmController(builder, plan: DoorPlan, timeline: DoorTimeline, knob_W, upper_body, *,
                         T: float = 0.005, gain: float = 10.0, pull_arm: str = "passive",
                         name: str = "hoap3.door_arm_controller") -> DoorArmController:
    """Adds a DoorArmController to `builder` (connect its ports yourself)."""
    system = builder.AddSystem(DoorArmController(plan, timeline, knob_W, upper_body, T=T,
                                                 gain=gain, pull_arm=pull_arm))
    system.set_name(name)
    return system


class DoorTaskState(LeafSystem):
    """The task state xi of thesis 4.3.1 in the door frame D (= World).

    .. pydrake_system::

        name: DoorTaskState
        input_ports:
        - robot_state
        output_ports:
        - xi

    Input ports:
      robot_state (69): the robot's positions and velocities, plant order.

    Output ports:
      xi (6): x_com, y_com (m), theta_com (the pelvis yaw, rad, continuous within (-pi, pi]),
        x_hand, y_hand, z_hand (the grasp point of the grasping hand, m).
    """

    def __init__(self, hand: str = "R"):
        super().__init__()
        self._ik = ArmDifferentialIK(hand)
        self._plant, self._model = self._ik.plant, self._ik.model
        self._base = self._plant.GetBodyByName("WAIST_LINK", self._model)
        self._robot = self.DeclareVectorInputPort("robot_state", NQ + NV)
        self.DeclareVectorOutputPort("xi", 6, self._calc)

    def _calc(self, context, output: BasicVector):
        q = self._robot.Eval(context)[:NQ]
        p_hand = self._ik.hand_position(q)
        ctx = self._ik.context_at(q)
        com = self._plant.CalcCenterOfMassPositionInWorld(ctx, [self._model])
        R = self._plant.EvalBodyPoseInWorld(ctx, self._base).rotation().matrix()
        yaw = math.atan2(R[1, 0], R[0, 0])
        output.SetFromVector(np.r_[com[:2], yaw, p_hand])


def AddDoorTaskState(builder, hand: str = "R", *, name: str = "door.task_state") -> DoorTaskState:
    system = builder.AddSystem(DoorTaskState(hand))
    system.set_name(name)
    return system


__all__ = ["BEHAVIOURS", "DoorTimeline", "DoorArmController", "AddDoorArmController",
           "DoorTaskState", "AddDoorTaskState"]
