"""Section 4: the reduced model's controller on HOAP-3's MultibodyPlant."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from hoap_drake.control import full_robot as fr
from hoap_drake.control.controllers import ApproximationConfig, FopidGains
from hoap_drake.control.reference import reference_from_knots
from hoap_drake.control.scheduling import Schedule
from hoap_drake.errors import ConfigError
from hoap_drake.robot.hoap3 import actuated_joints
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM
from hoap_drake.scenarios.config import load_scenario, shipped_scenarios

KNOTS = np.radians([[27.54, -53.32, 11.52], [32.35, -40.52, 27.13], [32.38, -28.6, 23.02],
                    [27.68, -17.6, -0.68]])


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(shipped_scenarios()[fr.FullRobotConfig().scenario])


@pytest.fixture(scope="module")
def reference():
    return reference_from_knots([0.0, 2.0, 4.0, 6.0], KNOTS)


def test_torque_map_is_the_transpose_of_the_angle_map(scenario):
    # Virtual work: the joint torques of generalised forces Q are J^T Q, J = d(q_pend)/d(joints).
    builder = DiagramBuilder()
    plant, _, model = fr._add_plant(builder, scenario, 0.0, 0.084, driven=True)
    D = fr._pendulum_state_map(plant, model)[0::2, :plant.num_positions()]
    M = fr._torque_map(plant, model)
    names = [j.name() for j in actuated_joints(plant, model)]
    cols = [plant.GetJointByName(n, model).position_start() for n in names]
    J = D[:, cols]
    driven = [names.index(n) for n in fr.DRIVEN_JOINTS]
    np.testing.assert_allclose(M[driven], J.T[driven])
    assert not np.any(np.delete(M, driven, axis=0))


def test_driven_actuators_pass_feed_forward_clamped_to_their_limits(scenario):
    builder = DiagramBuilder()
    plant, _, model = fr._add_plant(builder, scenario, 0.0, 0.084, driven=True)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ctx = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    names = [j.name() for j in actuated_joints(plant, model)]
    na = len(names)
    u = np.zeros(na)
    knee = names.index("RLEG_JOINT4")
    hip = names.index("RLEG_JOINT3")
    u[knee] = 100.0
    u[hip] = -0.7
    plant.get_actuation_input_port(model).FixValue(ctx, u)
    plant.get_desired_state_input_port(model).FixValue(ctx, np.zeros(2 * na))
    simulator.AdvanceTo(1e-3)  # the plant's sampled outputs read zero before the first step
    net = plant.get_net_actuation_output_port(model).Eval(ctx)
    assert net[knee] == pytest.approx(4.5)  # the knee's peak torque (manual table 6.5-1)
    assert net[hip] == pytest.approx(-0.7)  # no PD term: the feed-forward alone
    # Zero gains remove the in-plant controller (Drake's documented behaviour) on the driven
    # joints only; the others keep theirs.
    actuators = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices(model)]
    assert not actuators[knee].has_controller()
    assert actuators[names.index("BODY_JOINT1")].has_controller()


def test_wiring_holds_the_robot_under_a_plain_diagonal_pid(scenario, reference):
    # A modest diagonal PID through the same angle and torque maps keeps HOAP-3 up: the maps
    # and the zero-gain actuators are sound, whatever the reduced-model gains do.
    g = FopidGains.pid(np.eye(3) * 100.0, np.eye(3) * 300.0, np.eye(3) * 2.0)
    loop = fr.BuildFullRobotLoop(scenario, reference, "pid", gains=[g] * 3,
                                 schedule=Schedule((0.0, 2.0, 4.0, 6.0)),
                                 approximation=ApproximationConfig(method="oustaloup"),
                                 model_params=HOAP3_TRIPLE_PENDULUM)
    run = fr.simulate_full_robot(loop, 0.6)
    assert not run.fell, run.failure
    assert np.max(run.peak_error) < np.radians(3.0)
    assert run.max_foot_tilt < np.radians(2.0)


def test_in_plant_pd_holds_with_a_payload(scenario, reference):
    loop = fr.BuildFullRobotLoop(scenario, reference, "pd", payload=1.0)
    run = fr.simulate_full_robot(loop, 0.4)
    assert not run.fell
    assert np.max(run.peak_error) < np.radians(3.0)


def test_bad_full_robot_input(scenario, reference):
    with pytest.raises(ConfigError, match="mode 'lqr'"):
        fr.BuildFullRobotLoop(scenario, reference, "lqr")
    with pytest.raises(ConfigError, match="needs the reduced model's gains"):
        fr.BuildFullRobotLoop(scenario, reference, "fopid")
    with pytest.raises(ConfigError, match="payload"):
        fr.FullRobotConfig(payload=-1.0).validate()
