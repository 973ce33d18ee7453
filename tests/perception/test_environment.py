"""The environment file (XML and JSON): round trips, malformed files, Drake-loadable boxes."""

import subprocess
import sys

import numpy as np
import pytest
from pydrake.geometry import Box, Role
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from hoap_drake.environment import Environment, Obstacle, Plane
from hoap_drake.errors import DataError
from hoap_drake.perception.environment import (
    AddPerceivedObstacles,
    environment_xml,
    obstacle_pose,
    load_environment,
    write_environment_json,
    write_environment_xml,
)


def _env():
    obstacles = []
    for k, (c, s, yaw) in enumerate([((0.1, -0.2, 0.1), (0.3, 0.2, 0.2), 0.4),
                                     ((-0.7, 0.5, 0.05), (0.16, 0.12, 0.1), -1.0)]):
        R = RotationMatrix(RollPitchYaw(0.001, -0.002, yaw)).matrix()
        obstacles.append(Obstacle(f"obstacle_{k}", np.array(c), np.array(s), R,
                                  np.array(c) - 0.2, np.array(c) + 0.2, n_points=100 + k))
    return Environment(Plane([0.001, -0.002, 1.0], -0.003, 12000), obstacles,
                       (-1.5, 1.5, -1.2, 1.2))


@pytest.mark.parametrize("suffix", [".xml", ".json"])
def test_round_trip(tmp_path, suffix):
    env = _env()
    path = tmp_path / f"environment{suffix}"
    (write_environment_xml if suffix == ".xml" else write_environment_json)(path, env)
    back = load_environment(path)
    assert np.allclose(back.floor.coefficients, env.floor.coefficients, atol=1e-8)
    assert back.floor.inliers == 12000 and back.bounds == env.bounds
    for a, b in zip(back.obstacles, env.obstacles):
        assert a.id == b.id and a.n_points == b.n_points
        assert np.allclose(a.center, b.center, atol=1e-6)
        assert np.allclose(a.size, b.size, atol=1e-6)
        assert np.allclose(a.rotation, b.rotation, atol=1e-5)
        assert np.allclose(a.aabb_max, b.aabb_max, atol=1e-6)


XML = environment_xml(_env())


@pytest.mark.parametrize("text, match", [
    (XML.replace("</environment>", ""), r"line \d+: not well-formed XML"),
    (XML.replace('version="1"', 'version="7"'), r"line 2: <environment version='7'> is not"),
    (XML.replace(' c="', ' k="'), r"line 3: <floor> has no 'c' attribute"),
    (XML.replace('<size xyz="0.3 0.2 0.2"/>', '<size xyz="0.3 0.2"/>'),
     r"line 7: <size> xyz='0.3 0.2' must be 3 finite number\(s\)"),
    (XML.replace('<size xyz="0.3 0.2 0.2"/>', '<size xyz="0.3 -0.2 0.2"/>'),
     r"line 5: obstacle 'obstacle_0': size .* negative"),
    (XML.replace('<size xyz="0.3 0.2 0.2"/>', '<size xyz="0.3 abc 0.2"/>'),
     r"line 7: <size> xyz='0.3 abc 0.2' is not 3 number"),
    (XML.replace('id="obstacle_1"', 'id="obstacle_0"'), r"repeated ids"),
    (XML.replace('id="obstacle_1"', ''), r"line \d+: <obstacle> has no id"),
    (XML.replace('xmin="-1.5"', 'xmin="2"'), r"bounds"),
])
def test_malformed_xml_names_file_and_line(tmp_path, text, match):
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(DataError, match=match) as e:
        load_environment(path)
    assert "bad.xml" in str(e.value) and "\n" not in str(e.value)


def test_malformed_json_and_other_files(tmp_path):
    good = tmp_path / "good.json"
    write_environment_json(good, _env())
    text = good.read_text()
    for bad, match in [(text[:-5], r"line \d+: not valid JSON"),
                       (text.replace('"center"', '"centre"'), r"obstacles\[0\] has no 'center'"),
                       (text.replace('"version": 1', '"version": 2'), "version 2 is not"),
                       (text.replace('"normal": [', '"normal": [0, 0, '), r"floor.normal .* 3 finite")]:
        path = tmp_path / "bad.json"
        path.write_text(bad)
        with pytest.raises(DataError, match=match):
            load_environment(path)
    with pytest.raises(DataError, match="cannot be read"):
        load_environment(tmp_path / "missing.xml")
    other = tmp_path / "env.yaml"
    other.write_text("x: 1")
    with pytest.raises(DataError, match="unknown format '.yaml'"):
        load_environment(other)


def test_perceived_boxes_load_into_a_plant():
    env = _env()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    model = AddPerceivedObstacles(plant, env)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    inspector = scene_graph.model_inspector()
    body = plant.GetBodyByName("obstacles", model)
    frame = plant.GetBodyFrameIdOrThrow(body.index())
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    found = {}
    for role in (Role.kProximity, Role.kIllustration):
        for gid in inspector.GetGeometries(frame, role):
            shape = inspector.GetShape(gid)
            assert isinstance(shape, Box)
            found[(inspector.GetName(gid), role)] = (shape, query.GetPoseInWorld(gid))
    assert len(found) == 4
    for o in env.obstacles:
        shape, X_WG = found[(f"perceived_obstacles::{o.id}_collision", Role.kProximity)]
        assert np.allclose([shape.width(), shape.depth(), shape.height()], o.size)
        assert np.allclose(X_WG.translation(), o.center, atol=1e-6)
        assert np.allclose(X_WG.rotation().matrix(), o.rotation, atol=1e-5)


def test_obstacle_pose_and_footprint():
    o = _env().obstacles[0]
    X = obstacle_pose(o)
    assert np.allclose(X.translation(), o.center)
    assert np.allclose(X.rotation().matrix(), o.rotation)
    F = o.footprint()
    assert F.shape == (4, 2) and np.allclose(F.mean(axis=0), o.center[:2])
    sides = np.linalg.norm(np.diff(F, axis=0), axis=1)
    assert np.allclose(sides, o.size[[0, 1, 0]], atol=1e-3)  # the box is tilted by a few mrad


def test_the_types_are_plain_data_below_perception():
    """hoap_drake.environment loads without Drake or any chapter package."""
    code = ("import sys, hoap_drake.environment; "
            "print(sorted(m for m in sys.modules if m.startswith(('pydrake', 'hoap_drake.'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['hoap_drake.environment', 'hoap_drake.errors']"


def test_bad_types_raise_data_error():
    with pytest.raises(DataError, match="finite and nonzero"):
        Plane([0, 0, 0], 0.0)
    with pytest.raises(DataError, match="not a proper rotation"):
        Obstacle("o", np.zeros(3), np.ones(3), -np.eye(3), np.zeros(3), np.ones(3))
    with pytest.raises(DataError, match="bounds"):
        Environment(Plane([0, 0, 1], 0.0), (), (1, 0, 0, 1))
