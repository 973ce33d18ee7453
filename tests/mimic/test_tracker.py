"""The tracker model and the spline smoothing (hoap_drake.mimic.tracker)."""

import numpy as np
import pytest

from hoap_drake.errors import ConfigError
from hoap_drake.mimic.tracker import TrackerConfig, noise_std, spline_smooth, track


def _line(n=200, dt=1 / 60):
    t = np.arange(n) * dt
    p = np.stack([np.stack([0.5 * t + 0.1 * m, 0.2 * np.sin(2 * t), 1.0 + 0 * t], -1)
                  for m in range(4)], axis=1)
    return t, p


def test_noise_grows_with_the_squared_distance_and_is_seeded():
    cfg = TrackerConfig(noise_std_1m=0.003, min_noise_std=1e-4, dropout_rate=0.0)
    s = noise_std(np.array([[1.0, 0, 0], [2.0, 0, 0], [4.0, 0, 0]]), [0, 0, 0], cfg)
    assert s == pytest.approx([0.003, 0.012, 0.048])
    t, p = _line(4000)
    z, sigma = track(t, p, cfg, np.random.default_rng(1))
    # The empirical std of the error matches the model (4000 samples x 3 axes: within 5 %).
    err = (z - p) / sigma[..., None]
    assert np.std(err) == pytest.approx(1.0, rel=0.05)
    z2, _ = track(t, p, cfg, np.random.default_rng(1))
    assert np.array_equal(z, z2)
    z3, _ = track(t, p, cfg, np.random.default_rng(2))
    assert not np.array_equal(z, z3)


def test_dropouts_are_gaps_of_the_configured_lengths():
    cfg = TrackerConfig(dropout_rate=0.5, dropout_duration=[0.1, 0.5])
    dt = 1 / 60
    t = np.arange(60 * 60) * dt  # a minute
    p = np.zeros((t.size, 3, 3)) + [2.5, 0.0, 1.2]
    z, _ = track(t, p, cfg, np.random.default_rng(3))
    gaps = []
    for m in range(3):
        miss = np.isnan(z[:, m, 0])
        d = np.diff(np.r_[0, miss.astype(int), 0])
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        gaps += list((ends - starts) * dt)
    assert len(gaps) > 30  # about 0.5/s x 60 s x 3 tags, minus overlaps
    # Single gaps last 0.1-0.5 s (overlapping occlusions merge into longer ones, rarely).
    assert np.percentile(gaps, 10) >= 0.1 - dt and np.median(gaps) <= 0.5 + dt
    assert min(gaps) >= 0.1 - 2 * dt


def test_spline_smoothing_reduces_the_noise_and_gives_velocities():
    t, p = _line(300)
    rng = np.random.default_rng(0)
    sigma = 0.01
    z = p + rng.normal(0, sigma, p.shape)
    z[100:120, 1] = np.nan  # a gap
    pos, vel = spline_smooth(t, z, sigma)
    raw = np.sqrt(np.nanmean((z - p) ** 2))
    smooth = np.sqrt(np.mean((pos - p) ** 2))
    assert smooth < 0.5 * raw
    v_true = np.gradient(p, t, axis=0)
    assert np.median(np.abs(vel - v_true)[20:-20]) < 0.05


def test_config_ranges():
    with pytest.raises(ConfigError, match=r"tracker.dropout_duration\[1\]"):
        TrackerConfig(dropout_duration=[0.5, 0.1]).validate()
    with pytest.raises(ConfigError, match="min_noise_std"):
        TrackerConfig(min_noise_std=0.0).validate()
