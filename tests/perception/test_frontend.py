"""The PerceptionFrontEnd system in a diagram, and bad frames through it."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.perception import PointCloud
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource
from pydrake.systems.sensors import CameraInfo, ImageDepth32F

from hoap_drake.environment import Environment
from hoap_drake.perception.camera import camera_rotation_looking
from hoap_drake.perception.frontend import PerceptionFrontEnd
from hoap_drake.perception.pipeline import PerceptionError, PipelineConfig

INFO = CameraInfo(160, 120, 145.0, 145.0, 79.5, 59.5)
X_WB = RigidTransform(camera_rotation_looking([0.0, 0.0, -1.0], [0.0, -1.0, 0.0]), [0, 0, 2.0])


def _diagram(depth):
    builder = DiagramBuilder()
    image = ImageDepth32F(INFO.width(), INFO.height())
    image.mutable_data[:, :, 0] = depth
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(image)))
    pose = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_WB)))
    front = builder.AddSystem(PerceptionFrontEnd(INFO, PipelineConfig(voxel_size=0.02,
                                                                     min_points_per_voxel=1),
                                                 period=0.1))
    builder.Connect(src.get_output_port(), front.GetInputPort("depth_image"))
    builder.Connect(pose.get_output_port(), front.GetInputPort("camera_pose"))
    return builder.Build(), front


def test_front_end_sees_a_box_on_the_floor():
    # A camera 2 m above the floor looking straight down at a 0.4 m box (its top 0.3 m high).
    v, u = np.mgrid[0:120, 0:160]
    x = (u - 79.5) / 145.0 * 2.0
    y = (v - 59.5) / 145.0 * 2.0
    depth = np.full((120, 160), 2.0, dtype=np.float32)
    depth[(np.abs(x) < 0.2) & (np.abs(y) < 0.2)] = 1.7
    diagram, front = _diagram(depth)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.25)
    assert [r.stats["time"] for r in front.results] == pytest.approx([0.0, 0.1, 0.2])
    ctx = front.GetMyContextFromRoot(simulator.get_context())
    env = front.GetOutputPort("environment").Eval(ctx)
    assert isinstance(env, Environment)
    assert abs(env.floor.offset) < 0.005 and env.floor.normal[2] > 0.9999
    (box,) = env.obstacles
    assert np.allclose(box.center[:2], 0.0, atol=0.02)
    assert box.size[2] == pytest.approx(0.3, abs=0.02)
    cloud = front.GetOutputPort("point_cloud").Eval(ctx)
    assert isinstance(cloud, PointCloud) and cloud.has_rgbs() and cloud.size() > 100
    # process() gives the same without a diagram.
    again = front.process(depth, X_WB).environment
    assert np.allclose(again.obstacles[0].center, box.center)


@pytest.mark.parametrize("value, match", [(np.inf, "no valid depth"), (0.0, "no valid depth"),
                                          (np.nan, "no valid depth")])
def test_an_all_invalid_frame_is_an_error(value, match):
    diagram, front = _diagram(np.full((120, 160), value, dtype=np.float32))
    with pytest.raises(PerceptionError, match=match):
        Simulator(diagram).Initialize()
