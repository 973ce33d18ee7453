"""HOAP-3's sensors (hoap_drake/robot/sensors.py) on the robot standing in the contact simulation,
against the plant's own state and the station's CenterOfPressure system (an independent sum of
the same contact results)."""

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from hoap_drake.errors import ConfigError
from hoap_drake.robot.contact import AddCenterOfPressure
from hoap_drake.robot.hoap3 import (
    BASE_BODY,
    AddFloor,
    AddHoap3,
    posture,
    posture_vector,
    standing_base_pose,
)
from hoap_drake.robot.sensors import AddHoap3Sensors, SensorConfig, quantise, sample_noise

GRAVITY = 9.81

DURATION = 0.4


def _standing(config: SensorConfig, seed: int):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.001, discrete_contact_approximation="sap",
                             contact_model="hydroelastic_with_fallback"), builder)
    model = AddHoap3(plant)
    floor = AddFloor(plant)
    plant.Finalize()
    q = posture_vector(plant, model, posture("standing"))
    source = builder.AddSystem(ConstantVectorSource(np.r_[q, np.zeros(len(q))]))
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(model))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(len(q))))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(model))
    sensors = AddHoap3Sensors(builder, plant, model, scene_graph, config, seed=seed,
                              ground_model=floor)
    cop = AddCenterOfPressure(builder, plant, model, scene_graph, ground_model=floor)
    period = config.period
    logs = {name: LogVectorOutput(port, builder, period) for name, port in sensors.ports.items()}
    logs["state"] = LogVectorOutput(plant.get_state_output_port(model), builder, period)
    logs["state_fine"] = LogVectorOutput(plant.get_state_output_port(model), builder,
                                         plant.time_step())
    logs["cop_W"] = LogVectorOutput(cop.GetOutputPort("cop_W"), builder, period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    for joint, angle in zip([plant.get_joint_actuator(a).joint()
                             for a in plant.GetJointActuatorIndices(model)], q):
        joint.set_angle(context, float(angle))
    plant.SetFreeBodyPose(context, plant.GetBodyByName(BASE_BODY, model),
                          standing_base_pose(plant, plant.CreateDefaultContext(), model,
                                             posture("standing")))
    simulator.AdvanceTo(DURATION)
    root = simulator.get_context()
    data = {name: log.FindLog(root).data().T for name, log in logs.items()}
    data["t"] = logs["state"].FindLog(root).sample_times()
    return plant, model, sensors, data


@pytest.fixture(scope="module")
def standing():
    return _standing(SensorConfig(), seed=7)


def test_encoders_read_the_joint_angles_to_their_resolution(standing):
    plant, model, sensors, d = standing
    res = SensorConfig().encoder_resolution
    context = plant.CreateDefaultContext()
    joints = [plant.get_joint_actuator(a).joint() for a in plant.GetJointActuatorIndices(model)]
    q = []
    for x in d["state_fine"]:
        plant.SetPositionsAndVelocities(context, model, x)
        q.append([j.get_angle(context) for j in joints])
    q = np.array(q)
    meas = d["joint_positions"][2:-2]
    assert np.allclose(np.round(meas / res), meas / res, atol=1e-6)  # whole counts
    # The encoders' output logged at t_k is their sample of t_{k-1}, which equals the plant's
    # angles the fine log holds one plant step after t_{k-1} (Drake's event order, measured:
    # the other alignments miss by several counts): the quantisation error alone, half a count.
    r = int(round(SensorConfig().period / plant.time_step()))
    errors = {lag: float(np.max(np.abs(meas - q[np.arange(2, len(meas) + 2) * r + lag])))
              for lag in (-r - 1, -r, -r + 1)}
    assert errors[-r + 1] <= res / 2 + 1e-12, errors
    assert errors[-r] > 2 * res and errors[-r - 1] > 2 * res


def test_accelerometer_reads_gravity_plus_its_bias_standing(standing):
    plant, model, sensors, d = standing
    cfg = SensorConfig()
    late = d["t"] > 0.2  # after the settling
    acc = d["measured_acceleration"][late]
    # Standing still (trunk nearly upright): specific force ~ +g along the IMU's z.
    mean = acc.mean(axis=0)
    assert np.linalg.norm(mean) == pytest.approx(GRAVITY, abs=0.05 + 3 * cfg.accel_bias)
    assert mean[2] > 0.99 * GRAVITY - 3 * cfg.accel_bias
    # The gyro reads the trunk's angular velocity in its own axes (the IMU's are the body's)
    # plus its bias and noise: less the plant's true rate (of the sample before: the output
    # logged at t_k is the sample of t_{k-1}), its mean is the bias within the noise of a mean.
    # The trunk still rocks a few mrad/s while it settles, so the truth is taken off, not
    # assumed zero.
    context = plant.CreateDefaultContext()
    base = plant.GetBodyByName(BASE_BODY, model)
    w_B = []
    for x in d["state"]:
        plant.SetPositionsAndVelocities(context, model, x)
        R_WB = plant.EvalBodyPoseInWorld(context, base).rotation()
        w_B.append(R_WB.inverse() @ plant.EvalBodySpatialVelocityInWorld(context, base).rotational())
    w_B = np.array(w_B)
    k = np.flatnonzero(late)
    residual = d["measured_angular_velocity"][k] - w_B[k - 1]
    n = len(residual)
    assert np.allclose(residual.mean(axis=0), sensors.imu.gyro_bias,
                       atol=4 * cfg.gyro_noise / np.sqrt(n))
    assert np.std(residual[:, 0]) == pytest.approx(cfg.gyro_noise, rel=0.5)


def test_sole_forces_carry_the_weight_and_their_cop_is_the_contact_cop(standing):
    plant, model, _, d = standing
    late = d["t"] > 0.2
    mg = plant.CalcTotalMass(plant.CreateDefaultContext(), [model]) * GRAVITY
    forces = d["sole_normal_forces"][late]
    assert np.allclose(forces.sum(axis=1), mg, rtol=0.02)
    assert np.all(forces > 0.3 * mg)  # both feet loaded, standing
    # Each sole's CoP in its sole frame, placed in World with the plant's sole poses and weighted
    # by the forces, is the CoP the station's CenterOfPressure computes from the same contacts.
    context = plant.CreateDefaultContext()
    soles = [plant.GetFrameByName(n, model) for n in ("RLEG_SOLE", "LLEG_SOLE")]
    for x, f, cop_S, cop_W in zip(d["state"][late], forces, d["sole_cop_S"][late],
                                  d["cop_W"][late]):
        plant.SetPositionsAndVelocities(context, model, x)
        p = [s.CalcPoseInWorld(context) @ np.r_[cop_S[2 * i:2 * i + 2], 0.0]
             for i, s in enumerate(soles)]
        zmp = (f[0] * p[0][:2] + f[1] * p[1][:2]) / f.sum()
        assert np.linalg.norm(zmp - cop_W) < 1.5e-3
        # Each CoP under its own sole (108 x 73 mm, ankle at 40 mm from the heel).
        assert np.all(np.abs(cop_S[[1, 3]]) < 0.0415) and np.all(
            (-0.040 < cop_S[[0, 2]]) & (cop_S[[0, 2]] < 0.068))


def test_noise_is_a_function_of_the_seed():
    assert np.array_equal(sample_noise(3, 1, 10, 6), sample_noise(3, 1, 10, 6))
    assert not np.array_equal(sample_noise(3, 1, 10, 6), sample_noise(4, 1, 10, 6))
    assert not np.array_equal(sample_noise(3, 1, 10, 6), sample_noise(3, 1, 11, 6))


def test_quantise_rounds_to_counts():
    assert np.allclose(quantise([0.26, -0.24, 0.0], 0.1), [0.3, -0.2, 0.0])
    assert np.array_equal(quantise([0.123], 0.0), [0.123])


def test_bad_sensor_config_names_the_field():
    with pytest.raises(ConfigError, match=r"sensors\.period"):
        SensorConfig(period=0.0).validate()
    with pytest.raises(ConfigError, match=r"sensors\.gyro_noise"):
        SensorConfig(gyro_noise=float("nan")).validate()
