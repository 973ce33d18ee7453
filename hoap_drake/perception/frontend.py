"""The `PerceptionFrontEnd` system: depth frames in, the perceived environment out.

A thin Drake wrapper around `hoap_drake.perception.pipeline`, updated at each camera frame
(and at initialization); ports ``depth_image``, ``camera_pose`` -> ``environment``,
``point_cloud``.

Derivations and findings: docs/chapter6.md#perception-front-end
"""

import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F

from hoap_drake.perception.camera import DepthProjector
from hoap_drake.perception.pipeline import FLOOR, OBSTACLE, PipelineConfig, run_pipeline

#: Colours of the labelled cloud (fig. 6.7): floor, obstacles, rejected points.
FLOOR_RGB = (70, 160, 90)
OBSTACLE_RGB = (220, 60, 50)
REJECTED_RGB = (150, 150, 150)


class PerceptionFrontEnd(LeafSystem):
    """Depth image + camera pose -> the floor plane and obstacle boxes (thesis 6.2).

    .. pydrake_system::

        name: PerceptionFrontEnd
        input_ports:
        - depth_image
        - camera_pose
        output_ports:
        - environment
        - point_cloud

    Input ``depth_image``: ImageDepth32F, m (inf, 0 and NaN invalid), W x H of `camera_info`.
    Input ``camera_pose``: RigidTransform X_WB of the sensor body (RgbdSensor's
    ``body_pose_in_world``); the depth camera is at X_BD of it.
    Output ``environment``: the latest frame's `Environment` (floor, obstacles, room bounds).
    Output ``point_cloud``: the latest voxel cloud (PointCloud with xyzs, normals and rgbs:
    floor green, obstacles red, the rest grey), for Meshcat.

    ``results`` keeps the `PipelineResult` of every frame (with a ``project`` time), so that a
    run can report the time of each stage.
    """

    def __init__(self, camera_info: CameraInfo, config: PipelineConfig, period: float,
                 X_BD: RigidTransform = RigidTransform()):
        super().__init__()
        self._config = config.validate()
        self._project = DepthProjector(camera_info)
        self._X_BD = X_BD
        self._lo, self._hi = config.crop_box()
        self.results = []
        self._depth = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F(camera_info.width(),
                                                            camera_info.height())))
        self._pose = self.DeclareAbstractInputPort("camera_pose",
                                                   AbstractValue.Make(RigidTransform()))
        self._state = self.DeclareAbstractState(AbstractValue.Make(None))
        # Frame 0 at initialization, then one every period (not again at t = 0).
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, period, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)
        self.DeclareAbstractOutputPort("environment", lambda: AbstractValue.Make(None),
                                       self._calc_environment,
                                       prerequisites_of_calc={self.abstract_state_ticket(self._state)})
        self.DeclareAbstractOutputPort("point_cloud", lambda: AbstractValue.Make(PointCloud()),
                                       self._calc_cloud,
                                       prerequisites_of_calc={self.abstract_state_ticket(self._state)})

    def process(self, depth: np.ndarray, X_WB: RigidTransform):
        """One frame through the front end (no diagram needed); returns the PipelineResult."""
        t = time.perf_counter()
        X_WD = X_WB @ self._X_BD
        columns, n_valid = self._project(depth, X_WD, self._lo, self._hi, columns=True)
        project_ms = (time.perf_counter() - t) * 1e3
        return run_pipeline(columns, self._config, X_WD.translation(), cropped=True,
                            timings={"project": project_ms}, points_in=n_valid)

    def _update(self, context, state):
        image = self._depth.Eval(context)
        result = self.process(np.asarray(image.data)[:, :, 0], self._pose.Eval(context))
        result.stats["time"] = context.get_time()
        self.results.append(result)
        state.get_mutable_abstract_state(int(self._state)).set_value(result)

    def _result(self, context):
        return context.get_abstract_state(int(self._state)).get_value()

    def _calc_environment(self, context, output):
        output.set_value(self._result(context).environment)

    def _calc_cloud(self, context, output):
        output.set_value(labelled_cloud(self._result(context)))


def labelled_cloud(result) -> PointCloud:
    """The voxel cloud with normals, coloured by label (fig. 6.7)."""
    n = len(result.points)
    cloud = PointCloud(n, Fields(BaseField.kXYZs | BaseField.kNormals | BaseField.kRGBs))
    cloud.mutable_xyzs()[:] = result.points.T
    cloud.mutable_normals()[:] = result.normals.T
    rgb = np.tile(np.array(REJECTED_RGB, dtype=np.uint8)[:, None], (1, n))
    rgb[:, result.labels == FLOOR] = np.array(FLOOR_RGB, dtype=np.uint8)[:, None]
    rgb[:, result.labels == OBSTACLE] = np.array(OBSTACLE_RGB, dtype=np.uint8)[:, None]
    cloud.mutable_rgbs()[:] = rgb
    return cloud


def AddPerceptionFrontEnd(builder, sensor, depth_source, config: PipelineConfig,
                          camera_info: CameraInfo, period: float,
                          X_BD: RigidTransform = RigidTransform(),
                          name: str = "perception.front_end") -> PerceptionFrontEnd:
    """Adds a front end fed by `depth_source` (an ImageDepth32F output port) and the sensor's
    body pose; returns it."""
    front = builder.AddSystem(PerceptionFrontEnd(camera_info, config, period, X_BD))
    front.set_name(name)
    builder.Connect(depth_source, front.GetInputPort("depth_image"))
    builder.Connect(sensor.body_pose_in_world_output_port(), front.GetInputPort("camera_pose"))
    return front
