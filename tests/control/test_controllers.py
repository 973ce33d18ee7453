"""MIMO PID and PI^lambda D^mu as discrete Drake systems: semantics, equivalences, bad input."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from hoap_drake.control.controllers import (
    ApproximationConfig,
    FopidGains,
    FractionalPidController,
    MimoPidController,
    PyFractionalPidController,
    controller_state_space,
    incremental_form,
    sampled_form,
)
from hoap_drake.errors import ModelError
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, triple_pendulum_gravity
from hoap_drake.robot.reduced_systems import AddTriplePendulum

DT = 1e-3
RNG = np.random.default_rng(3)
GAINS = FopidGains(np.diag([300.0, 350.0, 320.0]) + 20 * RNG.standard_normal((3, 3)),
                   np.diag([900.0, 1100.0, 1000.0]), np.diag([12.0, 15.0, 14.0]), 0.6, 0.5)
APPROX = ApproximationConfig(method="oustaloup")


def _run(ss, e):
    """Simulate ``u_k = C z_k + D e_k``, ``z_{k+1} = A z_k + B e_k``."""
    z = np.zeros(ss.n_states)
    out = []
    for ek in e:
        out.append(ss.C @ z + ss.D @ ek)
        z = ss.A @ z + ss.B @ ek
    return np.array(out)


def test_pid_state_space_integrates_and_differentiates():
    kp, ki, kd = np.eye(3) * 2.0, np.eye(3) * 5.0, np.eye(3) * 0.3
    ss = controller_state_space(FopidGains.pid(kp, ki, kd), APPROX, DT)
    k = np.arange(2000)
    # Constant error 0.01: u = kp e + ki (Tustin integral) e.
    u = _run(ss, np.full((2000, 3), 0.01))
    np.testing.assert_allclose(u[:, 0], 2.0 * 0.01 + 5.0 * 0.01 * DT * (k + 0.5) + 0.3 * 0.01 *
                               _derivative_step(k), rtol=1e-9, atol=1e-12)
    # A ramp of slope 0.2 rad/s: after the derivative filter (1000 rad/s) settles, kd * 0.2.
    e = np.outer(0.2 * DT * k, np.ones(3))
    u = _run(controller_state_space(FopidGains.pid(0 * kp, 0 * ki, kd), APPROX, DT), e)
    assert u[-1, 1] == pytest.approx(0.3 * 0.2, rel=1e-6)


def _derivative_step(k):
    # Tustin of w s / (s + w) with w = 1000 rad/s, dt = 1 ms, fed a unit step.
    w = 1000.0
    c = 2.0 / DT
    pd = (c - w) / (c + w)
    g = w * c / (c + w)
    return g * pd ** k


def test_incremental_and_sampled_forms_are_the_same_controller():
    ss = controller_state_space(GAINS, APPROX, DT)
    e = 0.01 * RNG.standard_normal((300, 3))
    u = _run(ss, e)
    du = _run(incremental_form(ss), e)
    np.testing.assert_allclose(np.cumsum(du, axis=0), u, rtol=1e-9, atol=1e-9)
    sampled = sampled_form(ss)
    assert not np.any(sampled.D)
    # Sampled form: the output after the k-th update is u_k.
    z = np.zeros(sampled.n_states)
    held = []
    for ek in e:
        z = sampled.A @ z + sampled.B @ ek
        held.append(sampled.C @ z)
    np.testing.assert_allclose(held, u, rtol=1e-9, atol=1e-12)


def _closed_loop(controller, seconds=1.0):
    builder = DiagramBuilder()
    plant = AddTriplePendulum(builder)
    ctrl = builder.AddSystem(controller)
    q_ref = np.radians([30.0, -40.0, 20.0])
    ref = builder.AddSystem(ConstantVectorSource(q_ref + 0.02))
    builder.Connect(ref.get_output_port(), ctrl.GetInputPort("reference"))
    builder.Connect(plant.GetOutputPort("state"), ctrl.GetInputPort("state"))
    builder.Connect(ctrl.GetOutputPort("torque"), plant.GetInputPort("torque"))
    log = LogVectorOutput(plant.GetOutputPort("state"), builder, 0.01)
    simulator = Simulator(builder.Build())
    x0 = np.zeros(6)
    x0[0::2] = q_ref
    plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()).SetContinuousState(x0)
    simulator.AdvanceTo(seconds)
    return log.FindLog(simulator.get_context()).data(), q_ref


def test_linear_system_and_python_leaf_agree_in_closed_loop():
    u0 = triple_pendulum_gravity(HOAP3_TRIPLE_PENDULUM, np.radians([30.0, -40.0, 20.0]))
    c_linear = FractionalPidController(GAINS, APPROX, DT, u_offset=u0)
    c_python = PyFractionalPidController(GAINS, APPROX, DT, u_offset=u0)
    a, _ = _closed_loop(c_linear)
    b, _ = _closed_loop(c_python)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_ports_units_and_no_feedthrough():
    c = MimoPidController(np.eye(3), np.eye(3), np.eye(3))
    assert c.GetInputPort("reference").size() == 3
    assert c.GetInputPort("state").size() == 6
    assert c.GetOutputPort("torque").size() == 3
    assert not c.HasAnyDirectFeedthrough()
    assert c.gains().is_integer_order
    ctx = c.CreateDefaultContext()
    c.SetHeldTorque(ctx, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(c.GetOutputPort("torque").Eval(ctx), [1.0, 2.0, 3.0])


def test_gl_approximation_controller_builds():
    c = FractionalPidController(GAINS, ApproximationConfig(method="gl", gl_taps=16), DT)
    # 3 channels x (15 + 15) shift-register states + 3 held torques.
    assert c.state_space().n_states == 90


def test_bad_gains_and_orders():
    with pytest.raises(ModelError, match=r"shape \(2, 3\), expected \(n, n\)"):
        FopidGains(np.ones((2, 3)), np.eye(3), np.eye(3))
    with pytest.raises(ModelError, match=r"ki: gain matrix of shape \(2, 2\), expected \(3, 3\)"):
        FopidGains(np.eye(3), np.eye(2), np.eye(3))
    with pytest.raises(ModelError, match="non-finite"):
        FopidGains(np.eye(3), np.eye(3), np.full((3, 3), np.nan))
    with pytest.raises(ModelError, match=r"lambda = 1.5: order outside the supported range"):
        FopidGains(np.eye(3), np.eye(3), np.eye(3), 1.5, 0.5)
    with pytest.raises(ModelError, match=r"mu = -0.432: order outside the supported range"):
        FopidGains(np.eye(3), np.eye(3), np.eye(3), 0.595, -0.432)
    with pytest.raises(ModelError, match="method"):
        controller_state_space(GAINS, ApproximationConfig(method="crone"), DT)
    with pytest.raises(ModelError, match="w_lo < w_hi"):
        controller_state_space(GAINS, ApproximationConfig(w_lo=10.0, w_hi=1.0), DT)
    with pytest.raises(ModelError, match="poor"):
        controller_state_space(GAINS, ApproximationConfig(method="oustaloup", order=1,
                                                          margin_decades=0.0), DT)
    with pytest.raises(ModelError, match="u_offset"):
        FractionalPidController(GAINS, APPROX, DT, u_offset=[1.0, 2.0])
