"""Linearisation (eq. 5.15-5.16), schedules and bumpless switching."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from hoap_drake.control.controllers import (
    ApproximationConfig,
    FopidGains,
    FractionalPidController,
    controller_state_space,
)
from hoap_drake.control.scheduling import (
    GainScheduledController,
    Schedule,
    check_intervals,
    linearize_triple_pendulum,
    linearization_velocity_effect,
)
from hoap_drake.errors import ModelError
from hoap_drake.robot.reduced import (
    HOAP3_TRIPLE_PENDULUM,
    triple_pendulum_forward_dynamics,
    triple_pendulum_gravity,
)

DT = 1e-3
APPROX = ApproximationConfig(method="oustaloup")


def test_linearize_matches_finite_differences_and_holds_still():
    q0 = np.radians([29.3, -48.8, 17.5])
    A, B, u0 = linearize_triple_pendulum(HOAP3_TRIPLE_PENDULUM, q0)
    np.testing.assert_allclose(u0, triple_pendulum_gravity(HOAP3_TRIPLE_PENDULUM, q0))
    h = 1e-6
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = h
        f_plus = triple_pendulum_forward_dynamics(HOAP3_TRIPLE_PENDULUM, q0 + dq, np.zeros(3), u0)
        f_minus = triple_pendulum_forward_dynamics(HOAP3_TRIPLE_PENDULUM, q0 - dq, np.zeros(3), u0)
        np.testing.assert_allclose(A[1::2, 2 * j], (f_plus - f_minus) / (2 * h), rtol=1e-6)
        du = np.zeros(3)
        du[j] = h
        g_plus = triple_pendulum_forward_dynamics(HOAP3_TRIPLE_PENDULUM, q0, np.zeros(3), u0 + du)
        np.testing.assert_allclose(B[1::2, j], g_plus / h, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(A[0::2], np.eye(6)[1::2])  # q' = qd
    # Linearising at the moving reference point instead changes A only a little.
    assert linearization_velocity_effect(HOAP3_TRIPLE_PENDULUM, q0, [0.05, 0.15, 0.27]) < 1.0


@pytest.mark.parametrize("intervals, message", [
    ([[0, 2], [2.5, 4], [4, 6]], r"gap between region 0 \(ends 2 s\) and region 1 \(starts 2.5 s\)"),
    ([[0, 2], [1.5, 4], [4, 6]], r"region 0 \(ends 2 s\) overlaps region 1"),
    ([[0.5, 2], [2, 6]], "must start at 0 s"),
    ([[0, 2], [2, 5]], "before the end of the motion at 6 s"),
    ([[0, 2], [2, 2]], "end > start"),
    ([], "no regions"),
])
def test_schedule_with_gaps_or_overlaps_is_refused(intervals, message):
    with pytest.raises(ModelError, match=message):
        check_intervals(intervals, 6.0)


def test_state_schedule_uses_nearest_posture_with_hysteresis():
    centres = np.radians([[29.0, -49.0, 17.0], [33.0, -34.0, 30.0], [29.0, -21.0, 8.0]])
    s = Schedule((0.0, 2.0, 4.0, 6.0), "state", centres, hysteresis=0.02)
    mid = 0.5 * (centres[0] + centres[1])
    assert s.region_for_state(mid + 0.001 * (centres[1] - centres[0]), 0) == 0  # inside hysteresis
    assert s.region_for_state(centres[1], 0) == 1
    assert s.select(5.0, centres[2], 1) == 2
    assert Schedule((0.0, 2.0, 4.0)).select(2.0, None, 0) == 1
    with pytest.raises(ModelError, match="one posture per region"):
        Schedule((0.0, 2.0, 4.0), "state", centres)


def _open_loop_torque(controller, seconds=1.0, offset=None):
    """Constant error (reference 0.05 rad, state zero): the controller's torque log."""
    builder = DiagramBuilder()
    c = builder.AddSystem(controller)
    ref = builder.AddSystem(ConstantVectorSource(np.full(3, 0.05)))
    state = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(ref.get_output_port(), c.GetInputPort("reference"))
    builder.Connect(state.get_output_port(), c.GetInputPort("state"))
    log = LogVectorOutput(c.GetOutputPort("torque"), builder, DT)
    simulator = Simulator(builder.Build())
    if isinstance(controller, GainScheduledController):
        controller.SetInitial(simulator.get_mutable_context(), offset)
    simulator.AdvanceTo(seconds)
    data = log.FindLog(simulator.get_context())
    return data.sample_times(), data.data().T


def test_switching_is_bumpless():
    g1 = FopidGains(np.eye(3) * 100.0, np.eye(3) * 400.0, np.eye(3) * 2.0, 0.6, 0.5)
    g2 = FopidGains(np.eye(3) * 300.0, np.eye(3) * 4000.0, np.eye(3) * 6.0, 0.8, 0.7)
    u_init = np.array([1.0, -2.0, 0.5])
    sched = GainScheduledController([g1, g2], Schedule((0.0, 0.5, 1.0)), APPROX, DT, u_init)
    t, u = _open_loop_torque(sched, offset=u_init)
    t1, u1 = _open_loop_torque(FractionalPidController(g1, APPROX, DT, u_offset=u_init))
    t2, u2 = _open_loop_torque(FractionalPidController(g2, APPROX, DT, u_offset=u_init))
    k_switch = int(np.searchsorted(t, 0.5))
    # Before the switch: exactly the first controller.
    np.testing.assert_allclose(u[:k_switch], u1[:k_switch], rtol=1e-10, atol=1e-10)
    # Switching positionally would step the torque by this much ...
    jump = np.max(np.abs(u2[k_switch + 1] - u1[k_switch]))
    assert jump > 20.0
    # ... the scheduled command moves no more than the new controller's own step to step.
    step = np.max(np.abs(np.diff(u[k_switch - 2:k_switch + 3], axis=0)))
    own = np.max(np.abs(np.diff(u2[k_switch - 2:k_switch + 3], axis=0)))
    assert step <= own + 1e-9
    assert step < 0.05 * jump
    # After it: the second controller plus the constant that matched them at the switch.
    offset = u[k_switch + 5] - u2[k_switch + 5]
    np.testing.assert_allclose(u[k_switch + 5:] - u2[k_switch + 5:], np.tile(offset, (len(u) - k_switch - 5, 1)),
                               rtol=1e-8, atol=1e-8)


def test_scheduled_controller_validates_its_parts():
    g = FopidGains.pid(np.eye(3), np.eye(3), np.eye(3))
    with pytest.raises(ModelError, match="2 controllers for 3 regions"):
        GainScheduledController([g, g], Schedule((0.0, 1.0, 2.0, 3.0)), APPROX, DT)
    ss = controller_state_space(g, APPROX, DT)
    assert ss.n_states == 6  # 3 integrators + 3 band-limited differentiators


def test_state_mode_switches_on_the_measured_posture():
    centres = np.radians([[29.0, -49.0, 17.0], [33.0, -34.0, 30.0]])
    g = FopidGains.pid(np.eye(3), np.eye(3), np.eye(3))
    sched = GainScheduledController([g, g], Schedule((0.0, 1.0, 2.0), "state", centres, 0.01),
                                    APPROX, DT)
    builder = DiagramBuilder()
    c = builder.AddSystem(sched)
    x = np.zeros(6)
    x[0::2] = centres[1]
    ref = builder.AddSystem(ConstantVectorSource(centres[1]))
    state = builder.AddSystem(ConstantVectorSource(x))
    builder.Connect(ref.get_output_port(), c.GetInputPort("reference"))
    builder.Connect(state.get_output_port(), c.GetInputPort("state"))
    simulator = Simulator(builder.Build())
    sched.SetInitial(simulator.get_mutable_context(), np.zeros(3), region=0)
    simulator.AdvanceTo(0.01)  # at t = 0.01 s the time schedule would still say region 0
    ctx = c.GetMyContextFromRoot(simulator.get_context())
    assert c.GetOutputPort("active_region").Eval(ctx)[0] == 1
