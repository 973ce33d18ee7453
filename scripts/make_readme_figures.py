"""Makes the README's pictures (docs/figures/*.png) from a run's own outputs.

- ``NAME_frame.png`` (NAME: the run's shipped scenario, from its ``summary.json``): a frame of
  the run as its recording frames it (the scenario's ``view``: camera offset and target,
  following the pelvis), rendered headless by Drake's VTK `RgbdSensor` (`CameraConfig`) from
  the same scene (the scenario's directives), posed from the run's ``logs.npz`` (the logged
  state: HOAP-3's, and the door's hinge angle where there is a door) at the time of the largest
  door angle, or the last sample without a door (`ZOOM_OUT` times farther than the recording's
  camera, to show the scene around the robot; a scenario with a room camera, the whole task,
  is seen from that camera instead, high in the room's corner: from outside, its walls hide
  the robot);
- the run's own plots named in `PLOTS` that it has (e.g. ``whole_task_top_view.png``,
  ``whole_task_timeline.png``), copied;
- ``perceive_segmentation.png``: ``hoap-drake perceive`` on the shipped example cloud
  (``data/examples/room.ply``), its segmentation plot, copied.

Run from the repository after the main job (``bash scripts/bootstrap.sh run`` writes
out/whole_task/):

    .venv/bin/python scripts/make_readme_figures.py [--run out/whole_task] [--out docs/figures]
"""

import argparse
import copy
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ApplyCameraConfig, CameraConfig

from hoap_drake.perception.camera import camera_rotation_looking
from hoap_drake.robot.hoap3 import BASE_BODY
from hoap_drake.scenarios.config import SIMS_DIR, load_scenario
from hoap_drake.scenarios.station import AddPlantFromDirectives

REPO = Path(__file__).resolve().parents[1]
WIDTH, HEIGHT, FOV_Y_DEG = 960, 600, 45.0
#: The README's frame sees the scene from the recording's view direction, this much farther
#: away (the recording's offset frames the robot alone; the picture shows the door too).
ZOOM_OUT = 1.7
#: The run plots the README shows, where the run made them.
PLOTS = ("whole_task_top_view.png", "whole_task_timeline.png")


def _set_state(plant, context, model, scenario, logs, k: int) -> None:
    """The logged state at sample `k`: the whole plant's (the door run logs HOAP-3 and the
    door's hinge), or HOAP-3's alone."""
    x = logs["state"][k]
    if len(x) == plant.num_multibody_states():
        plant.SetPositionsAndVelocities(context, x)
    else:
        plant.SetPositionsAndVelocities(context, model, x)


def _room_camera(scenario):
    """The scenario's room camera (`CameraConfig`), for a task that perceives a room."""
    perception = getattr(scenario.task, "perception", None)
    return getattr(perception, "camera", None)


def render_frame(scenario, logs, k: int) -> np.ndarray:
    """The RGB image (H x W x 3, uint8) of the scenario's scene at log sample `k`, seen from its
    recording's view, or from its room camera where it has one (a room's walls hide the robot
    from outside)."""
    from pydrake.common.schema import Transform
    from pydrake.geometry import RenderEngineVtkParams, Rgba

    builder = DiagramBuilder()
    plant, scene_graph, _ = AddPlantFromDirectives(builder, scenario.plant_config,
                                                   scenario.directives)
    model = plant.GetModelInstanceByName(scenario.robot.model_instance)
    pose_context = plant.CreateDefaultContext()
    _set_state(plant, pose_context, model, scenario, logs, k)
    pelvis = plant.EvalBodyPoseInWorld(pose_context, plant.GetBodyByName(BASE_BODY, model)
                                       ).translation()
    room_camera = _room_camera(scenario)
    if room_camera is not None:
        # A room with walls (the whole task): its ceiling camera sees all of it.
        camera = copy.copy(room_camera)
        camera.name, camera.width = "readme", WIDTH
        camera.height = int(round(WIDTH * room_camera.height / room_camera.width))
        camera.depth, camera.rgb, camera.renderer_name = False, True, "readme_vtk"
        camera.renderer_class = RenderEngineVtkParams()
        camera.background = Rgba(0.93, 0.95, 0.98, 1.0)
    else:
        view = scenario.view
        target = np.array(view.target, dtype=float)
        if view.follow:
            target[:2] += pelvis[:2]
        eye = target + ZOOM_OUT * np.array(view.camera_offset, dtype=float)
        X_WC = RigidTransform(camera_rotation_looking(target - eye), eye)
        camera = CameraConfig(name="readme", width=WIDTH, height=HEIGHT, fps=10.0, depth=False,
                              rgb=True, renderer_name="readme_vtk",
                              renderer_class=RenderEngineVtkParams(),
                              background=Rgba(0.93, 0.95, 0.98, 1.0),
                              focal=CameraConfig.FovDegrees(y=FOV_Y_DEG), X_PB=Transform(X_WC))
    ApplyCameraConfig(camera, builder, plant=plant, scene_graph=scene_graph)
    sensor = builder.GetSubsystemByName("rgbd_sensor_readme")
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    _set_state(plant, plant.GetMyMutableContextFromRoot(root), model, scenario, logs, k)
    image = sensor.color_image_output_port().Eval(sensor.GetMyContextFromRoot(root))
    return np.asarray(image.data)[:, :, :3].copy()


def main() -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", default="out/whole_task",
                        help="a shipped scenario's run folder (its summary.json and logs.npz)")
    parser.add_argument("--out", default=str(REPO / "docs" / "figures"), help="where to write")
    args = parser.parse_args()
    run, out = Path(args.run), Path(args.out)
    for name in ("logs.npz", "summary.json"):
        if not (run / name).is_file():
            print(f"{run}/{name} not found: run the main job first (bash scripts/bootstrap.sh "
                  "run)", file=sys.stderr)
            return 2
    name = json.loads((run / "summary.json").read_text())["scenario"]
    if not (SIMS_DIR / f"{name}.yaml").is_file():
        print(f"{run} is a run of {name!r}, not of a shipped scenario (sims/)", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    scenario = load_scenario(SIMS_DIR / f"{name}.yaml")
    logs = dict(np.load(run / "logs.npz"))
    door = logs.get("door_state")
    k = int(np.argmax(door[:, 0])) if door is not None else len(logs["t"]) - 1
    rgb = render_frame(scenario, logs, k)
    fig = plt.figure(figsize=(rgb.shape[1] / 100, rgb.shape[0] / 100), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(rgb)
    ax.axis("off")
    label = f"{name} run, t = {logs['t'][k]:.2f} s"
    if door is not None:
        label += f": door at {np.degrees(door[k, 0]):.1f} deg"
    if _room_camera(scenario) is not None:
        label += ", seen by the room camera"
    ax.text(12, rgb.shape[0] - 16, f"{label} (Drake VTK RgbdSensor)", fontsize=12, color="0.15",
            bbox=dict(facecolor="white", alpha=0.7, lw=0))
    written = [f"{name}_frame.png"]
    fig.savefig(out / written[0])
    plt.close(fig)
    for plot in PLOTS:
        if (run / "plots" / plot).is_file():
            shutil.copyfile(run / "plots" / plot, out / plot)
            written.append(plot)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([str(Path(sys.executable).parent / "hoap-drake"), "perceive",
                        str(REPO / "data/examples/room.ply"), "--pose",
                        str(REPO / "data/examples/room_camera.yaml"), "--out", f"{tmp}/p"],
                       check=True)
        shutil.copyfile(f"{tmp}/p/plots/segmentation.png", out / "perceive_segmentation.png")
    for figure in written + ["perceive_segmentation.png"]:
        print(f"wrote {out / figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
