"""Door frame D, states xi, segmentation against the synthetic ground truth, loading errors."""

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.door.segmentation import (
    DoorDemo,
    SegmentationConfig,
    behaviour_trajectories,
    com_weights,
    door_frame,
    load_door_demonstrations,
    trial_states,
)
from hoap_drake.learning.door.plan import BEHAVIOURS
from hoap_drake.learning.demos.synthetic_door import generate_door_demonstrations
from hoap_drake.learning.demos.skeleton import (
    JOINTS,
    TRACKED,
    DoorInCamera,
    SkeletonTrial,
    TrialRejected,
    read_skeleton_trial,
    write_skeleton_trial,
)

KNOB_D = np.array([0.84, 0.06, 0.98])


@pytest.fixture(scope="module")
def default_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("door_demos")
    paths = generate_door_demonstrations(out, seed=0)
    return out, paths, load_door_demonstrations(out)


def _pose(yaw_deg=-30.0, pitch_deg=8.0, roll_deg=2.0, p=(-1.2, 2.1, 1.0)):
    """A camera pose in D: R_DK (columns = camera axes in D) and its position p_DK."""
    # Camera looking along D's direction (cos yaw, sin yaw), tilted down a little.
    base = np.column_stack([[0, 1, 0], [0, 0, 1], [1, 0, 0]]).astype(float)  # x left, y up, z fwd
    R = Rotation.from_euler("zyx", [yaw_deg, pitch_deg, roll_deg], degrees=True).as_matrix()
    return R @ base, np.asarray(p, dtype=float)


def _door_in(R_DK, p_DK, opens=True):
    cam = lambda q: (np.asarray(q, float) - p_DK) @ R_DK  # noqa: E731
    return DoorInCamera(hinge_bottom=cam([0, 0, 0]), hinge_top=cam([0, 0, 2.0]), knob=cam(KNOB_D),
                        width_m=0.9, height_m=2.0, knob_inset_m=0.06, knob_offset_m=0.06,
                        opens_towards_camera=opens)


def test_door_frame_recovers_the_camera_pose():
    R_DK, p_DK = _pose()
    assert np.isclose(np.linalg.det(R_DK), 1.0)
    fr = door_frame(_door_in(R_DK, p_DK))
    np.testing.assert_allclose(fr.R_DC, R_DK, atol=1e-9)
    np.testing.assert_allclose(fr.p_DC, p_DK, atol=1e-9)
    np.testing.assert_allclose(fr.knob_D, KNOB_D, atol=1e-9)
    q = np.array([[0.3, 1.2, 0.9], [1.0, 0.5, 1.5]])
    np.testing.assert_allclose(fr.to_door(fr.to_camera(q)), q, atol=1e-12)
    assert math.isclose(fr.knob_radius, math.hypot(0.84, 0.06))


def test_door_frame_rejects_inconsistent_doors():
    R_DK, p_DK = _pose()
    with pytest.raises(DataError, match="opens_towards_camera = False"):
        door_frame(_door_in(R_DK, p_DK, opens=False))
    d = _door_in(R_DK, p_DK)
    swapped = DoorInCamera(d.hinge_top, d.hinge_bottom, d.knob, 0.9, 2.0, 0.06, 0.06, True)
    with pytest.raises(DataError, match="hinge_top is above hinge_bottom"):
        door_frame(swapped)
    narrow = DoorInCamera(d.hinge_bottom, d.hinge_top, d.knob, 0.6, 2.0, 0.06, 0.06, True)
    with pytest.raises(DataError, match="from the hinge axis"):
        door_frame(narrow)


def test_com_weights_follow_the_segment_table():
    w = com_weights()
    assert w.shape == (20,) and math.isclose(w.sum(), 1.0) and np.all(w >= 0)
    # Independent check on a random body: sum of segment masses times segment COMs.
    rng = np.random.default_rng(0)
    P = {j: rng.normal(size=3) for j in JOINTS}
    mid = lambda a, b, f: P[a] + f * (P[b] - P[a])  # noqa: E731
    com = 0.081 * P["HEAD"] + 0.497 * 0.5 * (
        0.5 * (P["HIP_LEFT"] + P["HIP_RIGHT"]) + 0.5 * (P["SHOULDER_LEFT"] + P["SHOULDER_RIGHT"]))
    for s in ("LEFT", "RIGHT"):
        com = com + (0.028 * mid(f"SHOULDER_{s}", f"ELBOW_{s}", 0.436)
                     + 0.016 * mid(f"ELBOW_{s}", f"WRIST_{s}", 0.430) + 0.006 * P[f"HAND_{s}"]
                     + 0.100 * mid(f"HIP_{s}", f"KNEE_{s}", 0.433)
                     + 0.0465 * mid(f"KNEE_{s}", f"ANKLE_{s}", 0.433)
                     + 0.0145 * mid(f"ANKLE_{s}", f"FOOT_{s}", 0.5))
    np.testing.assert_allclose(w @ np.array([P[j] for j in JOINTS]), com, atol=1e-12)


def _turning_trial(turns=1.5, n=150):
    """A rigid 'body' spinning about its vertical axis at 1 m from the hinge, no noise."""
    R_DK, p_DK = _pose()
    t = np.arange(n) / 30.0
    yaw = -math.pi / 2 + 2 * math.pi * turns * t / t[-1]
    fwd = np.column_stack([np.cos(yaw), np.sin(yaw), 0 * t])
    left = np.column_stack([-np.sin(yaw), np.cos(yaw), 0 * t])
    centre = np.array([0.6, 1.4, 0.0])
    rng = np.random.default_rng(1)
    # Left and right joints mirror each other (same forward offset, opposite lateral one).
    base = {j.replace("_LEFT", "").replace("_RIGHT", "") for j in JOINTS}
    shape = {b: (rng.uniform(-0.05, 0.05), rng.uniform(0.05, 0.2), rng.uniform(0.1, 1.6))
             for b in sorted(base)}
    offs = {}
    for j in JOINTS:
        f, lat, up = shape[j.replace("_LEFT", "").replace("_RIGHT", "")]
        offs[j] = (f, lat if "LEFT" in j else -lat if "RIGHT" in j else 0.0, up)
    pos_D = np.stack([centre + o[0] * fwd + o[1] * left + [0, 0, o[2]] for o in offs.values()], 1)
    pos_C = (pos_D - p_DK) @ R_DK
    tr = SkeletonTrial(participant=1, trial=1, t=t, positions=pos_C,
                       state=np.full((n, 20), TRACKED, dtype=np.int8), height_m=1.7,
                       weight_kg=65.0, hand="right", door=_door_in(R_DK, p_DK))
    return tr, yaw, pos_D


def test_states_are_in_frame_D_with_a_continuous_yaw():
    tr, yaw, pos_D = _turning_trial()
    st = trial_states(tr, SegmentationConfig(accel_psd=50.0, noise_std_at_2m=1e-3))
    assert st.xi.shape == (150, 6) and st.xi_dot.shape == (150, 6)
    np.testing.assert_allclose(st.xi[:, 3:], pos_D[:, JOINTS.index("HAND_RIGHT")], atol=2e-3)
    np.testing.assert_allclose(st.xi[:, :2], (com_weights() @ pos_D)[:, :2], atol=2e-3)
    # Facing the closed door first (-pi/2); unwrapped over 1.5 turns, no 2 pi jumps.
    np.testing.assert_allclose(st.xi[:, 2], yaw, atol=0.02)
    assert np.max(np.abs(np.diff(st.xi[:, 2]))) < 0.2
    rate = 2 * math.pi * 1.5 / tr.t[-1]
    assert np.allclose(st.xi_dot[10:-10, 2], rate, rtol=0.03)


def test_default_set_loads_sorted_and_segmented(default_set):
    out, paths, demos = default_set
    assert len(paths) == 90 and len(demos) == 90
    assert [(d.participant, d.trial) for d in demos] == [(p, t) for p in range(1, 10)
                                                         for t in range(1, 11)]
    for d in demos:
        assert isinstance(d, DoorDemo) and d.t[0] == 0.0
        assert list(d.segments) == list(BEHAVIOURS)
        sl = list(d.segments.values())
        assert sl[0].start == 0 and sl[-1].stop == d.t.size
        assert all(a.stop == b.start and a.stop > a.start for a, b in zip(sl[:-1], sl[1:]))
        assert d.width == pytest.approx(0.9) and d.height == pytest.approx(2.0)
        np.testing.assert_allclose(d.knob_D, KNOB_D, atol=1e-6)
        assert 1.55 <= d.height_m <= 1.90


def test_segmentation_matches_the_ground_truth(default_set):
    _, _, demos = default_set
    errs = []
    for d in demos:
        gt = json.loads(d.source.with_suffix(".json").read_text())["ground_truth"]["segments_s"]
        t0 = gt["approach"][0]
        errs.append([d.t[d.segments[b].start] - (gt[b][0] - t0) for b in BEHAVIOURS[1:]])
    err = np.abs(np.array(errs))
    # Measured (seed 0): medians 0.05-0.06 s; 92 / 99 / 98 % within 0.2 s; worst 0.37 s.
    assert np.all(np.median(err, axis=0) < 0.1)
    assert np.all(np.mean(err < 0.2, axis=0) >= 0.88)
    assert np.max(err) < 0.5


def test_states_match_the_motion(default_set):
    _, _, demos = default_set
    for d in demos:
        gt = json.loads(d.source.with_suffix(".json").read_text())["ground_truth"]
        # Door angle from the hand on the knob: within 3 deg of the truth at the end.
        assert abs(d.door_angle[-1] - gt["door_angle_max_rad"]) < math.radians(3.0)
        assert np.all(np.diff(d.door_angle[: d.segments["pull_back"].start]) == 0)
        # The approach's peak COM speed is the walking speed (the gait sway adds a little).
        a = d.segments["approach"]
        peak = np.max(np.hypot(d.xi_dot[a, 0], d.xi_dot[a, 1]))
        assert abs(peak - gt["approach_speed_mps"]) < 0.15
        # xi_dot is the derivative of xi (RMS over the trial, against central differences).
        g = np.gradient(d.xi, d.t, axis=0)
        assert np.sqrt(np.mean((g[:, [0, 1, 3, 4, 5]] - d.xi_dot[:, [0, 1, 3, 4, 5]]) ** 2)) < 0.05
        # b3: the hand on the knob's circle about the hinge, within 3 cm.
        pb = d.segments["pull_back"]
        r = np.hypot(d.xi[pb, 3], d.xi[pb, 4])
        assert np.max(np.abs(r - np.hypot(0.84, 0.06))) < 0.03
        # Facing the door when grasping.
        g0 = d.segments["grasp"].start
        assert abs(d.xi[g0, 2] + math.pi / 2) < math.radians(10)


def test_behaviour_trajectories(default_set):
    _, _, demos = default_set
    trajs = behaviour_trajectories(demos[:5], "pull_back")
    assert len(trajs) == 5
    for (t, xi, xi_dot), d in zip(trajs, demos[:5]):
        sl = d.segments["pull_back"]
        assert t[0] == 0.0 and xi.shape == (sl.stop - sl.start, 6) == xi_dot.shape
        assert xi[-1, 1] - xi[0, 1] > 0.3   # the COM moves back from the door
    with pytest.raises(DataError, match="expected one of"):
        behaviour_trajectories(demos, "open")


def _truncate(src_csv, dst_folder, t_keep):
    tr = read_skeleton_trial(src_csv)
    n = int(np.searchsorted(tr.t, tr.t[0] + t_keep))
    cut = SkeletonTrial(participant=tr.participant, trial=tr.trial, t=tr.t[:n],
                        positions=tr.positions[:n], state=tr.state[:n], height_m=tr.height_m,
                        weight_kg=tr.weight_kg, hand=tr.hand, door=tr.door)
    return write_skeleton_trial(dst_folder, cut)[0], tr.ground_truth["segments_s"]


@pytest.mark.parametrize("behaviour,where", [("grasp", "grasp"), ("release", "pull_back")])
def test_a_missing_behaviour_names_the_trial_and_the_behaviour(default_set, tmp_path,
                                                              behaviour, where):
    _, paths, _ = default_set
    gt = json.loads(paths[13].with_suffix(".json").read_text())["ground_truth"]["segments_s"]
    # Cut the recording in the middle of `where`: the next behaviour never happens.
    keep = 0.5 * (gt[where][0] + gt[where][1]) - gt["approach"][0]
    if behaviour == "grasp":
        keep = gt["grasp"][0] - gt["approach"][0] + 0.3   # the hand starts, never reaches
    _truncate(paths[13], tmp_path, keep)
    with pytest.raises(DataError, match=rf"trial P02_T04 .*behaviour '{behaviour}' never occurs"):
        load_door_demonstrations(tmp_path)


def test_loading_errors(tmp_path):
    with pytest.raises(DataError, match="no such folder"):
        load_door_demonstrations(tmp_path / "nope")
    with pytest.raises(DataError, match="generate_door_demonstrations"):
        load_door_demonstrations(tmp_path)
    with pytest.raises(ConfigError, match="SegmentationConfig"):
        load_door_demonstrations(tmp_path, config={"knob_tolerance": 0.1})
    with pytest.raises(ConfigError, match="knob_tolerance"):
        SegmentationConfig(knob_tolerance=-1.0)
    with pytest.raises(ConfigError, match="com_onset_speed"):
        SegmentationConfig(com_onset_speed=0.5, move_speed=0.2)


def test_a_long_dropout_rejects_the_trial(tmp_path):
    generate_door_demonstrations(tmp_path, seed=5, n_participants=1, n_trials=2,
                                 long_dropouts=[(1, 2)])
    with pytest.raises(TrialRejected, match=r"P01_T02.*joint HAND_RIGHT is not tracked for 0\.6"):
        load_door_demonstrations(tmp_path)
