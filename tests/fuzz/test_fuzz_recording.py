"""Fuzz: the real stand-up recording's loader (`hoap_drake.robot.recording`) on mutated copies of
a recording-shaped folder (encoder counts, both feet's ZMP): a Hoap3StandupRecording or a
HoapDrakeError naming the file (or folder). The files are made here, in the recording's
format, so the suite needs no copy of the real recording."""

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hoap_drake.robot.recording import Hoap3StandupRecording, load_hoap3_standup

from .conftest import fuzz_settings, loads_or_names, mutated_text, numbers_replaced

FILES = ("levantate_sinRs.csv", "ZMP_left_leg", "ZMP_right_leg")


def _texts(samples=40):
    rng = np.random.default_rng(0)
    counts = "\n".join("2;" + ";".join(str(v) for v in rng.integers(-20000, 20000, 24))
                       for _ in range(samples)) + "\n"
    zmp = ["\n".join(" ".join(f"{v:.4f}" for v in rng.uniform(-40, 40, 3))
                     for _ in range(samples)) + "\n" for _ in range(2)]
    return dict(zip(FILES, [counts] + zmp))


TEXTS = _texts()


def _load(files):
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d) / "hoap3-standup"
        folder.mkdir()
        for name, content in files.items():
            data = content if isinstance(content, bytes) else \
                content.encode("utf-8", "surrogatepass")
            (folder / name).write_bytes(data)
        rec = loads_or_names(lambda: load_hoap3_standup(folder), [folder],
                             Hoap3StandupRecording)
        if rec is not None:
            n = rec.t.size
            assert rec.q.shape == (n, 3) and rec.zmp_measured.shape == (n,)
            assert np.all(np.isfinite(rec.q)) and np.all(np.isfinite(rec.zmp_measured))
            assert rec.period > 0
    return rec


def test_the_unmutated_folder_loads():
    assert _load(TEXTS).t.size == 40


@fuzz_settings(150)
@given(st.sampled_from(FILES), st.data())
def test_one_mutated_file(name, data):
    _load(dict(TEXTS, **{name: data.draw(mutated_text(TEXTS[name]))}))


@fuzz_settings(100)
@given(st.sampled_from(FILES), st.data())
def test_extreme_numbers(name, data):
    _load(dict(TEXTS, **{name: data.draw(numbers_replaced(TEXTS[name]))}))


@fuzz_settings(30)
@given(st.sampled_from(FILES), st.binary(max_size=200))
def test_one_file_of_bytes(name, content):
    _load(dict(TEXTS, **{name: content}))


@fuzz_settings(20)
@given(st.sets(st.sampled_from(FILES), min_size=1))
def test_missing_files(missing):
    _load({k: v for k, v in TEXTS.items() if k not in missing})
