"""Kalman filter + RTS smoother: accuracy on a known signal, gaps, and the Riccati steady state."""

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.demos.kalman import kalman_smooth, transition


def _signal(n=600, rate=30.0, seed=1, sigma=0.01, tracks=12):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    f = rng.uniform(0.2, 0.8, tracks)
    a = rng.uniform(0.05, 0.3, tracks)
    ph = rng.uniform(0, 2 * np.pi, tracks)
    p = a * np.sin(2 * np.pi * f * t[:, None] + ph)
    v = a * 2 * np.pi * f * np.cos(2 * np.pi * f * t[:, None] + ph)
    z = p + sigma * rng.standard_normal(p.shape)
    return t, p, v, z


def _rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_smoother_reduces_noise_and_estimates_velocity():
    sigma = 0.01
    t, p, v, z = _signal(sigma=sigma)
    res = kalman_smooth(t, z, q=0.2, measurement_std=sigma)
    raw = _rmse(z, p)
    assert abs(raw - sigma) < 0.1 * sigma  # the noise really is 1 cm
    # Smoothed positions: at least 2.2x better than the raw measurements (the smoother's own
    # steady-state std for this q, r and 30 Hz is 0.43 r, a factor 2.3).
    assert _rmse(res.position, p) < raw / 2.2
    # The smoother beats the forward filter.
    assert _rmse(res.position, p) < _rmse(res.filtered_position, p)
    # Velocity within 4 cm/s RMS (central differences of the raw data: r sqrt(2) / (2 dt) =
    # 0.21 m/s RMS).
    assert _rmse(res.velocity, v) < 0.04
    assert _rmse(np.gradient(z, t, axis=0), v) > 0.18
    # The reported std is of the right size (within a factor 2 of the actual error).
    err = _rmse(res.position, p)
    assert 0.5 * err < float(np.sqrt(np.mean(res.position_std[20:-20] ** 2))) < 2.0 * err


def test_vectorised_over_trailing_shape_matches_single_tracks():
    t, p, v, z = _signal(n=120, tracks=6)
    zz = z.reshape(120, 2, 3)
    res = kalman_smooth(t, zz, q=0.5, measurement_std=0.01)
    assert res.position.shape == (120, 2, 3) and res.gain.shape == (120, 2, 3, 2)
    one = kalman_smooth(t, z[:, 4], q=0.5, measurement_std=0.01)
    np.testing.assert_allclose(res.position.reshape(120, 6)[:, 4], one.position, atol=1e-12)
    np.testing.assert_allclose(res.velocity.reshape(120, 6)[:, 4], one.velocity, atol=1e-12)
    same = kalman_smooth(t, zz, q=0.5, measurement_std=np.full((2, 3), 0.01))
    np.testing.assert_allclose(same.position, res.position, atol=1e-15)
    with pytest.raises(ConfigError, match="does not broadcast"):
        kalman_smooth(t, zz, q=0.5, measurement_std=np.full(4, 0.01))


def test_per_sample_std_discounts_untrusted_samples():
    t, p, v, z = _signal(n=200, tracks=3)
    z = z.copy()
    z[100] += 0.3                       # a 30 cm glitch
    std = np.full(z.shape, 0.01)
    plain = kalman_smooth(t, z, q=0.2, measurement_std=std)
    std[100] = 3.0                      # flagged (e.g. an inferred Kinect sample)
    flagged = kalman_smooth(t, z, q=0.2, measurement_std=std)
    assert np.max(np.abs(plain.position[100] - p[100])) > 0.05
    assert np.max(np.abs(flagged.position[100] - p[100])) < 0.01


def test_nan_gaps_predict_only_and_are_bridged():
    sigma = 0.01
    t, p, v, z = _signal(sigma=sigma)
    z = z.copy()
    z[200:207, :] = np.nan  # 7 frames (0.23 s) missing in every track
    z[400, 3] = np.nan
    res = kalman_smooth(t, z, q=0.5, measurement_std=sigma)
    assert np.all(np.isfinite(res.position)) and np.all(np.isfinite(res.velocity))
    assert np.all(res.gain[200:207] == 0.0)
    # Inside the gap the smoother interpolates within a few cm of the truth ...
    assert np.max(np.abs(res.position[200:207] - p[200:207])) < 0.03
    # ... and its uncertainty grows there.
    assert np.all(res.position_std[203] > res.position_std[100])


def test_non_uniform_steps_are_handled():
    sigma = 0.01
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.choice([1 / 30, 2 / 30], size=400, p=[0.9, 0.1]))
    p = 0.2 * np.sin(2 * np.pi * 0.4 * t)
    v = 0.2 * 2 * np.pi * 0.4 * np.cos(2 * np.pi * 0.4 * t)
    z = p + sigma * rng.standard_normal(t.size)
    res = kalman_smooth(t, z, q=0.2, measurement_std=sigma)
    assert _rmse(res.position, p) < sigma / 2.2
    assert _rmse(res.velocity, v) < 0.04


def test_constant_acceleration_model_tracks_a_parabola():
    t = np.arange(200) / 30.0
    p = 0.3 * t**2
    rng = np.random.default_rng(4)
    z = p + 0.005 * rng.standard_normal(t.size)
    res = kalman_smooth(t, z, q=1e-3, measurement_std=0.005, model="ca")
    assert res.acceleration is not None
    assert abs(np.median(res.acceleration) - 0.6) < 0.05
    assert _rmse(res.velocity[20:], 0.6 * t[20:]) < 0.02


@pytest.mark.parametrize("model,q", [("cv", 0.5), ("ca", 2.0)])
def test_steady_state_gain_equals_the_riccati_solution(model, q):
    dt, r = 1 / 30.0, 0.01
    t = np.arange(400) * dt
    z = np.zeros(t.size)
    res = kalman_smooth(t, z, q=q, measurement_std=r, model=model)
    F, Q = transition(dt, q, model)
    n = F.shape[0]
    H = np.zeros((1, n))
    H[0, 0] = 1.0
    # Prediction covariance of the filter DARE (the dual of the control DARE).
    X = solve_discrete_are(F.T, H.T, Q, np.array([[r * r]]))
    K = X @ H.T / (H @ X @ H.T + r * r)
    np.testing.assert_allclose(res.gain[-1], K[:, 0], rtol=1e-6)


def test_bad_inputs_raise():
    t = np.arange(10) / 30.0
    with pytest.raises(DataError, match="strictly increasing"):
        kalman_smooth(t[::-1], np.zeros(10), q=1.0, measurement_std=0.01)
    with pytest.raises(DataError, match="no finite measurement"):
        kalman_smooth(t, np.full((10, 2), np.nan), q=1.0, measurement_std=0.01)
    with pytest.raises(ConfigError, match="model"):
        kalman_smooth(t, np.zeros(10), q=1.0, measurement_std=0.01, model="jerk")
    with pytest.raises(ConfigError, match="measurement_std"):
        kalman_smooth(t, np.zeros(10), q=1.0, measurement_std=0.0)
