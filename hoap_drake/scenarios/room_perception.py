"""What the robot sees of the room before it acts: one ceiling-camera frame through the front end.

`perceive_room(scenario, perception, context)` builds the scenario's scene (its directives)
with the room camera of `perception` (a `PerceptionTask`'s camera, noise and pipeline; the
camera also renders labels), places HOAP-3 where it starts (seated on the chair), renders one
frame, adds the depth noise, masks the robot's own pixels (`perception.self_filter`), and runs
the front end (`PerceptionFrontEnd.process`): the floor plane and the obstacle boxes, from the
noisy depth image, never from the scene's ground truth. The true boxes of ``obstacles`` come
along to score it (`compare_boxes`). Cached on disk by the scene, the camera and the seed.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import ApplyLcmBusConfig

from hoap_drake.environment import Environment
from hoap_drake.errors import ConfigError
from hoap_drake.robot.hoap3 import BASE_BODY, actuated_joints, posture
from hoap_drake.scenarios.station import AddPlantFromDirectives, initial_base_pose
from hoap_drake.seeds import derive_seeds

__all__ = ["RoomPerception", "perceive_room"]


@dataclasses.dataclass
class RoomPerception:
    """The perceived room and how good it is.

    Attributes:
      environment: the front end's floor and boxes (World frame).
      truth: the true boxes of the scored models (`Obstacle`s, ids = model names).
      stats: the front end's figures (points, clusters, stage times in ms) and the score:
        boxes found of the true ones, the worst centre and size errors (m), phantoms, the robot
        pixels masked.
      X_WC: the camera body's pose (4 x 4).
    """

    environment: Environment
    truth: list
    stats: dict
    X_WC: np.ndarray


def _render(scenario, perception):
    from hoap_drake.perception.camera import AddRoomCamera
    from hoap_drake.perception.frontend import PerceptionFrontEnd
    from hoap_drake.perception.camera import camera_info
    from hoap_drake.perception.ground_truth import true_obstacles
    from hoap_drake.perception.self_filter import body_render_labels, mask_labels

    builder = DiagramBuilder()
    plant, scene_graph, _ = AddPlantFromDirectives(builder, scenario.plant_config,
                                                   scenario.directives)
    camera = copy.deepcopy(perception.camera)
    camera.label = True
    buses = ApplyLcmBusConfig({camera.lcm_bus: None}, builder)
    sensor, noise = AddRoomCamera(builder, camera, perception.noise,
                                  derive_seeds(scenario.random_seed).sensor_noise, plant,
                                  scene_graph, lcm_buses=buses)
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(root)
    model = plant.GetModelInstanceByName(scenario.robot.model_instance)
    angles = posture(scenario.robot.initial_posture)
    for j in actuated_joints(plant, model):
        j.set_angle(plant_context, float(angles[j.name()]))
    plant.SetFreeBodyPose(plant_context, plant.GetBodyByName(BASE_BODY, model),
                          initial_base_pose(scenario, plant, model))
    sensor_context = sensor.GetMyContextFromRoot(root)
    depth = np.asarray(noise.get_output_port().Eval(noise.GetMyContextFromRoot(root)).data)
    labels = np.asarray(sensor.label_image_output_port().Eval(sensor_context).data)[:, :, 0]
    X_WB = sensor.body_pose_in_world_output_port().Eval(sensor_context)
    robot = body_render_labels(plant, scene_graph, model)
    masked = mask_labels(depth[:, :, 0], labels, robot)
    front = PerceptionFrontEnd(camera_info(camera), perception.pipeline, 1.0 / camera.fps,
                               camera.X_BD.GetDeterministicValue())
    result = front.process(masked, X_WB)
    truth = true_obstacles(plant, scene_graph, plant_context, list(perception.obstacles))
    n_masked = int(np.count_nonzero(np.isinf(masked) & np.isfinite(depth[:, :, 0])))
    return result, truth, n_masked, X_WB.GetAsMatrix4()


def perceive_room(scenario, perception, context) -> RoomPerception:
    """The room as the robot perceives it at the start (module docstring)."""
    from pydrake.common.yaml import yaml_dump_typed

    from hoap_drake.perception.ground_truth import compare_boxes
    from hoap_drake.scenarios.posture import PostureTask

    if not perception.obstacles:
        raise ConfigError("task.perception.obstacles: list the models the perceived boxes are "
                          "scored against (e.g. the chair, boxes and bucket)")
    scene = dataclasses.replace(scenario, task=PostureTask(), description="")
    inputs = {"scene": yaml_dump_typed(scene),
              "perception": yaml_dump_typed(perception), "seed": scenario.random_seed}

    def compute():
        result, truth, n_masked, X_WC = _render(scenario, perception)
        env = result.environment
        acc = compare_boxes(env.obstacles, truth, perception.targets.match_gate_m)
        tall = [t for t in truth if t.size[2] > perception.targets.min_obstacle_height]
        matched = {m[0] for m in acc.matches}
        stats = {
            "boxes_perceived": len(env.obstacles),
            "boxes_found": sum(1 for t in tall if t.id in matched),
            "boxes_true": len(tall),
            "box_center_error_max_m": acc.center_error_max,
            "box_size_error_max_m": acc.size_error_max,
            "phantoms": len(acc.phantoms),
            "floor_tilt_deg": math.degrees(env.floor.tilt()),
            "robot_pixels_masked": n_masked,
            "stage_ms": dict(result.timings_ms),
        }
        return RoomPerception(env, truth, stats, X_WC)

    return context.cached("whole_task_perception", inputs, compute)
