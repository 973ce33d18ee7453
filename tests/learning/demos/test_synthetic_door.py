"""The synthetic door-opening demonstrations: protocol, realism, determinism."""

import hashlib
import math

import numpy as np
import pytest

from hoap_drake.errors import ConfigError
from hoap_drake.learning.door.segmentation import com_weights, door_frame
from hoap_drake.learning.door.plan import BEHAVIOURS
from hoap_drake.learning.demos.synthetic_door import (
    HUMAN_DOOR,
    generate_door_demonstrations,
    synthetic_door_trial,
    synthetic_people,
)
from hoap_drake.learning.demos.skeleton import INFERRED, JOINTS, NOT_TRACKED, TRACKED

H = JOINTS.index("HAND_RIGHT")


@pytest.fixture(scope="module")
def trials():
    people = synthetic_people(9, np.random.default_rng([0, 0]))
    out = []
    for p in people:
        for k in (1, 2, 3):
            out.append((p, synthetic_door_trial(p, k, np.random.default_rng([0, p.number, k]))))
    return out


def _times(syn):
    t0 = syn.recording.t[0]
    return syn.recording.t - t0, {b: (v[0] - t0, v[1] - t0) for b, v in syn.segments_s.items()}


def test_people_follow_the_protocol():
    people = synthetic_people(9, np.random.default_rng(3))
    h = np.array([p.height for p in people])
    np.testing.assert_allclose(np.sort(h), np.linspace(1.55, 1.90, 9))
    bmi = np.array([p.weight / p.height**2 for p in people])
    assert np.all((bmi > 21.9) & (bmi < 26.1))
    assert all(0.6 <= p.walk_speed <= 1.1 for p in people)
    with pytest.raises(ConfigError, match="n_participants"):
        synthetic_people(0, np.random.default_rng(0))


def test_approach_walks_at_human_speed_and_stops_in_front_of_the_knob(trials):
    w = com_weights()
    for p, syn in trials:
        t, seg = _times(syn)
        com = w @ syn.joints_D                                 # (N, 3), noise-free
        a = (t < seg["approach"][1])
        v = np.hypot(*np.gradient(com[:, :2], t, axis=0).T)
        assert 0.55 < v[a].max() < 1.25                        # 0.6-1.1 m/s plus sway
        assert 1.9 < com[0, 1] < 2.9                           # starts 2.0-2.8 m away
        y_stop = com[np.searchsorted(t, seg["approach"][1]) - 1, 1]
        assert 0.4 < y_stop < 0.75
        sh = syn.joints_D[np.searchsorted(t, seg["grasp"][0]), JOINTS.index("SHOULDER_RIGHT")]
        assert abs(sh[0] - 0.84) < 0.08                        # right shoulder before the knob
        # The sway of a walk: the COM's lateral (x) motion oscillates during the approach.
        assert np.ptp(com[a, 0] - np.polyval(np.polyfit(t[a], com[a, 0], 3), t[a])) > 0.01


def test_the_hand_stays_on_the_knob_while_the_door_opens(trials):
    for p, syn in trials:
        t, seg = _times(syn)
        b3 = (t >= seg["pull_back"][0]) & (t < seg["pull_back"][1])
        gap = np.linalg.norm(syn.joints_D[b3, H] - syn.knob_D[b3], axis=1)
        assert gap.max() < 0.02
        # The knob on its arc about the hinge axis, the door opened to 60-85 deg.
        r = np.hypot(syn.knob_D[:, 0], syn.knob_D[:, 1])
        np.testing.assert_allclose(r, math.hypot(0.84, 0.06), atol=1e-12)
        assert math.radians(60) <= syn.door_angle.max() <= math.radians(85)
        assert np.all(syn.door_angle[t < seg["pull_back"][0]] == 0)
        gt = syn.recording.ground_truth
        assert 0.5 <= gt["step_back_m"] <= 0.9
        # b2 and b4 last as the protocol says (reach 0.8-1.5 s plus a 0.2-0.5 s hold, ...).
        assert 1.0 <= seg["grasp"][1] - seg["grasp"][0] <= 2.0 + 1e-9
        assert seg["release"][1] - seg["release"][0] >= 1.1
        assert list(seg) == list(BEHAVIOURS)
        # The hand is back down at rest at the end.
        assert syn.joints_D[-1, H, 2] < HUMAN_DOOR["knob_z_m"] - 0.1


def test_kinect_like_sampling_noise_and_dropouts(trials):
    dt_all, res, depth = [], [], []
    for p, syn in trials:
        rec = syn.recording
        fr = door_frame(rec.door)
        dt_all.append(np.diff(rec.t))
        truth_C = fr.to_camera(syn.joints_D)
        ok = rec.state == TRACKED
        res.append((rec.positions - truth_C)[ok])
        depth.append(truth_C[..., 2][ok])
        assert np.all(truth_C[..., 2] > 0.8) and np.all(truth_C[..., 2] < 4.5)
        # Tracking losses are short (<= 5 frames) and their positions are NaN.
        for j in range(20):
            lost = np.concatenate([[0], (rec.state[:, j] == NOT_TRACKED).astype(int), [0]])
            d = np.diff(lost)
            assert np.all(np.flatnonzero(d == -1) - np.flatnonzero(d == 1) <= 5)
        assert np.all(np.isnan(rec.positions[rec.state == NOT_TRACKED]))
        assert np.mean(rec.state == INFERRED) < 0.05
    dt = np.concatenate(dt_all)
    assert abs(np.median(dt) - 1 / 30) < 1e-3 and np.all(dt > 0) and np.max(dt) > 1.5 / 30
    res, depth = np.concatenate(res), np.concatenate(depth)
    near2 = np.abs(depth - 2.0) < 0.15
    # About 1 cm per coordinate at 2 m, growing with depth.
    assert 0.008 < np.std(res[near2]) < 0.012
    far = depth > 2.8
    assert np.std(res[far]) > 1.5 * np.std(res[near2])


def _digest(folder):
    h = hashlib.sha256()
    for p in sorted(folder.iterdir()):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def test_generation_is_deterministic_for_a_seed(tmp_path):
    a = generate_door_demonstrations(tmp_path / "a", seed=7, n_participants=2, n_trials=2)
    generate_door_demonstrations(tmp_path / "b", seed=7, n_participants=2, n_trials=2)
    generate_door_demonstrations(tmp_path / "c", seed=8, n_participants=2, n_trials=2)
    assert [p.name for p in a] == ["P01_T01.csv", "P01_T02.csv", "P02_T01.csv", "P02_T02.csv"]
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b") != _digest(tmp_path / "c")
    assert len(list((tmp_path / "a").glob("*.json"))) == 4


def test_generator_options_are_checked(tmp_path):
    with pytest.raises(ConfigError, match="n_participants"):
        generate_door_demonstrations(tmp_path, n_participants=0)
    with pytest.raises(ConfigError, match="long_dropouts"):
        generate_door_demonstrations(tmp_path, n_participants=1, n_trials=1,
                                     long_dropouts=[(2, 1)])
