"""Fuzz: scenario YAML (`hoap_drake.scenarios.config.load_scenario`): shipped scenario files
mutated (tokens, extreme numbers, lines, cuts), or bytes: a checked Scenario, or a
HoapDrakeError naming the file; never another exception (Drake's RuntimeError included),
never a hang."""

import tempfile
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from hoap_drake.scenarios.config import Scenario, load_scenario, shipped_scenarios

from .conftest import fuzz_settings, loads_or_names, mutated_text, numbers_replaced

NAMES = ("standing", "walk", "door", "stand_up_imitation", "perception")
TEXTS = {name: shipped_scenarios()[name].read_text() for name in NAMES}


def _load(text):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "scenario.yaml"
        path.write_bytes(text if isinstance(text, bytes) else
                         text.encode("utf-8", "surrogatepass"))
        return loads_or_names(lambda: load_scenario(path), [path], Scenario)


def test_the_shipped_files_load():
    for text in TEXTS.values():
        assert _load(text) is not None


@fuzz_settings(150)
@given(st.sampled_from(NAMES), st.data())
def test_mutated_scenarios(name, data):
    _load(data.draw(mutated_text(TEXTS[name])))


@fuzz_settings(150)
@given(st.sampled_from(NAMES), st.data())
def test_extreme_numbers(name, data):
    _load(data.draw(numbers_replaced(TEXTS[name])))


@fuzz_settings(30)
@given(st.binary(max_size=200))
def test_bytes(data):
    _load(data)
