"""The clip reader and the skeleton's forward kinematics (hoap_drake.mimic.clip)."""

import json
import re

import numpy as np
import pytest

from hoap_drake.errors import DataError
from hoap_drake.mimic.clip import (
    CLIP_FIELDS, DATA_DIR, FRAME_SIZE, SKELETON_FILE, TAG_NAMES, read_clip, read_skeleton,
    tag_positions)

CLIPS = sorted(DATA_DIR.glob("humanoid3d_*.txt"))


def _frames(name="humanoid3d_walk.txt"):
    return json.loads((DATA_DIR / name).read_text())


def _write(tmp_path, data, name="clip.txt"):
    p = tmp_path / name
    p.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return p


def test_shipped_clips_read_and_fk_matches_the_readme():
    assert len(CLIPS) == 3
    s = read_skeleton()
    for path in CLIPS:
        c = read_clip(path)
        assert c.t[0] == 0 and np.all(np.diff(c.t) > 0)
        P = tag_positions(c, s)
        assert P.shape == (c.n_frames, len(TAG_NAMES), 3) and np.all(np.isfinite(P))
        i = {n: k for k, n in enumerate(TAG_NAMES)}
        # Rigid segments keep their length in every frame (thigh 1.686 x 0.25 m, forearm ...).
        for a, b, L in (("r_hip", "r_knee", 1.686184 / 4), ("l_knee", "l_foot", 1.639480 / 4),
                        ("r_shoulder", "r_elbow", 1.099152 / 4),
                        ("l_elbow", "l_hand", 1.035788 / 4)):
            assert np.allclose(np.linalg.norm(P[:, i[a]] - P[:, i[b]], axis=1), L, atol=1e-9)
        # Standing on the floor, z up: feet near the floor, shoulders above the hips; the
        # dancer's left is World +y at the start (the clip's z is the right).
        assert P[:, [i["r_foot"], i["l_foot"]], 2].min() > 0.0
        assert P[:, [i["r_foot"], i["l_foot"]], 2].min() < 0.08
        assert np.all(P[:, i["r_shoulder"], 2] > P[:, i["r_hip"], 2] + 0.2)  # a dancer bends over
        assert P[0, i["l_hip"], 1] > P[0, i["r_hip"], 1]
    # data/dance/README.md: frame 0 of dance_a, support ankle 0.07 m, hips 0.82 m, swing 0.24 m.
    P0 = tag_positions(read_clip(DATA_DIR / "humanoid3d_dance_a.txt"), s)[0]
    assert P0[TAG_NAMES.index("r_hip"), 2] == pytest.approx(0.82, abs=0.01)
    assert sorted(P0[10:, 2]) == pytest.approx([0.073, 0.242], abs=0.005)


def test_zero_rotation_frame_puts_the_skeleton_in_its_reference_pose(tmp_path):
    frame = []
    for name, n in CLIP_FIELDS:
        frame += {1: [0.0], 3: [0.0, 0.9, 0.0], 4: [1.0, 0.0, 0.0, 0.0]}[n]
    frame[0] = 1 / 60
    assert len(frame) == FRAME_SIZE
    p = _write(tmp_path, {"Loop": "none", "Frames": [frame, frame]})
    P = tag_positions(read_clip(p), read_skeleton())[0]
    i = {n: k for k, n in enumerate(TAG_NAMES)}
    # Straight legs: the ankle 0.25 (1.686 + 1.639) m below the hip; the hips 0.085 m apart.
    assert P[i["r_hip"], 2] - P[i["r_foot"], 2] == pytest.approx((1.686184 + 1.63948) / 4)
    assert P[i["l_hip"], 1] - P[i["r_hip"], 1] == pytest.approx(2 * 0.339548 / 4)
    assert P[i["r_hip"], 2] == pytest.approx(0.9)


@pytest.mark.parametrize("edit, message", [
    (lambda F: F[3].pop(), r"frame 3 has 43 values; the format has 44"),
    (lambda F: F[5].__setitem__(20, float("nan")), r"frame 5, field right_knee = nan"),
    (lambda F: F[2].__setitem__(26, 0.9), r"frame 2, field right_shoulder: quaternion norm"),
    (lambda F: F[4].__setitem__(0, 0.0), r"frame 4, field duration = 0.0 s"),
    (lambda F: F[1].__setitem__(7, "x"), r"frame 1, field root.z = 'x'"),
])
def test_bad_frames_are_one_line_errors_naming_file_frame_and_field(tmp_path, edit, message):
    data = _frames()
    edit(data["Frames"])
    p = _write(tmp_path, data)
    with pytest.raises(DataError, match=message) as e:
        read_clip(p)
    assert str(p) in str(e.value) and "\n" not in str(e.value)


def test_a_zero_duration_clip_and_other_malformed_files(tmp_path):
    data = _frames()
    for f in data["Frames"]:
        f[0] = 0.0
    with pytest.raises(DataError, match="frame 0, field duration = 0.0 s"):
        read_clip(_write(tmp_path, data))
    with pytest.raises(DataError, match=r"1 frame\(s\); a clip needs at least 2"):
        read_clip(_write(tmp_path, {"Frames": data["Frames"][:1]}))
    with pytest.raises(DataError, match=r"line 2: not JSON"):
        read_clip(_write(tmp_path, '{"Frames":\n [1, 2,, 3]}'))
    with pytest.raises(DataError, match=r'a "Frames" list'):
        read_clip(_write(tmp_path, {"frames": []}))
    with pytest.raises(DataError, match="cannot read the clip"):
        read_clip(tmp_path / "absent.txt")


def test_a_skeleton_missing_a_joint_names_it(tmp_path):
    text = SKELETON_FILE.read_text()
    cut = re.sub(r'<joint name="left_elbow".*?</joint>', "", text, flags=re.S)
    p = tmp_path / "skeleton.urdf"
    p.write_text(cut)
    with pytest.raises(DataError, match=r"skeleton.urdf: the skeleton lacks joint\(s\) left_elbow"):
        read_skeleton(p)
    p.write_text("<robot><joint")
    with pytest.raises(DataError, match="not a URDF skeleton"):
        read_skeleton(p)
