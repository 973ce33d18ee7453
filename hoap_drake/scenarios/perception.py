"""The perception task: the room camera's frames through the front end, and the COM path from
beside the chair to the door (thesis 6.2, 6.3.1, fig. 6.5 and 6.7). A standalone task: the room
and camera without HOAP-3's station.

`run` renders ``simulation_duration`` worth of frames at the camera's rate (t = 0 included),
runs the front end on each, compares every frame with the ground truth (the listed obstacle
models' geometry), plans the COM path on the last frame's environment and writes the
environment (XML, JSON, SDF of the perceived boxes), ``summary.json`` (obstacles found, floor and
box errors, phantoms, path length and clearances to the perceived and the true boxes, timings),
``plots/`` (segmentation: fig. 6.7; top view: fig. 6.5), ``logs.npz`` and the recording.
Metric definitions: docs/chapter6.md#the-perception-scenario

This module must not use ``from __future__ import annotations`` (Drake's yaml loader reads the
dataclasses' annotations).
"""

import dataclasses
import math
import time
import typing
from pathlib import Path

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.sensors import CameraConfig, RgbdSensor

from hoap_drake.errors import ConfigError, HoapDrakeError, SimulationError
from hoap_drake.io import run_summary, write_json_atomic, write_npz_atomic, write_text_atomic
from hoap_drake.perception.camera import AddRoomCamera, DepthNoise, DepthNoiseConfig, camera_info
from hoap_drake.perception.environment import (
    write_environment_json,
    write_environment_sdf,
    write_environment_xml,
)
from hoap_drake.perception.frontend import AddPerceptionFrontEnd, PerceptionFrontEnd
from hoap_drake.perception.ground_truth import compare_boxes, floor_errors, true_obstacles
from hoap_drake.perception.pipeline import PipelineConfig
from hoap_drake.planning.com_path import HOAP3_FOOTPRINT_RADIUS, PathConfig
from hoap_drake.scenarios.station import AddPlantFromDirectives, make_meshcat
from hoap_drake.scenarios.visualization import initial_camera
from hoap_drake.scenarios.task_defaults import (  # noqa: F401  (the task interface)
    no_references as references,
    no_preparation as prepare,
    nothing_needed as needs,
)
from hoap_drake.seeds import derive_seeds

NAME = "perception"
USES_ROBOT = False
STANDALONE = True


@dataclasses.dataclass
class PlannerSettings:
    """The COM path query (World x-y, m) and the free space's inflation.

    Attributes:
      start_xy: where the COM starts (beside the chair).
      goal_xy: where it ends (in front of the door).
      robot_radius: HOAP-3's footprint disc, m (half the diagonal of its two soles).
      margin: the safety margin added to it, m.
      max_iterations: RRT-Connect's budget.
      path: shortcutting, corner rounding and resampling (`PathConfig`).
    """

    start_xy: list[float] = dataclasses.field(default_factory=lambda: [-0.92, -0.45])
    goal_xy: list[float] = dataclasses.field(default_factory=lambda: [1.2, 0.43])
    robot_radius: float = HOAP3_FOOTPRINT_RADIUS
    margin: float = 0.05
    max_iterations: int = 5000
    path: PathConfig = dataclasses.field(default_factory=PathConfig)


@dataclasses.dataclass
class AccuracyTargets:
    """What counts as success (issue 6, section 2), SI units."""

    floor_normal_deg: float = 1.0
    floor_offset_m: float = 0.01
    box_center_m: float = 0.03
    box_size_m: float = 0.05
    min_obstacle_height: float = 0.05
    match_gate_m: float = 0.25


@dataclasses.dataclass
class PerceptionTask:
    """The room camera and the front end, the COM path query, the accuracy targets.

    Attributes:
      camera: Drake's `CameraConfig` of the room camera (depth needed).
      noise: the depth noise model (`DepthNoiseConfig`).
      pipeline: the front end's settings (`PipelineConfig`).
      obstacles: the models (added by directives) that the run scores its boxes against.
      environment_file: an environment file (``.xml`` / ``.json``, e.g. what
        ``hoap-drake perceive`` wrote from a real cloud) used instead of the camera: no frame is
        rendered; the run scores that environment against the directives' obstacles and plans
        the COM path on it. A relative path is taken from the current folder.
      floor_height: the floor's true height, m.
      planner: the COM path query.
      targets: what counts as success.
    """

    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    noise: DepthNoiseConfig = dataclasses.field(default_factory=DepthNoiseConfig)
    pipeline: PipelineConfig = dataclasses.field(default_factory=PipelineConfig)
    obstacles: typing.List[str] = dataclasses.field(default_factory=list)
    environment_file: str = ""
    floor_height: float = 0.0
    planner: PlannerSettings = dataclasses.field(default_factory=PlannerSettings)
    targets: AccuracyTargets = dataclasses.field(default_factory=AccuracyTargets)


def validate(scenario, where: str) -> None:
    """Checks what the loader cannot: ranges, names, the camera."""
    s = scenario.task
    if not s.camera.depth:
        raise ConfigError(f"{where}: camera.depth must be true: the front end needs depth")
    if not s.camera.fps > 0:
        raise ConfigError(f"{where}: camera.fps must be > 0, got {s.camera.fps}")
    s.noise.validate(f"{where}: noise")
    s.pipeline.validate(f"{where}: pipeline")
    s.planner.path.validate(f"{where}: planner.path")
    for name, value in (("planner.start_xy", s.planner.start_xy),
                        ("planner.goal_xy", s.planner.goal_xy)):
        if len(value) != 2 or not all(math.isfinite(v) for v in value):
            raise ConfigError(f"{where}: {name} must be [x, y] in m, got {value}")
    if not s.planner.robot_radius > 0 or s.planner.margin < 0:
        raise ConfigError(f"{where}: planner.robot_radius must be > 0 and planner.margin >= 0")
    if s.planner.max_iterations < 1:
        raise ConfigError(f"{where}: planner.max_iterations must be >= 1")
    if s.environment_file and not Path(s.environment_file).is_file():
        raise ConfigError(f"{where}: task.environment_file {s.environment_file!r} is not a file "
                          "(give an environment .xml / .json, e.g. from hoap-drake perceive)")
    names = [d.add_model.name for d in scenario.directives if d.add_model is not None]
    for name in s.obstacles:
        if name not in names:
            raise ConfigError(f"{where}: obstacles names {name!r}, which no directive adds (the "
                              f"directives add {names})")


def describe(scenario) -> str:
    t = scenario.task
    return scenario.description or (f"perception: {len(t.obstacles)} obstacles, camera "
                                    f"{t.camera.width} x {t.camera.height}")


# ----------------------------------------------------------------------------- the diagram


@dataclasses.dataclass
class PerceptionHandles:
    plant: MultibodyPlant
    scene_graph: SceneGraph
    sensor: RgbdSensor
    noise: DepthNoise
    front_end: PerceptionFrontEnd
    diagram: Diagram
    simulator: Simulator | None = None


def BuildPerceptionDiagram(s, meshcat=None) -> PerceptionHandles:
    """The room's plant, the camera and its noise, the front end and (with a Meshcat) the
    visualization."""
    from pydrake.systems.lcm import ApplyLcmBusConfig
    from pydrake.visualization import ApplyVisualizationConfig

    builder = DiagramBuilder()
    plant, scene_graph, _ = AddPlantFromDirectives(builder, s.plant_config, s.directives)
    # One null LCM bus per name (no traffic: runs are headless), shared by camera and Meshcat.
    buses = ApplyLcmBusConfig({name: None for name in {s.task.camera.lcm_bus,
                                                        s.visualization.lcm_bus}}, builder)
    seeds = derive_seeds(s.random_seed)
    sensor, noise = AddRoomCamera(builder, s.task.camera, s.task.noise, seeds.sensor_noise, plant,
                                  scene_graph, lcm_buses=buses)
    X_BD = s.task.camera.X_BD.GetDeterministicValue()
    front = AddPerceptionFrontEnd(builder, sensor, noise.get_output_port(), s.task.pipeline,
                                  camera_info(s.task.camera), 1.0 / s.task.camera.fps, X_BD)
    if meshcat is not None:
        ApplyVisualizationConfig(s.visualization, builder, lcm_buses=buses, plant=plant,
                                 scene_graph=scene_graph, meshcat=meshcat)
        initial_camera(meshcat, s.view)  # the room from the scenario's view (no follow)
    diagram = builder.Build()
    diagram.set_name("perception")
    return PerceptionHandles(plant, scene_graph, sensor, noise, front, diagram)


def build_diagram(config):
    """The scenario's system diagram (for `hoap-drake diagram`)."""
    return BuildPerceptionDiagram(config).diagram


# ----------------------------------------------------------------------------- the run


def simulate_frames(s, meshcat=None, name: str = "perception"):
    """Builds the diagram and renders ``simulation_duration`` worth of camera frames through the
    front end; returns (handles, root context, true obstacles). The frames' results are in
    ``handles.front_end.results``. With a Meshcat, the run is recorded into it."""
    h = BuildPerceptionDiagram(s, meshcat)
    simulator = h.simulator = Simulator(h.diagram)
    if meshcat is not None:
        meshcat.StartRecording(frames_per_second=1.0 / s.visualization.publish_period,
                               set_visualizations_while_recording=False)
    try:
        simulator.Initialize()
        frames = int(math.floor(s.simulation_duration * s.task.camera.fps + 1e-9))
        simulator.AdvanceTo(frames / s.task.camera.fps)
        simulator.AdvancePendingEvents()   # the frame due exactly at the end
    except HoapDrakeError:
        raise
    except RuntimeError as e:
        raise SimulationError(f"scenario {name}: Drake failed while rendering or perceiving: "
                              f"{' '.join(str(e).split())}") from e
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    root = simulator.get_context()
    truth = true_obstacles(h.plant, h.scene_graph, h.plant.GetMyContextFromRoot(root),
                           s.task.obstacles)
    return h, root, truth


def _frame_metrics(env, truth, s) -> dict:
    tall = [t for t in truth if t.size[2] > s.task.targets.min_obstacle_height]
    acc = compare_boxes(env.obstacles, truth, s.task.targets.match_gate_m)
    normal_err, offset_err = floor_errors(env, true_height=s.task.floor_height)
    matched = {m[0] for m in acc.matches}
    return {
        "accuracy": acc,
        "found": sum(1 for t in tall if t.id in matched),
        "true": len(tall),
        "floor_normal_error_deg": math.degrees(normal_err),
        "floor_offset_error_m": offset_err,
        "box_center_error_max_m": acc.center_error_max,
        "box_size_error_max_m": acc.size_error_max,
        "phantoms": len(acc.phantoms),
    }


def run(scenario, name: str, out_dir, context, options) -> dict:
    """Runs the scenario and writes its outputs into `out_dir` (module docstring)."""
    from hoap_drake.perception.plots import perception_plots
    from hoap_drake.planning.com_path import free_space

    s = scenario
    out_dir = Path(out_dir)
    do_record = s.record if options.record is None else options.record
    meshcat = make_meshcat() if do_record else None
    if s.task.environment_file:
        return _run_environment_file(s, name, out_dir, meshcat)
    wall0 = time.perf_counter()
    h, root, truth = simulate_frames(s, meshcat, name)
    results = h.front_end.results
    per_frame = [_frame_metrics(r.environment, truth, s) for r in results]
    last = results[-1]
    env = last.environment

    # The COM path on the last frame's environment.
    metrics = _summarise(per_frame, results, truth, s)
    plan, failure = _plan_path(env, truth, s, metrics)
    failure = failure or _failure(metrics, s)

    # Outputs.
    write_environment_xml(out_dir / "environment.xml", env)
    write_environment_json(out_dir / "environment.json", env)
    write_environment_sdf(out_dir / "perceived_obstacles.sdf", env)
    clean = np.asarray(h.sensor.depth_image_32F_output_port().Eval(
        h.sensor.GetMyContextFromRoot(root)).data)[:, :, 0].copy()
    noisy = np.asarray(h.noise.get_output_port().Eval(
        h.noise.GetMyContextFromRoot(root)).data)[:, :, 0].copy()
    p = s.task.planner
    plots = perception_plots(out_dir / "plots", last, truth, plan, s.task, clean, noisy, results,
                             None if plan is None else free_space(env, p.robot_radius, p.margin))
    stage_names = list(results[0].timings_ms)
    logs = {
        "frame_time": np.array([r.stats["time"] for r in results]),
        "stage_names": np.array(stage_names),
        "stage_ms": np.array([[r.timings_ms[k] for k in stage_names] for r in results]),
        "depth_clean": clean.astype(np.float32),
        "depth_noisy": noisy.astype(np.float32),
        "voxel_points": last.points, "voxel_normals": last.normals,
        "labels": last.labels, "cluster": last.cluster,
    }
    if plan is not None:
        logs.update(com_path=plan.path, rrt_path=plan.rrt_path, shortcut_path=plan.shortcut)
    write_npz_atomic(out_dir / "logs.npz", **logs)
    if meshcat is not None:
        from hoap_drake.perception.plots import draw_in_meshcat

        draw_in_meshcat(meshcat, last, plan, s.task, h)
        write_text_atomic(out_dir / "recording.html", meshcat.StaticHtml())
    wall = time.perf_counter() - wall0
    sim_time = root.get_time()
    summary = run_summary(name, s.random_seed, sim_time_s=sim_time, wall_time_s=wall,
                          failure=failure, metrics=metrics, plots=plots, out_dir=out_dir,
                          seeds=derive_seeds(s.random_seed).as_dict())
    write_json_atomic(out_dir / "summary.json", summary)
    return summary


def _plan_path(env, truth, s, metrics: dict):
    """The COM path on `env` (RRT-Connect, shortcuts, corners), its metrics added to `metrics`
    (its clearance to the true boxes too) and the footsteps along it; (plan or None, failure or
    None)."""
    from hoap_drake.planning.com_path import free_space, path_clearance, plan_com_path_detailed
    from hoap_drake.planning.rrt import PlanningError
    from hoap_drake.walking.footstep_plans import plan_along_path

    p = s.task.planner
    failure = None
    plan = None
    t = time.perf_counter()
    try:
        plan = plan_com_path_detailed(env, p.start_xy, p.goal_xy, robot_radius=p.robot_radius,
                                      margin=p.margin, seed=derive_seeds(s.random_seed).rrt,
                                      max_iterations=p.max_iterations, config=p.path)
    except PlanningError as e:
        failure = f"no COM path: {e}"
    metrics["plan_ms"] = (time.perf_counter() - t) * 1e3
    walk_steps = None
    if plan is not None:
        true_env = dataclasses.replace(env, obstacles=tuple(truth))
        true_space = free_space(true_env, p.robot_radius, 0.0, p.path.grid_resolution)
        metrics.update({
            "path_length_m": plan.length,
            "path_clearance_min_m": plan.clearance_min,
            "path_clearance_true_min_m": path_clearance(true_space, plan.path),
            "path_curvature_max": plan.curvature_max,
            "path_sharp_corners": plan.sharp_corners,
            "path_points": len(plan.path),
            "rrt_ms": plan.stats["rrt_ms"],
            "rrt_iterations": plan.stats["iterations"],
            "rrt_tree_sizes": [plan.stats["start_tree"], plan.stats["goal_tree"]],
            "rrt_path_length_m": float(np.linalg.norm(np.diff(plan.rrt_path, axis=0), axis=1).sum()),
        })
        try:
            walk_steps = plan_along_path(plan.path).n_steps
        except HoapDrakeError as e:
            failure = f"the footstep planner rejected the COM path: {e}"
    metrics["walk_steps"] = walk_steps
    return plan, failure


def _run_environment_file(s, name: str, out_dir: Path, meshcat) -> dict:
    """The run of a scenario with ``task.environment_file``: that environment in place of the
    camera's, scored against the directives' obstacles; the COM path planned on it."""
    from hoap_drake.meshcat_draw import draw_box, draw_polyline
    from hoap_drake.perception.environment import load_environment, obstacle_pose
    from hoap_drake.perception.plots import top_view_plot
    from hoap_drake.planning.com_path import free_space

    wall0 = time.perf_counter()
    env = load_environment(Path(s.task.environment_file))
    builder = DiagramBuilder()
    plant, scene_graph, _ = AddPlantFromDirectives(builder, s.plant_config, s.directives)
    if meshcat is not None:
        from pydrake.visualization import ApplyVisualizationConfig

        ApplyVisualizationConfig(s.visualization, builder, plant=plant, scene_graph=scene_graph,
                                 meshcat=meshcat)
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    truth = true_obstacles(plant, scene_graph, plant.GetMyContextFromRoot(root), s.task.obstacles)
    frame = _frame_metrics(env, truth, s)
    metrics = {"environment_file": str(s.task.environment_file), "frames": 0,
               **{k: v for k, v in frame.items() if k not in ("accuracy", "found", "true")},
               "obstacles_found": frame["found"], "obstacles_true": frame["true"],
               "obstacles_perceived": len(env.obstacles),
               "missed": sorted(frame["accuracy"].missed)}
    plan, failure = _plan_path(env, truth, s, metrics)
    failure = failure or _failure(metrics, s)
    write_environment_xml(out_dir / "environment.xml", env)
    write_environment_json(out_dir / "environment.json", env)
    write_environment_sdf(out_dir / "perceived_obstacles.sdf", env)
    p = s.task.planner
    plots = [top_view_plot(out_dir / "plots" / "top_view.png", env, truth, plan, s.task,
                           None if plan is None else free_space(env, p.robot_radius, p.margin))]
    if plan is not None:
        write_npz_atomic(out_dir / "logs.npz", com_path=plan.path, rrt_path=plan.rrt_path,
                         shortcut_path=plan.shortcut)
    if meshcat is not None:
        diagram.ForcedPublish(root)
        for o in env.obstacles:
            draw_box(meshcat, f"perception/boxes/{o.id}", o.size, obstacle_pose(o))
        if plan is not None:
            draw_polyline(meshcat, "perception/com_path", plan.path, z=0.01)
        write_text_atomic(out_dir / "recording.html", meshcat.StaticHtml())
    summary = run_summary(name, s.random_seed, wall_time_s=time.perf_counter() - wall0,
                          failure=failure, metrics=metrics, plots=plots, out_dir=out_dir,
                          seeds=derive_seeds(s.random_seed).as_dict())
    write_json_atomic(out_dir / "summary.json", summary)
    return summary


def _summarise(per_frame, results, truth, s) -> dict:
    def worst(key):
        values = [f[key] for f in per_frame if not math.isnan(f[key])]
        return max(values) if values else math.nan

    last = per_frame[-1]
    stages = list(results[0].timings_ms)
    totals = [sum(r.timings_ms.values()) for r in results]
    timed = results[1:] if len(results) > 1 else results   # the first frame pays for warm-up
    per_obstacle = {}
    for f in per_frame:
        for true_id, perc_id, c_err, s_err, yaw_err in f["accuracy"].matches:
            e = per_obstacle.setdefault(true_id, {"center_error_max_m": 0.0,
                                                  "size_error_max_m": 0.0,
                                                  "yaw_error_max_deg": 0.0, "frames_found": 0})
            e["center_error_max_m"] = max(e["center_error_max_m"], c_err)
            e["size_error_max_m"] = max(e["size_error_max_m"], s_err)
            e["yaw_error_max_deg"] = max(e["yaw_error_max_deg"], math.degrees(yaw_err))
            e["frames_found"] += 1
    return {
        "frames": len(results),
        "obstacles_found": min(f["found"] for f in per_frame),
        "obstacles_true": last["true"],
        "obstacles_perceived": len(results[-1].environment.obstacles),
        "floor_normal_error_deg": worst("floor_normal_error_deg"),
        "floor_offset_error_m": worst("floor_offset_error_m"),
        "box_center_error_max_m": worst("box_center_error_max_m"),
        "box_size_error_max_m": worst("box_size_error_max_m"),
        "phantoms": max(f["phantoms"] for f in per_frame),
        "missed": sorted({m for f in per_frame for m in f["accuracy"].missed}),
        "floor_fraction": float(np.mean([r.stats["floor_fraction"] for r in results])),
        "voxels": int(np.median([r.stats["voxels"] for r in results])),
        "frame_ms": float(np.median([sum(r.timings_ms.values()) for r in timed])),
        "frame_ms_first": totals[0],
        "frame_ms_stages": {k: float(np.median([r.timings_ms[k] for r in timed])) for k in stages},
        "per_obstacle": per_obstacle,
    }


def _failure(m: dict, s):
    t = s.task.targets
    if m["obstacles_found"] < m["obstacles_true"]:
        return (f"found {m['obstacles_found']} of the {m['obstacles_true']} obstacles taller than "
                f"{t.min_obstacle_height} m in some frame (missed {', '.join(m['missed'])})")
    checks = [("floor_normal_error_deg", t.floor_normal_deg, "deg"),
              ("floor_offset_error_m", t.floor_offset_m, "m"),
              ("box_center_error_max_m", t.box_center_m, "m"),
              ("box_size_error_max_m", t.box_size_m, "m")]
    for key, limit, unit in checks:
        if not m[key] <= limit:
            return f"{key} = {m[key]:.4f} {unit}, above the target {limit} {unit}"
    if m["phantoms"] > 0:
        return f"{m['phantoms']} phantom obstacle(s) perceived (boxes matching no real obstacle)"
    if m.get("path_clearance_true_min_m", math.inf) < s.task.planner.robot_radius:
        return (f"the COM path passes {m['path_clearance_true_min_m']:.3f} m from a real "
                f"obstacle, less than the robot's radius {s.task.planner.robot_radius:.3f} m")
    return None
