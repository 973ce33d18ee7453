"""The walking controller: COM plan + footsteps -> joint targets and feed-forward torques.

Thesis 2.3.4. `WalkingController` (a discrete Drake system updated at the planner's period T)
takes the planner's COM state and jerk, solves the whole-body IK (`WholeBodyIK`) one sample
ahead, differentiates the IK centrally for joint rates and accelerations, turns them into
feed-forward torques on the supporting feet (`SupportInverseDynamics`), and extrapolates the
desired state to second order between updates for the in-plant PD. `right_foot_share` splits
the load in double support by where the ZMP reference lies between the feet.

Derivations and findings: docs/chapter2.md#walking-controller
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from hoap_drake.robot.dynamics import MakeHoap3DynamicsPlant
from hoap_drake.robot.hoap3 import NJ, NQ, NV, actuated_joints, posture
from hoap_drake.walking.feedforward import SupportInverseDynamics
from hoap_drake.walking.footsteps import FootstepPlan
from hoap_drake.walking.support import zmp_reference
from hoap_drake.walking.swing import foot_trajectories
from hoap_drake.walking.ik import sole_pose
from hoap_drake.walking.whole_body_ik import WholeBodyIK



def right_foot_share(in_contact_r: bool, in_contact_l: bool, zmp_xy, p_r, p_l) -> float:
    """The right foot's share of the load: 1 or 0 on one foot; on two, by where the ZMP lies
    along the segment between the feet (projected, clipped to [0, 1])."""
    if in_contact_r and not in_contact_l:
        return 1.0
    if in_contact_l and not in_contact_r:
        return 0.0
    d = np.asarray(p_l[:2]) - np.asarray(p_r[:2])
    s = float(np.dot(np.asarray(zmp_xy) - p_r[:2], d) / np.dot(d, d))
    return float(np.clip(1.0 - s, 0.0, 1.0))


class WalkingController(LeafSystem):
    """Whole-body IK and inverse-dynamics feed-forward of a walk.

    Derivation: docs/chapter2.md#walking-controller.

    .. pydrake_system::

        name: WalkingController
        input_ports:
        - com_state
        - com_jerk
        - upper_body_positions (optional)
        - footstep_shifts (optional)
        output_ports:
        - desired_state
        - feedforward_torque
        - positions_desired

    Input ports:
      com_state (6): COM (x, y) m, (xd, yd) m/s, (xdd, ydd) m/s^2 at the current sample time.
      com_jerk (2): the COM jerk over the coming sample, m/s^3.
      upper_body_positions (28, only with ``upper_body_input``): joint angles (rad) in actuator
        order of which the arms, head and waist are used (legs ignored): the upper body the IK
        and the inverse dynamics assume from this update on (e.g. an arm reaching out, whose
        COM shift the legs then compensate). Its rates come from the same central differences.

    Output ports:
      desired_state (56): joint angles (rad) then rates (rad/s) in actuator order, for the
        plant's `desired_state` input (in-plant PD).
      feedforward_torque (28): joint torques (N m) in actuator order, for the plant's actuation.
      positions_desired (35): the planned positions of the whole robot (floating base first, in
        the plant order of the robot), for logging.

    Args:
      plan: the footstep plan (the swing trajectories and ZMP reference come from it).
      T: the update period, s (the planner's).
      zc: the COM height, m.
      upper_body: joint angles of the arms, head and waist (default: the `standing` posture).
      upper_body_input: declare the ``upper_body_positions`` input (then it must be connected).
      shift_input: declare the ``footstep_shifts`` input (2 N: each footstep's shift, m, from
        the stabiliser's step adjustment): the feet re-planned from the shifted footsteps, the
        swinging foot blended into its new path by touch-down.
    """

    def __init__(self, plan: FootstepPlan, T: float, zc: float, upper_body=None, *,
                 upper_body_input: bool = False, shift_input: bool = False):
        super().__init__()
        self._T = T
        self._zc = zc
        self._plant, self._model = MakeHoap3DynamicsPlant()
        self._context = self._plant.CreateDefaultContext()
        self._ik = WholeBodyIK(self._plant, self._model,
                               upper_body=upper_body if upper_body is not None else posture("standing"))
        self._id = SupportInverseDynamics(self._plant, self._model)
        self._plan = plan
        self._feet = foot_trajectories(plan, T)
        self._t_ref, self._zmp_ref = zmp_reference(plan, T)
        self._shifts = None
        self._K = len(self._t_ref)
        joints = actuated_joints(self._plant, self._model)
        self._q_joint = np.array([j.position_start() for j in joints])
        self._v_joint = np.array([j.velocity_start() for j in joints])
        # Discrete state: [t_k, q_{k-1} (35), q_k (35), v_k (34), a_k (34), tau_k (28)].
        self._i_t = 0
        self._i_qprev = slice(1, 1 + NQ)
        self._i_q = slice(1 + NQ, 1 + 2 * NQ)
        self._i_v = slice(1 + 2 * NQ, 1 + 2 * NQ + NV)
        self._i_a = slice(1 + 2 * NQ + NV, 1 + 2 * NQ + 2 * NV)
        self._i_tau = slice(1 + 2 * NQ + 2 * NV, 1 + 2 * NQ + 2 * NV + NJ)
        # Indices into the state of the joints' q_k, v_k, a_k (what desired_state reads).
        self._i_desired_q = self._i_qprev.start + self._q_joint
        self._i_desired_v = self._i_v.start + self._v_joint
        self._i_desired_a = self._i_a.start + self._v_joint
        q0 = self.positions_at(0, self._zmp_ref[0])
        x0 = np.zeros(1 + 2 * NQ + 2 * NV + NJ)
        x0[self._i_qprev] = q0
        x0[self._i_q] = q0
        self._state = self.DeclareDiscreteState(x0)
        self._com_state = self.DeclareVectorInputPort("com_state", 6)
        self._com_jerk = self.DeclareVectorInputPort("com_jerk", 2)
        self._upper = (self.DeclareVectorInputPort("upper_body_positions", NJ)
                       if upper_body_input else None)
        self._shift_in = None
        if shift_input:
            self._shift_in = self.DeclareVectorInputPort("footstep_shifts", 2 * len(plan.steps))
            self.DeclareInitializationPublishEvent(self._reset_shifts)
        self.DeclarePeriodicDiscreteUpdateEvent(T, 0.0, self._update)
        self.DeclareVectorOutputPort("desired_state", 2 * NJ, self._calc_desired_state,
                                     prerequisites_of_calc={self.time_ticket(),
                                                            self.discrete_state_ticket(self._state)})
        self.DeclareVectorOutputPort("feedforward_torque", NJ, self._calc_feedforward,
                                     prerequisites_of_calc={self.discrete_state_ticket(self._state)})
        self.DeclareVectorOutputPort("positions_desired", NQ, self._calc_positions,
                                     prerequisites_of_calc={self.discrete_state_ticket(self._state)})
        self._initial_positions = q0

    @property
    def initial_positions(self) -> np.ndarray:
        """The robot's positions (35,) at t = 0: the IK of the plan's first sample."""
        return self._initial_positions.copy()

    def positions_at(self, k: int, com_xy) -> np.ndarray:
        """The IK positions (35,) for sample k with the COM at (com_xy, zc)."""
        k = int(np.clip(k, 0, self._K - 1))
        fr, fl = self._feet["R"], self._feet["L"]
        X_WP, qj = self._ik.solve((com_xy[0], com_xy[1], self._zc), sole_pose(fr.p[k], fr.yaw[k]),
                                  sole_pose(fl.p[k], fl.yaw[k]),
                                  where=f"t = {k * self._T:.3f} s")
        return self._ik.full_positions(X_WP, qj)

    def _qdot_to_v(self, q, qdot):
        self._plant.SetPositions(self._context, q)
        return self._plant.MapQDotToVelocity(self._context, qdot)

    def _reset_shifts(self, context):
        self._feet = foot_trajectories(self._plan, self._T)
        self._zmp_ref = zmp_reference(self._plan, self._T)[1]
        self._shifts = None
        return EventStatus.Succeeded()

    def _replan(self, context, k: int):
        """Re-plans the feet (and the load split's ZMP reference) from shifted footsteps; the
        foot in the air blends from its current path into the new one by touch-down."""
        shifts = self._shift_in.Eval(context)
        if self._shifts is not None and np.array_equal(shifts, self._shifts):
            return
        self._shifts = shifts.copy()
        if not np.any(shifts):
            return
        from hoap_drake.walking.stabiliser import shifted_plan

        plan = shifted_plan(self._plan, shifts)
        new = foot_trajectories(plan, self._T)
        self._zmp_ref = zmp_reference(plan, self._T)[1]
        k0 = int(np.clip(k + 1, 0, self._K - 1))
        for side, old in self._feet.items():
            tr = new[side]
            if not old.in_contact[k0]:
                landed = np.flatnonzero(tr.in_contact[k0:])
                k1 = k0 + (int(landed[0]) if landed.size else self._K - 1 - k0)
                if k1 > k0:
                    tau = (np.arange(k0, k1 + 1) - k0) / (k1 - k0)
                    r = (tau * tau * (3 - 2 * tau))[:, None]
                    seg = slice(k0, k1 + 1)
                    tr.p[seg, :2] = old.p[seg, :2] + r * (tr.p[seg, :2] - old.p[seg, :2])
            tr.p[:k0] = old.p[:k0]
            self._feet[side] = tr

    def _update(self, context, discrete_state):
        T = self._T
        k = int(round(context.get_time() / T))
        if self._shift_in is not None:
            self._replan(context, k)
        x = discrete_state.get_vector(0).CopyToVector()
        s = self._com_state.Eval(context)
        j = self._com_jerk.Eval(context)
        if self._upper is not None:
            self._ik.set_upper_body_positions(self._upper.Eval(context))
        p, v, a = s[0:2], s[2:4], s[4:6]
        if k == 0:
            # At rest at the start: the previous sample is the current one.
            q_prev = q_k = x[self._i_q]
        else:
            q_prev, q_k = x[self._i_qprev], x[self._i_q]
        com_next = p + v * T + a * T * T / 2 + j * T ** 3 / 6
        q_next = self.positions_at(k + 1, com_next)
        v_minus = self._qdot_to_v(q_k, (q_k - q_prev) / T)
        v_plus = self._qdot_to_v(q_k, (q_next - q_k) / T)
        v_k = 0.5 * (v_minus + v_plus)
        a_k = (v_plus - v_minus) / T
        kk = min(k, self._K - 1)
        fr, fl = self._feet["R"], self._feet["L"]
        share = right_foot_share(fr.in_contact[kk], fl.in_contact[kk], self._zmp_ref[kk],
                                 fr.p[kk], fl.p[kk])
        tau, _ = self._id.solve(q_k, v_k, a_k, share, where=f"t = {k * T:.3f} s")
        x[self._i_t] = k * T
        x[self._i_qprev] = q_k
        x[self._i_q] = q_next
        x[self._i_v] = v_k
        x[self._i_a] = a_k
        x[self._i_tau] = tau
        discrete_state.get_mutable_vector(0).SetFromVector(x)
        return EventStatus.Succeeded()

    # The state after the update at t_k holds q_{k+1} as "current" for the next update; the
    # desired state at t in [t_k, t_{k+1}) is the expansion about q_k = the state's q_prev.
    def _calc_desired_state(self, context, output: BasicVector):
        # Evaluated at every plant step: plain indexing only (np.r_ costs ~20 us a call).
        x = context.get_discrete_state(0).get_value()
        dt = context.get_time() - x[0]
        q, v, a = x[self._i_desired_q], x[self._i_desired_v], x[self._i_desired_a]
        out = output.get_mutable_value()
        out[:NJ] = q + (v + 0.5 * a * dt) * dt
        out[NJ:] = v + a * dt

    def _calc_feedforward(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(0).get_value()[self._i_tau])

    def _calc_positions(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(0).get_value()[self._i_qprev])


def AddWalkingController(builder, plan: FootstepPlan, T: float, zc: float, *,
                         name: str = "hoap3.walking_controller", upper_body=None,
                         upper_body_input: bool = False,
                         shift_input: bool = False) -> WalkingController:
    """Adds a WalkingController to `builder` (connect its ports yourself)."""
    system = builder.AddSystem(WalkingController(plan, T, zc, upper_body,
                                                 upper_body_input=upper_body_input,
                                                 shift_input=shift_input))
    system.set_name(name)
    return system
