"""Demonstrations: the synthetic generator, the reader, the human chain, metadata, normalisation."""

import json
import shutil

import numpy as np
import pytest

from hoap_drake.errors import DataError
from hoap_drake.learning.demos.c3d import fill_gaps, read_c3d_markers, write_c3d_markers
from hoap_drake.learning.demos.demonstrations import (
    load_demonstrations,
    load_participant,
    normalise_time,
    read_sidecar,
)
from hoap_drake.learning.demos.humans import (
    HUMAN_MASS_FRACTIONS,
    fit_chain,
    foot_range,
    human_link_masses,
    sagittal_track,
    segment_lengths,
)
from hoap_drake.learning.demos.synthetic_standup import (
    TABLE_3_2,
    SyntheticConfig,
    synthetic_participant_body,
    synthetic_trial,
    write_synthetic_demonstrations,
)
from hoap_drake.learning.standup.template import group_comparison, human_template

SMALL = SyntheticConfig(participants=TABLE_3_2[:2], trials_per_participant=3, seed=11,
                        occlusion_probability=0.5)


@pytest.fixture(scope="module")
def demos_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos")
    write_synthetic_demonstrations(out, SMALL)
    return out


def _copy_participant(demos_dir, tmp_path, number=1):
    dst = tmp_path / f"participant{number:02d}"
    shutil.copytree(demos_dir / f"participant{number:02d}", dst)
    return dst


def _edit_sidecar(folder, **changes):
    path = folder / "participant.json"
    data = json.loads(path.read_text())
    for k, v in changes.items():
        if v is None:
            data.pop(k, None)
        else:
            data[k] = v
    path.write_text(json.dumps(data))


def test_appendix_b_masses():
    assert sum(HUMAN_MASS_FRACTIONS) == pytest.approx(1.0)
    np.testing.assert_allclose(human_link_masses(68.3), 68.3 * np.array([0.0754, 0.3486, 0.5760]))
    with pytest.raises(DataError, match="body weight"):
        human_link_masses(-1)


def test_the_fit_recovers_the_generators_angles_and_lengths():
    rng = np.random.default_rng(5)
    body = synthetic_participant_body(1.79, rng)
    trial = synthetic_trial(body, rng, occlusion_probability=1.0)
    filled, gaps = fill_gaps(trial.markers, 240.0)
    assert len(gaps) == 1
    track = sagittal_track(filled)
    lengths = np.median(segment_lengths(track), axis=0)
    np.testing.assert_allclose(lengths[:2], [body.shank, body.thigh], rtol=0.01)
    assert lengths[2] == pytest.approx(0.65 * body.trunk, rel=0.01)
    q, rms = fit_chain(track, lengths)
    assert rms < 0.003
    assert np.max(np.abs(np.degrees(q - trial.q))) < 1.0
    heel, toe = foot_range(track)
    # The generator's foot: ankle 23 % and toe tip 100 % of the foot length from the heel.
    assert heel == pytest.approx(-0.23 * body.foot, abs=0.01)
    assert toe == pytest.approx(0.77 * body.foot, abs=0.01)


def test_the_generator_is_deterministic(tmp_path):
    cfg = SyntheticConfig(participants=TABLE_3_2[:1], trials_per_participant=1, seed=3)
    a = write_synthetic_demonstrations(tmp_path / "a", cfg)
    b = write_synthetic_demonstrations(tmp_path / "b", cfg)
    c = write_synthetic_demonstrations(tmp_path / "c", SyntheticConfig(
        participants=TABLE_3_2[:1], trials_per_participant=1, seed=4))
    ma = read_c3d_markers(tmp_path / "a/participant01/trial01.c3d").positions
    mb = read_c3d_markers(tmp_path / "b/participant01/trial01.c3d").positions
    mc = read_c3d_markers(tmp_path / "c/participant01/trial01.c3d").positions
    np.testing.assert_array_equal(ma["C7"], mb["C7"])
    assert a == b and a != c
    assert ma["C7"].shape != mc["C7"].shape or not np.array_equal(ma["C7"], mc["C7"])
    meta = json.loads((tmp_path / "a/demonstrations.json").read_text())
    assert meta["synthetic"] is True and "synthetic" in meta["description"]


def test_load_the_small_set(demos_dir):
    d = load_demonstrations(demos_dir)
    assert [p.info.number for p in d.participants] == [1, 2]
    p1 = d.participants[0]
    assert p1.info.weight_kg == 68.3 and p1.info.height_m == 1.79 and len(p1.trials) == 3
    np.testing.assert_allclose(p1.masses, human_link_masses(68.3))
    assert 0.22 < p1.lengths[0] / 1.79 < 0.27
    for tr in p1.trials:
        assert tr.rate == 240.0 and tr.q.shape == (tr.t.size, 3) and tr.tau.shape == (tr.t.size, 3)
        # Quiet standing at the end: the ZMP is on the foot (the chair is gone).
        end = tr.t > tr.t[-1] - 0.3
        assert np.all((tr.zmp[end] > p1.foot[0]) & (tr.zmp[end] < p1.foot[1]))
        # Seated at the start: without the chair the ZMP is behind the heel (thesis fig. 3.5).
        assert tr.zmp[0] < p1.foot[0]


def test_time_normalisation(demos_dir):
    d = load_demonstrations(demos_dir)
    T, trials = normalise_time(d)
    slowest = max(tr.t[-1] for _, tr in d.trials)
    assert T == pytest.approx(slowest)
    assert len({tr.t.size for tr in trials}) == 1 and trials[0].t[1] == pytest.approx(0.01)
    for (p, raw), tr in zip(d.trials, trials):
        after = tr.t > raw.t[-1] + 1e-9
        if after.any():  # held still after the trial's own end
            assert np.all(tr.q[after] == tr.q[after][0])
    T2, scaled = normalise_time(d, method="scale")
    assert T2 == pytest.approx(T) and scaled[0].q.shape == trials[0].q.shape
    with pytest.raises(DataError, match="method"):
        normalise_time(d, method="warp")


def test_template_and_missing_groups(demos_dir):
    tpl = human_template(load_demonstrations(demos_dir))
    assert tpl.T_poly.shape == (35, 35) and len(tpl.poly) == 6
    np.testing.assert_allclose(tpl.T_gauss.sum(axis=1), 1.0)
    r = tpl.rewards("poly")
    assert r.shape == (6, tpl.t.size) and 0 <= r.min() and r.max() <= 1
    with pytest.raises(DataError, match=r"participant group \[3, 5, 6, 7\]: no trials"):
        group_comparison(tpl)


@pytest.mark.parametrize("changes,message", [
    ({"height_m": 1.2}, r"height_m = 1.2 m, but the markers"),
    ({"trials": 5}, r"field 'trials' says 5 but the folder has 3 C3D files"),
    ({"name": "participant07"}, r"SUBJECTS:NAMES is 'participant01' but .* 'participant07'"),
    ({"frame_rate_hz": 100.0}, r"frame rate 240 Hz differs from the participant's stated 100 Hz"),
    ({"weight_kg": None}, r"field 'weight_kg' is missing"),
    ({"weight_kg": "heavy"}, r"field 'weight_kg' = 'heavy' is not a valid float"),
])
def test_metadata_that_disagrees_with_the_files(demos_dir, tmp_path, changes, message):
    folder = _copy_participant(demos_dir, tmp_path)
    _edit_sidecar(folder, **changes)
    with pytest.raises(DataError, match=message):
        load_participant(folder)


def test_a_long_gap_rejects_that_trial_only(demos_dir, tmp_path):
    folder = _copy_participant(demos_dir, tmp_path)
    path = folder / "trial02.c3d"
    markers = read_c3d_markers(path).positions
    markers["L_HIP"][200:260] = np.nan  # 0.25 s
    write_c3d_markers(path, 240.0, markers, subject="participant01")
    p = load_participant(folder)
    assert len(p.trials) == 2
    (file, reason), = p.rejected
    assert file.endswith("trial02.c3d") and "marker L_HIP is missing for 60 frames" in reason
    for name in ("trial01.c3d", "trial03.c3d"):
        m = read_c3d_markers(folder / name).positions
        m["R_KNEE"][100:200] = np.nan
        write_c3d_markers(folder / name, 240.0, m, subject="participant01")
    with pytest.raises(DataError, match="every trial was rejected"):
        load_participant(folder)


def test_folder_errors(tmp_path):
    with pytest.raises(DataError, match="demonstrations folder not found"):
        load_demonstrations(tmp_path / "nothing")
    with pytest.raises(DataError, match="no participant folders"):
        load_demonstrations(tmp_path)
    (tmp_path / "p").mkdir()
    with pytest.raises(DataError, match="participant sidecar not found"):
        read_sidecar(tmp_path / "p" / "participant.json")
    (tmp_path / "p" / "participant.json").write_text("{bad json")
    with pytest.raises(DataError, match="line 1: not valid JSON"):
        read_sidecar(tmp_path / "p" / "participant.json")


# Issue 17, item 4: corrupt trials are dropped one by one (a warning naming the file and why,
# listed in `rejected`), never learned from.

def _without(folder, name, tmp_path):
    """The participant folder without trial `name` (the sidecar's count adjusted): the
    reference a dropped trial must give."""
    ref = tmp_path / "reference" / folder.name
    shutil.copytree(folder, ref)
    (ref / name).unlink()
    data = json.loads((ref / "participant.json").read_text())
    data["trials"] -= 1
    (ref / "participant.json").write_text(json.dumps(data))
    return load_participant(ref)


def _assert_dropped(folder, name, tmp_path, caplog, needle):
    with caplog.at_level("WARNING", logger="hoap_drake"):
        p = load_participant(folder)
    (file, reason), = p.rejected
    assert file.endswith(name) and needle in reason, reason
    assert any(name in r.getMessage() and needle in r.getMessage() for r in caplog.records)
    ref = _without(folder, name, tmp_path)
    assert [t.path.name for t in p.trials] == [t.path.name for t in ref.trials]
    np.testing.assert_array_equal(p.lengths, ref.lengths)
    np.testing.assert_array_equal(p.torque_limits, ref.torque_limits)
    return p


def test_a_c3d_cut_short_is_rejected(demos_dir, tmp_path, caplog):
    from hoap_drake.learning.demos.c3d import TrialRejected, declared_frames

    folder = _copy_participant(demos_dir, tmp_path)
    path = folder / "trial02.c3d"
    frames = read_c3d_markers(path).frames
    assert declared_frames(path)[0] == frames
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    declared, held = declared_frames(path)
    assert declared == frames and held < frames / 2 + 1
    with pytest.raises(TrialRejected, match=f"declares {frames} frames but the file holds only "
                                            f"{held}"):
        read_c3d_markers(path)
    _assert_dropped(folder, "trial02.c3d", tmp_path, caplog, "cut short")


def test_a_c3d_with_only_its_header_is_not_readable(tmp_path):
    path = tmp_path / "h.c3d"
    path.write_bytes(b"\x02\x50" + bytes(100))
    with pytest.raises(DataError, match="not a readable C3D file"):
        read_c3d_markers(path)


@pytest.mark.parametrize("unit, factor, needle", [
    ("m", 1000.0, "POINT:UNITS 'm'"),   # millimetres labelled metres
    ("mm", 0.1, "POINT:UNITS 'mm'"),    # ten times too small
    ("cm", 0.01, "POINT:UNITS 'cm'"),   # metres labelled centimetres: 100 times too small
])
def test_a_trial_in_the_wrong_units_is_rejected(demos_dir, tmp_path, caplog, unit, factor,
                                                needle):
    folder = _copy_participant(demos_dir, tmp_path)
    path = folder / "trial03.c3d"
    m = read_c3d_markers(path)
    write_c3d_markers(path, m.rate, {k: v * factor for k, v in m.positions.items()},
                      subject=m.subject, unit=unit)
    p = _assert_dropped(folder, "trial03.c3d", tmp_path, caplog, needle)
    # Plausible torques: the limits stay those of a 68 kg body, not 1e11 N m.
    assert p.torque_limits.max() < 1000.0


def test_every_trial_in_the_wrong_units_blames_the_sidecar_or_the_units(demos_dir, tmp_path):
    folder = _copy_participant(demos_dir, tmp_path)
    for path in sorted(folder.glob("*.c3d")):
        m = read_c3d_markers(path)
        write_c3d_markers(path, m.rate, {k: v * 1000 for k, v in m.positions.items()},
                          subject=m.subject, unit="m")
    with pytest.raises(DataError, match=r"height_m = 1.79 m, but the markers.*POINT:UNITS"):
        load_participant(folder)


def test_a_participant_folder_without_its_sidecar_is_a_warning_and_listed(demos_dir, tmp_path,
                                                                          caplog):
    root = tmp_path / "set"
    shutil.copytree(demos_dir, root)
    (root / "participant02" / "participant.json").unlink()
    (root / "plots").mkdir()  # a folder without trials is not a participant: no warning
    with caplog.at_level("WARNING", logger="hoap_drake"):
        demos = load_demonstrations(root)
    assert [p.info.number for p in demos.participants] == [1]
    (folder, reason), = demos.skipped
    assert folder.endswith("participant02") and "no participant.json" in reason
    assert demos.rejected[0] == (folder, reason)
    messages = [r.getMessage() for r in caplog.records]
    assert any("participant02" in m and "skipped" in m for m in messages)
    assert not any("plots" in m for m in messages)
