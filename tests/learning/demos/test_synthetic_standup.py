"""The synthetic stand-up set in memory equals its C3D files read back, bit for bit."""

import dataclasses

import numpy as np
import pytest

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.demos.c3d import markers_as_read, read_c3d_markers, write_c3d_markers
from hoap_drake.learning.demos.demonstrations import load_demonstrations
from hoap_drake.learning.demos.markers import DEFAULT_LABELS, MarkerMap
from hoap_drake.learning.demos.synthetic_standup import (
    TABLE_3_2,
    SyntheticConfig,
    synthetic_demonstrations,
    synthetic_participant_body,
    synthetic_trial,
    write_synthetic_demonstrations,
)


def _written_and_read(tmp_path, positions, rate=240.0, marker_map=None, **kw):
    path = write_c3d_markers(tmp_path / "t.c3d", rate, positions, marker_map, **kw)
    return path, read_c3d_markers(path, marker_map, required=())


def test_markers_as_read_is_the_file_at_its_float32_precision(tmp_path, assert_identical):
    rng = np.random.default_rng(4)
    trial = synthetic_trial(synthetic_participant_body(1.7, rng), rng, occlusion_probability=1.0)
    pos = dict(trial.markers)
    odd = rng.normal(size=(trial.t.size, 3))
    odd[3, 1] = np.nan                   # a partly missing sample stays partly missing
    odd[4] = 0.0
    odd[5, 0], odd[6, 2] = np.inf, -np.inf
    odd[7, 0] = 1e36                     # beyond float32 in mm: inf in the file
    pos["C7"] = odd
    for unit, rate, subject in (("mm", 240.0, "participant01"), ("cm", 239.7, "  a b "),
                                ("m", 100.0, ""), ("mm", 120.0, None)):
        path, read = _written_and_read(tmp_path, pos, rate, subject=subject, unit=unit)
        mem = markers_as_read(path, rate, pos, subject=subject, unit=unit, required=())
        assert_identical(read, mem, f"{unit}/{rate}/{subject!r}")
    # The file really rounds: float64 positions are not what comes back.
    assert not np.array_equal(read.positions["R_KNEE"], pos["R_KNEE"])
    # Labels come back stripped (a map with padded labels then misses them, as the reader does).
    labels = MarkerMap({**DEFAULT_LABELS, "R_ANKLE": " RLM ", "C7": "c7"})
    path, read = _written_and_read(tmp_path, pos, marker_map=labels)
    assert_identical(read, markers_as_read(path, 240.0, pos, labels, required=()))
    assert "R_ANKLE" not in read.positions and "RLM" in read.labels_in_file


def test_markers_as_read_fails_as_the_reader_does(tmp_path):
    rng = np.random.default_rng(5)
    pos = synthetic_trial(synthetic_participant_body(1.8, rng), rng).markers
    cases = [
        (dict(rate=40.0), {}),
        (dict(), dict(expected_rate=100.0)),
        (dict(positions={k: v[:1] for k, v in pos.items()}), {}),
        (dict(positions={k: v for k, v in pos.items() if k != "L_KNEE"}), {}),
    ]
    for write_kw, read_kw in cases:
        rate = write_kw.get("rate", 240.0)
        positions = write_kw.get("positions", pos)
        path = write_c3d_markers(tmp_path / "bad.c3d", rate, positions)
        with pytest.raises(DataError) as from_file:
            read_c3d_markers(path, **read_kw)
        with pytest.raises(DataError) as in_memory:
            markers_as_read(path, rate, positions, **read_kw)
        assert str(in_memory.value) == str(from_file.value)


@pytest.mark.parametrize("config", [
    SyntheticConfig(),  # the set the learning uses: 8 participants x 20 trials, seed 0
    SyntheticConfig(participants=(TABLE_3_2[2], TABLE_3_2[0]), trials_per_participant=4,
                    occlusion_probability=1.0, seed=7, rate_hz=200.0),
], ids=["default", "unsorted-occluded-200Hz"])
def test_every_synthetic_trial_equals_its_file(tmp_path, assert_identical, config):
    write_synthetic_demonstrations(tmp_path, config)
    read = load_demonstrations(tmp_path)
    mem = synthetic_demonstrations(config, folder=tmp_path)
    assert len(mem.trials) == len(config.participants) * config.trials_per_participant
    assert_identical(read, mem)
    if config.occlusion_probability == 1.0:
        assert all(tr.gaps for _, tr in mem.trials)
    # The default folder names the set; the numbers do not depend on it.
    other = synthetic_demonstrations(config)
    assert str(other.folder) == f"<synthetic seed {config.seed}>"
    assert_identical(other.participants[0].trials[0].q, mem.participants[0].trials[0].q)


def test_rejections_and_marker_maps_equal_the_files(tmp_path, assert_identical):
    config = SyntheticConfig(participants=TABLE_3_2[:2], trials_per_participant=5, seed=3,
                             occlusion_probability=0.6)
    labels = MarkerMap.from_mapping({"R_ANKLE": "RLM", "L_ANKLE": "LLM"})
    write_synthetic_demonstrations(tmp_path, config, marker_map=labels)
    read = load_demonstrations(tmp_path, labels, max_gap_s=0.03)
    mem = synthetic_demonstrations(config, marker_map=labels, folder=tmp_path, max_gap_s=0.03)
    assert read.rejected  # some gaps are longer than 0.03 s
    assert_identical(read, mem)
    # Every trial rejected: the same error.
    config = dataclasses.replace(config, trials_per_participant=2, occlusion_probability=1.0)
    write_synthetic_demonstrations(tmp_path / "all", config)
    with pytest.raises(DataError, match="every trial was rejected") as from_file:
        load_demonstrations(tmp_path / "all", max_gap_s=0.0)
    with pytest.raises(DataError) as in_memory:
        synthetic_demonstrations(config, folder=tmp_path / "all", max_gap_s=0.0)
    assert str(in_memory.value) == str(from_file.value)


def test_in_memory_set_writes_nothing(no_temporary_files):
    demos = synthetic_demonstrations(SyntheticConfig(participants=TABLE_3_2[:1],
                                                     trials_per_participant=2))
    assert len(demos.trials) == 2


def test_participant_numbers_must_differ():
    with pytest.raises(ConfigError, match="repeat"):
        SyntheticConfig(participants=(TABLE_3_2[0], TABLE_3_2[0]))
