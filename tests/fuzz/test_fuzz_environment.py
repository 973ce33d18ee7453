"""Fuzz: the perceived environment's files (`hoap_drake.perception.environment`, XML and JSON)
mutated load to an Environment or raise a HoapDrakeError naming the file."""

import json
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from pydrake.math import RollPitchYaw, RotationMatrix

from hoap_drake.environment import Environment, Obstacle, Plane
from hoap_drake.perception.environment import (
    environment_dict,
    environment_xml,
    load_environment,
)

from .conftest import fuzz_settings, loads_or_names, mutated_json, mutated_text


def _env():
    obstacles = []
    for k, (c, s, yaw) in enumerate([((0.1, -0.2, 0.1), (0.3, 0.2, 0.2), 0.4),
                                     ((-0.7, 0.5, 0.05), (0.16, 0.12, 0.1), -1.0)]):
        R = RotationMatrix(RollPitchYaw(0.001, -0.002, yaw)).matrix()
        obstacles.append(Obstacle(f"obstacle_{k}", np.array(c), np.array(s), R,
                                  np.array(c) - 0.2, np.array(c) + 0.2, n_points=100 + k))
    return Environment(Plane([0.001, -0.002, 1.0], -0.003, 12000), obstacles,
                       (-1.5, 1.5, -1.2, 1.2))


XML = environment_xml(_env())
DATA = environment_dict(_env())


def _load(text, suffix):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"environment{suffix}"
        path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"))
        env = loads_or_names(lambda: load_environment(path), [path], Environment)
    return env


def test_the_unmutated_files_load():
    assert len(_load(XML, ".xml").obstacles) == 2
    assert len(_load(json.dumps(DATA), ".json").obstacles) == 2


@fuzz_settings(300)
@given(mutated_text(XML))
def test_mutated_xml(text):
    _load(text, ".xml")


@fuzz_settings(300)
@given(mutated_json(DATA))
def test_mutated_json(text):
    _load(text, ".json")


@fuzz_settings(30)
@given(st.binary(max_size=300), st.sampled_from([".xml", ".json"]))
def test_bytes(data, suffix):
    _load(data, suffix)
