"""The vectorised PD simulation against Drake (TriplePendulumPlant + PidController)."""

import numpy as np
import pytest

from hoap_drake.errors import ConfigError
from hoap_drake.learning.demos.chain import chain_torques
from hoap_drake.learning.standup.simulation import (
    PdGains,
    StandupTiming,
    pd_static_equilibrium,
    simulate_pd,
    simulate_with_drake,
    standup_spline,
)
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, triple_pendulum_gravity

D = np.radians
SEATED = D([27.5, -53.3, 11.5])
STANDING = D([20.0, -20.0, 10.0])
VIAS = D(np.array([[30.0, -40.0, 30.0], [20.0, -43.0, 17.0], [12.0, -30.0, 20.0]]))


def test_spline_is_drakes_clamped_cubic_then_a_hold():
    from pydrake.trajectories import PiecewisePolynomial

    timing = StandupTiming()
    t = np.linspace(0, timing.t_end, 301)
    q, qd = standup_spline(SEATED, VIAS[0], STANDING, timing, t)
    ref = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, timing.t_via, timing.t_rise], np.column_stack([SEATED, VIAS[0], STANDING]),
        np.zeros(3), np.zeros(3))
    inside = t <= timing.t_rise
    expected = np.array([ref.value(tk).ravel() for tk in t[inside]])
    expected_d = np.array([ref.EvalDerivative(tk, 1).ravel() for tk in t[inside]])
    np.testing.assert_allclose(q[0, inside], expected, atol=1e-12)
    np.testing.assert_allclose(qd[0, inside], expected_d, atol=1e-11)
    np.testing.assert_allclose(q[0, ~inside], np.broadcast_to(STANDING, q[0, ~inside].shape))
    assert np.all(qd[0, ~inside] == 0)


def test_vectorised_simulation_equals_one_at_a_time():
    batch = simulate_pd(SEATED, VIAS, STANDING)
    for i in range(len(VIAS)):
        one = simulate_pd(SEATED, VIAS[i], STANDING)
        np.testing.assert_allclose(batch.q[i], one.q[0], rtol=0, atol=1e-13)
        np.testing.assert_allclose(batch.zmp[i], one.zmp[0], rtol=0, atol=1e-13)


def test_states_match_drake_within_1e_6():
    # Drake: TriplePendulumPlant + PidController + TrajectorySource, RK5 at 1e-12. Two via points:
    # an ordinary stand-up and a straight-knee one (the stiff case).
    fine = StandupTiming(dt=0.001, output_every=10)
    fitness = StandupTiming()  # the DE fitness' 5 ms step
    vias = np.vstack([VIAS[1], D([1.9, -2.5, 22.5])])
    ours_fine = simulate_pd(SEATED, vias, STANDING, timing=fine)
    ours_fast = simulate_pd(SEATED, vias, STANDING, timing=fitness)
    for i in range(2):
        t, x = simulate_with_drake(SEATED, vias[i], STANDING, timing=fine)
        np.testing.assert_allclose(t, ours_fine.t)
        assert np.max(np.abs(x[:, :3] - ours_fine.q[i])) < 1e-6
        assert np.max(np.abs(x[:, 3:] - ours_fine.qd[i])) < 1e-6
        # The fitness' own discretisation error (documented in simulation.py).
        assert np.max(np.abs(x[:, :3] - ours_fast.q[i])) < 1e-6
        assert np.max(np.abs(x[:, 3:] - ours_fast.qd[i])) < 1e-3


def test_rk4_at_the_fitness_step_is_stable_over_the_search_box():
    # Amplification of RK4 on the closed loop's eigenvalues, worst over via-point-like postures.
    from hoap_drake.learning.standup.problems import RobotStandup
    from hoap_drake.robot.reduced import triple_pendulum_mass_matrix

    lo, hi = RobotStandup().via_box()
    rng = np.random.default_rng(0)
    Q = np.vstack([lo + rng.random((300, 3)) * (hi - lo), np.zeros((1, 3))])
    gains, dt = PdGains(), StandupTiming().dt
    worst = 0.0
    for q in Q:
        H = triple_pendulum_mass_matrix(HOAP3_TRIPLE_PENDULUM, q)
        A = np.block([[np.zeros((3, 3)), np.eye(3)],
                      [-np.linalg.solve(H, np.diag(gains.kp)), -np.linalg.solve(H, np.diag(gains.kd))]])
        z = np.linalg.eigvals(A) * dt
        worst = max(worst, np.max(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)))
    assert worst < 1.0


def test_pd_torque_is_the_inverse_dynamics_of_the_simulated_motion():
    m = simulate_pd(SEATED, VIAS, STANDING)
    p = HOAP3_TRIPLE_PENDULUM
    tau = chain_torques(np.asarray(p.lengths), np.asarray(p.masses), m.q, m.qd, m.qdd)
    np.testing.assert_allclose(tau, m.tau, atol=1e-9)


def test_the_chain_starts_at_rest_in_the_pd_equilibrium():
    gains = PdGains()
    q0 = pd_static_equilibrium(HOAP3_TRIPLE_PENDULUM, gains, SEATED)[0]
    np.testing.assert_allclose(np.asarray(gains.kp) * (SEATED - q0),
                               triple_pendulum_gravity(HOAP3_TRIPLE_PENDULUM, q0), atol=1e-10)
    m = simulate_pd(SEATED, VIAS[0], STANDING)
    np.testing.assert_allclose(m.q[0, 0], q0)
    assert np.max(np.abs(m.qdd[0, 0])) < 1e-9  # at rest, balanced


def test_bad_timing_and_gains():
    with pytest.raises(ConfigError, match="multiple of dt"):
        StandupTiming(t_via=1.0033)
    with pytest.raises(ConfigError, match="t_via < t_rise"):
        StandupTiming(t_via=2.0, t_rise=1.0)
    with pytest.raises(ConfigError, match="kp"):
        PdGains(kp=(1.0, -1.0, 1.0))
