"""Thesis 2.1's worked example (fig. 2.17-2.20): both hands trace circles; inverse and forward
dynamics of it.

`hoap-drake dynamics --out DIR` writes ``plots/arm_torques.png`` (fig. 2.19),
``plots/forward_dynamics.png`` (fig. 2.20) and ``summary.json``.

Derivations and findings: docs/chapter2.md#dynamics-demo
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hoap_drake.io import save_figure_atomic, write_json_atomic  # noqa: E402
from hoap_drake.robot.dynamics import (  # noqa: E402
    MakeHoap3DynamicsPlant,
    compare_forward_dynamics,
    inverse_dynamics,
    plot_forward_dynamics_comparison,
)
from hoap_drake.robot.hoap3 import posture  # noqa: E402


def arm_circle_trajectory(t: np.ndarray, *, amplitude: float = 0.35, period: float = 2.0,
                          pitch_centre: float = math.radians(45.0),
                          roll_centre: float = math.radians(25.0)):
    """Shoulder pitch and roll of both arms on a circle in joint space, with two derivatives.

    Returns a dict joint name -> (q, qd, qdd), each (N,) (rad, rad/s, rad/s^2). The left arm's
    roll is the mirror of the right's (the manual's roll ranges are mirrored).
    """
    w = 2 * math.pi / period
    s, c = np.sin(w * t), np.cos(w * t)
    pitch = (pitch_centre + amplitude * s, amplitude * w * c, -amplitude * w * w * s)
    roll = (roll_centre + amplitude * c, -amplitude * w * s, -amplitude * w * w * c)
    neg = tuple(-x for x in roll)
    return {"RARM_JOINT1": pitch, "LARM_JOINT1": pitch, "LARM_JOINT2": roll, "RARM_JOINT2": neg}


def run_dynamics_demo(out_dir: Path, *, duration: float = 4.0, rate: float = 100.0) -> dict:
    """Runs the worked example and writes its figures and summary into `out_dir`."""
    plant, model = MakeHoap3DynamicsPlant(weld_base=True)
    t = np.arange(0.0, duration + 1e-12, 1.0 / rate)
    arms = arm_circle_trajectory(t)
    base = posture("standing")
    names = list(plant.GetPositionNames(model, add_model_instance_prefix=False))
    q = np.zeros((len(t), plant.num_positions()))
    v = np.zeros((len(t), plant.num_velocities()))
    vdot = np.zeros_like(v)
    for k, name in enumerate(names):
        joint = name.removesuffix("_q")
        if joint in arms:
            q[:, k], v[:, k], vdot[:, k] = arms[joint]
        else:
            q[:, k] = base[joint]
    tau = inverse_dynamics(plant, None, t, q, v, vdot)
    result = compare_forward_dynamics(plant, q, v, tau, t=t, vdot_reference=vdot)
    out_dir = Path(out_dir)
    plots = [plot_forward_dynamics_comparison(result, out_dir / "plots" / "forward_dynamics.png")]

    fig, ax = plt.subplots(figsize=(7, 4))
    for k, name in enumerate(names):
        joint = name.removesuffix("_q")
        if joint.startswith(("RARM", "LARM")) and joint[-1] in "1234":
            ax.plot(t, tau[:, k], label=joint)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("joint torque (N m)")
    ax.set_title("inverse dynamics of the arm circles (RNEA)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    plots.append(save_figure_atomic(fig, out_dir / "plots" / "arm_torques.png"))
    plt.close(fig)

    summary = {
        "duration_s": duration,
        "samples": len(t),
        "crba_aba_max_abs_diff": result["max_abs_diff"],
        "crba_aba_max_rel_diff": result["max_rel_diff"],
        "crba_max_abs_error_vs_reference": result["max_abs_error_crba"],
        "aba_max_abs_error_vs_reference": result["max_abs_error_aba"],
        "peak_arm_torque_n_m": {
            name.removesuffix("_q"): float(np.max(np.abs(tau[:, k])))
            for k, name in enumerate(names) if name.startswith(("RARM", "LARM"))
        },
        "plots": [str(p.relative_to(out_dir)) for p in plots],
    }
    write_json_atomic(out_dir / "summary.json", summary)
    return summary
