"""Fuzz: folders of C3D stand-up demonstrations (`hoap_drake.learning.demos`): a trial's bytes
damaged (cut, bytes or header words overwritten), its sidecar or the marker table mutated, or
files missing: `load_demonstrations` gives a DemonstrationSet or a HoapDrakeError naming a file
or folder of the set; never another exception, never a hang."""

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hoap_drake.learning.demos.demonstrations import DemonstrationSet, load_demonstrations
from hoap_drake.learning.demos.synthetic_standup import (
    TABLE_3_2,
    SyntheticConfig,
    write_synthetic_demonstrations,
)

from .conftest import fuzz_settings, loads_or_names, mutated_json

CONFIG = SyntheticConfig(participants=TABLE_3_2[:1], trials_per_participant=2, seed=3,
                         occlusion_probability=0.0)
PARTICIPANT = "participant01"
TRIALS = ("trial01.c3d", "trial02.c3d")


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    out = tmp_path_factory.mktemp("c3d_fuzz") / "demos"
    write_synthetic_demonstrations(out, CONFIG)
    return out


def _load(demos, change):
    """A copy of the set, `change(root)` applied, loaded."""
    with tempfile.TemporaryDirectory() as d:
        root = Path(d) / "demos"
        shutil.copytree(demos, root)
        change(root)
        out = loads_or_names(lambda: load_demonstrations(root), [root], DemonstrationSet)
        if out is not None:
            for _, trial in out.trials:
                assert np.all(np.isfinite(trial.q)) and np.all(np.isfinite(trial.tau))
                assert np.all(np.isfinite(trial.zmp))
    return out


def test_the_unmutated_set_loads(demos):
    assert len(_load(demos, lambda root: None).trials) == 2


WORDS = st.one_of(st.sampled_from([0, 1, 2, 0x7FFF, 0x8000, 0xFFFF, 945, 946, 21, 20]),
                  st.integers(0, 0xFFFF))


@st.composite
def damage(draw, size):
    """(kind, offset, value) operations on a C3D file of `size` bytes: the file cut, a byte
    overwritten (mostly in the header and parameter blocks), a 16-bit header word set."""
    ops = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["cut", "byte", "byte", "word", "word"]))
        if kind == "cut":
            ops.append(("cut", draw(st.integers(0, size)), 0))
        elif kind == "byte":
            where = draw(st.sampled_from([(0, 512), (512, 2048), (2048, size)]))
            ops.append(("byte", draw(st.integers(where[0], where[1] - 1)),
                        draw(st.integers(0, 255))))
        else:
            ops.append(("word", 2 * draw(st.integers(0, 20)), draw(WORDS)))
    return ops


def _apply(path, ops):
    data = bytearray(path.read_bytes())
    for kind, offset, value in ops:
        if kind == "cut":
            data = data[:offset]
        elif offset < len(data):
            if kind == "byte":
                data[offset] = value
            else:
                data[offset:offset + 2] = int(value).to_bytes(2, "little")[:len(data) - offset]
    path.write_bytes(bytes(data))


@fuzz_settings(60)
@given(st.sampled_from(TRIALS), st.data())
def test_a_damaged_trial(demos, trial, data):
    path = demos / PARTICIPANT / trial
    ops = data.draw(damage(path.stat().st_size))
    _load(demos, lambda root: _apply(root / PARTICIPANT / trial, ops))


SIDECAR = {"participant": 1, "name": PARTICIPANT, "weight_kg": 68.3, "height_m": 1.79,
           "frame_rate_hz": 240.0, "trials": 2, "synthetic": True}


def test_the_sidecar_is_the_writers(demos):
    assert json.loads((demos / PARTICIPANT / "participant.json").read_text()) == SIDECAR


@fuzz_settings(100)
@given(mutated_json(SIDECAR))
def test_a_mutated_sidecar(demos, text):
    _load(demos, lambda root: (root / PARTICIPANT / "participant.json").write_text(text))


@fuzz_settings(40)
@given(mutated_json({"R_ANKLE": "RANK", "L_KNEE": "LKNE"}))
def test_a_mutated_marker_table(demos, text):
    _load(demos, lambda root: (root / "markers.json").write_text(text))


@fuzz_settings(20)
@given(st.sets(st.sampled_from([f"{PARTICIPANT}/participant.json", f"{PARTICIPANT}/trial01.c3d",
                                f"{PARTICIPANT}/trial02.c3d", "empty.c3d", "extra/x.c3d"]),
               min_size=1))
def test_files_missing_or_extra(demos, changes):
    def change(root):
        for name in sorted(changes):
            path = root / name
            if path.exists():
                path.unlink()
            else:
                path.parent.mkdir(exist_ok=True)
                path.write_bytes(b"")
    _load(demos, change)
