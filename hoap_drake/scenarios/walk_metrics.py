"""Metrics and plots of walk scenarios, from the diagram's logged outputs.

Metrics (SI), besides the posture metrics:
- ``steps_planned``; ``steps_due``: the steps whose touch-down (plus half a double support)
  falls inside the logged run (all of them unless the run was cut short); ``steps_taken``: of
  those, the steps whose swing foot is in contact (more than 5 % of m g) half a double support
  after its touch-down, wherever it landed; ``footsteps_within_10mm``: of those, the ones within
  10 mm and 0.05 rad of their footstep (the walk's success needs all of them);
- ``planned_distance_m``, ``distance_m``, ``distance_ratio``: travel of the midpoint of the
  soles from start to end, planned and measured (projected on the planned travel);
- ``fraction_cop_inside``: the fraction of logged samples, after t = 0, whose CoP lies inside
  the support polygon of the loaded soles (the CoP margin is ``cop_margin_min_m``);
- ``heading_drift_rad``: final pelvis yaw minus the planned final pelvis yaw;
- ``com_tracking_max_error_m``: the largest horizontal distance between the planned and the
  simulated COM;
- ``zmp_model_max_error_m``: the cart-table model ZMP against the ZMP reference;
- ``feedforward_peak_torque_ratio``: per joint, the largest inverse-dynamics torque of the plan
  over the manual's peak (the thesis' check of fig. 2.13 / 2.14), with its maximum and joint;
- ``zmp_planner_comparison``: on the walk's own ZMP reference, our preview COM against Drake's
  `ZmpPlanner` (an independent closed-form LQR with acceleration input, at the same R): the
  largest COM difference, each method's largest model-ZMP tracking error, and their peak COM
  accelerations and jerks (`planner_comparison`).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from hoap_drake.io import save_figure_atomic  # noqa: E402
from hoap_drake.robot.hoap3 import BASE_BODY, SOLE_FRAMES  # noqa: E402
from hoap_drake.robot.joints import joint  # noqa: E402
from hoap_drake.scenarios.metrics import GRAVITY, robot_mass  # noqa: E402
from hoap_drake.walking.drake_reference import drake_zmp_planner_com  # noqa: E402
from hoap_drake.walking.support import phase_support_polygon  # noqa: E402
from hoap_drake.walking.preview import preview_com  # noqa: E402

STEP_POSITION_TOLERANCE = 0.010
STEP_YAW_TOLERANCE = 0.05
CONTACT_LOAD_FRACTION = 0.05


def _yaw(R: np.ndarray) -> float:
    return float(np.arctan2(R[1, 0], R[0, 0]))


def _kinematics(handles, logs):
    """Per logged sample: sole poses (xy, yaw) by side, the base yaw and the COM."""
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    frames = {s: plant.GetFrameByName(n, model) for s, n in SOLE_FRAMES.items()}
    base = plant.GetBodyByName(BASE_BODY, model)
    n = len(logs["t"])
    soles = {s: np.empty((n, 3)) for s in frames}
    base_yaw = np.empty(n)
    com = np.empty((n, 3))
    for k, x in enumerate(logs["state"]):
        plant.SetPositionsAndVelocities(context, x)
        for s, f in frames.items():
            X = f.CalcPoseInWorld(context)
            soles[s][k] = (*X.translation()[:2], _yaw(X.rotation().matrix()))
        base_yaw[k] = _yaw(plant.EvalBodyPoseInWorld(context, base).rotation().matrix())
        com[k] = plant.CalcCenterOfMassPositionInWorld(context, [model])
    return soles, np.unwrap(base_yaw), com


def planner_comparison(t_ref, zmp_ref, zc: float, config) -> dict:
    """Our preview COM against Drake's ZmpPlanner on one ZMP reference (same zc and R)."""
    ours = preview_com(zmp_ref, zc, config.T, config.preview_samples, Qe=config.Qe, R=config.R)
    drake = drake_zmp_planner_com(t_ref, zmp_ref, zc, Qy=config.Qe, R=config.R)

    def peak(a):
        return float(np.max(np.abs(a)))

    return {
        "com_max_diff_m": float(np.max(np.hypot(*(ours.com - drake.com).T))),
        "preview_zmp_max_error_m": float(np.max(np.hypot(*(ours.zmp - zmp_ref).T))),
        "drake_zmp_max_error_m": float(np.max(np.hypot(*(drake.zmp - zmp_ref).T))),
        "preview_peak_com_acc_m_s2": peak(ours.com_acc),
        "drake_peak_com_acc_m_s2": peak(drake.com_acc),
        "preview_peak_jerk_m_s3": peak(ours.jerk),
        "drake_peak_jerk_m_s3": peak(drake.jerk),
    }


def walk_metrics(handles, stack, logs: dict) -> dict:
    """The walk metrics of the module docstring."""
    w = stack
    plan = w.plan
    t = logs["t"]
    soles, base_yaw, com = _kinematics(handles, logs)
    mg = robot_mass(handles) * GRAVITY
    forces = logs["foot_normal_forces"]
    side_index = {"R": 0, "L": 1}

    due = taken = within = 0
    ds = plan.gait.double_support_time
    for ph in plan.phases():
        if ph.kind != "single" or ph.swing_to is None:
            continue
        k = int(np.searchsorted(t, ph.t1 + ds / 2))
        if k >= len(t):
            continue
        s = ph.swing
        target = ph.swing_to
        p = soles[s][k]
        close = (np.hypot(p[0] - target.x, p[1] - target.y) < STEP_POSITION_TOLERANCE
                 and abs(np.angle(np.exp(1j * (p[2] - target.yaw)))) < STEP_YAW_TOLERANCE)
        loaded = forces[k, side_index[s]] > CONTACT_LOAD_FRACTION * mg
        due += 1
        taken += int(loaded)
        within += int(close and loaded)

    start = 0.5 * (np.array([plan.steps[0].x, plan.steps[0].y])
                   + np.array([plan.steps[1].x, plan.steps[1].y]))
    end_feet = plan.final_feet()
    end = 0.5 * (np.array([end_feet[0].x, end_feet[0].y]) + np.array([end_feet[1].x, end_feet[1].y]))
    planned = end - start
    planned_distance = float(np.linalg.norm(planned))
    mid0 = 0.5 * (soles["R"][0, :2] + soles["L"][0, :2])
    mid1 = 0.5 * (soles["R"][-1, :2] + soles["L"][-1, :2])
    direction = planned / planned_distance if planned_distance > 0 else np.zeros(2)
    distance = float(np.dot(mid1 - mid0, direction)) if planned_distance > 0 else 0.0
    final_yaw = np.angle(np.exp(1j * 0.5 * (end_feet[0].yaw + end_feet[1].yaw)))
    drift = float(np.angle(np.exp(1j * (base_yaw[-1] - final_yaw))))

    margin = logs["support_margin"][:, 0]
    after = t > 2 * handles.plant.time_step()
    inside = float(np.mean(margin[after] > 0.0)) if after.any() else None

    # The planner's outputs describe the next sample (ZmpPreviewPlanner): compare with the
    # simulated COM one planner period later.
    com_plan = logs["com_state"][:, 0:2]
    lag = int(round(w.T / (t[1] - t[0]))) if len(t) > 1 else 0
    com_err = np.hypot(*(com_plan[: len(t) - lag] - com[lag:, :2]).T)
    zmp_err = np.hypot(*(logs["zmp_planned"] - logs["zmp_reference"]).T)
    tau_ff = logs["feedforward_torque"]
    ff = {n: float(np.max(np.abs(tau_ff[:, k])) / joint(n).torque_peak)
          for k, n in enumerate(handles.joint_names)}
    worst = max(ff, key=ff.get)
    return {
        "steps_planned": plan.n_steps,
        "steps_due": due,
        "steps_taken": taken,
        "footsteps_within_10mm": within,
        "planned_distance_m": planned_distance,
        "distance_m": distance,
        "distance_ratio": distance / planned_distance if planned_distance > 0 else None,
        "fraction_cop_inside": inside,
        "heading_drift_rad": drift,
        "com_height_m": stack.zc,
        "com_tracking_max_error_m": float(np.max(com_err)),
        "zmp_model_max_error_m": float(np.max(zmp_err)),
        "feedforward_peak_torque_ratio": ff,
        "feedforward_peak_torque_ratio_max": ff[worst],
        "feedforward_peak_torque_ratio_max_joint": worst,
        "zmp_planner_comparison": planner_comparison(w.t_ref, w.zmp_ref, w.zc, w.config),
    }


#: A walk succeeds when it does not fall, takes every step and travels this much of the plan.
MIN_DISTANCE_RATIO = 0.9


def walk_failure(metrics: dict) -> str | None:
    """Why a walk that did not fall still failed, or None."""
    if metrics["footsteps_within_10mm"] < metrics["steps_planned"]:
        return (f"{metrics['footsteps_within_10mm']} of {metrics['steps_planned']} footsteps "
                f"landed within {STEP_POSITION_TOLERANCE * 1e3:.0f} mm and "
                f"{STEP_YAW_TOLERANCE} rad of their target ({metrics['steps_taken']} steps "
                "taken)")
    ratio = metrics["distance_ratio"]
    if ratio is not None and ratio < MIN_DISTANCE_RATIO:
        return f"travelled {ratio:.0%} of the planned distance (less than {MIN_DISTANCE_RATIO:.0%})"
    return None


def walk_plots(handles, stack, logs: dict, plots_dir: Path) -> list[Path]:
    """Fig. 2.10 (COM and ZMP against the support limits), a top view, leg torques (fig. 2.13,
    2.14)."""
    w = stack
    plan = w.plan
    plots_dir = Path(plots_dir)
    paths = []
    phases = plan.phases()

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for axis, ax in enumerate(axes):
        for ph in phases:
            poly = phase_support_polygon(ph)
            ax.fill_between([ph.t0, ph.t1], poly[:, axis].min() * 1e3, poly[:, axis].max() * 1e3,
                            color="0.85", lw=0)
        ax.plot(w.t_ref, w.zmp_ref[:, axis] * 1e3, "k--", lw=1, label="ZMP reference")
        ax.plot(logs["t"], logs["zmp_planned"][:, axis] * 1e3, "C1", lw=1, label="planned ZMP")
        ax.plot(logs["t"], logs["com_state"][:, axis] * 1e3, "C0", lw=1.5, label="planned COM")
        ax.plot(logs["t"], logs["cop_W"][:, axis] * 1e3, "C2", lw=0.6, alpha=0.8,
                label="CoP (contact)")
        ax.set_ylabel(f"{'xy'[axis]} (mm)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=7)
    axes[1].set_xlabel("time (s)")
    fig.suptitle("COM and ZMP (fig. 2.10); grey: extent of the support polygon")
    paths.append(save_figure_atomic(fig, plots_dir / "com_zmp.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 5))
    # Footsteps coloured by their order (time), right solid, left dashed; the CoP as dots
    # coloured by time on the same scale: a long walk's overlapping soles stay readable.
    cmap = plt.get_cmap("viridis")
    n = max(len(plan.steps) - 1, 1)
    for k, step in enumerate(plan.steps):
        ax.add_patch(Polygon(step.corners() * 1e3, closed=True, fill=False,
                             ec=cmap(k / n), lw=1.0, ls="-" if step.side == "R" else "--"))
    soles, _, com = _kinematics(handles, logs)
    ax.plot(logs["com_state"][:, 0] * 1e3, logs["com_state"][:, 1] * 1e3, "C3", lw=1.5,
            label="planned COM")
    ax.plot(com[:, 0] * 1e3, com[:, 1] * 1e3, "k:", lw=1, label="simulated COM")
    t = logs["t"]
    cop = logs["cop_W"]
    every = max(1, len(t) // 600)
    ax.scatter(cop[::every, 0] * 1e3, cop[::every, 1] * 1e3, c=t[::every] / max(t[-1], 1e-9),
               cmap=cmap, vmin=0, vmax=1, s=2, lw=0, label="CoP (coloured by time)")
    ax.plot([], [], "-", color="0.3", label="right footstep")
    ax.plot([], [], "--", color="0.3", label="left footstep")
    bar = fig.colorbar(plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, t[-1])), ax=ax,
                       fraction=0.03, pad=0.02)
    bar.set_label("time (s); footsteps by their order")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.legend(loc="best", fontsize=7, markerscale=4)
    ax.set_title(f"footsteps ({len(plan.steps)}, coloured by order), COM and CoP")
    paths.append(save_figure_atomic(fig, plots_dir / "footsteps.png"))
    plt.close(fig)

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    t = logs["t"]
    for ax, side in zip(axes, ("R", "L")):
        for ph in phases:
            if ph.kind == "single" and ph.swing == side:
                ax.axvspan(ph.t0, ph.t1, color="0.9", lw=0)
        limits = {}
        for c, k in enumerate((3, 4, 5)):
            name = f"{side}LEG_JOINT{k}"
            i = handles.joint_names.index(name)
            ax.plot(t, logs["feedforward_torque"][:, i], color=f"C{c}", lw=1,
                    label=f"{name} (plan)")
            ax.plot(t, logs["net_actuation"][:, i], color=f"C{c}", ls=":", lw=0.8,
                    label=f"{name} (sim)")
            limits.setdefault(joint(name).torque_peak, []).append(f"JOINT{k}")
        for peak, names in sorted(limits.items()):
            line = ax.axhline(peak, color="r", lw=0.8, ls="-" if peak == max(limits) else "-.",
                              label=f"peak torque +/- {peak:g} N m ({', '.join(names)})")
            ax.axhline(-peak, color=line.get_color(), lw=0.8, ls=line.get_linestyle())
        ax.set_ylabel("torque (N m)")
        ax.set_title(f"{'right' if side == 'R' else 'left'} leg; grey: swinging (fig. 2.13), "
                     "white: supporting (fig. 2.14)", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=3, loc="upper left")
    axes[1].set_xlabel("time (s)")
    fig.suptitle("leg torques: planned (inverse dynamics) and simulated, against the manual's "
                 "peaks")
    paths.append(save_figure_atomic(fig, plots_dir / "leg_torques.png"))
    plt.close(fig)
    return paths
