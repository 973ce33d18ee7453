"""Thesis fig. 2.18-2.20 on the simulated dance.

From the run's logs (positions, velocities and the plant's accelerations, subsampled):
fig. 2.18 the arm joints' angles (``dance_arm_angles.png``); fig. 2.19 the joint torques the
motion needs by RNEA (`hoap_drake.robot.dynamics.inverse_dynamics` on the contact-free floating
plant: the base's six entries stand for the contact wrench), with the simulated actuation for
comparison (``dance_arm_torques.png``); fig. 2.20 the accelerations that those torques give by
CRBA and by ABA against the simulated ones (``dance_forward_dynamics.png``).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hoap_drake.errors import SimulationError  # noqa: E402
from hoap_drake.io import save_figure_atomic  # noqa: E402
from hoap_drake.robot.hoap3 import BASE_BODY  # noqa: E402
from hoap_drake.robot.dynamics import (  # noqa: E402
    MakeHoap3DynamicsPlant, compare_forward_dynamics, inverse_dynamics,
    plot_forward_dynamics_comparison)

#: Every this many logged samples go into the dynamics figures.
SUBSAMPLE = 5


def dance_dynamics(handles, logs: dict) -> dict:
    """RNEA torques and the CRBA / ABA comparison along the logged dance (module docstring)."""
    plant_s, model_s = handles.plant, handles.model
    plant, model = MakeHoap3DynamicsPlant()
    if list(plant.GetVelocityNames(model, add_model_instance_prefix=False)) != list(
            plant_s.GetVelocityNames(model_s, add_model_instance_prefix=False)):
        raise SimulationError("dance figures: the station's robot and the dynamics plant "
                              "order their velocities differently")
    ctx = plant_s.CreateDefaultContext()
    rows = range(0, len(logs["t"]), SUBSAMPLE)
    q, v, a = [], [], []
    for k in rows:
        plant_s.SetPositionsAndVelocities(ctx, logs["state"][k])
        q.append(plant_s.GetPositions(ctx, model_s))
        v.append(plant_s.GetVelocities(ctx, model_s))
        a.append(plant_s.GetVelocitiesFromArray(model_s, logs["generalized_acceleration"][k]))
    t = logs["t"][list(rows)]
    q, v, a = np.array(q), np.array(v), np.array(a)
    # The discrete plant's base quaternion drifts from unit norm by ~1e-6; the dynamics
    # routines want it exact.
    b = plant.GetBodyByName(BASE_BODY, model).floating_positions_start()
    q[:, b:b + 4] /= np.linalg.norm(q[:, b:b + 4], axis=1, keepdims=True)
    tau = inverse_dynamics(plant, model, t, q, v, a)
    result = compare_forward_dynamics(plant, q, v, tau, t=t, vdot_reference=a)
    result["tau_rnea"] = tau
    result["samples"] = rows
    return result


def dance_figures(handles, logs: dict, plots_dir: Path) -> list[Path]:
    """The three figures of the module docstring; returns their paths."""
    plots_dir = Path(plots_dir)
    names = list(handles.joint_names)
    t = logs["t"]
    q = logs["robot_positions"] if "robot_positions" in logs else None
    out = []
    arms = [n for n in names if ("ARM_JOINT" in n and n[-1] in "1234")]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    plant, model = handles.plant, handles.model
    idx = {n: plant.GetJointByName(n, model).position_start() for n in arms}
    if q is None:
        ctx = plant.CreateDefaultContext()
        q = []
        for x in logs["state"]:
            plant.SetPositionsAndVelocities(ctx, x)
            q.append(plant.GetPositions(ctx, model))
        q = np.array(q)
    for ax, side, title in ((axes[0], "L", "(a) left arm"), (axes[1], "R", "(b) right arm")):
        for n in arms:
            if n.startswith(side):
                ax.plot(t, np.degrees(q[:, idx[n]]), label=n)
        ax.set_title(title)
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("joint angle (deg)")
    fig.suptitle("fig. 2.18 on the dance: arm joint angles (simulated)")
    out.append(save_figure_atomic(fig, plots_dir / "dance_arm_angles.png"))
    plt.close(fig)

    dyn = logs.pop("_dance_dynamics", None) or dance_dynamics(handles, logs)
    vel_names = [n.removesuffix("_w") for n in dyn["velocity_names"]]
    tau = dyn["tau_rnea"]
    ts = dyn["t"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    act = logs["net_actuation"][list(dyn["samples"])]
    for ax, side, title in ((axes[0], "L", "(a) left arm"), (axes[1], "R", "(b) right arm")):
        for n in arms:
            if not n.startswith(side):
                continue
            j = [i for i, m in enumerate(vel_names) if m.endswith(n)]
            line, = ax.plot(ts, tau[:, j[0]], label=f"{n} RNEA")
            ax.plot(ts, act[:, names.index(n)], ":", color=line.get_color(), alpha=0.7)
        ax.set_title(title + " (dotted: simulated actuation)")
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("joint torque (N m)")
    fig.suptitle("fig. 2.19 on the dance: arm torques by RNEA")
    out.append(save_figure_atomic(fig, plots_dir / "dance_arm_torques.png"))
    plt.close(fig)
    out.append(plot_forward_dynamics_comparison(dyn, plots_dir / "dance_forward_dynamics.png"))
    return out
