"""Fuzz: the door demonstrations' skeleton trials (`hoap_drake.learning.demos.skeleton`): a
mutated CSV or JSON sidecar reads to a SkeletonTrial or raises a HoapDrakeError naming the
CSV or the sidecar."""

import dataclasses
import json
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hoap_drake.learning.demos.skeleton import SkeletonTrial, read_skeleton_trial, \
    write_skeleton_trial
from hoap_drake.learning.demos.synthetic_door import synthetic_door_recordings

from .conftest import fuzz_settings, loads_or_names, mutated_json, mutated_text, \
    numbers_replaced


def _files(frames=30):
    rec = synthetic_door_recordings(seed=0, n_participants=1, n_trials=1)[0]
    rec = dataclasses.replace(rec, t=rec.t[:frames], positions=rec.positions[:frames],
                              state=rec.state[:frames])
    with tempfile.TemporaryDirectory() as d:
        csv, sidecar = write_skeleton_trial(Path(d), rec)
        return csv.name, csv.read_text(), json.loads(sidecar.read_text())


NAME, CSV, SIDECAR = _files()


def _read(csv_text, sidecar_text):
    with tempfile.TemporaryDirectory() as d:
        csv = Path(d) / NAME
        for path, text in ((csv, csv_text), (csv.with_suffix(".json"), sidecar_text)):
            if text is not None:
                path.write_bytes(text if isinstance(text, bytes) else
                                 text.encode("utf-8", "surrogatepass"))
        trial = loads_or_names(lambda: read_skeleton_trial(csv),
                               [csv, csv.with_suffix(".json")], SkeletonTrial)
        if trial is not None:
            n = trial.t.size
            assert trial.positions.shape == (n, 20, 3) and np.all(np.isfinite(trial.positions))
            assert np.all(np.diff(trial.t) > 0)
    return trial


def test_the_unmutated_trial_reads():
    assert _read(CSV, json.dumps(SIDECAR)).t.size == 30


@fuzz_settings(150)
@given(mutated_text(CSV))
def test_mutated_csv(text):
    _read(text, json.dumps(SIDECAR))


@fuzz_settings(100)
@given(numbers_replaced(CSV))
def test_extreme_numbers_in_the_csv(text):
    _read(text, json.dumps(SIDECAR))


@fuzz_settings(150)
@given(mutated_json(SIDECAR))
def test_mutated_sidecar(text):
    _read(CSV, text)


@fuzz_settings(30)
@given(st.binary(max_size=300), st.booleans())
def test_bytes(data, in_csv):
    _read(data, json.dumps(SIDECAR)) if in_csv else _read(CSV, data)


def test_a_missing_sidecar_or_csv():
    _read(CSV, None)
    _read(None, json.dumps(SIDECAR))
