"""HOAP-3's own sensors as Drake systems: joint encoders, the trunk IMU, the sole force sensors.

HOAP-3 (thesis Appendix A; its manual) senses its joint angles by encoders, the trunk's
acceleration and angular velocity by a 3-axis accelerometer and gyroscope, and the feet's
loads by four force sensors per sole. Each sensor here samples the plant every
`SensorConfig.period` (a discrete system: what it reports between samples is the last sample).

- `Hoap3Encoders`: the actuated joint angles quantised to `encoder_resolution`, and their
  rates by the backward difference of two quantised samples (how an encoder gives a rate).
- The IMU: Drake's `Accelerometer` and `Gyroscope` on the IMU body at `IMU_POSE_B` (the
  accelerometer's place in mc-hoap3's HOAP-3 model: WAIST, (-32.5, 0, 109.5) mm), then
  `ImuNoise`: a constant bias per run and white noise per sample, drawn from the scenario's
  seed root (`hoap_drake.seeds`, child ``imu_noise``).
- `SoleForceSensors`: per foot, the normal force and the centre of pressure in the sole frame
  S (what the four load cells of a sole give, summed), from the plant's contact results
  (point pairs and hydroelastic surfaces with the ground model).

`AddHoap3Sensors(builder, plant, model, scene_graph, config, seed)` adds and wires them all.
Findings and the estimator that reads them: docs/balance.md.
"""


import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import BasicVector, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.sensors import Accelerometer, Gyroscope

from hoap_drake.errors import ConfigError, require_number
from hoap_drake.robot.contact import FOOT_BODIES
from hoap_drake.robot.hoap3 import BASE_BODY, NJ, SOLE_FRAMES, actuated_joints

#: The body carrying the IMU, and the IMU frame S in it (mc-hoap3: the accelerometer in WAIST at
#: (-32.5, 0, 109.5) mm, axes along the body's).
IMU_BODY = BASE_BODY
IMU_POSE_B = RigidTransform([-0.0325, 0.0, 0.1095])

#: The sides of the soles in the order of every two-foot output (right, then left).
SIDES = ("R", "L")


@dataclasses.dataclass
class SensorConfig:
    """The sensors' sampling, resolution and noise (the numbers the manual does not give are
    assumptions, named as such in docs/balance.md).

    Attributes:
      period: the sampling period of every sensor, s.
      encoder_resolution: one encoder count, rad (0: no quantisation).
      gyro_noise: the gyroscope's white noise per sample (standard deviation), rad/s.
      gyro_bias: the standard deviation of the gyroscope's constant bias per axis, rad/s.
      accel_noise: the accelerometer's white noise per sample, m/s^2.
      accel_bias: the standard deviation of the accelerometer's constant bias per axis, m/s^2.
      force_noise: the sole force sensors' white noise on each normal force, N.
      load_threshold: below this normal force a sole's CoP is reported as NaN, N.
    """

    period: float = 0.005
    encoder_resolution: float = 2.0 * math.pi / 65536.0
    gyro_noise: float = 0.005
    gyro_bias: float = 0.005
    accel_noise: float = 0.05
    accel_bias: float = 0.05
    force_noise: float = 0.05
    load_threshold: float = 1.0

    def validate(self, where: str = "sensors") -> "SensorConfig":
        require_number(self.period, f"{where}.period", 1e-4, 0.1, unit="s")
        for name, hi in (("encoder_resolution", 0.1), ("gyro_noise", 1.0), ("gyro_bias", 1.0),
                         ("accel_noise", 10.0), ("accel_bias", 10.0), ("force_noise", 10.0),
                         ("load_threshold", 50.0)):
            require_number(getattr(self, name), f"{where}.{name}", 0.0, hi)
        return self


def quantise(x: np.ndarray, resolution: float) -> np.ndarray:
    """`x` rounded to the nearest multiple of `resolution` (unchanged for resolution 0)."""
    x = np.asarray(x, dtype=float)
    return x if resolution <= 0 else np.round(x / resolution) * resolution


def sample_noise(seed: int, stream: int, k: int, n: int) -> np.ndarray:
    """n standard normal numbers for sample k of a sensor's noise `stream`, a pure function of
    (seed, stream, k): the same run draws the same noise however often a port is evaluated."""
    return np.random.default_rng([int(seed), int(stream), int(k)]).standard_normal(n)


class Hoap3Encoders(LeafSystem):
    """Joint encoders: quantised joint angles and their backward-difference rates.

    .. pydrake_system::

        name: Hoap3Encoders
        input_ports:
        - state
        output_ports:
        - joint_positions
        - joint_velocities

    Input ports:
      state (69): the robot's plant state (the model instance's positions then velocities).

    Output ports:
      joint_positions (28): the actuated joint angles, actuator order, quantised, rad.
      joint_velocities (28): (q_k - q_{k-1}) / period of the quantised samples, rad/s (0 at the
        first sample).
    """

    def __init__(self, plant: MultibodyPlant, model: ModelInstanceIndex, config: SensorConfig):
        super().__init__()
        config.validate()
        joints = actuated_joints(plant, model)
        # The model's positions are contiguous in the plant's: index them from its first.
        start = min(plant.get_joint(i).position_start() for i in plant.GetJointIndices(model)
                    if plant.get_joint(i).num_positions() > 0)
        self._iq = np.array([j.position_start() - start for j in joints])
        self._res = config.encoder_resolution
        self._period = config.period
        self._state = self.DeclareDiscreteState(2 * NJ)  # [q_k, q_{k-1}]
        self.DeclareVectorInputPort("state", plant.num_multibody_states(model))
        self.DeclareInitializationDiscreteUpdateEvent(self._initialise)
        self.DeclarePeriodicDiscreteUpdateEvent(config.period, 0.0, self._sample)
        ticket = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort("joint_positions", NJ, self._calc_q,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("joint_velocities", NJ, self._calc_v,
                                     prerequisites_of_calc=ticket)

    def _read(self, context):
        return quantise(self.get_input_port(0).Eval(context)[self._iq], self._res)

    def _initialise(self, context, discrete_state):
        q = self._read(context)
        discrete_state.get_mutable_vector(0).SetFromVector(np.r_[q, q])
        return EventStatus.Succeeded()

    def _sample(self, context, discrete_state):
        old = context.get_discrete_state(0).get_value()
        discrete_state.get_mutable_vector(0).SetFromVector(np.r_[self._read(context), old[:NJ]])
        return EventStatus.Succeeded()

    def _calc_q(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(0).get_value()[:NJ])

    def _calc_v(self, context, output: BasicVector):
        x = context.get_discrete_state(0).get_value()
        output.SetFromVector((x[:NJ] - x[NJ:]) / self._period)


class ImuNoise(LeafSystem):
    """Samples an ideal IMU (Drake's Accelerometer and Gyroscope) and adds bias and noise.

    .. pydrake_system::

        name: ImuNoise
        input_ports:
        - acceleration
        - angular_velocity
        output_ports:
        - measured_acceleration
        - measured_angular_velocity

    Input ports:
      acceleration (3): the accelerometer's reading, R_SW (a_WS - g_W), in the IMU frame S, m/s^2.
      angular_velocity (3): the gyroscope's reading, w_WS in S, rad/s.

    Output ports:
      measured_acceleration (3): the sampled reading + bias + white noise, m/s^2.
      measured_angular_velocity (3): likewise, rad/s.

    Args:
      config: the noise and bias levels and the period.
      seed: the seed of this run's IMU noise (the ``imu_noise`` child of the seed root).
    """

    def __init__(self, config: SensorConfig, seed: int):
        super().__init__()
        config.validate()
        self._cfg = config
        self._seed = int(seed)
        bias = sample_noise(seed, 0, 0, 6)  # stream 0: the biases, drawn once
        self.accel_bias = config.accel_bias * bias[:3]
        self.gyro_bias = config.gyro_bias * bias[3:]
        self._state = self.DeclareDiscreteState(6)
        self.DeclareVectorInputPort("acceleration", 3)
        self.DeclareVectorInputPort("angular_velocity", 3)
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        self.DeclarePeriodicDiscreteUpdateEvent(config.period, 0.0, self._sample)
        ticket = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort(
            "measured_acceleration", 3,
            lambda c, o: o.SetFromVector(c.get_discrete_state(0).get_value()[:3]),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "measured_angular_velocity", 3,
            lambda c, o: o.SetFromVector(c.get_discrete_state(0).get_value()[3:]),
            prerequisites_of_calc=ticket)

    def _sample(self, context, discrete_state):
        k = int(round(context.get_time() / self._cfg.period))
        w = sample_noise(self._seed, 1, k, 6)
        a = self.get_input_port(0).Eval(context) + self.accel_bias + self._cfg.accel_noise * w[:3]
        g = self.get_input_port(1).Eval(context) + self.gyro_bias + self._cfg.gyro_noise * w[3:]
        discrete_state.get_mutable_vector(0).SetFromVector(np.r_[a, g])
        return EventStatus.Succeeded()


def foot_contact_wrenches(plant: MultibodyPlant, contact_results: ContactResults, inspector,
                          feet: dict, ground_model: ModelInstanceIndex | None = None) -> dict:
    """The contact wrench on each foot body, {side: (f_W (3,), M_W (3,) about the world
    origin)}, from the point-pair and hydroelastic contacts of that body with the ground model
    (None: with any other body). The per-foot split of `contact.contact_wrench_on_model`."""
    out = {side: (np.zeros(3), np.zeros(3)) for side in feet}
    side_of = {int(index): side for side, index in feet.items()}

    def add(body, other, force, point, torque=None):
        side = side_of.get(int(body))
        if side is None:
            return
        if ground_model is not None and plant.get_body(other).model_instance() != ground_model:
            return
        f, M = out[side]
        f += force
        M += np.cross(point, force) + (torque if torque is not None else 0.0)

    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        force = np.asarray(info.contact_force())  # on B
        point = np.asarray(info.contact_point())
        add(info.bodyB_index(), info.bodyA_index(), force, point)
        add(info.bodyA_index(), info.bodyB_index(), -force, point)
    for i in range(contact_results.num_hydroelastic_contacts()):
        info = contact_results.hydroelastic_contact_info(i)
        surface = info.contact_surface()
        body_m = plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_M())).index()
        body_n = plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_N())).index()
        F = info.F_Ac_W()  # on the body of id_M, at the centroid
        force, torque = np.asarray(F.translational()), np.asarray(F.rotational())
        point = np.asarray(surface.centroid())
        add(body_m, body_n, force, point, torque)
        add(body_n, body_m, -force, point, -torque)
    return out


def sole_cop(f_W: np.ndarray, M_W: np.ndarray, X_WS: RigidTransform,
             load_threshold: float) -> tuple[float, np.ndarray]:
    """(normal force along the sole's z, CoP (x, y) in the sole frame S) of one foot's wrench;
    the CoP is NaN when the normal force is below `load_threshold`."""
    R_SW = X_WS.rotation().inverse()
    p = X_WS.translation()
    f_S = R_SW @ f_W
    M_S = R_SW @ (M_W - np.cross(p, f_W))  # about the sole origin, in S
    fz = float(f_S[2])
    if fz < load_threshold:
        return fz, np.full(2, np.nan)
    return fz, np.array([-M_S[1] / fz, M_S[0] / fz])


class SoleForceSensors(LeafSystem):
    """Per sole: the normal force and the centre of pressure in the sole frame, sampled.

    .. pydrake_system::

        name: SoleForceSensors
        input_ports:
        - contact_results
        - body_poses
        output_ports:
        - sole_normal_forces
        - sole_cop_S

    Input ports:
      contact_results: the plant's ContactResults (abstract).
      body_poses: the plant's body poses (abstract vector<RigidTransform>).

    Output ports:
      sole_normal_forces (2): right, left normal force along the sole's z, + noise, N.
      sole_cop_S (4): right (x, y), left (x, y): the CoP in each sole frame S (``*LEG_SOLE``,
        on the sole under the ankle), m; NaN where the force is below ``load_threshold``.
    """

    def __init__(self, plant: MultibodyPlant, model: ModelInstanceIndex, scene_graph,
                 config: SensorConfig, seed: int,
                 ground_model: ModelInstanceIndex | None = None):
        super().__init__()
        config.validate()
        self._plant = plant
        self._cfg = config
        self._seed = int(seed)
        self._inspector = scene_graph.model_inspector()
        self._ground = ground_model
        self._feet = {s: plant.GetBodyByName(FOOT_BODIES[s], model).index() for s in SIDES}
        self._X_FS = {s: plant.GetFrameByName(SOLE_FRAMES[s], model).GetFixedPoseInBodyFrame()
                      for s in SIDES}
        self._state = self.DeclareDiscreteState(6)
        self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        self.DeclarePeriodicDiscreteUpdateEvent(config.period, 0.0, self._sample)
        ticket = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort(
            "sole_normal_forces", 2,
            lambda c, o: o.SetFromVector(c.get_discrete_state(0).get_value()[:2]),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "sole_cop_S", 4,
            lambda c, o: o.SetFromVector(c.get_discrete_state(0).get_value()[2:]),
            prerequisites_of_calc=ticket)

    def _sample(self, context, discrete_state):
        results = self.get_input_port(0).Eval(context)
        poses = self.get_input_port(1).Eval(context)
        wrenches = foot_contact_wrenches(self._plant, results, self._inspector, self._feet,
                                         self._ground)
        k = int(round(context.get_time() / self._cfg.period))
        noise = self._cfg.force_noise * sample_noise(self._seed, 2, k, 2)
        out = np.empty(6)
        for i, s in enumerate(SIDES):
            X_WS = poses[int(self._feet[s])] @ self._X_FS[s]
            fz, cop = sole_cop(*wrenches[s], X_WS, self._cfg.load_threshold)
            out[i] = fz + noise[i]
            out[2 + 2 * i: 4 + 2 * i] = cop
        discrete_state.get_mutable_vector(0).SetFromVector(out)
        return EventStatus.Succeeded()


@dataclasses.dataclass
class Hoap3Sensors:
    """The sensor systems and their output ports by name (`AddHoap3Sensors`)."""

    encoders: Hoap3Encoders
    accelerometer: Accelerometer
    gyroscope: Gyroscope
    imu: ImuNoise
    soles: SoleForceSensors
    ports: dict


def AddHoap3Sensors(builder: DiagramBuilder, plant: MultibodyPlant, model: ModelInstanceIndex,
                    scene_graph, config: SensorConfig | None = None, *, seed: int = 0,
                    ground_model: ModelInstanceIndex | None = None,
                    prefix: str = "hoap3.sensors") -> Hoap3Sensors:
    """Adds the encoders, the IMU (Drake's Accelerometer and Gyroscope + `ImuNoise`) and the
    sole force sensors, wired to `plant`. `seed`: the run's ``imu_noise`` seed (the force
    sensors draw from it too, on their own stream). The returned ``ports`` are
    ``joint_positions``, ``joint_velocities``, ``measured_acceleration``,
    ``measured_angular_velocity``, ``sole_normal_forces``, ``sole_cop_S``."""
    config = (config or SensorConfig()).validate()
    if not plant.is_finalized():
        raise ConfigError("AddHoap3Sensors: finalize the plant first")
    encoders = builder.AddSystem(Hoap3Encoders(plant, model, config))
    encoders.set_name(f"{prefix}.encoders")
    builder.Connect(plant.get_state_output_port(model), encoders.get_input_port(0))
    body = plant.GetBodyByName(IMU_BODY, model)
    accel = builder.AddSystem(Accelerometer(body, IMU_POSE_B, plant.gravity_field().gravity_vector()))
    accel.set_name(f"{prefix}.accelerometer")
    gyro = builder.AddSystem(Gyroscope(body, IMU_POSE_B))
    gyro.set_name(f"{prefix}.gyroscope")
    for sensor in (accel, gyro):
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        builder.Connect(plant.get_body_spatial_velocities_output_port(),
                        sensor.get_body_velocities_input_port())
    builder.Connect(plant.get_body_spatial_accelerations_output_port(),
                    accel.get_body_accelerations_input_port())
    imu = builder.AddSystem(ImuNoise(config, seed))
    imu.set_name(f"{prefix}.imu")
    builder.Connect(accel.get_measurement_output_port(), imu.get_input_port(0))
    builder.Connect(gyro.get_measurement_output_port(), imu.get_input_port(1))
    soles = builder.AddSystem(SoleForceSensors(plant, model, scene_graph, config, seed,
                                               ground_model))
    soles.set_name(f"{prefix}.soles")
    builder.Connect(plant.get_contact_results_output_port(), soles.get_input_port(0))
    builder.Connect(plant.get_body_poses_output_port(), soles.get_input_port(1))
    ports = {
        "joint_positions": encoders.GetOutputPort("joint_positions"),
        "joint_velocities": encoders.GetOutputPort("joint_velocities"),
        "measured_acceleration": imu.GetOutputPort("measured_acceleration"),
        "measured_angular_velocity": imu.GetOutputPort("measured_angular_velocity"),
        "sole_normal_forces": soles.GetOutputPort("sole_normal_forces"),
        "sole_cop_S": soles.GetOutputPort("sole_cop_S"),
    }
    return Hoap3Sensors(encoders, accel, gyro, imu, soles, ports)
