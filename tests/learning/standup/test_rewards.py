"""Reward functions (eq. 3.23-3.29) and the reading of eq. 3.24."""

import numpy as np
import pytest

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.standup.rewards import (
    RewardRange,
    gaussian_reward,
    hoap3_reward_spec,
    polynomial_coefficients,
    polynomial_reward,
    reward_profile,
    zmp_weight,
)


def test_symmetric_reading_passes_its_five_points_and_stays_in_0_1():
    rng = RewardRange(0.0, 108.0)
    pts = np.array([0.0, 27.0, 54.0, 81.0, 108.0])
    np.testing.assert_allclose(polynomial_reward(pts, rng), [0, 0.8, 1, 0.8, 0], atol=1e-12)
    x = np.linspace(0, 108, 2001)
    f = polynomial_reward(x, rng)
    assert f.min() >= -1e-12 and f.max() <= 1 + 1e-12
    assert np.argmax(f) == 1000  # the peak is the median
    assert np.all(np.diff(f[:1001]) >= -1e-12) and np.all(np.diff(f[1000:]) <= 1e-12)
    # The even quartic 1 - 11/15 y^2 - 4/15 y^4 in y = (x - med) / half range.
    y = (x - 54.0) / 54.0
    np.testing.assert_allclose(f, 1 - 11 / 15 * y**2 - 4 / 15 * y**4, atol=1e-12)


def test_printed_reading_overshoots_and_is_not_centred():
    # Eq. 3.24 as printed (min = 0): 0.8 at med/2 and 3 med/4. The quartic through those points
    # peaks at 1.81 at 79 % of the range: neither centred on the median nor a reward in [0, 1].
    rng = RewardRange(0.0, 108.0)
    x = np.linspace(0, 108, 100001)
    f = polynomial_reward(x, rng, "printed")
    np.testing.assert_allclose(polynomial_reward([0, 27, 40.5, 54, 108], rng, "printed"),
                               [0, 0.8, 0.8, 1, 0], atol=1e-12)
    assert f.max() == pytest.approx(1.81, abs=0.005)
    assert x[np.argmax(f)] / 108 == pytest.approx(0.787, abs=0.002)


def test_zero_median_torque_reward_works_in_both_readings():
    rng = RewardRange(-9.0, 9.0, 0.0)
    np.testing.assert_allclose(polynomial_reward([-9, -4.5, 0, 4.5, 9], rng), [0, .8, 1, .8, 0],
                               atol=1e-12)
    # The printed form divided by a zero median is singular; the thesis-map reading (fractions
    # of the way from the minimum) is not.
    np.testing.assert_allclose(polynomial_reward([-9, -4.5, -2.25, 0, 9], rng, "printed"),
                               [0, .8, .8, 1, 0], atol=1e-12)
    assert polynomial_coefficients(rng).shape == (5,)


def test_outside_the_limits_is_zero_and_gaussian_is_as_printed():
    rng = RewardRange(0.0, 108.0)
    assert polynomial_reward(-1.0, rng) == 0.0 and polynomial_reward(109.0, rng) == 0.0
    x = np.array([0.0, 30.0, 54.0, 120.0])
    np.testing.assert_allclose(gaussian_reward(x, rng),
                               np.exp(-36 * (x - 54) ** 2 / (2 * 108.0 ** 2)))
    assert gaussian_reward(0.0, rng) == pytest.approx(np.exp(-4.5))


def test_cubic_zmp_weight():
    T = 3.0
    t = np.array([0.0, 1.5, 3.0, 4.0])
    w = zmp_weight(t, T)
    a, b = -2 / T**3, 3 / T**2
    np.testing.assert_allclose(w[:3], a * t[:3] ** 3 + b * t[:3] ** 2)
    assert w[0] == 0 and w[2] == pytest.approx(1) and w[3] == pytest.approx(1) and w[1] == 0.5


def test_total_reward_is_eq_3_26():
    spec = hoap3_reward_spec(horizon=2.0)
    t = np.linspace(0, 2, 5)
    zmp = np.array([-0.05, 0.0, 0.014, 0.03, 0.07])
    tau = np.column_stack([np.linspace(-9, 9, 5), np.zeros(5), np.full(5, 4.5)])
    p = reward_profile(spec, t, zmp, tau)
    r_zmp = polynomial_reward(zmp, spec.zmp)
    r_tau = np.mean([polynomial_reward(tau[:, j], spec.torque[j]) for j in range(3)], axis=0)
    np.testing.assert_allclose(p.r, 0.5 * (zmp_weight(t, 2.0) * r_zmp + r_tau))
    eq = reward_profile(spec.with_(weights="equal"), t, zmp, tau)
    np.testing.assert_allclose(eq.r, 0.5 * (r_zmp + r_tau))
    batch = reward_profile(spec, t, np.stack([zmp, zmp]), np.stack([tau, tau]))
    assert batch.r.shape == (2, 5) and batch.mean.shape == (2,)


def test_bad_reward_inputs():
    with pytest.raises(ConfigError, match="lower < upper"):
        RewardRange(1.0, 1.0)
    with pytest.raises(ConfigError, match="median"):
        RewardRange(0.0, 1.0, 2.0)
    with pytest.raises(ConfigError, match="kind"):
        hoap3_reward_spec(kind="cosine")
    with pytest.raises(ConfigError, match="reading"):
        polynomial_coefficients(RewardRange(0, 1), "mine")
    with pytest.raises(DataError, match="expected t"):
        reward_profile(hoap3_reward_spec(), np.arange(3.0), np.zeros(4), np.zeros((4, 3)))
