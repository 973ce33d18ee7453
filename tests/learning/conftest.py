"""Shared helpers of the learning tests: bit-for-bit comparison, no temporary files."""

import dataclasses
import tempfile

import numpy as np
import pytest


def _assert_identical(a, b, where="value"):
    """Dataclasses, dicts, sequences and arrays equal bit for bit (NaN where NaN, same dtype)."""
    assert type(a) is type(b), f"{where}: {type(a)} vs {type(b)}"
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            _assert_identical(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=True), \
            f"{where}: max |difference| {np.nanmax(np.abs(a - b))}"
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            _assert_identical(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_identical(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} vs {b!r}"


@pytest.fixture
def assert_identical():
    """``assert_identical(a, b)``: equal bit for bit, recursively (dataclasses, arrays...)."""
    return _assert_identical


def forbid_temporary_files(monkeypatch):
    """Make every ``tempfile`` maker and the C3D writer of the synthetic set raise."""
    def refuse(*args, **kwargs):
        raise AssertionError("a temporary file or folder was made")

    for name in ("mkdtemp", "mkstemp", "TemporaryDirectory", "NamedTemporaryFile"):
        monkeypatch.setattr(tempfile, name, refuse)
    monkeypatch.setattr("hoap_drake.learning.demos.synthetic_standup.write_c3d_markers", refuse)


@pytest.fixture
def no_temporary_files(monkeypatch):
    """While the test runs, making a temporary file or folder (or a C3D file) fails it."""
    forbid_temporary_files(monkeypatch)
