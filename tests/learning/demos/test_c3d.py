"""C3D reading and writing, units, rates, labels, gaps."""

import json

import numpy as np
import pytest

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.demos.c3d import (
    TrialRejected,
    fill_gaps,
    read_c3d_markers,
    write_c3d_markers,
)
from hoap_drake.learning.demos.markers import DEFAULT_LABELS, MARKERS, REQUIRED, MarkerMap


def _markers(frames=60, rate=240.0):
    t = np.arange(frames) / rate
    out = {}
    for k, name in enumerate(MARKERS):
        out[name] = np.column_stack([0.1 * k + 0.05 * np.sin(t), 0.01 * k + 0 * t,
                                     0.5 + 0.02 * k + 0.1 * t])
    return out


def _write_raw(path, labels, points_m, *, rate=240.0, unit="mm", unit_param=True):
    import ezc3d

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(labels)
    data = np.ones((4, len(labels), points_m.shape[2]))
    scale = {"mm": 1000.0, "m": 1.0, "cm": 100.0}.get(unit, 1.0)
    data[:3] = points_m * scale
    c3d["data"]["points"] = data
    if unit_param:
        c3d.add_parameter("POINT", "UNITS", unit)
    c3d.write(str(path))


def test_round_trip_in_metres_with_occlusions(tmp_path):
    pos = _markers()
    pos["R_WRIST"][10:15] = np.nan
    path = write_c3d_markers(tmp_path / "t.c3d", 240.0, pos, subject="participant01")
    back = read_c3d_markers(path, expected_rate=240.0)
    assert back.rate == 240.0 and back.unit == "mm" and back.subject == "participant01"
    assert set(back.positions) == set(MARKERS) and back.frames == 60
    for name in MARKERS:
        np.testing.assert_allclose(back.positions[name], pos[name], atol=1e-6, equal_nan=True)
    assert np.isnan(back.positions["R_WRIST"][10:15]).all()


@pytest.mark.parametrize("unit,scale", [("m", 1.0), ("cm", 100.0)])
def test_units_are_read_from_the_file(tmp_path, unit, scale):
    pos = _markers(10)
    pts = np.stack([pos[n].T for n in MARKERS], axis=1)
    _write_raw(tmp_path / "u.c3d", [DEFAULT_LABELS[n] for n in MARKERS], pts, unit=unit)
    back = read_c3d_markers(tmp_path / "u.c3d")
    np.testing.assert_allclose(back.positions["C7"], pos["C7"], atol=1e-5)


def test_missing_required_markers_are_named(tmp_path):
    pos = {k: v for k, v in _markers(10).items() if k not in ("L_KNEE", "R_MT1")}
    path = write_c3d_markers(tmp_path / "m.c3d", 240.0, pos)
    with pytest.raises(DataError, match=r"missing required marker\(s\) L_KNEE \(label 'LKNE'\), "
                                         r"R_MT1 \(label 'R1MT'\)"):
        read_c3d_markers(path)


def test_wrong_unit_rate_and_file(tmp_path):
    pos = _markers(10)
    pts = np.stack([pos[n].T for n in MARKERS], axis=1)
    labels = [DEFAULT_LABELS[n] for n in MARKERS]
    _write_raw(tmp_path / "inch.c3d", labels, pts, unit="in")
    with pytest.raises(DataError, match=r"POINT:UNITS is 'in'"):
        read_c3d_markers(tmp_path / "inch.c3d")
    _write_raw(tmp_path / "slow.c3d", labels, pts, rate=30.0)
    with pytest.raises(DataError, match="30 Hz is below 50 Hz"):
        read_c3d_markers(tmp_path / "slow.c3d")
    path = write_c3d_markers(tmp_path / "r.c3d", 100.0, pos)
    with pytest.raises(DataError, match="frame rate 100 Hz differs from the participant's stated 240 Hz"):
        read_c3d_markers(path, expected_rate=240.0)
    (tmp_path / "junk.c3d").write_bytes(b"not a c3d file at all" * 20)
    with pytest.raises(DataError, match="not a readable C3D file"):
        read_c3d_markers(tmp_path / "junk.c3d")
    with pytest.raises(DataError, match="not found"):
        read_c3d_markers(tmp_path / "absent.c3d")


def test_a_lab_label_table(tmp_path):
    table = {"R_ANKLE": "RLM", "L_ANKLE": "LLM"}
    (tmp_path / "markers.json").write_text(json.dumps(table))
    mm = MarkerMap.from_json(tmp_path / "markers.json")
    assert mm.label("R_ANKLE") == "RLM" and mm.label("R_KNEE") == DEFAULT_LABELS["R_KNEE"]
    path = write_c3d_markers(tmp_path / "lab.c3d", 240.0, _markers(10), mm)
    assert set(read_c3d_markers(path, mm).positions) == set(MARKERS)
    with pytest.raises(DataError, match="R_ANKLE"):
        read_c3d_markers(path)  # default labels: RANK is not in the file
    with pytest.raises(ConfigError, match="unknown marker name"):
        MarkerMap.from_mapping({"R_TOE": "RTOE"})
    with pytest.raises(ConfigError, match="same file label"):
        MarkerMap.from_mapping({"R_ANKLE": "RKNE"})
    assert len(MARKERS) == 21 and set(REQUIRED) <= set(MARKERS)


def test_short_gaps_are_splined_long_gaps_reject():
    rate = 240.0
    t = np.arange(240) / rate
    truth = np.column_stack([np.sin(2 * t), np.cos(3 * t), t**2])
    gappy = truth.copy()
    gappy[100:120] = np.nan  # 20 frames, 0.083 s
    gappy[:3] = np.nan  # at the start: held
    filled, gaps = fill_gaps({"R_KNEE": gappy}, rate)
    assert gaps == [("R_KNEE", 0, 3), ("R_KNEE", 100, 20)]
    # A 20-frame spline fill of a smooth track: within 0.01 mm, far below 1 mm marker noise.
    np.testing.assert_allclose(filled["R_KNEE"][100:120], truth[100:120], atol=1e-5)
    np.testing.assert_allclose(filled["R_KNEE"][:3], np.repeat(truth[3:4], 3, axis=0))
    long = truth.copy()
    long[50:80] = np.nan  # 30 frames, 0.125 s
    with pytest.raises(TrialRejected, match=r"trial7: marker R_HIP is missing for 30 frames "
                                            r"\(0.125 s\) from t = 0.208 s"):
        fill_gaps({"R_HIP": long}, rate, where="trial7")
