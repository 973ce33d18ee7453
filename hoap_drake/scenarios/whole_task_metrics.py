"""The whole task's metrics and plots (the list is in `whole_task`'s docstring).

Each skill's own metrics and plots are those of its scenario, on the logs of its time window:
the stand-up's (`stand_up.standup_metrics`) from the start to the end of its blend, the walk's
(`walk_metrics`) from the walk's first step time on (before it the robot is seated: its CoP is
on the chair), the door's (`door_metrics`) over its timeline. Plots: ``whole_task_top_view``
(true and perceived obstacles, the COM path, the footsteps, the simulated COM, the door),
``whole_task_timeline`` (the skills over time, with the trunk height and the door angle), and
the skills' own.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from hoap_drake.io import save_figure_atomic  # noqa: E402
from hoap_drake.scenarios.metrics import trunk_heights  # noqa: E402

__all__ = ["whole_task_metrics", "whole_task_failure", "whole_task_plots", "window"]


def window(logs: dict, t0: float, t1: float = math.inf) -> dict:
    """The logs' samples with t0 <= t <= t1 (per-sample arrays cut, the rest kept)."""
    t = logs["t"]
    keep = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    return {k: (v[keep] if isinstance(v, np.ndarray) and v.ndim >= 1 and len(v) == len(t)
                and k != "joint_names" else v) for k, v in logs.items()}


def _skill_rows(handles, logs) -> list[dict]:
    h = handles.task
    t = logs["t"]
    index = logs["skill"][:, 0]
    failure = handles.monitor.failure
    rows = []
    for i, s in enumerate(h.schedule):
        started, done = bool(np.any(index >= i)), bool(np.any(index > i))
        row = {"name": s.label, "success": done,
               "t_start_s": float(t[np.argmax(index >= i)]) if started else None,
               "t_end_s": float(t[np.argmax(index > i)]) if done else None,
               "t_planned_end_s": s.t_end, "failure": None}
        if not done:
            row["failure"] = ((failure or f"the run ended at t = {t[-1]:.2f} s, before the "
                               f"skill's planned end ({s.t_end:.2f} s)")
                              if started else "not started")
            if started and failure and not failure.startswith(s.label):
                row["failure"] = f"{s.label}: {failure}"
        rows.append(row)
    return rows


def _true_clearance(handles) -> tuple[float | None, float | None]:
    """The COM path's least distance to the true obstacles but the chair, and to the chair."""
    from hoap_drake.environment import Environment, Plane
    from hoap_drake.planning.com_path import free_space, path_clearance

    h = handles.task
    p = h.prepared
    if p.path is None:
        return None, None
    env = p.perception.environment
    name = _chair_name(handles)
    others = [o for o in p.perception.truth if o.id != name]
    chairs = [o for o in p.perception.truth if o.id == name]
    flat = Plane(np.array([0.0, 0.0, 1.0]), 0.0)

    def clearance(boxes):
        if not boxes:
            return None
        space = free_space(Environment(flat, tuple(boxes), env.bounds), 1e-9, 0.0)
        return float(path_clearance(space, p.path))

    return clearance(others), clearance(chairs)


def _chair_name(handles) -> str:
    return handles.task.order_plan.skills[0].arguments.get("chair", "chair")


def whole_task_metrics(handles, logs: dict) -> dict:
    from hoap_drake.scenarios.door_metrics import door_metrics
    from hoap_drake.scenarios.stand_up import standup_metrics
    from hoap_drake.scenarios.walk_metrics import walk_metrics

    h = handles.task
    p = h.prepared
    rows = _skill_rows(handles, logs)
    fall = handles.monitor.failure
    out = {
        "task_success": bool(rows and all(r["success"] for r in rows)) and fall is None,
        "order": p.plan.order,
        "plan": [s.to_dict() for s in p.plan.skills],
        "skills": rows,
        "fell": fall is not None and fall.startswith("fell"),
        "perception": p.perception.stats,
        "prepare_wall_s": dict(p.timings),
    }
    monitor = next((m for m in h.monitors if hasattr(m, "wall_times")), None)
    if monitor is not None:
        import time

        walls = monitor.wall_times(time.perf_counter())
        for row, wall in zip(rows, walls):
            row["wall_s"] = wall
    out["skills_planned"] = len(rows)
    out["skills_succeeded"] = sum(1 for r in rows if r["success"])
    su_end = h.schedule[0].t_end
    out["stand_up"] = standup_metrics(handles, window(logs, 0.0, su_end))
    out["stood_up"] = out["stand_up"]["stood_up"]
    out["seat_off_time_s"] = out["stand_up"]["seat_off_time_s"]
    if p.path is not None:
        clearance, chair = _true_clearance(handles)
        out.update({
            "path_length_m": float(np.linalg.norm(np.diff(p.path, axis=0), axis=1).sum()),
            "path_clearance_min_m": clearance,
            "chair_clearance_start_m": chair,
            "path_clearance_required_m": p.path_stats["robot_radius_m"] + p.path_stats["margin_m"],
            **{k: v for k, v in p.path_stats.items() if k.startswith("rrt")},
        })
        walk = window(logs, p.t_walk_start)
        out["walk"] = walk_metrics(handles, h.stack, walk) if len(walk["t"]) > 1 else None
    if h.timeline is not None:
        door = window(logs, h.timeline.approach)
        # A run that ended (fell, was cut short) before the door has no door metrics.
        out["door"] = door_metrics(handles, door) if len(door["t"]) > 1 else None
        for key in ("door_angle_max_deg", "door_angle_final_deg", "door_pass_angle_deg"):
            out[key] = out["door"][key] if out["door"] else None
    return out


def whole_task_failure(metrics: dict) -> str | None:
    for row in metrics["skills"]:
        if not row["success"]:
            return row["failure"]
    door = metrics.get("door")
    if door:
        from hoap_drake.scenarios.door_metrics import door_failure

        why = door_failure(door)
        if why:
            return f"open_door: {why}"
    return None


def _footprint(o) -> np.ndarray:
    return np.asarray(o.footprint())


def whole_task_plots(handles, logs: dict, plots_dir) -> list[Path]:
    from hoap_drake.scenarios.door_metrics import door_plots
    from hoap_drake.scenarios.stand_up import standup_plots
    from hoap_drake.scenarios.walk_metrics import walk_plots

    h = handles.task
    p = h.prepared
    plots_dir = Path(plots_dir)
    paths = [_top_view(handles, logs, plots_dir), _timeline(handles, logs, plots_dir)]
    paths += standup_plots(handles, window(logs, 0.0, h.schedule[0].t_end), plots_dir)
    walk = window(logs, p.t_walk_start)
    if p.path is not None and len(walk["t"]) > 1:
        paths += walk_plots(handles, h.stack, walk, plots_dir)
    door = window(logs, h.timeline.approach) if h.timeline is not None else None
    if door is not None and len(door["t"]) > 1:
        paths += door_plots(handles, door, plots_dir)
    return paths


def _top_view(handles, logs, plots_dir: Path) -> Path:
    from hoap_drake.meshcat_draw import footprint_corners
    from hoap_drake.robot.urdf import SOLE_HEEL, SOLE_LENGTH, SOLE_TOE, SOLE_WIDTH

    h = handles.task
    p = h.prepared
    fig, ax = plt.subplots(figsize=(7, 7))
    for i, o in enumerate(p.perception.truth):
        ax.add_patch(Polygon(_footprint(o), closed=True, fc="0.6", ec="0.3", alpha=0.6,
                             label="true obstacles" if i == 0 else None))
        ax.text(*np.asarray(o.center)[:2], o.id, fontsize=7, ha="center")
    for i, o in enumerate(p.perception.environment.obstacles):
        ax.add_patch(Polygon(_footprint(o), closed=True, fill=False, ec="C3", lw=1.2,
                             label="perceived boxes" if i == 0 else None))
    if p.path is not None:
        ax.plot(p.path[:, 0], p.path[:, 1], "C0-", lw=1.5, label="COM path (RRT-Connect)")
    if h.sequence is not None:
        for k, f in enumerate(h.sequence.steps):
            c = footprint_corners(f.x, f.y, f.yaw, SOLE_LENGTH, SOLE_WIDTH,
                                  centre_ahead=0.5 * (SOLE_TOE - SOLE_HEEL))
            ax.add_patch(Polygon(c, closed=True, fill=False,
                                 ec="C2" if f.side == "L" else "C1", lw=0.5, alpha=0.7))
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    com = np.empty((len(logs["t"]), 2))
    for k, x in enumerate(logs["state"]):
        plant.SetPositionsAndVelocities(context, x)
        com[k] = plant.CalcCenterOfMassPositionInWorld(context, [model])[:2]
    ax.plot(com[:, 0], com[:, 1], "k-", lw=0.8, label="simulated COM")
    if h.hinge is not None:
        alpha = logs["door_state"][-1, 0]
        ax.plot([0, 0.45 * math.cos(alpha)], [0, 0.45 * math.sin(alpha)], "C4-", lw=2,
                label=f"door at the end ({math.degrees(alpha):.0f} deg)")
    b = p.perception.environment.bounds
    if b is not None:
        ax.plot([b[0], b[1], b[1], b[0], b[0]], [b[2], b[2], b[3], b[3], b[2]], "k:", lw=0.8,
                label="room (perceived bounds)")
    ax.plot([], [], "C1-", lw=0.5, label="right footsteps")
    ax.plot([], [], "C2-", lw=0.5, label="left footsteps")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, door frame)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"whole task: {p.plan.order!r}")
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(True, alpha=0.3)
    path = save_figure_atomic(fig, plots_dir / "whole_task_top_view.png")
    plt.close(fig)
    return path


def _timeline(handles, logs, plots_dir: Path) -> Path:
    h = handles.task
    t = logs["t"]
    rows = _skill_rows(handles, logs)
    fig, axes = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True,
                             gridspec_kw={"height_ratios": [1, 2]})
    ax = axes[0]
    for i, r in enumerate(rows):
        t0 = r["t_start_s"]
        if t0 is None:
            continue
        t1 = r["t_end_s"] if r["t_end_s"] is not None else t[-1]
        ax.barh(0, t1 - t0, left=t0, color="C2" if r["success"] else "C3", ec="k")
        ax.text(0.5 * (t0 + t1), 0, r["name"], ha="center", va="center", fontsize=8)
    ax.set_yticks([])
    ax.set_title("skills over time (green: ended well, red: failed)")
    ax = axes[1]
    ax.plot(t, trunk_heights(handles, logs["state"]), label="trunk height (m)")
    if h.hinge is not None:
        ax2 = ax.twinx()
        ax2.plot(t, np.degrees(logs["door_state"][:, 0]), "C4", label="door angle (deg)")
        ax2.set_ylabel("door angle (deg)")
        ax2.legend(loc="lower right", fontsize=7)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("trunk height (m)")
    ax.legend(loc="lower left", fontsize=7)
    ax.grid(True, alpha=0.3)
    path = save_figure_atomic(fig, plots_dir / "whole_task_timeline.png")
    plt.close(fig)
    return path
