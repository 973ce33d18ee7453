"""Rooms nobody arranged: seeded layouts of the whole task's obstacles, and runs over them.

`draw_layout(scenario, rng)` moves every obstacle of a `WholeTask` scenario but the chair (its
weld's pose) to a place drawn uniformly in the room (`perception.pipeline.room_bounds` less
`WALL_CLEARANCE`), with a yaw drawn uniformly, until it keeps out of the zones the task needs
and off the other obstacles:
- the robot's zone: a disc of `ROBOT_ZONE` about where it stands up and where its path starts
  (``path.leave_chair`` ahead);
- the door's zone: the panel's swing (a disc of the panel's width about the hinge) and a disc of
  `DOOR_ZONE` about the door plan's approach start (`DoorTask.learning.robot_start`, where every
  learned approach starts), which the walk must reach;
- `OBSTACLE_GAP` between obstacles' footprints.
A layout is kept only if a passage exists: RRT-Connect finds a COM path on the layout's *true*
boxes with the robot's radius and margin from the path's start to the door's approach (a room
whose passage is closed is drawn again, at most `MAX_DRAWS` times, then a `ConfigError`).
`run_layouts(...)` draws `n` layouts from a seed, writes each as a scenario file, runs them
through an executor (`hoap_drake.parallel`), and writes ``layouts.csv`` / ``layouts.json``
(per layout: the obstacles' poses, success, the failure, key metrics) and the success rate.
"""

import copy
import csv
import dataclasses
import io as _io
import json
import math
from pathlib import Path

import numpy as np

from hoap_drake.errors import ConfigError

__all__ = ["draw_layout", "run_layouts", "LayoutRun", "run_layout"]

WALL_CLEARANCE = 0.15
ROBOT_ZONE = 0.40
DOOR_ZONE = 0.35
DOOR_PANEL = 0.44
OBSTACLE_GAP = 0.05
MAX_DRAWS = 200


def _weld_of(scenario, model: str):
    for d in scenario.directives:
        w = d.add_weld
        if w is not None and w.child.split("::")[0] == model:
            return w
    raise ConfigError(f"layouts: model {model!r} has no add_weld directive to move")


def _true_boxes(scenario, models):
    from hoap_drake.perception.ground_truth import true_obstacles
    from hoap_drake.scenarios.station import AddPlantFromDirectives
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant, scene_graph, _ = AddPlantFromDirectives(builder, scenario.plant_config,
                                                   scenario.directives)
    return true_obstacles(plant, scene_graph, plant.CreateDefaultContext(), list(models))


def _passage(scenario, boxes):
    """The RRT-Connect COM path on the true `boxes` (PlanResult) or the planner's message."""
    from hoap_drake.environment import Environment, Plane
    from hoap_drake.planning.com_path import HOAP3_FOOTPRINT_RADIUS, plan_com_path_detailed
    from hoap_drake.planning.rrt import PlanningError
    from hoap_drake.seeds import derive_seeds

    w = scenario.task
    p = w.path
    start = _path_start(scenario)
    goal = np.asarray(w.door.learning.robot_start[:2], dtype=float)
    others = [b for b in boxes if b.id != w.chair_model]
    env = Environment(Plane(np.array([0.0, 0.0, 1.0]), 0.0), tuple(others),
                      tuple(w.perception.pipeline.room_bounds))
    try:
        return plan_com_path_detailed(env, start, goal,
                                      robot_radius=p.robot_radius or HOAP3_FOOTPRINT_RADIUS,
                                      margin=p.margin, seed=derive_seeds(scenario.random_seed).rrt,
                                      max_iterations=p.max_iterations, config=p.path), None
    except PlanningError as e:
        return None, str(e)


def _path_start(scenario) -> np.ndarray:
    r = scenario.robot
    yaw = r.initial_yaw
    return (np.asarray(r.initial_xy, dtype=float)
            + scenario.task.path.leave_chair * np.array([math.cos(yaw), math.sin(yaw)]))


def draw_layout(scenario, rng: np.random.Generator):
    """A copy of `scenario` with its obstacles (but the chair) placed anew (module docstring);
    returns (scenario, the number of draws it took)."""
    from pydrake.common.schema import Transform
    from pydrake.math import RigidTransform, RollPitchYaw

    w = scenario.task
    movable = [m for m in w.obstacles if m != w.chair_model]
    if not movable:
        raise ConfigError("layouts: the scenario lists no obstacles to move besides the chair")
    base = copy.deepcopy(scenario)
    sizes = {b.id: b for b in _true_boxes(base, movable)}
    x0, x1, y0, y1 = w.perception.pipeline.room_bounds
    keep_out = [(np.asarray(base.robot.initial_xy, dtype=float), ROBOT_ZONE),
                (_path_start(base), ROBOT_ZONE),
                (np.zeros(2), DOOR_PANEL + 0.05),
                (np.asarray(w.door.learning.robot_start[:2], dtype=float), DOOR_ZONE)]
    chair = _true_boxes(base, [w.chair_model])
    for draw in range(1, MAX_DRAWS + 1):
        layout = copy.deepcopy(base)
        placed = list(chair)
        ok = True
        for model in movable:
            box = sizes[model]
            half = 0.5 * float(np.hypot(box.size[0], box.size[1]))
            for _ in range(100):
                xy = np.array([rng.uniform(x0 + WALL_CLEARANCE + half, x1 - WALL_CLEARANCE - half),
                               rng.uniform(y0 + WALL_CLEARANCE + half, y1 - WALL_CLEARANCE - half)])
                yaw = rng.uniform(-math.pi, math.pi)
                if any(np.linalg.norm(xy - c) < r + half for c, r in keep_out):
                    continue
                if any(np.linalg.norm(xy - np.asarray(o.center[:2])) < half + 0.5 * float(
                        np.hypot(o.size[0], o.size[1])) + OBSTACLE_GAP for o in placed):
                    continue
                break
            else:
                ok = False
                break
            weld = _weld_of(layout, model)
            z = 0.0 if weld.X_PC is None else float(weld.X_PC.translation[2])
            weld.X_PC = Transform(RigidTransform(RollPitchYaw(0.0, 0.0, yaw),
                                                 [float(xy[0]), float(xy[1]), z]))
            placed.append(dataclasses.replace(box, center=np.array([xy[0], xy[1], box.center[2]])))
        if not ok:
            continue
        plan, _ = _passage(layout, _true_boxes(layout, w.obstacles))
        if plan is not None:
            return layout, draw
    raise ConfigError(f"layouts: no layout with a passage to the door in {MAX_DRAWS} draws; "
                      "the room is too small for these obstacles")


@dataclasses.dataclass(frozen=True)
class LayoutRun:
    """One layout's run, as plain data for a worker: the scenario file, its output folder."""

    index: int
    scenario_file: str
    out_dir: str


def run_layout(task: LayoutRun) -> dict:
    """In a worker: run the layout's scenario file headless; its row."""
    from hoap_drake.scenarios.config import load_scenario
    from hoap_drake.scenarios.runner import run_scenario

    from hoap_drake.scenarios.runner import RunOptions, prepare_context
    from hoap_drake.scenarios.whole_task import SEQUENCER_CHECK, plan_duration, prepare

    scenario = load_scenario(task.scenario_file)
    # The walk around this room's obstacles may be longer than the shipped room's: the run
    # lasts as long as the plan (the prepare step is cached, so the run reuses it).
    need = plan_duration(scenario, prepare(scenario, prepare_context(RunOptions())))
    scenario.simulation_duration = max(scenario.simulation_duration,
                                       math.ceil(need + SEQUENCER_CHECK + 0.5))
    summary = run_scenario(scenario, "whole_task", Path(task.out_dir), quiet=True, record=False)
    m = summary.get("metrics") or {}
    return {"success": bool(summary["success"]), "failure": summary.get("failure"),
            "sim_time_s": summary.get("sim_time_s"), "wall_time_s": summary.get("wall_time_s"),
            "path_length_m": m.get("path_length_m"),
            "path_clearance_min_m": m.get("path_clearance_min_m"),
            "door_angle_final_deg": m.get("door_angle_final_deg"), "fell": m.get("fell")}


def _poses(scenario) -> dict:
    out = {}
    for m in scenario.task.obstacles:
        if m == scenario.task.chair_model:
            continue
        from pydrake.math import RollPitchYaw

        X = _weld_of(scenario, m).X_PC.GetDeterministicValue()
        out[m] = [round(float(v), 4) for v in X.translation()[:2]] + [
            round(math.degrees(RollPitchYaw(X.rotation()).yaw_angle()), 2)]
    return out


def run_layouts(scenario, out_dir, n: int, seed: int, executor, *, progress=None) -> dict:
    """Draws `n` layouts from `seed`, runs them on `executor`, writes the tables; the summary
    (``success_rate``, per-layout rows)."""
    from pydrake.common.yaml import yaml_dump_typed

    from hoap_drake.io import write_json_atomic, write_text_atomic

    if n < 1:
        raise ConfigError(f"--layouts {n}: give at least 1")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x1A7]))
    tasks, poses, draws = [], {}, {}
    for k in range(n):
        layout, d = draw_layout(scenario, rng)
        folder = out / f"layout_{k:03d}"
        folder.mkdir(exist_ok=True)
        file = folder / "scenario.yaml"
        write_text_atomic(file, yaml_dump_typed(layout))
        tasks.append(LayoutRun(k, str(file), str(folder / "run")))
        poses[k], draws[k] = _poses(layout), d
    rows = {}
    for index, result in executor.submit_all(run_layout, tasks):
        if isinstance(result, BaseException):
            result = {"success": False, "failure": None,
                      "error": f"{type(result).__name__}: {' '.join(str(result).split())}"}
        rows[index] = {"layout": index, "draws": draws[index], "obstacles": poses[index],
                       **result}
        if progress is not None:
            progress(rows[index])
    ordered = [rows[k] for k in sorted(rows)]
    rate = sum(1 for r in ordered if r["success"]) / len(ordered)
    summary = {"layouts": n, "seed": seed, "success_rate": rate, "rows": ordered}
    write_json_atomic(out / "layouts.json", summary)
    keys = ["layout", "success", "failure", "error", "path_length_m", "path_clearance_min_m",
            "door_angle_final_deg", "fell", "sim_time_s", "wall_time_s", "draws", "obstacles"]
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
    writer.writeheader()
    for r in ordered:
        writer.writerow({k: (json.dumps(r.get(k)) if k == "obstacles" else r.get(k))
                         for k in keys})
    write_text_atomic(out / "layouts.csv", buf.getvalue())
    return summary

