"""Logs, metrics and plots of posture scenarios, computed from the diagram's logged outputs.

Metrics of `standing` and `sway` (all SI):
- ``torso_height_drift_m``: largest |z(t) - z(0)| of the trunk frame (on the waist axis);
- ``normal_force_ratio``: mean vertical floor force over m g after the settling time, and
  ``normal_force_ratio_max_error``: its largest deviation from 1 after settling;
- ``cop_margin_min_m``: the smallest signed distance of the centre of pressure to the edges of the
  support polygon (positive inside) after the first step;
- ``peak_torque_ratio``: per joint, the largest |tau| over the manual's peak torque, and
  ``peak_torque_ratio_max`` with the joint that reaches it;
- ``zmp_cop_max_diff_m``, ``zmp_cop_rms_diff_m``: the multibody ZMP (thesis eq. 2.55-2.56,
  from the logged state and accelerations) against the centre of pressure from contact results,
  after the settling time;
- ``total_mass_kg``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hoap_drake.io import save_figure_atomic  # noqa: E402
from hoap_drake.robot.hoap3 import TRUNK_BODY  # noqa: E402
from hoap_drake.robot.joints import joint  # noqa: E402
from hoap_drake.robot.zmp import multibody_zmp  # noqa: E402

#: Samples before this time are left out of the force and CoP metrics (the sampled contact
#: results read zero until the first step, and the PD settles the initial sag), s.
SETTLING_TIME = 0.5
GRAVITY = 9.81


def collect_logs(handles, root_context) -> dict[str, np.ndarray]:
    """The loggers' data as arrays keyed by signal name, plus `t` and `joint_names`."""
    out: dict[str, np.ndarray] = {}
    t = None
    for name, logger in handles.loggers.items():
        log = logger.FindLog(root_context)
        if t is None:
            t = log.sample_times().copy()
        out[name] = log.data().T.copy()
    out["t"] = t
    out["joint_names"] = np.array(handles.joint_names)
    return out


def trunk_heights(handles, state: np.ndarray) -> np.ndarray:
    """Height of the trunk frame for each logged plant state."""
    plant = handles.plant
    context = plant.CreateDefaultContext()
    trunk = plant.GetBodyByName(TRUNK_BODY, handles.model)
    z = np.empty(len(state))
    for k, x in enumerate(state):
        plant.SetPositionsAndVelocities(context, x)
        z[k] = plant.EvalBodyPoseInWorld(context, trunk).translation()[2]
    return z


def robot_mass(handles) -> float:
    plant = handles.plant
    return float(sum(plant.get_body(b).default_mass()
                     for b in plant.GetBodyIndices(handles.model)))


def zmp_log(handles, logs: dict) -> np.ndarray:
    """The multibody ZMP of the robot for each logged sample, N x 2 (NaN where undefined)."""
    plant = handles.plant
    context = plant.CreateDefaultContext()
    out = np.empty((len(logs["t"]), 2))
    for k, (x, vdot) in enumerate(zip(logs["state"], logs["generalized_acceleration"])):
        plant.SetPositionsAndVelocities(context, x)
        out[k] = multibody_zmp(plant, context, vdot, model=handles.model, undefined="nan")
    return out


def posture_metrics(handles, logs: dict) -> dict:
    """The metrics of the module docstring (adds ``zmp_W`` to `logs`)."""
    t = logs["t"]
    logs["zmp_W"] = zmp_log(handles, logs)
    zmp_cop = np.linalg.norm(logs["zmp_W"] - logs["cop_W"], axis=1)
    z = trunk_heights(handles, logs["state"])
    mass = robot_mass(handles)
    settled = t >= SETTLING_TIME
    stepped = t > 2 * handles.plant.time_step()
    fz = logs["normal_force"][:, 0]
    margin = logs["support_margin"][:, 0]
    tau = logs["net_actuation"]
    ratios = {name: float(np.max(np.abs(tau[:, k])) / joint(name).torque_peak)
              for k, name in enumerate(handles.joint_names)}
    worst = max(ratios, key=ratios.get)
    mg = mass * GRAVITY
    metrics = {
        "total_mass_kg": mass,
        "torso_height_initial_m": float(z[0]),
        "torso_height_drift_m": float(np.max(np.abs(z - z[0]))),
        "normal_force_ratio": float(np.mean(fz[settled]) / mg) if settled.any() else None,
        "normal_force_ratio_max_error": (float(np.max(np.abs(fz[settled] / mg - 1.0)))
                                         if settled.any() else None),
        "cop_margin_min_m": float(np.nanmin(margin[stepped])) if stepped.any() else None,
        "cop_margin_mean_m": float(np.nanmean(margin[stepped])) if stepped.any() else None,
        "peak_torque_ratio": ratios,
        "peak_torque_ratio_max": ratios[worst],
        "peak_torque_ratio_max_joint": worst,
        "zmp_cop_max_diff_m": float(np.nanmax(zmp_cop[settled])) if settled.any() else None,
        "zmp_cop_rms_diff_m": (float(np.sqrt(np.nanmean(zmp_cop[settled] ** 2)))
                               if settled.any() else None),
    }
    return metrics


def posture_plots(handles, logs: dict, plots_dir: Path) -> list[Path]:
    """Trunk height, floor force, CoP and its margin, peak torque ratios: PNGs in `plots_dir`."""
    t = logs["t"]
    z = trunk_heights(handles, logs["state"])
    mg = robot_mass(handles) * GRAVITY
    paths = []

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    axes[0].plot(t, (z - z[0]) * 1e3)
    axes[0].set_ylabel("trunk height change (mm)")
    axes[1].plot(t, logs["normal_force"][:, 0] / mg, label="total")
    axes[1].plot(t, logs["foot_normal_forces"][:, 0] / mg, label="right foot")
    axes[1].plot(t, logs["foot_normal_forces"][:, 1] / mg, label="left foot")
    axes[1].set_ylabel("floor force / m g")
    axes[1].legend(loc="best", fontsize=8)
    axes[2].plot(t, logs["support_margin"][:, 0] * 1e3)
    axes[2].set_ylabel("CoP margin (mm)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle("HOAP-3 posture: height, floor force, CoP margin")
    paths.append(save_figure_atomic(fig, Path(plots_dir) / "posture.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 5))
    cop = logs["cop_W"]
    every = max(1, len(t) // 800)
    dots = ax.scatter(cop[::every, 0] * 1e3, cop[::every, 1] * 1e3, c=t[::every], s=3, lw=0,
                      cmap="viridis", label="CoP (contact), coloured by time")
    fig.colorbar(dots, ax=ax, fraction=0.04, pad=0.02).set_label("time (s)")
    if "zmp_W" in logs:
        zmp = logs["zmp_W"]
        ax.plot(zmp[:, 0] * 1e3, zmp[:, 1] * 1e3, "-", color="C1", lw=0.5, alpha=0.7,
                label="multibody ZMP")
    _draw_soles(ax, handles, logs["state"][0])
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.legend(loc="best", fontsize=8, markerscale=3)
    ax.set_title("centre of pressure and soles at t = 0")
    paths.append(save_figure_atomic(fig, Path(plots_dir) / "cop.png"))
    plt.close(fig)

    tau = logs["net_actuation"]
    ratios = [np.max(np.abs(tau[:, k])) / joint(n).torque_peak
              for k, n in enumerate(handles.joint_names)]
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.bar(range(len(ratios)), ratios)
    ax.axhline(1.0, color="r", lw=1)
    ax.set_xticks(range(len(ratios)), handles.joint_names, rotation=90, fontsize=7)
    ax.set_ylabel("peak |tau| / manual peak")
    ax.set_title("joint torques against the manual's peaks")
    paths.append(save_figure_atomic(fig, Path(plots_dir) / "torque_ratio.png"))
    plt.close(fig)
    return paths


def _draw_soles(ax, handles, x0):
    from hoap_drake.robot.contact import FOOT_BODIES, sole_corners_F

    plant = handles.plant
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, x0)
    for side, body in FOOT_BODIES.items():
        X = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(body, handles.model))
        c = (X.GetAsMatrix4() @ np.c_[sole_corners_F(side), np.ones(4)].T).T[[0, 1, 3, 2, 0], :2]
        ax.plot(c[:, 0] * 1e3, c[:, 1] * 1e3, "r-" if side == "R" else "b-",
                label=f"{'right' if side == 'R' else 'left'} sole")
