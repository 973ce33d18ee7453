"""The station's plant: collision geometry that Drake's broad phase can hold.

A HalfSpace on a body (even one welded to the world) is a dynamic geometry in SceneGraph, and
FCL's tree update with its unbounded box crashed the whole task by a segfault at random steps
(Drake issue #19263; docs/architecture.md#the-floor). The floor is a box; a plane on a body is
refused with the reason.
"""

import pytest
from pydrake.geometry import Box, HalfSpace, Role
from pydrake.multibody.parsing import ModelDirective
from pydrake.systems.framework import DiagramBuilder

from hoap_drake.errors import ConfigError
from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
from hoap_drake.scenarios.station import FLOOR_HALF_SIZE, AddPlantFromDirectives

PLANE_SDF = """<?xml version="1.0"?>
<sdf version="1.7">
  <model name="ground">
    <link name="ground">
      <collision name="plane_collision">
        <geometry><plane><normal>0 0 1</normal><size>4 4</size></plane></geometry>
      </collision>
    </link>
  </model>
</sdf>
"""


def _directives(yaml_text):
    import yaml

    from pydrake.common.yaml import yaml_load_typed

    return [yaml_load_typed(schema=ModelDirective, data=yaml.safe_dump(d))
            for d in yaml.safe_load(yaml_text)]


def test_a_collision_plane_on_a_welded_body_is_refused(tmp_path):
    sdf = tmp_path / "ground.sdf"
    sdf.write_text(PLANE_SDF)
    directives = _directives(f"""
- add_model: {{name: ground, file: "file://{sdf}"}}
- add_weld: {{parent: world, child: ground::ground}}
""")
    scenario = load_scenario(shipped_scenarios()["standing"])
    with pytest.raises(ConfigError, match=r"collision plane 'ground::plane_collision' is on the "
                                          r"body 'ground::ground'.*Drake issue #19263.*finite box"):
        AddPlantFromDirectives(DiagramBuilder(), scenario.plant_config, directives)


@pytest.mark.parametrize("name", ["standing", "door", "whole_task"])
def test_the_floor_is_a_box_whose_top_face_is_z0(name):
    scenario = load_scenario(shipped_scenarios()[name])
    plant, scene_graph, _ = AddPlantFromDirectives(DiagramBuilder(), scenario.plant_config,
                                                   scenario.directives)
    inspector = scene_graph.model_inspector()
    shapes = [inspector.GetShape(g) for g in inspector.GetAllGeometryIds(Role.kProximity)]
    assert not any(isinstance(s, HalfSpace) for s in shapes)
    floor = plant.GetBodyByName("floor", plant.GetModelInstanceByName(scenario.ground_model))
    (g,) = plant.GetCollisionGeometriesForBody(floor)
    box = inspector.GetShape(g)
    assert isinstance(box, Box)
    X_WB = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), floor)
    X_WG = X_WB @ inspector.GetPoseInFrame(g)
    assert X_WG.rotation().IsExactlyIdentity()
    assert X_WG.translation()[2] + box.height() / 2 == pytest.approx(0.0, abs=1e-12)
    # Wider than anywhere a robot may start or walk (the visible square) by metres.
    assert min(box.width(), box.depth()) / 2 >= FLOOR_HALF_SIZE + 2.0
