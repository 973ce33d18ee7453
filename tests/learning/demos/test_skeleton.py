"""The skeleton-recording format: round trip, gap filling, and every reader error."""

import json

import numpy as np
import pytest

from hoap_drake.errors import DataError
from hoap_drake.learning.demos.skeleton import (
    INFERRED,
    JOINTS,
    NOT_TRACKED,
    TRACKED,
    DoorInCamera,
    SkeletonTrial,
    TrialRejected,
    fill_tracking_gaps,
    read_skeleton_trial,
    write_skeleton_trial,
)

RATE = 30.0


def _door():
    return DoorInCamera(hinge_bottom=np.array([-0.5, -1.0, 3.0]),
                        hinge_top=np.array([-0.5, 1.0, 3.0]),
                        knob=np.array([0.34, -0.02, 3.06]), width_m=0.9, height_m=2.0,
                        knob_inset_m=0.06, knob_offset_m=0.06, opens_towards_camera=True)


def _truth(n=60):
    t = 10.0 + np.arange(n) / RATE
    k = np.arange(len(JOINTS))
    pos = np.empty((n, len(JOINTS), 3))
    pos[..., 0] = 0.02 * k + 0.1 * np.sin(2 * np.pi * 0.5 * t)[:, None]
    pos[..., 1] = -0.8 + 0.08 * k + 0.05 * np.cos(2 * np.pi * 0.7 * t)[:, None]
    pos[..., 2] = 2.5 + 0.01 * k - 0.2 * (t - t[0])[:, None]
    return t, pos


def _trial(n=60, **kw):
    t, pos = _truth(n)
    state = np.full((n, len(JOINTS)), TRACKED, dtype=np.int8)
    args = dict(participant=3, trial=7, t=t, positions=pos, state=state, height_m=1.74,
                weight_kg=70.5, hand="right", door=_door(), ground_truth={"note": "x"})
    args.update(kw)
    return SkeletonTrial(**args)


def test_round_trip_keeps_positions_states_and_sidecar(tmp_path):
    tr = _trial()
    tr.state[5:9, JOINTS.index("ELBOW_LEFT")] = INFERRED
    csv_path, json_path = write_skeleton_trial(tmp_path, tr)
    assert csv_path.name == "P03_T07.csv" and json_path.name == "P03_T07.json"
    back = read_skeleton_trial(csv_path)
    assert (back.participant, back.trial, back.hand) == (3, 7, "right")
    assert back.height_m == 1.74 and back.weight_kg == 70.5 and back.ground_truth == {"note": "x"}
    np.testing.assert_allclose(back.t, tr.t, atol=1e-6)
    np.testing.assert_allclose(back.positions, tr.positions, atol=1e-5)
    np.testing.assert_array_equal(back.state, tr.state)
    assert back.inferred[6, JOINTS.index("ELBOW_LEFT")] and not back.filled.any()
    np.testing.assert_allclose(back.door.knob, tr.door.knob)
    assert back.door.opens_towards_camera is True
    header = csv_path.read_text().splitlines()[0].split(",")
    assert header[:5] == ["time_s", "HIP_CENTER_x", "HIP_CENTER_y", "HIP_CENTER_z",
                          "HIP_CENTER_state"] and len(header) == 81


def test_short_gaps_are_filled_by_a_spline_and_flagged(tmp_path):
    tr = _trial()
    j = JOINTS.index("HAND_RIGHT")
    tr.state[20:27, j] = NOT_TRACKED            # 7 frames = 0.233 s <= 0.25 s
    tr.state[0:3, JOINTS.index("FOOT_LEFT")] = NOT_TRACKED   # at the start: held
    csv_path, _ = write_skeleton_trial(tmp_path, tr)
    assert "nan" in csv_path.read_text()
    back = read_skeleton_trial(csv_path)
    _, truth = _truth()
    assert back.filled[20:27, j].all() and back.filled.sum() == 7 + 3
    # The smooth motion is recovered inside the gap to well under a millimetre.
    assert np.max(np.abs(back.positions[20:27, j] - truth[20:27, j])) < 1e-3
    f = JOINTS.index("FOOT_LEFT")
    np.testing.assert_allclose(back.positions[0:3, f], np.repeat(back.positions[3:4, f], 3, 0))


def test_long_tracking_loss_rejects_the_trial_naming_joint_and_span(tmp_path):
    tr = _trial()
    tr.state[20:28, JOINTS.index("HAND_RIGHT")] = NOT_TRACKED   # 8 frames = 0.267 s
    csv_path, _ = write_skeleton_trial(tmp_path, tr)
    with pytest.raises(TrialRejected, match=r"P03_T07.*HAND_RIGHT.*0\.267 s.*t = 10\.667"):
        read_skeleton_trial(csv_path)
    assert read_skeleton_trial(csv_path, max_gap_s=0.3).filled.sum() == 8


def test_untracked_positions_are_ignored_whatever_they_hold(tmp_path):
    tr = _trial()
    csv_path, _ = write_skeleton_trial(tmp_path, tr)
    lines = csv_path.read_text().splitlines()
    header = lines[0].split(",")
    cx, cs = header.index("HEAD_x"), header.index("HEAD_state")
    row = lines[11].split(",")
    row[cx], row[cs] = "0.00000", "0"   # a Kinect writes zeros for a lost joint
    lines[11] = ",".join(row)
    csv_path.write_text("\n".join(lines) + "\n")
    back = read_skeleton_trial(csv_path)
    assert back.filled[10, JOINTS.index("HEAD")]
    _, truth = _truth()
    assert abs(back.positions[10, JOINTS.index("HEAD"), 0] - truth[10, 3, 0]) < 1e-3


def test_fill_tracking_gaps_checks_max_gap():
    t, pos = _truth(30)
    state = np.full((30, len(JOINTS)), TRACKED, dtype=np.int8)
    with pytest.raises(DataError, match="max_gap_s"):
        fill_tracking_gaps(t, pos, state, max_gap_s=-1.0)


def _edit_csv(path, fn):
    lines = path.read_text().splitlines()
    path.write_text("\n".join(fn(lines)) + "\n")


def _edit_json(path, fn):
    d = json.loads(path.read_text())
    fn(d)
    path.write_text(json.dumps(d))


def _rename_column(old, new):
    def fn(lines):
        lines[0] = lines[0].replace(old, new)
        return lines
    return fn


def _drop_joint(name, column=False):
    def fn(lines):
        header = lines[0].split(",")
        keep = [i for i, h in enumerate(header)
                if not (h == name if column else h.startswith(name + "_"))]
        return [",".join(line.split(",")[i] for i in keep) for line in lines]
    return fn


def _swap_rows(lines):
    lines[5], lines[6] = lines[6], lines[5]
    return lines


def _set_field(row, col, value):
    def fn(lines):
        header = lines[0].split(",")
        fields = lines[row].split(",")
        fields[header.index(col)] = value
        lines[row] = ",".join(fields)
        return lines
    return fn


def _scale_to_mm(lines):
    header = lines[0].split(",")
    out = [lines[0]]
    for line in lines[1:]:
        f = line.split(",")
        out.append(",".join(f"{float(v) * 1000:.3f}" if h[-2:] in ("_x", "_y", "_z") else v
                            for h, v in zip(header, f)))
    return out


CSV_ERRORS = [
    (_rename_column("HEAD_x,HEAD_y,HEAD_z,HEAD_state", "NOSE_x,NOSE_y,NOSE_z,NOSE_state"),
     r"P03_T07\.csv: unknown joint name\(s\) NOSE"),
    (_drop_joint("KNEE_LEFT"), r"P03_T07\.csv: missing joint\(s\) KNEE_LEFT"),
    (_drop_joint("SPINE_z", column=True), r"joint SPINE lacks column\(s\) SPINE_z"),
    (_rename_column("time_s", "time_ms"), r"first column is 'time_ms'; expected 'time_s'"),
    (_swap_rows, r"'time_s' is not strictly increasing at row 6"),
    (_set_field(4, "WRIST_LEFT_state", "3"), r"WRIST_LEFT_state = 3 at t = 10\.100 s"),
    (_set_field(4, "WRIST_LEFT_x", "nan"), r"joint WRIST_LEFT has state 2 but a non-finite"),
    (_scale_to_mm, r"positions must be in metres"),
    (lambda lines: lines[:-1], r"field 'frames' = 60 but P03_T07\.csv has 59 rows"),
]


@pytest.mark.parametrize("edit,message", CSV_ERRORS)
def test_csv_errors_name_the_file_and_the_column(tmp_path, edit, message):
    csv_path, _ = write_skeleton_trial(tmp_path, _trial())
    _edit_csv(csv_path, edit)
    with pytest.raises(DataError, match=message):
        read_skeleton_trial(csv_path)


def _del(key):
    def fn(d):
        del d[key]
    return fn


def _put(key, value):
    def fn(d):
        d[key] = value
    return fn


def _door_put(key, value):
    def fn(d):
        d["door"][key] = value
    return fn


JSON_ERRORS = [
    (_put("units", {"length": "mm", "time": "s"}), r"field 'units'.*metres"),
    (_put("participant", 4), r"field 'participant' = 4 disagrees with the file name \(3\)"),
    (_put("trial", 8), r"field 'trial' = 8 disagrees"),
    (_put("format", "kinect-dump"), r"field 'format'"),
    (_put("version", 2), r"field 'version'"),
    (_put("hand", "both"), r"field 'hand'"),
    (_put("camera_frame", "world"), r"field 'camera_frame'"),
    (_del("height_m"), r"field 'height_m' is missing"),
    (_del("door"), r"field 'door' is missing"),
    (_door_put("knob", [1.0, 2.0]), r"field 'door\.knob'"),
    (_door_put("opens_towards_camera", "yes"), r"door\.opens_towards_camera"),
    (_put("ground_truth", [1, 2]), r"'ground_truth' must be an object"),
]


@pytest.mark.parametrize("edit,message", JSON_ERRORS)
def test_sidecar_errors_name_the_file_and_the_field(tmp_path, edit, message):
    csv_path, json_path = write_skeleton_trial(tmp_path, _trial())
    _edit_json(json_path, edit)
    with pytest.raises(DataError, match=r"P03_T07\.json.*" + message):
        read_skeleton_trial(csv_path)


def test_missing_sidecar_and_bad_names(tmp_path):
    csv_path, json_path = write_skeleton_trial(tmp_path, _trial())
    json_path.unlink()
    with pytest.raises(DataError, match=r"P03_T07\.json: sidecar missing"):
        read_skeleton_trial(csv_path)
    other = tmp_path / "trial3.csv"
    other.write_text("time_s\n")
    with pytest.raises(DataError, match="PNN_TMM.csv"):
        read_skeleton_trial(other)
    with pytest.raises(DataError, match="file not found"):
        read_skeleton_trial(tmp_path / "P09_T09.csv")
