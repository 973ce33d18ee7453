"""Reduced models (thesis 2.2, 2.3): closed forms against Drake's MultibodyPlant and each other."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, MultibodyForces, RevoluteJoint, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Linearize

from hoap_drake.errors import DataError, ModelError
from hoap_drake.robot import lipm as lp
from hoap_drake.robot import reduced as rd
from hoap_drake.robot import reduced_systems as rs
from hoap_drake.robot.reduced import (
    HOAP3_TRIPLE_PENDULUM,
    DoublePendulumParams,
    TriplePendulumParams,
)

G = 9.81
DOUBLE = DoublePendulumParams(lengths=(0.43, 0.26), masses=(1.2, 3.7))


def _rel_err(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


# ---------------------------------------------------------------------------------------------
# An independent engine: the same chain as a MultibodyPlant with relative revolute joints.
# ---------------------------------------------------------------------------------------------
def _chain_plant(lengths, masses, gravity):
    """Point masses (1 um spheres) at link tips, revolute joints about +y, relative angles.

    Body i's frame sits at its mass (the tip of link i); joint i's child frame is offset
    (0, 0, -l_i) from it, so at angle theta the tip is at the joint + R_y(theta) (0, 0, l_i) =
    (l sin theta, 0, l cos theta): the thesis' sign, no flip needed.
    """
    plant = MultibodyPlant(0.0)
    parent = plant.world_frame()
    for i, (length, mass) in enumerate(zip(lengths, masses)):
        body = plant.AddRigidBody(f"link{i + 1}", SpatialInertia.SolidSphereWithMass(mass, 1e-6))
        child = plant.AddFrame(FixedOffsetFrame(
            f"joint{i + 1}_child", body.body_frame(), RigidTransform([0.0, 0.0, -length])))
        plant.AddJoint(RevoluteJoint(f"joint{i + 1}", parent, child, [0.0, 1.0, 0.0]))
        parent = body.body_frame()
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -gravity])
    plant.Finalize()
    return plant


def _selection(n):
    """q_rel = S q_abs."""
    return np.eye(n) - np.eye(n, k=-1)


@pytest.mark.parametrize("case", ["triple", "double"])
def test_closed_form_matches_multibody_plant(case):
    if case == "triple":
        params = HOAP3_TRIPLE_PENDULUM
        fns = (rd.triple_pendulum_mass_matrix, rd.triple_pendulum_coriolis,
               rd.triple_pendulum_gravity, rd.triple_pendulum_inverse_dynamics,
               rd.triple_pendulum_joint_torques)
    else:
        params = DOUBLE
        fns = (rd.double_pendulum_mass_matrix, rd.double_pendulum_coriolis,
               rd.double_pendulum_gravity, rd.double_pendulum_inverse_dynamics,
               rd.double_pendulum_joint_torques)
    mass_matrix, coriolis, gravity, inverse_dynamics, joint_torques = fns
    n = len(params.lengths)
    plant = _chain_plant(params.lengths, params.masses, params.gravity)
    context = plant.CreateDefaultContext()
    S = _selection(n)
    S_inv = np.linalg.inv(S)
    rng = np.random.default_rng(20140101)
    q = rng.uniform(-1.2, 1.2, size=(20, n))
    qd = rng.uniform(-3.0, 3.0, size=(20, n))
    qdd = rng.uniform(-10.0, 10.0, size=(20, n))
    H = mass_matrix(params, q)
    C = coriolis(params, q, qd)
    Gv = gravity(params, q)
    tau = inverse_dynamics(params, q, qd, qdd)
    u = joint_torques(params, q, qd, qdd)
    worst = 0.0
    for k in range(q.shape[0]):
        plant.SetPositions(context, S @ q[k])
        plant.SetVelocities(context, S @ qd[k])
        # Absolute -> relative: H_r = S^-T H S^-1, (C qd)_r = S^-T C qd, G_r = S^-T G, u = S^-T Q.
        errors = [
            _rel_err(plant.CalcMassMatrix(context), S_inv.T @ H[k] @ S_inv),
            _rel_err(plant.CalcBiasTerm(context), S_inv.T @ C[k]),
            _rel_err(-plant.CalcGravityGeneralizedForces(context), S_inv.T @ Gv[k]),
        ]
        # CalcInverseDynamics sees gravity only through the force elements' contribution.
        applied = MultibodyForces(plant)
        plant.CalcForceElementsContribution(context, applied)
        u_mbp = plant.CalcInverseDynamics(context, S @ qdd[k], applied)
        errors += [_rel_err(u_mbp, S_inv.T @ tau[k]), _rel_err(u_mbp, u[k])]
        worst = max(worst, *errors)
    print(f"{case} pendulum vs MultibodyPlant: worst relative error {worst:.2e}")
    assert worst < 1e-9


def test_triple_pendulum_terms_match_thesis_equations():
    """The generic chain core against eq. 2.36-2.47 written out term by term."""
    l1, l2, l3 = HOAP3_TRIPLE_PENDULUM.lengths
    m1, m2, m3 = HOAP3_TRIPLE_PENDULUM.masses
    q1, q2, q3 = q = np.array([0.4, -0.9, 0.2])
    qd = np.array([0.7, -1.1, 0.5])
    cos, sin = np.cos, np.sin
    h = np.array([
        [l1**2 * (m1 + m2 + m3), (m2 + m3) * l1 * l2 * cos(q1 - q2), m3 * l1 * l3 * cos(q1 - q3)],
        [(m2 + m3) * l1 * l2 * cos(q1 - q2), l2**2 * (m2 + m3), m3 * l2 * l3 * cos(q2 - q3)],
        [m3 * l1 * l3 * cos(q1 - q3), m3 * l2 * l3 * cos(q2 - q3), l3**2 * m3],
    ])
    c12 = -(m2 + m3) * l1 * l2 * sin(q2 - q1)
    c13 = -m3 * l1 * l3 * sin(q3 - q1)
    c23 = -m3 * l2 * l3 * sin(q3 - q2)
    c = np.array([[0, c12, c13], [-c12, 0, c23], [-c13, -c23, 0]])
    g = -G * np.array([l1 * (m1 + m2 + m3) * sin(q1), l2 * (m2 + m3) * sin(q2), l3 * m3 * sin(q3)])
    P = HOAP3_TRIPLE_PENDULUM
    np.testing.assert_allclose(rd.triple_pendulum_mass_matrix(P, q), h, rtol=1e-14)
    np.testing.assert_allclose(rd.triple_pendulum_coriolis(P, q, qd), c @ qd**2, rtol=1e-13)
    np.testing.assert_allclose(rd.triple_pendulum_gravity(P, q), g, rtol=1e-14)


def test_double_pendulum_matches_eq_2_18_2_19():
    l1, l2 = DOUBLE.lengths
    m1, m2 = DOUBLE.masses
    q1, q2 = q = np.array([0.3, -0.6])
    qd1, qd2 = qd = np.array([1.2, -0.4])
    qdd1, qdd2 = qdd = np.array([-2.0, 3.0])
    s12, c12 = np.sin(q1 - q2), np.cos(q1 - q2)
    tau1 = ((m1 + m2) * l1**2 * qdd1 + m2 * l1 * l2 * qdd2 * c12 + m2 * l1 * l2 * qd2**2 * s12
            - (m1 + m2) * G * l1 * np.sin(q1))
    tau2 = (m2 * l2**2 * qdd2 + m2 * l1 * l2 * qdd1 * c12 - m2 * l1 * l2 * qd1**2 * s12
            - m2 * G * l2 * np.sin(q2))
    np.testing.assert_allclose(
        rd.double_pendulum_inverse_dynamics(DOUBLE, q, qd, qdd), [tau1, tau2], rtol=1e-13)
    np.testing.assert_allclose(
        rd.double_pendulum_forward_dynamics(DOUBLE, q, qd, [tau1, tau2]), qdd, rtol=1e-12)


def test_forward_inverse_round_trip_and_zmp_identities():
    P = HOAP3_TRIPLE_PENDULUM
    rng = np.random.default_rng(7)
    q, qd, qdd = (rng.uniform(-1, 1, size=(50, 3)) * s for s in (1.0, 2.0, 5.0))
    tau = rd.triple_pendulum_inverse_dynamics(P, q, qd, qdd)
    np.testing.assert_allclose(rd.triple_pendulum_forward_dynamics(P, q, qd, tau), qdd,
                               rtol=1e-10, atol=1e-10)
    # Static ZMP is the COM's ground projection.
    x, _ = rd.triple_pendulum_positions(P, q)
    m = np.array(P.masses)
    np.testing.assert_allclose(rd.triple_pendulum_zmp(P, q, 0 * q, 0 * q), x @ m / m.sum(),
                               rtol=1e-12)
    # Moment balance about the ankle: ZMP * vertical force = -(ankle motor torque).
    x, z = rd.triple_pendulum_positions(P, q)
    zdd = np.cumsum(np.array(P.lengths) * (-np.sin(q) * qdd - np.cos(q) * qd**2), axis=1)
    fz = (m * (zdd + G)).sum(axis=1)
    u = rd.triple_pendulum_joint_torques(P, q, qd, qdd)
    np.testing.assert_allclose(rd.triple_pendulum_zmp(P, q, qd, qdd) * fz, -u[:, 0],
                               rtol=1e-9, atol=1e-12)
    # Conversions are inverse of each other.
    np.testing.assert_allclose(rd.joint_torques_to_generalized_forces(u), tau, atol=1e-12)
    np.testing.assert_allclose(
        rd.relative_to_absolute_angles(rd.absolute_to_relative_angles(q)), q, atol=1e-15)
    # Single-state calls keep the rank.
    assert rd.triple_pendulum_zmp(P, q[0], qd[0], qdd[0]).shape == ()
    assert rd.triple_pendulum_mass_matrix(P, q[0]).shape == (3, 3)


def _fd_jacobians(f, x0, u0, eps=1e-6):
    A = np.column_stack([(f(x0 + eps * e, u0) - f(x0 - eps * e, u0)) / (2 * eps)
                         for e in np.eye(len(x0))])
    B = np.column_stack([(f(x0, u0 + eps * e) - f(x0, u0 - eps * e)) / (2 * eps)
                         for e in np.eye(len(u0))])
    return A, B


@pytest.mark.parametrize("q0", [np.zeros(3), np.array([0.48, -0.93, 0.2])])
def test_linearize_triple_pendulum_matches_finite_differences(q0):
    P = HOAP3_TRIPLE_PENDULUM
    plant = rs.TriplePendulumPlant(P)
    context = plant.CreateDefaultContext()
    x0 = np.zeros(6)
    x0[0::2] = q0
    u0 = rd.triple_pendulum_gravity(P, q0)  # holds the pendulum still: an equilibrium
    context.SetContinuousState(x0)
    plant.get_input_port(0).FixValue(context, u0)
    lin = Linearize(plant, context)
    lin_zmp = Linearize(plant, context, output_port_index=plant.GetOutputPort("zmp").get_index())

    def f(x, u):
        xdot = np.empty(6)
        xdot[0::2] = x[1::2]
        xdot[1::2] = rd.triple_pendulum_forward_dynamics(P, x[0::2], x[1::2], u)
        return xdot

    def zmp(x, u):
        qdd = rd.triple_pendulum_forward_dynamics(P, x[0::2], x[1::2], u)
        return np.atleast_1d(rd.triple_pendulum_zmp(P, x[0::2], x[1::2], qdd))

    A, B = _fd_jacobians(f, x0, u0)
    Cz, Dz = _fd_jacobians(zmp, x0, u0)
    np.testing.assert_allclose(lin.A(), A, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(lin.B(), B, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(lin.C(), np.eye(6), atol=1e-14)
    np.testing.assert_allclose(lin.D(), 0.0, atol=1e-14)
    np.testing.assert_allclose(lin_zmp.C(), Cz, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(lin_zmp.D(), Dz, rtol=1e-6, atol=1e-7)
    # Feedthrough: only the zmp port depends on the torque input.
    assert not plant.HasDirectFeedthrough(0, plant.GetOutputPort("state").get_index())
    assert plant.HasDirectFeedthrough(0, plant.GetOutputPort("zmp").get_index())


def test_systems_convert_to_symbolic_and_autodiff():
    for system in (rs.TriplePendulumPlant(), rs.DoublePendulumPlant(DOUBLE), rs.LipmPlant(0.32)):
        assert system.ToAutoDiffXd() is not None
        assert system.ToSymbolic() is not None
    builder = DiagramBuilder()
    added = rs.AddTriplePendulum(builder, name="hoap3.triple_pendulum")
    assert added.get_name() == "hoap3.triple_pendulum"
    assert added.params() == HOAP3_TRIPLE_PENDULUM


def test_double_pendulum_plant_linearizes():
    plant = rs.DoublePendulumPlant(DOUBLE)
    context = plant.CreateDefaultContext()
    plant.get_input_port(0).FixValue(context, np.zeros(2))
    lin = Linearize(plant, context)
    assert lin.A().shape == (4, 4)
    np.testing.assert_allclose(lin.A()[0], [0, 1, 0, 0])


def test_lipm_closed_form_matches_simulation():
    zc = 0.32
    builder = DiagramBuilder()
    lipm = rs.AddLipm(builder, zc)
    p = np.array([0.01, -0.02])
    source = builder.AddSystem(ConstantVectorSource(p))
    builder.Connect(source.get_output_port(), lipm.get_input_port(0))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    x0, xd0 = np.array([0.0, 0.03]), np.array([0.1, -0.05])
    lipm.GetMyMutableContextFromRoot(context).SetContinuousState(np.r_[x0, xd0])
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    times = np.linspace(0.0, 0.8, 9)
    simulated = []
    for t in times:
        simulator.AdvanceTo(t)
        simulated.append(lipm.get_output_port(0).Eval(lipm.GetMyContextFromRoot(context)))
    simulated = np.array(simulated)
    x, xd = lp.lipm_state(x0, xd0, zc, times, zmp=p)
    assert x.shape == (9, 2)
    np.testing.assert_allclose(simulated[:, :2], x, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(simulated[:, 2:], xd, rtol=1e-6, atol=1e-8)
    # The closed form satisfies the LIPM: its ZMP is the commanded one.
    xdd = lp.lipm_acceleration(x, p, zc)
    np.testing.assert_allclose(lp.lipm_zmp(x, xdd, zc), np.broadcast_to(p, x.shape), atol=1e-12)
    assert lp.lipm_time_constant(zc) == pytest.approx(np.sqrt(zc / G))


def test_inverted_pendulum_3d_matches_eq_2_57_and_2_61():
    """The J^T reading of eq. 2.10 reproduces eq. 2.57 and the y dynamics of eq. 2.61.

    Eq. 2.58 as printed has the opposite sign on its right-hand side; eq. 2.61 (derived from
    it) has the sign the equations of motion give: m (z ydd - y zdd) = -(D/cos th_r) tau_r + m g y.
    """
    m = 4.9
    q = np.array([[0.1, 0.2, 0.3], [-0.2, 0.35, 0.28]])
    pdd = np.array([[0.3, -0.1, 0.2], [1.0, 0.4, -0.5]])
    forces = lp.inverted_pendulum_3d_generalized_forces(m, q, pdd)
    p = lp.inverted_pendulum_3d_position(q)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), q[:, 2], rtol=1e-14)
    x, y, z = p.T
    root = np.sqrt(1 - np.sin(q[:, 0]) ** 2 - np.sin(q[:, 1]) ** 2)
    lhs = m * (z * pdd[:, 0] - x * pdd[:, 2])
    np.testing.assert_allclose(lhs, root / np.cos(q[:, 1]) * forces[:, 1] + m * G * x, rtol=1e-12)
    lhs_y = m * (z * pdd[:, 1] - y * pdd[:, 2])
    np.testing.assert_allclose(lhs_y, -root / np.cos(q[:, 0]) * forces[:, 0] + m * G * y,
                               rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, field", [
    (dict(lengths=(0.1, 0.2), masses=(1, 1, 1)), "lengths"),
    (dict(lengths=(0.1, -0.2, 0.3), masses=(1, 1, 1)), "lengths"),
    (dict(lengths=(0.1, 0.2, 0.3), masses=(1, float("nan"), 1)), "masses"),
    (dict(lengths=(0.1, 0.2, 0.3), masses=("a", 1, 1)), "masses"),
    (dict(lengths=(0.1, 0.2, 0.3), masses=(1, 1, 1), gravity=0.0), "gravity"),
])
def test_bad_params_raise_model_error(kwargs, field):
    with pytest.raises(ModelError, match=f"TriplePendulumParams.{field}"):
        TriplePendulumParams(**kwargs)


def test_bad_params_type_and_lipm_height():
    with pytest.raises(ModelError, match="params: expected a TriplePendulumParams"):
        rd.triple_pendulum_gravity(DOUBLE, np.zeros(3))
    with pytest.raises(ModelError, match="zc"):
        rs.LipmPlant(-0.3)
    with pytest.raises(ModelError, match="zc"):
        lp.lipm_state(0.0, 0.0, float("nan"), [0.0])


@pytest.mark.parametrize("call, message", [
    (lambda P: rd.triple_pendulum_mass_matrix(P, np.zeros((5, 2))), r"q: expected shape \(3,\)"),
    (lambda P: rd.triple_pendulum_mass_matrix(P, np.zeros((2, 3, 3))), r"q: expected shape"),
    (lambda P: rd.triple_pendulum_gravity(P, [0.1, np.nan, 0.0]), "q: non-finite"),
    (lambda P: rd.triple_pendulum_zmp(P, np.zeros((4, 3)), np.zeros((5, 3)), np.zeros((4, 3))),
     "mismatched inputs"),
    (lambda P: rd.triple_pendulum_inverse_dynamics(P, np.zeros(3), np.zeros((1, 3)),
                                                   np.zeros(3)), "mismatched inputs"),
    (lambda P: rd.triple_pendulum_coriolis(P, np.zeros((2, 3)), [["a", 0, 0], [0, 0, 0]]),
     "qd: expected a numeric array"),
    (lambda P: rd.triple_pendulum_forward_dynamics(P, np.zeros(3), np.zeros(3), np.full(3, np.inf)),
     "tau: non-finite"),
    (lambda P: rd.double_pendulum_zmp(DOUBLE, np.zeros(3), np.zeros(3), np.zeros(3)),
     r"q: expected shape \(2,\)"),
    (lambda P: lp.lipm_state([0.0, 0.0], [0.0, 0.0, 0.0], 0.3, [0.0]), "mismatched inputs"),
    (lambda P: lp.lipm_state(0.0, 0.0, 0.3, np.zeros((2, 2))), "t: expected"),
    (lambda P: lp.lipm_zmp([0.0, np.nan], [0.0, 0.0], 0.3), "x: non-finite"),
    (lambda P: lp.inverted_pendulum_3d_position([1.2, 1.2, 0.3]), "below the ground"),
    (lambda P: rd.absolute_to_relative_angles(np.zeros((2, 2, 2))), "q_abs: expected shape"),
])
def test_bad_arrays_raise_data_error(call, message):
    with pytest.raises(DataError, match=message):
        call(HOAP3_TRIPLE_PENDULUM)
