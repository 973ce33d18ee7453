"""Atomic writes: whole files or none, with the usual permissions."""

import os
import stat

import numpy as np
import pytest

from hoap_drake.io import write_atomic, write_json_atomic, write_npz_atomic


def test_results_are_readable_by_others_as_the_umask_allows(tmp_path):
    path = write_json_atomic(tmp_path / "summary.json", {"a": 1.0, "b": float("nan")})
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    assert path.read_text().strip().endswith("}")
    assert '"b": null' in path.read_text()


def test_an_interrupted_write_leaves_nothing(tmp_path):
    def fail(tmp):
        with open(tmp, "w") as f:
            f.write("half")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError, match="interrupted"):
        write_atomic(tmp_path / "result.txt", fail)
    assert list(tmp_path.iterdir()) == []
    write_npz_atomic(tmp_path / "logs.npz", t=np.arange(3))
    assert np.array_equal(np.load(tmp_path / "logs.npz")["t"], np.arange(3))
