"""Batched 3-link ZMP and torques against hoap_drake.robot.reduced."""

import numpy as np

from hoap_drake.learning.demos.chain import chain_points, chain_torques, chain_zmp
from hoap_drake.robot.reduced import (
    HOAP3_TRIPLE_PENDULUM,
    TriplePendulumParams,
    triple_pendulum_inverse_dynamics,
    triple_pendulum_positions,
    triple_pendulum_zmp,
)


def _states(n=50, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (n, 3)), rng.uniform(-2, 2, (n, 3)), rng.uniform(-5, 5, (n, 3))


def test_chain_matches_reduced_on_random_states():
    p = HOAP3_TRIPLE_PENDULUM
    q, qd, qdd = _states()
    l, m = np.asarray(p.lengths), np.asarray(p.masses)
    np.testing.assert_allclose(chain_zmp(l, m, q, qd, qdd), triple_pendulum_zmp(p, q, qd, qdd),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(chain_torques(l, m, q, qd, qdd),
                               triple_pendulum_inverse_dynamics(p, q, qd, qdd), rtol=1e-12,
                               atol=1e-12)
    x, z = chain_points(l, q)
    xr, zr = triple_pendulum_positions(p, q)
    np.testing.assert_allclose(x, xr)
    np.testing.assert_allclose(z, zr)


def test_chain_broadcasts_over_parameter_sets():
    q, qd, qdd = _states(20, 1)
    rng = np.random.default_rng(2)
    L = rng.uniform(0.1, 0.5, (4, 3))
    M = rng.uniform(0.1, 4.0, (4, 3))
    zmp = chain_zmp(L[:, None, :], M[:, None, :], q[None], qd[None], qdd[None])
    tau = chain_torques(L[:, None, :], M[:, None, :], q[None], qd[None], qdd[None])
    assert zmp.shape == (4, 20) and tau.shape == (4, 20, 3)
    for s in range(4):
        p = TriplePendulumParams(lengths=tuple(L[s]), masses=tuple(M[s]))
        np.testing.assert_allclose(zmp[s], triple_pendulum_zmp(p, q, qd, qdd), rtol=1e-12)
        np.testing.assert_allclose(tau[s], triple_pendulum_inverse_dynamics(p, q, qd, qdd),
                                   rtol=1e-12, atol=1e-12)


def test_zmp_depends_only_on_mass_ratios():
    # Why the identification cannot fix the mass scale (see identification.py).
    q, qd, qdd = _states(10, 3)
    l = np.array([0.17, 0.26, 0.26])
    m = np.array([0.5, 0.5, 3.9])
    np.testing.assert_allclose(chain_zmp(l, 2.7 * m, q, qd, qdd), chain_zmp(l, m, q, qd, qdd))
    np.testing.assert_allclose(chain_torques(l, 2.7 * m, q, qd, qdd),
                               2.7 * chain_torques(l, m, q, qd, qdd))
