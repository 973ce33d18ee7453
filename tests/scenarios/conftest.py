"""The baselines helper (tests/scenarios/baselines.py) as a fixture: under pytest's importlib
mode a test module cannot import a sibling module."""

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("scenario_baselines",
                                               Path(__file__).with_name("baselines.py"))
_baselines = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_baselines)


@pytest.fixture(scope="session")
def baselines():
    return _baselines
