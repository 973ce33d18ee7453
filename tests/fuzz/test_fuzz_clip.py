"""Fuzz: the dance clips (`hoap_drake.mimic.clip.read_clip`): a shipped clip's first frames,
mutated (JSON fields, extreme numbers, text, bytes), read to a Clip or a HoapDrakeError naming
the file."""

import json
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hoap_drake.mimic.clip import DATA_DIR, Clip, read_clip

from .conftest import fuzz_settings, loads_or_names, mutated_json, mutated_text, \
    numbers_replaced

_data = json.loads((DATA_DIR / "humanoid3d_walk.txt").read_text())
CLIP = {"Loop": _data.get("Loop", "none"), "Frames": _data["Frames"][:4]}
TEXT = json.dumps(CLIP)


def _read(text):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "clip.txt"
        path.write_bytes(text if isinstance(text, bytes) else
                         text.encode("utf-8", "surrogatepass"))
        clip = loads_or_names(lambda: read_clip(path), [path], Clip)
        if clip is not None:
            assert np.all(np.isfinite(clip.t)) and np.all(np.diff(clip.t) > 0)
    return clip


def test_the_unmutated_clip_reads():
    assert _read(TEXT).t.size == 4


@fuzz_settings(150)
@given(mutated_json(CLIP))
def test_mutated_json(text):
    _read(text)


@fuzz_settings(100)
@given(numbers_replaced(TEXT))
def test_extreme_numbers(text):
    _read(text)


@fuzz_settings(60)
@given(mutated_text(TEXT))
def test_mutated_text(text):
    _read(text)


@fuzz_settings(20)
@given(st.binary(max_size=200))
def test_bytes(data):
    _read(data)
