"""The recording's view (hoap_drake/scenarios/visualization.py): the camera rig recorded in the
Meshcat animation follows the body exactly (a free body drifting at constant velocity, no
gravity: x(t) = x0 + v t), is not animated without `follow`, and bad view numbers are ConfigErrors
naming the field. The animation is read back from the recording's static HTML (msgpack)."""

import base64
import re

import numpy as np
import pytest
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.visualization import VisualizationConfig

from hoap_drake.errors import ConfigError
from hoap_drake.scenarios.visualization import (
    CAMERA_RIG,
    AddViewToStation,
    ViewConfig,
    validate_view,
)

msgpack = pytest.importorskip("msgpack")

P0 = np.array([0.3, -0.2, 0.5])
V = np.array([0.5, -0.25, 0.0])
FPS = 20.0


def _recorded_camera_track(view: ViewConfig, duration: float = 1.0) -> dict:
    """Simulates the drifting body with the view's camera; frame -> recorded rig position."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    model = plant.AddModelInstance("drifter")
    plant.AddRigidBody("base", model, SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
    plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])
    plant.Finalize()
    meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    visualization = VisualizationConfig(publish_period=1 / FPS, publish_contacts=False)
    AddViewToStation(builder, view, visualization, plant, model, "base", meshcat)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    body = plant.GetBodyByName("base", model)
    plant.SetFreeBodyPose(context, body, RigidTransform(P0))
    plant.SetFreeBodySpatialVelocity(context, body, SpatialVelocity(np.zeros(3), V))
    meshcat.StartRecording(frames_per_second=FPS, set_visualizations_while_recording=False)
    simulator.AdvanceTo(duration)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    html = meshcat.StaticHtml()
    for blob in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        raw = base64.b64decode(blob)
        if b"set_animation" not in raw[:40]:
            continue
        command = msgpack.unpackb(raw, raw=False)
        assert command["options"]["play"]  # the recording plays when opened
        for animation in command["animations"]:
            if animation["path"] == CAMERA_RIG:
                assert animation["clip"]["fps"] == FPS
                track, = [t for t in animation["clip"]["tracks"] if t["name"] == ".position"]
                return {k["time"]: np.array(k["value"]) for k in track["keys"]}
    return {}


def test_the_camera_follows_the_body_in_the_recording():
    track = _recorded_camera_track(ViewConfig(follow=True))
    assert len(track) >= FPS  # every publish of the second
    for frame, p in track.items():
        t = frame / FPS
        np.testing.assert_allclose(p, [*(P0[:2] + V[:2] * t), 0.0], atol=1e-9,
                                   err_msg=f"frame {frame}")


def test_without_follow_the_camera_is_not_animated():
    assert _recorded_camera_track(ViewConfig(follow=False)) == {}


@pytest.mark.parametrize("field, value, match", [
    ("camera_offset", [0.0, 0.0, 0.01], "puts the camera on its target"),
    ("camera_offset", [1.0, 1.0], r"camera_offset must have 3 entries"),
    ("target", [0.0, 0.0, float("nan")], r"view.target\[2\]"),
    ("contact_force_scale", 0.0, "contact_force_scale"),
    ("contact_force_threshold", -1.0, "contact_force_threshold"),
])
def test_bad_view_numbers_name_the_field(field, value, match):
    view = ViewConfig(**{field: value})
    with pytest.raises(ConfigError, match=match):
        validate_view(view, "scenario.yaml: view")
