"""The walking state estimator: base pose, COM and COM velocity, measured ZMP from the sensors.

What the robot can know of itself from `hoap_drake.robot.sensors` (no plant state is read):

- base orientation R_WB from the IMU: the gyroscope's rate integrated on SO(3),
  R <- R exp([R_BS w_S] dt), with a complementary correction of roll and pitch towards the
  gravity direction the accelerometer reads when its magnitude is within 10 % of g
  (`attitude_gain` per sample; yaw is the integral alone), the IMU's own acceleration (its
  kinematic velocity, below, differenced over a sample) taken out of that reading first;
- base position from the stance foot's kinematics: the stance foot (the sole with the larger
  normal force) is taken as fixed where it was when it became the stance foot, so
  p_WB = p_WS - R_WB p_BS(q) with p_BS(q) the sole's position from the encoders' angles;
- the COM and its velocity from the model (`MakeHoap3DynamicsPlant`) at that base pose and the
  encoders' angles and rates, the base's linear velocity being the one that keeps the stance
  sole still (v_WS = 0) given the gyro's angular velocity;
- the measured ZMP: the soles' CoPs (in their sole frames) placed by the estimated sole poses,
  weighted by their normal forces (thesis eq. 2.55-2.56 measured, as the thesis' force sensors do).

Derivation and measured errors: docs/balance.md#estimator
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.systems.framework import BasicVector, DiagramBuilder, EventStatus, LeafSystem

from hoap_drake.robot.dynamics import MakeHoap3DynamicsPlant
from hoap_drake.robot.hoap3 import BASE_BODY, NJ, SOLE_FRAMES, actuated_joints
from hoap_drake.robot.sensors import IMU_POSE_B, SIDES

GRAVITY = 9.81

#: The estimate's discrete state: [quaternion w x y z (4), p_WB (3), p_WS anchor (3), stance
#: (1: 0 right, 1 left), com (3), com velocity (3), zmp (2), the IMU's velocity v_WS (3), 1 after the first update, the IMU's acceleration low-passed (3)].
_IQ, _IP, _IA, _IS, _IC, _IV, _IZ, _II, _IT, _IA2 = (
    slice(0, 4), slice(4, 7), slice(7, 10), 10, slice(11, 14), slice(14, 17), slice(17, 19),
    slice(19, 22), 22, slice(23, 26))
_N = 26


def _exp_so3(w: np.ndarray) -> np.ndarray:
    """The rotation matrix exp([w]) of a rotation vector w (rad)."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    return AngleAxis(angle, w / angle).rotation()


class WalkingStateEstimator(LeafSystem):
    """The estimate of the module docstring, updated every `period`.

    .. pydrake_system::

        name: WalkingStateEstimator
        input_ports:
        - joint_positions
        - joint_velocities
        - measured_acceleration
        - measured_angular_velocity
        - sole_normal_forces
        - sole_cop_S
        output_ports:
        - com_estimate
        - com_velocity_estimate
        - zmp_measured
        - base_pose_estimate
        - stance_foot

    Input ports (from `AddHoap3Sensors`):
      joint_positions (28), joint_velocities (28): encoders, actuator order, rad and rad/s.
      measured_acceleration (3): the IMU's specific force in its frame S, m/s^2.
      measured_angular_velocity (3): the IMU's rate in S, rad/s.
      sole_normal_forces (2): right, left, N.
      sole_cop_S (4): right (x, y), left (x, y) in each sole frame, m (NaN unloaded).

    Output ports:
      com_estimate (3): p_WCom, m.
      com_velocity_estimate (3): v_WCom, m/s.
      zmp_measured (2): the measured ZMP in World (x, y), m; NaN with no load.
      base_pose_estimate (7): X_WB as quaternion (w, x, y, z) then position, m.
      stance_foot (1): 0 for the right, 1 for the left sole.

    Args:
      q_init: the robot's positions at t = 0 (35: base quaternion w x y z and position, then
        the joints in the plant's order): where it starts, known (the right sole's anchor).
      period: the update period, s (the sensors').
      attitude_gain: the complementary filter's correction per sample (0: gyro alone).
      switch_force: a foot becomes the stance foot when it carries this much more than the
        other, N.
      accel_filter: the time constant of the low-pass on the IMU's kinematic acceleration, s.
    """

    def __init__(self, q_init: np.ndarray, period: float, *,
                 attitude_gain: float = 0.002, switch_force: float = 5.0,
                 accel_filter: float = 0.05):
        super().__init__()
        self._plant, self._model = MakeHoap3DynamicsPlant()
        self._context = self._plant.CreateDefaultContext()
        self._period = period
        self._gain = attitude_gain
        self._switch = switch_force
        self._accel_filter = accel_filter
        joints = actuated_joints(self._plant, self._model)
        self._iq = np.array([j.position_start() for j in joints])
        self._iv = np.array([j.velocity_start() for j in joints])
        self._base = self._plant.GetBodyByName(BASE_BODY, self._model)
        self._soles = {s: self._plant.GetFrameByName(SOLE_FRAMES[s], self._model) for s in SIDES}
        self._R_BS = IMU_POSE_B.rotation().matrix()
        self._p_BS = IMU_POSE_B.translation()
        q_init = np.asarray(q_init, dtype=float)
        x0 = np.zeros(_N)
        x0[_IQ] = q_init[0:4] / np.linalg.norm(q_init[0:4])
        x0[_IP] = q_init[4:7]
        self._set(RigidTransform(Quaternion(x0[_IQ]), x0[_IP]), q_init[self._iq], np.zeros(NJ),
                  np.zeros(6))
        x0[_IA] = self._sole_pose("R").translation()  # starts on the right sole, anchored
        x0[_IS] = 0
        x0[_IC] = self._plant.CalcCenterOfMassPositionInWorld(self._context, [self._model])
        x0[_IZ] = np.nan
        self._state = self.DeclareDiscreteState(x0)
        self._inputs = [self.DeclareVectorInputPort(name, n) for name, n in (
            ("joint_positions", NJ), ("joint_velocities", NJ), ("measured_acceleration", 3),
            ("measured_angular_velocity", 3), ("sole_normal_forces", 2), ("sole_cop_S", 4))]
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        ticket = {self.discrete_state_ticket(self._state)}
        for name, sl in (("com_estimate", _IC), ("com_velocity_estimate", _IV),
                         ("zmp_measured", _IZ)):
            self.DeclareVectorOutputPort(
                name, sl.stop - sl.start,
                lambda c, o, sl=sl: o.SetFromVector(c.get_discrete_state(0).get_value()[sl]),
                prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "base_pose_estimate", 7,
            lambda c, o: o.SetFromVector(c.get_discrete_state(0).get_value()[0:7]),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "stance_foot", 1,
            lambda c, o: o.SetFromVector([c.get_discrete_state(0).get_value()[_IS]]),
            prerequisites_of_calc=ticket)

    def _set(self, X_WB: RigidTransform, q: np.ndarray, qd: np.ndarray, V_base: np.ndarray):
        x = np.zeros(self._plant.num_positions())
        x[0:4] = X_WB.rotation().ToQuaternion().wxyz()
        x[4:7] = X_WB.translation()
        x[self._iq] = q
        v = np.zeros(self._plant.num_velocities())
        v[0:6] = V_base
        v[self._iv] = qd
        self._plant.SetPositions(self._context, x)
        self._plant.SetVelocities(self._context, v)

    def _sole_pose(self, side: str) -> RigidTransform:
        return self._soles[side].CalcPoseInWorld(self._context)

    def _update(self, context, discrete_state):
        x = context.get_discrete_state(0).get_value().copy()
        q, qd, acc, gyro, forces, cops = (port.Eval(context) for port in self._inputs)
        dt = self._period
        # Attitude, predicted: the gyro's rate integrated.
        R = Quaternion(x[_IQ] / np.linalg.norm(x[_IQ])).rotation()
        w_B = self._R_BS @ gyro
        R_WB = RotationMatrix(R @ _exp_so3(w_B * dt))
        # Stance: the sole carrying clearly more; re-anchor it where it is now.
        stance = int(x[_IS])
        other = 1 - stance
        if forces[other] > forces[stance] + self._switch:
            self._set(RigidTransform(R_WB, x[_IP]), q, qd, np.zeros(6))
            x[_IA] = self._sole_pose(SIDES[other]).translation()
            stance = other
        side = SIDES[stance]
        # Base position from the anchored stance sole.
        self._set(RigidTransform(R_WB), q, qd, np.zeros(6))
        p_WB = x[_IA] - self._sole_pose(side).translation()
        X_WB = RigidTransform(R_WB, p_WB)
        # Base velocity: the gyro's rate, and the linear velocity that keeps the sole still.
        w_W = R_WB.matrix() @ w_B
        self._set(X_WB, q, qd, np.r_[w_W, np.zeros(3)])
        v_sole = self._soles[side].CalcSpatialVelocityInWorld(self._context).translational()
        v_WB = -v_sole
        self._set(X_WB, q, qd, np.r_[w_W, v_WB])
        com = self._plant.CalcCenterOfMassPositionInWorld(self._context, [self._model])
        vcom = self._plant.CalcCenterOfMassTranslationalVelocityInWorld(self._context,
                                                                         [self._model])
        # Measured ZMP: the soles' CoPs at their estimated poses, weighted by their loads.
        total, moment = 0.0, np.zeros(2)
        for i, s in enumerate(SIDES):
            cop = cops[2 * i: 2 * i + 2]
            if np.all(np.isfinite(cop)) and forces[i] > 0:
                p = self._sole_pose(s) @ np.r_[cop, 0.0]
                total += forces[i]
                moment += forces[i] * p[:2]
        # Attitude, corrected: the specific force is a_WS - g; less the IMU's own acceleration
        # (its kinematic velocity differenced over the sample) it is -g, pointing up; roll and
        # pitch are pulled towards it.
        v_imu = v_WB + np.cross(w_W, R_WB.matrix() @ self._p_BS)
        R = R_WB.matrix()
        if self._gain > 0 and x[_IT] > 0:
            # The IMU's own acceleration, low-passed (time constant `accel_filter`): the
            # difference of encoder-derived velocities is too noisy to take raw.
            x[_IA2] += (dt / (dt + self._accel_filter)) * ((v_imu - x[_II]) / dt - x[_IA2])
            up_B = self._R_BS @ acc - R.T @ x[_IA2]
            norm = float(np.linalg.norm(up_B))
            if abs(norm - GRAVITY) < 0.1 * GRAVITY:
                up_predicted = R.T @ np.array([0.0, 0.0, 1.0])
                R = R @ _exp_so3(self._gain * np.cross(up_B / norm, up_predicted))
        quaternion = RotationMatrix(R).ToQuaternion().wxyz()
        x[_IQ] = quaternion / np.linalg.norm(quaternion)
        x[_IP] = p_WB
        x[_IS] = stance
        x[_IC] = com
        x[_IV] = vcom
        x[_IZ] = moment / total if total > 0 else np.nan
        x[_II] = v_imu
        x[_IT] = 1.0
        discrete_state.get_mutable_vector(0).SetFromVector(x)
        return EventStatus.Succeeded()


def AddWalkingStateEstimator(builder: DiagramBuilder, sensor_ports: dict, q_init: np.ndarray,
                             period: float, *,
                             name: str = "hoap3.state_estimator",
                             **kwargs) -> WalkingStateEstimator:
    """Adds a WalkingStateEstimator fed by `sensor_ports` (`Hoap3Sensors.ports`)."""
    system = builder.AddSystem(WalkingStateEstimator(q_init, period, **kwargs))
    system.set_name(name)
    for port in ("joint_positions", "joint_velocities", "measured_acceleration",
                 "measured_angular_velocity", "sole_normal_forces", "sole_cop_S"):
        builder.Connect(sensor_ports[port], system.GetInputPort(port))
    return system
