"""Multi-body ZMP of HOAP-3 (thesis 2.3.1, eq. 2.55-2.56) against independent references.

- static: the ZMP is the ground projection of the COM (Drake's CalcCenterOfMassPositionInWorld);
- dynamic: the ground reaction wrench from the rate of change of the robot's spatial momentum
  about the world origin (Drake's CalcSpatialMomentumInWorldAboutPoint, differentiated in time
  with a 5-point stencil along an analytic trajectory), and the wrench the floating base needs
  by RNEA (CalcInverseDynamics), each turned into the point of zero horizontal moment.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from hoap_drake.errors import DataError, ModelError
from hoap_drake.robot.dynamics import MakeHoap3DynamicsPlant, inverse_dynamics
from hoap_drake.robot.hoap3 import (
    AddFloor,
    AddHoap3,
    actuated_joints,
    posture,
    posture_vector,
    standing_base_pose,
)
from hoap_drake.robot.zmp import (
    AddMultibodyZmp,
    MultibodyZmp,
    body_zmp_terms,
    multibody_zmp,
    zmp_from_body_terms,
)

G = 9.81


@pytest.fixture(scope="module")
def robot():
    return MakeHoap3DynamicsPlant()


def trajectory(plant, model, t, seed=2):
    """Analytic floating-base motion about the standing posture: q, v, vdot rows for times t."""
    rng = np.random.default_rng(seed)
    joints = actuated_joints(plant, model)
    stand = posture("standing")
    q0 = np.array([stand[j.name()] for j in joints])
    amp = rng.uniform(0.05, 0.2, q0.size)
    w = 2 * math.pi * rng.uniform(0.5, 1.5, q0.size)
    phi = rng.uniform(0, 2 * math.pi, q0.size)
    u = np.array([0.2, 0.9, -0.4]) / np.linalg.norm([0.2, 0.9, -0.4])
    c = np.array([0.015, 0.01, 0.01])
    wb = np.array([4.0, 3.0, 5.0])
    t = np.atleast_1d(np.asarray(t, dtype=float))
    q = np.zeros((t.size, plant.num_positions()))
    v = np.zeros((t.size, plant.num_velocities()))
    a = np.zeros_like(v)
    for k, tk in enumerate(t):
        th = 0.15 * np.sin(1.5 * tk)
        thd, thdd = 0.225 * np.cos(1.5 * tk), -0.3375 * np.sin(1.5 * tk)
        q[k, :4] = RotationMatrix(AngleAxis(th, u)).ToQuaternion().wxyz()
        q[k, 4:7] = [0.0, 0.0, 0.31] + c * np.sin(wb * tk)
        v[k, :6] = np.concatenate([thd * u, c * wb * np.cos(wb * tk)])
        a[k, :6] = np.concatenate([thdd * u, -c * wb**2 * np.sin(wb * tk)])
        arg = w * tk + phi
        for i, j in enumerate(joints):
            q[k, j.position_start()] = q0[i] + amp[i] * np.sin(arg[i])
            v[k, j.velocity_start()] = amp[i] * w[i] * np.cos(arg[i])
            a[k, j.velocity_start()] = -amp[i] * w[i] ** 2 * np.sin(arg[i])
    return q, v, a


def zero_horizontal_moment_point(F_W, N_WO_W, h):
    """Solves (N_O - P x F)_x = (N_O - P x F)_y = 0 for P = (x, y, h), as a 2x2 linear system."""
    # (P x F)_x = y F_z - h F_y,  (P x F)_y = h F_x - x F_z.
    A = np.array([[0.0, F_W[2]], [-F_W[2], 0.0]])
    b = np.array([N_WO_W[0] + h * F_W[1], N_WO_W[1] - h * F_W[0]])
    return np.linalg.solve(A, b)


def momentum_rate_zmp(plant, model, tk, h_floor=0.0, dt=1e-3):
    ctx = plant.CreateDefaultContext()
    steps = np.array([-2, -1, 1, 2]) * dt
    weights = np.array([1, -8, 8, -1]) / (12 * dt)
    q, v, _ = trajectory(plant, model, tk + steps)
    L = []
    for k in range(4):
        plant.SetPositions(ctx, q[k])
        plant.SetVelocities(ctx, v[k])
        h_WO = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, np.zeros(3))
        L.append(np.concatenate([h_WO.rotational(), h_WO.translational()]))
    Ldot = weights @ np.array(L)
    q0, v0, _ = trajectory(plant, model, tk)
    plant.SetPositions(ctx, q0[0])
    plant.SetVelocities(ctx, v0[0])
    mass = plant.CalcTotalMass(ctx)
    p_com = plant.CalcCenterOfMassPositionInWorld(ctx)
    weight_W = mass * np.array([0.0, 0.0, -G])
    F_floor = Ldot[3:] - weight_W                       # P_dot = F_floor + M g
    N_floor = Ldot[:3] - np.cross(p_com, weight_W)      # L_dot_O = N_floor + p_com x M g
    return zero_horizontal_moment_point(F_floor, N_floor, h_floor)


def set_state(plant, q, v):
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, v)
    return ctx


# ------------------------------------------------------------------------------------- static

@pytest.mark.parametrize("name", ["standing", "seated", "zero"])
@pytest.mark.parametrize("floor_height", [0.0, 0.05])
def test_static_zmp_is_com_projection(robot, name, floor_height):
    plant, model = robot
    ctx = plant.CreateDefaultContext()
    X_WB = standing_base_pose(plant, ctx, model, posture(name))
    # Tilt and shift the whole robot: the statement holds in any static configuration.
    plant.SetFreeBodyPose(ctx, plant.GetBodyByName("WAIST_LINK", model),
                          RigidTransform(RotationMatrix.MakeXRotation(0.2), [0.1, -0.2, 0.0])
                          @ X_WB)
    zmp = multibody_zmp(plant, ctx, np.zeros(plant.num_velocities()), floor_height=floor_height)
    p_com = plant.CalcCenterOfMassPositionInWorld(ctx)
    np.testing.assert_allclose(zmp, p_com[:2], atol=1e-12, rtol=0)


# ------------------------------------------------------------------------------------ dynamic

@pytest.mark.parametrize("tk", [0.2, 0.75, 1.4])
def test_dynamic_zmp_equals_momentum_rate_reference(robot, tk):
    plant, model = robot
    q, v, a = trajectory(plant, model, tk)
    ctx = set_state(plant, q[0], v[0])
    zmp = multibody_zmp(plant, ctx, a[0])
    ref = momentum_rate_zmp(plant, model, tk)
    # Agreement is limited by the stencil's O(dt^4) truncation (about 1e-12 m at dt = 1 ms).
    np.testing.assert_allclose(zmp, ref, atol=1e-10, rtol=0)
    # The motion is dynamic: the ZMP is millimetres away from the COM's projection.
    assert np.linalg.norm(zmp - plant.CalcCenterOfMassPositionInWorld(ctx)[:2]) > 0.004
    # On a raised floor plane too.
    np.testing.assert_allclose(multibody_zmp(plant, ctx, a[0], floor_height=0.04),
                               momentum_rate_zmp(plant, model, tk, h_floor=0.04),
                               atol=1e-10, rtol=0)


def test_dynamic_zmp_equals_rnea_base_wrench(robot):
    """The wrench the floating base needs (RNEA) stands in for the floor's: same ZMP."""
    plant, model = robot
    t = np.array([0.1, 0.5, 0.9, 1.3])
    q, v, a = trajectory(plant, model, t)
    tau = inverse_dynamics(plant, None, t, q, v, a)
    for k in range(t.size):
        ctx = set_state(plant, q[k], v[k])
        p_WBo = q[k, 4:7]
        F = tau[k, 3:6]
        N_O = tau[k, 0:3] + np.cross(p_WBo, F)
        ref = zero_horizontal_moment_point(F, N_O, 0.0)
        np.testing.assert_allclose(multibody_zmp(plant, ctx, a[k]), ref, atol=1e-12, rtol=0)


def test_rotational_inertia_terms_matter(robot):
    """Dropping I alpha + w x I w (point masses) moves the ZMP of this motion measurably."""
    plant, model = robot
    q, v, a = trajectory(plant, model, 0.75)
    ctx = set_state(plant, q[0], v[0])
    terms = body_zmp_terms(plant, ctx, a[0])
    full = zmp_from_body_terms(terms["m"], terms["p_WCm"], terms["a_WCm"], terms["I_Cm_W"],
                               terms["w_WB"], terms["alpha_WB"], terms["g_W"])
    point_masses = zmp_from_body_terms(terms["m"], terms["p_WCm"], terms["a_WCm"],
                                       0 * terms["I_Cm_W"], terms["w_WB"], terms["alpha_WB"],
                                       terms["g_W"])
    np.testing.assert_allclose(full, multibody_zmp(plant, ctx, a[0]), atol=0, rtol=0)
    assert np.linalg.norm(full - point_masses) > 1e-4
    assert terms["m"].sum() == pytest.approx(8.8024, abs=1e-9)


def test_model_selects_the_robot_in_a_shared_plant(robot):
    plant1, model1 = robot
    plant2 = MultibodyPlant(0.0)
    other = AddHoap3(plant2, name="other_robot")
    hoap = AddHoap3(plant2)
    plant2.Finalize()
    q, v, a = trajectory(plant1, model1, 0.4)
    ctx1 = set_state(plant1, q[0], v[0])
    ctx2 = plant2.CreateDefaultContext()
    plant2.SetPositions(ctx2, hoap, q[0])
    plant2.SetVelocities(ctx2, hoap, v[0])
    # The other robot hangs far away, accelerating: it must not enter the sum.
    plant2.SetPositions(ctx2, other, q[0] + np.r_[0, 0, 0, 0, 5.0, 5.0, 0, np.zeros(28)])
    a2 = np.zeros(plant2.num_velocities())
    plant2.SetVelocitiesInArray(hoap, a[0], a2)
    plant2.SetVelocitiesInArray(other, a[0] * 0.5, a2)
    np.testing.assert_allclose(multibody_zmp(plant2, ctx2, a2, model=hoap),
                               multibody_zmp(plant1, ctx1, a[0]), atol=1e-14, rtol=0)
    assert not np.allclose(multibody_zmp(plant2, ctx2, a2), multibody_zmp(plant1, ctx1, a[0]))


# ------------------------------------------------------------------------------------- system

def test_system_output_equals_function(robot):
    plant, model = robot
    system = MultibodyZmp(plant, model, floor_height=0.01)
    assert system.get_input_port(0).get_name() == "state"
    assert system.get_input_port(1).get_name() == "generalized_acceleration"
    assert system.get_output_port(0).get_name() == "zmp_W"
    assert system.get_input_port(0).size() == 69 and system.get_input_port(1).size() == 34
    ctx = system.CreateDefaultContext()
    for tk in (0.3, 1.1):
        q, v, a = trajectory(plant, model, tk)
        system.get_state_input_port().FixValue(ctx, np.concatenate([q[0], v[0]]))
        system.get_generalized_acceleration_input_port().FixValue(ctx, a[0])
        out = system.get_zmp_output_port().Eval(ctx)
        expected = multibody_zmp(plant, set_state(plant, q[0], v[0]), a[0], model=model,
                                 floor_height=0.01)
        np.testing.assert_array_equal(out, expected)


def _standing_diagram(sampled: bool):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    model = AddHoap3(plant)
    AddFloor(plant)
    plant.SetUseSampledOutputPorts(sampled)
    plant.Finalize()
    zmp = AddMultibodyZmp(builder, plant, model)
    # A (negligible) ZMP feedback into the actuation: a loop only if the acceleration port
    # depends on the actuation.
    gain = builder.AddSystem(MatrixGain(np.full((plant.num_actuated_dofs(model), 2), 1e-9)))
    builder.Connect(zmp.get_zmp_output_port(), gain.get_input_port())
    builder.Connect(gain.get_output_port(), plant.get_actuation_input_port(model))
    return builder, plant, model, zmp


def test_diagram_with_discrete_plant_and_zmp_feedback():
    builder, plant, model, zmp = _standing_diagram(sampled=True)
    assert zmp.get_name() == "hoap3.zmp"
    diagram = builder.Build()  # no algebraic loop with sampled output ports
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    pc = plant.GetMyContextFromRoot(root)
    angles = posture("standing")
    # The soles 0.1 mm into the floor: in contact from the first step. Exactly touching, the
    # box floor presses with nothing, the first step is a free fall (z'' = -g) and the ZMP,
    # whose denominator is the vertical force, is NaN (so is the actuation it feeds).
    X_WB = RigidTransform([0, 0, -1e-4]) @ standing_base_pose(plant, pc, model, angles)
    plant.SetFreeBodyPose(pc, plant.GetBodyByName("WAIST_LINK", model), X_WB)
    qd = posture_vector(plant, model, angles)
    plant.get_desired_state_input_port(model).FixValue(pc, np.concatenate([qd, 0 * qd]))
    zc = zmp.GetMyContextFromRoot(root)
    # Before the first step the sampled acceleration reads zero: the static ZMP.
    np.testing.assert_allclose(zmp.get_zmp_output_port().Eval(zc),
                               plant.CalcCenterOfMassPositionInWorld(pc, [model])[:2],
                               atol=1e-12, rtol=0)
    simulator.AdvanceTo(0.02)
    out = zmp.get_zmp_output_port().Eval(zc)
    vdot = plant.get_generalized_acceleration_output_port().Eval(pc)
    assert np.abs(vdot).max() > 0.0
    np.testing.assert_allclose(out, multibody_zmp(plant, pc, vdot, model=model),
                               atol=1e-15, rtol=0)
    # Standing on both soles: the ZMP lies between the feet.
    assert abs(out[0]) < 0.07 and abs(out[1]) < 0.08


def test_live_output_ports_make_the_feedback_an_algebraic_loop():
    builder, *_ = _standing_diagram(sampled=False)
    with pytest.raises(RuntimeError, match="algebraic loop"):
        builder.Build()


# --------------------------------------------------------------------------------- bad input

def test_bad_inputs(robot):
    plant, model = robot
    ctx = plant.CreateDefaultContext()
    with pytest.raises(DataError, match=r"vdot has shape \(33,\)"):
        multibody_zmp(plant, ctx, np.zeros(33))
    with pytest.raises(DataError, match=r"vdot\[5\] = nan"):
        multibody_zmp(plant, ctx, np.where(np.arange(34) == 5, np.nan, 0.0))
    with pytest.raises(DataError, match="undefined='maybe' is not one of raise, nan"):
        multibody_zmp(plant, ctx, np.zeros(34), undefined="maybe")
    with pytest.raises(DataError, match="floor_height = nan"):
        multibody_zmp(plant, ctx, np.zeros(34), floor_height=float("nan"))
    system = MultibodyZmp(plant, model)
    sc = system.CreateDefaultContext()
    x = plant.GetPositionsAndVelocities(ctx)
    x[40] = np.inf
    system.get_state_input_port().FixValue(sc, x)
    system.get_generalized_acceleration_input_port().FixValue(sc, np.zeros(34))
    with pytest.raises(DataError, match=r"state\[40\] = inf.*at t = 0 s in"):
        system.get_zmp_output_port().Eval(sc)
    with pytest.raises(ModelError, match="not finalized"):
        multibody_zmp(MultibodyPlant(0.0), None, np.zeros(0))
    with pytest.raises(ModelError, match="not finalized"):
        MultibodyZmp(MultibodyPlant(0.0))
    with pytest.raises(ModelError, match="model instance 7 is not in the plant"):
        multibody_zmp(plant, ctx, np.zeros(34), model=type(model)(7))


def test_free_fall_has_no_zmp(robot):
    plant, model = robot
    ctx = plant.CreateDefaultContext()
    falling = np.zeros(34)
    falling[5] = -G  # every body accelerates with gravity: no floor reaction
    with pytest.raises(DataError, match="ZMP is undefined"):
        multibody_zmp(plant, ctx, falling)
    assert np.isnan(multibody_zmp(plant, ctx, falling, undefined="nan")).all()
    system = MultibodyZmp(plant, model)
    sc = system.CreateDefaultContext()
    system.get_state_input_port().FixValue(sc, plant.GetPositionsAndVelocities(ctx))
    system.get_generalized_acceleration_input_port().FixValue(sc, falling)
    assert np.isnan(system.get_zmp_output_port().Eval(sc)).all()
    strict = MultibodyZmp(plant, model, undefined="raise")
    strict_ctx = strict.CreateDefaultContext()
    strict_ctx.SetTime(1.25)
    strict.get_state_input_port().FixValue(strict_ctx, plant.GetPositionsAndVelocities(ctx))
    strict.get_generalized_acceleration_input_port().FixValue(strict_ctx, falling)
    with pytest.raises(DataError, match=r"at t = 1.25 s"):
        strict.get_zmp_output_port().Eval(strict_ctx)
