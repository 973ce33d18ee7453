"""The shipped perception room for the planning tests: its true boxes and what one frame sees."""

import dataclasses

import pytest

from hoap_drake.scenarios import perception
from hoap_drake.scenarios.config import SIMS_DIR, load_scenario


@pytest.fixture(scope="session")
def shipped():
    """(scenario, perceived environment of one frame, environment of the true boxes)."""
    s = load_scenario(SIMS_DIR / "perception.yaml")
    s.simulation_duration = 0.0
    s.record = False
    h, root, truth = perception.simulate_frames(s)
    perceived = h.front_end.results[-1].environment
    return s, perceived, dataclasses.replace(perceived, obstacles=tuple(truth))
