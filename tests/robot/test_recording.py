"""The real HOAP-3 stand-up recording: loader, smoothing, and the thesis' identification figures."""

import numpy as np
import pytest

from hoap_drake.errors import DataError
from hoap_drake.robot import reduced as rd
from hoap_drake.robot import recording as rec

STANDUP = rec.shared_standup_dir()
needs_recording = pytest.mark.skipif(
    not (STANDUP / "levantate_sinRs.csv").is_file(),
    reason=f"HOAP-3 stand-up recording not found in {STANDUP} "
    f"(set {rec.STANDUP_ENV_VAR} to its folder)",
)


@pytest.fixture(scope="module")
def standup():
    return rec.load_hoap3_standup(STANDUP)


@pytest.fixture(scope="module")
def standup_model(standup):
    q, qd, qdd = rec.smooth_derivatives(standup.t, standup.q)
    P = rd.HOAP3_TRIPLE_PENDULUM
    return dict(
        q=q, qd=qd, qdd=qdd,
        zmp=rd.triple_pendulum_zmp(P, q, qd, qdd),
        tau=rd.triple_pendulum_inverse_dynamics(P, q, qd, qdd),
        u=rd.triple_pendulum_joint_torques(P, q, qd, qdd),
    )


def test_default_folder_and_override(monkeypatch, tmp_path):
    monkeypatch.delenv(rec.STANDUP_ENV_VAR, raising=False)
    assert rec.shared_standup_dir().parts[-3:] == ("shared", "data", "hoap3-standup")
    monkeypatch.setenv(rec.STANDUP_ENV_VAR, str(tmp_path))
    assert rec.shared_standup_dir() == tmp_path


@needs_recording
def test_recording_shape_and_postures(standup):
    n = 1487
    assert standup.q.shape == (n, 3) and standup.t.shape == (n,) and standup.zmp_measured.shape == (n,)
    assert standup.period == pytest.approx(0.002)
    assert standup.t[-1] == pytest.approx(2.972)
    np.testing.assert_allclose(np.degrees(standup.q[0]), [27.5, -53.3, 11.5], atol=0.1)
    np.testing.assert_allclose(np.degrees(standup.q[-1]), [27.7, -17.6, -0.7], atol=0.1)
    # mm -> m; within the foot's reach of the ankle (heel -40 mm, toe +68 mm, chair at start).
    assert np.all(np.abs(standup.zmp_measured) < 0.1)
    np.testing.assert_allclose(standup.zmp_measured, 0.5 * (standup.zmp_left + standup.zmp_right))


@needs_recording
def test_model_zmp_follows_measured_zmp(standup, standup_model):
    mae = float(np.mean(np.abs(standup_model["zmp"] - standup.zmp_measured)))
    print(f"model vs measured ZMP: mean absolute error {1000 * mae:.2f} mm (thesis: about 8 mm)")
    assert mae < 0.010


@needs_recording
def test_peak_torques_match_thesis(standup_model):
    """Eq. 2.34 read literally (forces conjugate to absolute angles) gives the thesis' peaks."""
    thesis = np.array([4.5, 9.0, 5.0])
    peaks = np.abs(standup_model["tau"]).max(axis=0)
    joint_peaks = np.abs(standup_model["u"]).max(axis=0)
    print(f"peak |tau| eq. 2.34: {np.round(peaks, 2)} N m; relative-joint motor torques: "
          f"{np.round(joint_peaks, 2)} N m; thesis {thesis}")
    np.testing.assert_allclose(peaks, thesis, rtol=0.15)
    # The other reading does not reproduce the thesis (ankle 3.4, knee 7.0 N m): this pins the
    # choice documented in triple_pendulum_inverse_dynamics.
    assert abs(joint_peaks[0] - thesis[0]) / thesis[0] > 0.15
    assert abs(joint_peaks[1] - thesis[1]) / thesis[1] > 0.15


@needs_recording
def test_smoothing_stays_within_quantisation(standup, standup_model):
    step = np.pi / 180 / rec.COUNTS_PER_DEGREE
    residual = standup_model["q"] - standup.q
    assert np.sqrt(np.mean(residual**2)) < step
    # Accelerations of a slow stand-up, not differentiated quantisation noise.
    assert np.abs(standup_model["qdd"]).max() < 2.0


def test_smooth_derivatives_of_a_known_signal():
    t = np.arange(0.0, 3.0, 0.002)
    q = np.c_[0.3 * np.sin(2 * np.pi * 0.4 * t), 0.1 * t**2]
    s, sd, sdd = rec.smooth_derivatives(t, q)
    w = 2 * np.pi * 0.4
    inner = slice(200, -200)  # natural end conditions (qdd = 0) reach about 0.3 s inwards
    np.testing.assert_allclose(s[inner], q[inner], atol=1e-4)
    np.testing.assert_allclose(sd[inner, 0], 0.3 * w * np.cos(w * t[inner]), atol=2e-3)
    np.testing.assert_allclose(sdd[inner, 0], -0.3 * w**2 * np.sin(w * t[inner]), atol=2e-3)
    np.testing.assert_allclose(sdd[inner, 1], 0.2, atol=1e-3)
    one = rec.smooth_derivatives(t, q[:, 0])
    assert one[2].shape == t.shape


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------
def _write_recording(folder, rows=6, joints_line=None, zmp_rows=None):
    folder.mkdir(parents=True, exist_ok=True)
    line = "2;2;0;40;13550;16899;-5756;-334;18810;-2000;1;8801;0;40;-13550;-16899;5756;425;" \
           "-18800;2000;0;-8800;418;331;60"
    lines = [line] * rows
    if joints_line is not None:
        lines[joints_line[0] - 1] = joints_line[1]
    (folder / "levantate_sinRs.csv").write_text("\n".join(lines) + "\n")
    for name in ("ZMP_left_leg", "ZMP_right_leg"):
        n = rows if zmp_rows is None else zmp_rows
        (folder / name).write_text("-0.65 -38.42 17.68\n" * n)
    return folder


def test_loads_a_small_well_formed_copy(tmp_path):
    recording = rec.load_hoap3_standup(_write_recording(tmp_path / "ok"))
    assert recording.q.shape == (6, 3)
    assert recording.zmp_measured[0] == pytest.approx(-0.03842)
    np.testing.assert_allclose(np.degrees(recording.q[0]), [27.54, -53.32, 11.52], atol=0.01)


def test_missing_folder_and_file(tmp_path):
    with pytest.raises(DataError, match="folder of the HOAP-3 stand-up recording not found"):
        rec.load_hoap3_standup(tmp_path / "nowhere")
    folder = _write_recording(tmp_path / "partial")
    (folder / "ZMP_right_leg").unlink()
    with pytest.raises(DataError, match=r"ZMP_right_leg: file not found"):
        rec.load_hoap3_standup(folder)


@pytest.mark.parametrize("bad_line, message", [
    ("2;2;0;40;13550;x;-5756;-334;18810;-2000;1;8801;0;40;-13550;-16899;5756;425;"
     "-18800;2000;0;-8800;418;331;60", r"levantate_sinRs.csv, line 4: field 'x' is not an integer"),
    ("2;2;0;40;13550", r"levantate_sinRs.csv, line 4: expected 25 integer fields, got 5"),
    ("3;2;0;40;13550;16899;-5756;-334;18810;-2000;1;8801;0;40;-13550;-16899;5756;425;"
     "-18800;2000;0;-8800;418;331;60", r"levantate_sinRs.csv, line 4: sample period 3 ms"),
])
def test_malformed_joint_file(tmp_path, bad_line, message):
    folder = _write_recording(tmp_path / "bad", joints_line=(4, bad_line))
    with pytest.raises(DataError, match=message):
        rec.load_hoap3_standup(folder)


def test_malformed_zmp_files(tmp_path):
    folder = _write_recording(tmp_path / "short", zmp_rows=5)
    with pytest.raises(DataError, match=r"ZMP_left_leg: 5 samples, but levantate_sinRs.csv has 6"):
        rec.load_hoap3_standup(folder)
    folder = _write_recording(tmp_path / "nan")
    (folder / "ZMP_left_leg").write_text("-0.65 -38.42 17.68\n" * 2 + "0 nan 1\n" + "0 1 2\n" * 3)
    with pytest.raises(DataError, match=r"ZMP_left_leg, line 3: non-finite"):
        rec.load_hoap3_standup(folder)
    (folder / "ZMP_left_leg").write_text("1 2\n" * 6)
    with pytest.raises(DataError, match=r"ZMP_left_leg, line 1: expected 3 numeric fields"):
        rec.load_hoap3_standup(folder)
    (folder / "ZMP_left_leg").write_text("")
    with pytest.raises(DataError, match=r"ZMP_left_leg: the file is empty"):
        rec.load_hoap3_standup(folder)


def test_env_var_is_used_by_default(monkeypatch, tmp_path):
    folder = _write_recording(tmp_path / "env")
    monkeypatch.setenv(rec.STANDUP_ENV_VAR, str(folder))
    assert rec.load_hoap3_standup().folder == folder


@pytest.mark.parametrize("t, q, kwargs, message", [
    (np.arange(4.0), np.zeros(4), {}, "t: expected a 1-D array of at least 5"),
    (np.array([0, 1, 1, 2, 3.0]), np.zeros(5), {}, "strictly increasing"),
    (np.arange(6.0), np.zeros((5, 3)), {}, r"q: expected shape \(6,\) or \(6, k\)"),
    (np.arange(6.0), np.r_[0, 0, np.nan, 0, 0, 0], {}, "q: non-finite value .* row 2"),
    (np.arange(6.0), np.zeros(6), {"cutoff_hz": 0.0}, "cutoff_hz: expected a positive"),
])
def test_smooth_derivatives_bad_input(t, q, kwargs, message):
    with pytest.raises(DataError, match=message):
        rec.smooth_derivatives(t, q, **kwargs)
