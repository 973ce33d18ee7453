"""The fuzz suite's property can fail: another exception type, an error naming no file, a
multi-line message, a wrong return type and a hang each fail it."""

import time

import pytest

from hoap_drake.errors import DataError

from .conftest import loads_or_names, no_hang


def test_a_project_error_naming_the_file_passes():
    def read():
        raise DataError("/tmp/x.c3d: broken")
    assert loads_or_names(read, ["/tmp/x.c3d"], dict) is None
    assert loads_or_names(lambda: {"a": 1}, ["/tmp/x.c3d"], dict) == {"a": 1}


@pytest.mark.parametrize("read, message", [
    (lambda: int("x"), "invalid literal"),                           # another exception type
    (lambda: (_ for _ in ()).throw(DataError("broken")), "names none of"),
    (lambda: (_ for _ in ()).throw(DataError("/tmp/x.c3d:\nline 2")), "multi-line"),
    (lambda: [1], "returned list"),
])
def test_the_property_fails(read, message):
    with pytest.raises((AssertionError, ValueError), match=message):
        loads_or_names(read, ["/tmp/x.c3d"], dict)


def test_a_hang_fails():
    with pytest.raises(AssertionError, match="hung"):
        with no_hang(0.2, "the test"):
            time.sleep(5)
