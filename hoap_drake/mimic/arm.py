"""Differential inverse kinematics of one HOAP-3 arm: the hand's grasp point follows a path.

Thesis 4.3.4 ("the joint trajectory is computed using the humanoid Jacobian"), for the four DC
joints of one arm (shoulder pitch, roll, yaw, elbow):

    qdot = J+ (v_d + K (p_d - p)) + (I - J# J) k_0 g(q),     J+ = J^T (J J^T + lambda^2 I)^-1

with J the grasp point's 3 x 4 Jacobian on the *measured* configuration, a damped
pseudo-inverse, a null-space term down Liegeois' joint-limit cost, and the commanded angles
integrated and clipped inside the limits. The grasp point (`hoap_drake.robot.hoap3.GRASP_POINT_H`
on `hand_link_name`) is the centre of the gripper. `ArmDifferentialIK` is plain numpy on a
private plant (`MakeHoap3DynamicsPlant`); the Drake system that schedules it is in the door
scenario.

Derivations and findings: docs/chapter2.md#arm-mimicking
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from hoap_drake.errors import DataError
from hoap_drake.robot.dynamics import MakeHoap3DynamicsPlant
from hoap_drake.robot.hoap3 import GRASP_POINT_H, actuated_joints, hand_link_name

__all__ = ["arm_joint_names", "ArmDifferentialIK"]


def arm_joint_names(side: str) -> list[str]:
    """The four DC joints of an arm, shoulder to elbow."""
    _check_side(side)
    return [f"{side}ARM_JOINT{k}" for k in (1, 2, 3, 4)]


def _check_side(side):
    if side not in ("R", "L"):
        raise DataError(f"arm side = {side!r}: expected 'R' or 'L'")


class ArmDifferentialIK:
    """The differential IK of docs/chapter2.md#arm-mimicking for one arm.

    Args:
      side: "R" or "L".
      damping: lambda of the damped pseudo-inverse, m.
      null_gain: k_0 of the null-space joint-limit term, 1/s.
      limit_margin: the commanded angles stay this far inside the joint limits, rad.

    Attributes:
      joint_names: the arm's joints; actuator_indices: their indices in the robot's actuator
      order (`actuated_joints`), for the 28-vectors of the controllers; position_indices,
      velocity_indices: theirs in the robot's positions (35) and velocities (34).
    """

    def __init__(self, side: str = "R", *, damping: float = 0.02, null_gain: float = 20.0,
                 limit_margin: float = math.radians(3.0)):
        _check_side(side)
        for name, v in (("damping", damping), ("null_gain", null_gain),
                        ("limit_margin", limit_margin)):
            if not (math.isfinite(v) and v >= 0):
                raise DataError(f"ArmDifferentialIK: {name} = {v!r} must be finite and >= 0")
        self.side = side
        self.damping, self.null_gain = float(damping), float(null_gain)
        self.plant, self.model = MakeHoap3DynamicsPlant()
        self._context = self.plant.CreateDefaultContext()
        self._hand = self.plant.GetBodyByName(hand_link_name(side), self.model).body_frame()
        self.joint_names = arm_joint_names(side)
        joints = [self.plant.GetJointByName(n, self.model) for n in self.joint_names]
        self._iv = np.array([j.velocity_start() for j in joints])
        self.position_indices = np.array([j.position_start() for j in joints])
        self.velocity_indices = self._iv.copy()
        order = [j.name() for j in actuated_joints(self.plant, self.model)]
        self.actuator_indices = np.array([order.index(n) for n in self.joint_names])
        lower = np.array([j.position_lower_limits()[0] for j in joints])
        upper = np.array([j.position_upper_limits()[0] for j in joints])
        if np.any(upper - lower <= 2 * limit_margin):
            raise DataError(f"ArmDifferentialIK: limit_margin {limit_margin} rad leaves no range")
        self.lower, self.upper = lower + limit_margin, upper - limit_margin
        self._mid, self._range = 0.5 * (lower + upper), upper - lower
        self.nq = self.plant.num_positions(self.model)

    def _set(self, q_robot) -> None:
        q = np.asarray(q_robot, dtype=float)
        if q.shape != (self.nq,) or not np.all(np.isfinite(q)):
            raise DataError(f"ArmDifferentialIK: robot positions of shape {q.shape}; expected "
                            f"({self.nq},) finite (floating base first, plant order)")
        self.plant.SetPositions(self._context, self.model, q)

    def context_at(self, q_robot):
        """The private plant's context at the robot positions (35,) (read-only use)."""
        self._set(q_robot)
        return self._context

    def hand_position(self, q_robot) -> np.ndarray:
        """The grasp point in World for the robot positions (35,), m."""
        self._set(q_robot)
        return self.plant.CalcPointsPositions(self._context, self._hand, GRASP_POINT_H[:, None],
                                              self.plant.world_frame())[:, 0]

    def jacobian(self, q_robot) -> np.ndarray:
        """d p_hand / d q_arm (3 x 4) at the robot positions (35,)."""
        self._set(q_robot)
        J = self.plant.CalcJacobianTranslationalVelocity(
            self._context, JacobianWrtVariable.kV, self._hand, GRASP_POINT_H,
            self.plant.world_frame(), self.plant.world_frame())
        return J[:, self._iv]

    def limit_gradient(self, q_arm) -> np.ndarray:
        """g = -dH/dq of Liegeois' cost (docs/chapter2.md#arm-mimicking), 1/rad."""
        return -2.0 * (np.asarray(q_arm) - self._mid) / self._range ** 2

    def rates(self, q_robot, q_arm, v_task, dt: float | None = None) -> np.ndarray:
        """qdot (4,) for the task-space velocity v_task (3,) at the measured robot positions;
        the null-space term is evaluated at the commanded arm angles q_arm.

        With a step dt, a joint that the step would push past its (margin-reduced) limit is
        locked (its Jacobian column and null-space row removed) and the rates are solved again
        for the others, so a saturated joint does not stall the task (up to 4 passes)."""
        J_full = self.jacobian(q_robot)
        v_task = np.asarray(v_task, dtype=float)
        q_arm = np.asarray(q_arm, dtype=float)
        free = np.ones(4, dtype=bool)
        for _ in range(4):
            J = J_full * free[None, :]
            JJt = J @ J.T + self.damping ** 2 * np.eye(3)
            J_pinv = J.T @ np.linalg.solve(JJt, np.eye(3))
            # The exact projector (not the damped inverse's), so the joint-limit term cannot
            # leak into the task and leave a steady-state error.
            N = (np.eye(4) - np.linalg.pinv(J, rcond=1e-6) @ J) * free[:, None]
            qd = J_pinv @ v_task + N @ (self.null_gain * self.limit_gradient(q_arm))
            if dt is None:
                return qd
            q_next = q_arm + qd * dt
            blocked = free & (((q_next > self.upper) & (qd > 0)) | ((q_next < self.lower) & (qd < 0)))
            if not blocked.any():
                return qd
            free &= ~blocked
        return qd * free

    def step(self, q_robot, q_arm, p_target, v_target, dt: float, gain: float):
        """One update: (q_arm_next (4,), qdot (4,), p_hand (3,)).

        v = v_target + gain (p_target - p_hand(q_robot)); the commanded angles q_arm move by
        qdot dt and are clipped to the limits (less the margin).
        """
        p = self.hand_position(q_robot)
        v = np.asarray(v_target, dtype=float) + gain * (np.asarray(p_target, dtype=float) - p)
        qd = self.rates(q_robot, q_arm, v, dt)
        q_next = np.clip(np.asarray(q_arm, dtype=float) + qd * dt, self.lower, self.upper)
        return q_next, (q_next - np.asarray(q_arm)) / dt, p
