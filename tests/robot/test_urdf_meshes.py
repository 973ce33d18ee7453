"""HOAP-3's real meshes (models/meshes/*.obj) as the visual geometry of models/hoap3*.urdf:
each sits on its link, checked against the primitive model written from the manual's numbers
(`hoap3_urdf_text(meshes=False)`) and the sole boxes; the dynamics are those of the primitive
model (only the visuals differ).

The meshes are read by Drake's own OBJ reader (`Mesh.GetConvexHull`), their poses by the scene
graph of a plant parsed from the committed URDF.
"""

import numpy as np
import pytest
from pydrake.geometry import Box, Cylinder, Mesh, Sphere
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder

from hoap_drake.robot.hoap3 import MODELS_DIR, RegisterHoap3Package, posture, set_posture
from hoap_drake.robot.urdf import (
    ANKLE_TO_SOLE,
    MESH_LINKS,
    SOLE_HEEL,
    SOLE_INBOARD,
    SOLE_OUTBOARD,
    SOLE_TOE,
    URDF_FILES,
    hoap3_urdf_text,
)


def _plant(text=None, url=None):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = Parser(plant)
    RegisterHoap3Package(parser)
    model = (parser.AddModels(url=url) if url else parser.AddModelsFromString(text, "urdf"))[0]
    plant.Finalize()
    return plant, scene_graph, model


def _visuals(plant, scene_graph) -> dict:
    """Body name -> [(shape, X_BG)] of its visual (illustration) geometries."""
    inspector = scene_graph.model_inspector()
    out = {}
    for i in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        out[body.name()] = [(inspector.GetShape(g), inspector.GetPoseInFrame(g))
                            for g in plant.GetVisualGeometriesForBody(body)]
    return out


def _corners(shape) -> np.ndarray:
    """Points whose bounding box is the shape's, in the shape's frame."""
    if isinstance(shape, Mesh):
        hull = shape.GetConvexHull()
        return np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    if isinstance(shape, Box):
        half = np.array([shape.width(), shape.depth(), shape.height()]) / 2
    elif isinstance(shape, Cylinder):
        half = np.array([shape.radius(), shape.radius(), shape.length() / 2])
    elif isinstance(shape, Sphere):
        half = np.full(3, shape.radius())
    else:
        raise TypeError(type(shape))
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return signs * half


def _bounds(shapes_poses) -> tuple[np.ndarray, np.ndarray]:
    P = np.vstack([_corners(s) @ X.rotation().matrix().T + X.translation()
                   for s, X in shapes_poses])
    return P.min(axis=0), P.max(axis=0)


@pytest.fixture(scope="module")
def meshed():
    plant, scene_graph, model = _plant(url="package://hoap_drake/hoap3.urdf")
    return plant, model, _visuals(plant, scene_graph)


@pytest.fixture(scope="module")
def primitive():
    plant, scene_graph, model = _plant(text=hoap3_urdf_text(meshes=False))
    return _visuals(plant, scene_graph)


def test_every_mesh_link_shows_its_shipped_mesh(meshed):
    _, _, visuals = meshed
    for link in MESH_LINKS:
        (shape, X_BG), = visuals[link]
        assert isinstance(shape, Mesh), link
        assert shape.source().path() == MODELS_DIR / "meshes" / f"{link}.obj"
        assert X_BG.IsExactlyIdentity()  # the mesh is written in its link's frame
        assert len(_corners(shape)) > 20, link
    assert visuals["HEAD_LINK2"] == []  # HEAD_LINK3's mesh is the head


def test_each_mesh_overlaps_its_links_primitive_shape(meshed, primitive):
    """The mesh's bounding box (link frame) overlaps the primitive visual's box by at least
    5 mm on every axis: none is left at the model's origin or on another link."""
    _, _, visuals = meshed
    for link in MESH_LINKS:
        lo, hi = _bounds(visuals[link])
        plo, phi = _bounds(primitive[link])
        overlap = np.minimum(hi, phi) - np.maximum(lo, plo)
        assert np.all(overlap > 0.005), (link, overlap)
        assert np.all(hi - lo > 0.02), link  # a real part, not a speck


def test_mesh_placements_differ_link_by_link(meshed):
    """The meshes are not all at one place: at the standing posture their centres in World are
    spread over the robot's height (soles at 0, head near 0.5 m)."""
    plant, model, visuals = meshed
    context = plant.CreateDefaultContext()
    set_posture(plant, context, model, posture("standing"))
    centres = {}
    for link in MESH_LINKS:
        lo, hi = _bounds(visuals[link])
        X_WB = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(link, model))
        centres[link] = X_WB @ ((lo + hi) / 2)
    z = {k: c[2] - plant.EvalBodyPoseInWorld(
        context, plant.GetBodyByName("RLEG_LINK6", model)).translation()[2] + ANKLE_TO_SOLE
        for k, c in centres.items()}
    assert z["RLEG_LINK6"] < 0.05 and z["LLEG_LINK6"] < 0.05
    assert z["RLEG_LINK4"] < z["RLEG_LINK3"] < z["WAIST_LINK"] < z["BODY_LINK"] < z["HEAD_LINK3"]
    assert 0.40 < z["HEAD_LINK3"] < 0.60
    assert centres["RARM_LINK4"][1] < -0.08 < 0.08 < centres["LARM_LINK4"][1]


@pytest.mark.parametrize("side", ["R", "L"])
def test_soles_are_flush_with_the_sole_boxes(meshed, side):
    """The foot mesh's underside is the sole box's bottom face (within 2 mm in height) and
    its outline the sole's 108 x 73 mm rectangle (within 3 mm on each edge)."""
    _, _, visuals = meshed
    lo, hi = _bounds(visuals[f"{side}LEG_LINK6"])
    assert lo[2] == pytest.approx(-ANKLE_TO_SOLE, abs=0.002)
    outboard, inboard = (-SOLE_OUTBOARD, SOLE_INBOARD) if side == "R" else (-SOLE_INBOARD,
                                                                             SOLE_OUTBOARD)
    np.testing.assert_allclose([lo[0], hi[0], lo[1], hi[1]],
                               [-SOLE_HEEL, SOLE_TOE, outboard, inboard], atol=0.003)


@pytest.mark.parametrize("contact", list(URDF_FILES))
def test_meshes_change_the_visuals_only(contact):
    """Masses, inertias, joints and collision geometry of the meshed URDF are those of the
    primitive one: the text differs only inside ``<visual>`` elements."""
    import re

    def strip(text):
        return re.sub(r"\s*<visual name=.*?</visual>", "", text, flags=re.S)

    assert strip(hoap3_urdf_text(contact)) == strip(hoap3_urdf_text(contact, meshes=False))
    assert "<mesh" in hoap3_urdf_text(contact)


def test_the_vtk_renderer_draws_the_meshes():
    """Drake's VTK renderer (the room camera's) reads the OBJ files (it refuses one without
    normals) and sees HOAP-3 where it stands: a depth camera 1 m ahead of the standing robot,
    looking back at it, finds the robot's labels over half its middle, at 0.9-1.0 m (the
    trunk's front lies 0.01-0.03 m ahead of the pelvis frame)."""
    from pydrake.geometry import (
        ClippingRange,
        ColorRenderCamera,
        DepthRange,
        DepthRenderCamera,
        MakeRenderEngineVtk,
        RenderCameraCore,
        RenderEngineVtkParams,
    )
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.systems.sensors import CameraInfo

    from hoap_drake.robot.hoap3 import BASE_BODY, standing_base_pose

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    parser = Parser(plant)
    RegisterHoap3Package(parser)
    model = parser.AddModels(url="package://hoap_drake/hoap3.urdf")[0]
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    standing = posture("standing")
    X_WB = standing_base_pose(plant, plant.CreateDefaultContext(), model, standing)
    set_posture(plant, plant_context, model, standing)
    plant.SetFreeBodyPose(plant_context, plant.GetBodyByName(BASE_BODY, model), X_WB)
    # The camera (z forward, x right, y down) at 1 m along +x, looking back along -x.
    p_WC = X_WB.translation() + [1.0, 0.0, 0.0]
    X_WC = RigidTransform(RollPitchYaw(-np.pi / 2, 0.0, np.pi / 2), p_WC)
    core = RenderCameraCore("vtk", CameraInfo(160, 120, np.radians(60)), ClippingRange(0.05, 5.0),
                            RigidTransform())
    camera = DepthRenderCamera(core, DepthRange(0.06, 4.0))
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    world = scene_graph.world_frame_id()
    depth = np.asarray(query.RenderDepthImage(camera, world, X_WC).data)[..., 0]
    labels = np.asarray(query.RenderLabelImage(ColorRenderCamera(core), world, X_WC).data)[..., 0]
    middle = (slice(40, 80), slice(60, 100))
    robot = np.isin(labels[middle], [int(i) for i in plant.GetBodyIndices(model)])
    assert robot.mean() > 0.5, robot.mean()
    d = depth[middle][robot]
    assert 0.9 < np.median(d) < 1.0, np.median(d)  # measured 0.98
