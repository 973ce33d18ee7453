"""Room layouts for the perception tests: the shipped scenario with its obstacles moved."""

import copy
import math

import pytest
from pydrake.common.schema import Transform
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import AddModel, AddWeld, ModelDirective

from hoap_drake.scenarios import perception
from hoap_drake.scenarios.config import SIMS_DIR, load_scenario

SHIPPED = SIMS_DIR / "perception.yaml"

#: Obstacle model -> file, of the shipped scenario.
FILES = {"chair": "standup_chair.sdf", "box_large": "box_large.sdf",
         "box_medium": "box_medium.sdf", "box_small": "box_small.sdf",
         "box_flat": "box_flat.sdf", "bucket": "bucket.sdf"}
LINKS = {"chair": "chair"}

#: Layouts: name -> {instance: (model, x, y, yaw deg)}.
LAYOUTS = {
    # Obstacles touching the north, east and south walls.
    "walls": {"box_medium": ("box_medium", 0.3, 1.10, 0.0),
              "box_small": ("box_small", 1.42, -0.55, 0.0),
              "box_large": ("box_large", -0.3, -1.025, 0.0),
              "bucket": ("bucket", 1.0, 1.08, 0.0),
              "box_flat": ("box_flat", -0.45, 0.4, 30.0)},
    # Two boxes 8 cm apart (face to face), a third 10 cm from them across a diagonal.
    "close": {"box_medium": ("box_medium", 0.1, 0.3, 0.0),
              "box_small": ("box_small", 0.1 + 0.15 + 0.08 + 0.08, 0.3, 0.0),
              "box_flat": ("box_flat", -0.55, -0.4, -20.0),
              "bucket": ("bucket", 0.6, -0.55, 0.0)},
    # Far from the camera, where the depth noise is largest.
    "far": {"box_small": ("box_small", 1.2, -0.8, 15.0),
            "box_flat": ("box_flat", 1.15, 0.75, -40.0),
            "box_medium": ("box_medium", 0.9, 0.0, 45.0),
            "chair": ("chair", -0.4, 0.6, 180.0)},
}


def layout_scenario(placements: dict, frames: int = 3):
    """The shipped scenario with only the room, the door and the given obstacles."""
    s = load_scenario(SHIPPED)
    keep = []
    obstacle_names = set(load_scenario(SHIPPED).task.obstacles)
    skip = False
    for d in s.directives:
        if d.add_model is not None:
            skip = d.add_model.name in obstacle_names
        if not skip:
            keep.append(d)
        if d.add_weld is not None:
            skip = False
    for name, (model, x, y, yaw) in placements.items():
        keep.append(ModelDirective(add_model=AddModel(
            file=f"package://hoap_drake/{FILES[model]}", name=name)))
        X = RigidTransform(RollPitchYaw(0, 0, math.radians(yaw)), [x, y, 0.0])
        keep.append(ModelDirective(add_weld=AddWeld(
            parent="world", child=f"{name}::{LINKS.get(model, 'body')}", X_PC=Transform(X))))
    s.directives = keep
    s.task.obstacles = list(placements)
    s.simulation_duration = (frames - 1) / s.task.camera.fps
    s.record = False
    return s


_cache = {}


def perceive(name_or_placements, frames: int = 3):
    """(front-end results of each frame, true obstacles, scenario) for a layout (cached)."""
    key = (str(name_or_placements), frames)
    if key not in _cache:
        if name_or_placements == "shipped":
            s = load_scenario(SHIPPED)
            s.simulation_duration = (frames - 1) / s.task.camera.fps
            s.record = False
        else:
            placements = LAYOUTS.get(name_or_placements, name_or_placements)
            s = layout_scenario(copy.deepcopy(placements), frames)
        h, root, truth = perception.simulate_frames(s)
        _cache[key] = (list(h.front_end.results), truth, s)
    return _cache[key]


@pytest.fixture(scope="session")
def shipped_frames():
    return perceive("shipped")


@pytest.fixture(scope="session")
def perceive_layout():
    """`perceive` as a fixture (test modules cannot import conftest under importlib mode)."""
    return perceive


@pytest.fixture(scope="session")
def layout_names():
    return ["shipped", *LAYOUTS]
