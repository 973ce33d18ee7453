"""The thesis' chapter-3 figures, drawn from a run's own data (matplotlib, no display).

File names say which thesis figure each one redraws: ``fig3_4_identification.png``,
``fig3_5_human_zmp.png``, ``fig3_6_human_torques.png``, ``fig3_7_reward_functions.png``,
``fig3_8_human_rewards.png``, ``fig3_11_rtpm.png``, ``fig3_12_stick_figures.png``,
``fig3_13_robot_zmp.png``, ``fig3_14_robot_torques.png``, ``fig3_15_robot_rewards.png``,
``fig3_17_rtpm_human_robot.png``, ``fig3_18_rtpm_groups.png``. Fig. 3.13 in the thesis
compares the model ZMP with the real robot's; here the model ZMP of the simulated motion is
drawn with that of the commanded spline (the contact simulation, section 6, gives the robot's).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hoap_drake.io import save_figure_atomic
from hoap_drake.learning.demos.chain import chain_points, chain_zmp
from hoap_drake.learning.standup.rewards import RewardRange, gaussian_reward, polynomial_reward

__all__ = [
    "plot_identification",
    "plot_human_zmp",
    "plot_human_torques",
    "plot_reward_functions",
    "plot_human_rewards",
    "plot_rtpm_pair",
    "plot_stick_figures",
    "plot_robot_zmp",
    "plot_robot_torques",
    "plot_robot_rewards",
    "write_learn_figures",
    "write_identification_figure",
    "write_demos_figure",
]

_JOINTS = ("ankle (link 1)", "knee (link 2)", "hip (link 3)")


def plot_identification(result) -> Figure:
    """Fig. 3.4: measured ZMP vs the identified model's and table 3.1's, with the sole."""
    fig = Figure(figsize=(8, 4.2))
    ax = fig.add_subplot()
    ax.plot(result.t, 1000 * result.zmp_measured, "k", lw=1, label="measured (feet sensors)")
    ax.plot(result.t, 1000 * result.zmp_model, "C0",
            label=f"identified model (MAE {1000 * result.zmp_mae_m:.2f} mm)")
    ax.plot(result.t, 1000 * result.zmp_thesis, "C1--",
            label=f"table 3.1 parameters (MAE {1000 * result.thesis_zmp_mae_m:.2f} mm)")
    for y in (-40, 68):
        ax.axhline(y, color="r", ls=":", lw=1)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("sagittal ZMP from the ankle (mm)")
    ax.set_title("HOAP-3 stand-up: model vs measured ZMP (thesis fig. 3.4)")
    ax.legend(fontsize=8)
    return fig


def _participant_rows(template, number):
    idx = [i for i, tr in enumerate(template.trials) if tr.participant == number]
    return idx


def plot_human_zmp(template, participant) -> Figure:
    """Fig. 3.5: one participant's ZMP over its trials, mean +- std, the foot's limits."""
    fig = Figure(figsize=(8, 4.2))
    ax = fig.add_subplot()
    idx = _participant_rows(template, participant.info.number)
    zmp = np.array([template.trials[i].zmp for i in idx]) * 1000
    for row in zmp:
        ax.plot(template.t, row, color="0.6", lw=0.7)
    m, s = zmp.mean(axis=0), zmp.std(axis=0)
    ax.plot(template.t, m, "r", lw=2, label="mean")
    ax.fill_between(template.t, m - s, m + s, color="r", alpha=0.2, label="+- std")
    for y in participant.foot:
        ax.axhline(1000 * y, color="r", ls=":", lw=1)
    ax.set_ylim(min(-400, zmp.min()), max(300, 1000 * participant.foot[1] + 50))
    ax.set_xlabel("normalised time (s)")
    ax.set_ylabel("ZMP from the ankle (mm)")
    ax.set_title(f"participant {participant.info.number} ({participant.info.weight_kg:g} kg, "
                 f"{participant.info.height_m:g} m): 3-link ZMP of {len(idx)} trials (fig. 3.5)")
    ax.legend(fontsize=8)
    return fig


def plot_human_torques(template, participant) -> Figure:
    """Fig. 3.6: one participant's joint torques over its trials, mean +- std."""
    fig = Figure(figsize=(8, 7))
    idx = _participant_rows(template, participant.info.number)
    tau = np.array([template.trials[i].tau for i in idx])
    for j in range(3):
        ax = fig.add_subplot(3, 1, j + 1)
        for row in tau[:, :, j]:
            ax.plot(template.t, row, color="0.6", lw=0.7)
        m, s = tau[:, :, j].mean(axis=0), tau[:, :, j].std(axis=0)
        ax.plot(template.t, m, "r", lw=2)
        ax.fill_between(template.t, m - s, m + s, color="r", alpha=0.2)
        ax.set_ylabel(f"{_JOINTS[j]}\n(N m)", fontsize=8)
    ax.set_xlabel("normalised time (s)")
    fig.suptitle(f"participant {participant.info.number}: 3-link torques (eq. 2.34, fig. 3.6)")
    return fig


def plot_reward_functions() -> Figure:
    """Fig. 3.7: the polynomial (both readings) and the gaussian-like reward on the robot's ZMP."""
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    rng = RewardRange(0.0, 108.0)
    x = np.linspace(-10, 118, 600)
    ax.plot(x, polynomial_reward(x, rng, "symmetric"), "C0", label="polynomial (our reading)")
    ax.plot(x, polynomial_reward(x, rng, "printed"), "C0:",
            label="polynomial, eq. 3.24 as printed (peaks 1.81)")
    ax.plot(x, gaussian_reward(x, rng), "C2", label="gaussian-like (eq. 3.25)")
    ax.set_xlabel("theta: ZMP from the heel (mm), HOAP-3's sole")
    ax.set_ylabel("reward")
    ax.set_title("reward functions (fig. 3.7)")
    ax.legend(fontsize=8)
    return fig


def plot_human_rewards(template) -> Figure:
    """Fig. 3.8: each participant's mean reward, and all trials' mean +- std."""
    fig = Figure(figsize=(8, 4.2))
    ax = fig.add_subplot()
    for n in template.participants:
        ax.plot(template.t, template.rewards("poly", [n]).mean(axis=0), "C0", lw=0.8)
    allr = template.rewards("poly")
    m, s = allr.mean(axis=0), allr.std(axis=0)
    ax.plot(template.t, m, "r", lw=2, label=f"mean of {allr.shape[0]} trials")
    ax.fill_between(template.t, m - s, m + s, color="r", alpha=0.2, label="+- std")
    ax.set_ylim(0, 1)
    ax.set_xlabel("normalised time (s)")
    ax.set_ylabel("reward r_H (eq. 3.26)")
    ax.set_title("human reward: each participant's mean (blue), all trials (fig. 3.8)")
    ax.legend(fontsize=8)
    return fig


def plot_rtpm_pair(T1, T2, titles, suptitle) -> Figure:
    """Two RTPM heat maps side by side (fig. 3.11, 3.17, 3.18)."""
    fig = Figure(figsize=(10.5, 4.6))
    fig.subplots_adjust(wspace=0.45)
    for k, (T, title) in enumerate(zip((T1, T2), titles)):
        ax = fig.add_subplot(1, 2, k + 1)
        n = T.shape[0]
        im = ax.imshow(T, origin="lower", extent=(0, 1, 0, 1), vmin=0, vmax=1, cmap="viridis")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("reward at k+1")
        ax.set_ylabel("reward at k")
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.suptitle(f"{suptitle} ({n} reward bins)")
    return fig


def plot_stick_figures(robot, solutions) -> Figure:
    """Fig. 3.12 / 3.16: snapshots of the simulated 3-link chain for each solution."""
    fig = Figure(figsize=(10, 2.6 * len(solutions)))
    t = robot.timing.sample_times
    frames = np.linspace(0, t.size - 1, 9).astype(int)
    l = np.asarray(robot.params.lengths)
    for row, sol in enumerate(solutions):
        ax = fig.add_subplot(len(solutions), 1, row + 1)
        q = sol.motion["q"]
        for k, i in enumerate(frames):
            x, z = chain_points(l, q[i])
            off = 0.25 * k
            ax.plot(off + np.r_[0.0, x], np.r_[0.0, z], "-o", color=f"C{row}", ms=3)
            ax.plot([off + robot.zmp_range[0], off + robot.zmp_range[1]], [0, 0], "k", lw=3)
            ax.text(off, -0.06, f"{t[i]:.2f} s", fontsize=7, ha="center")
        ax.set_aspect("equal")
        ax.set_ylim(-0.1, 0.75)
        ax.set_yticks([])
        ax.set_xticks([])
        ax.set_title(f"{sol.name}: via point {np.degrees(sol.q_via).round(1).tolist()} deg, "
                     f"mean reward {sol.mean_reward:.3f}", fontsize=9)
    fig.suptitle("3-link chain standing up (thesis fig. 3.12)")
    return fig


def plot_robot_zmp(robot, solutions) -> Figure:
    """Fig. 3.13: ZMP of each solution's simulated motion and of its commanded spline."""
    fig = Figure(figsize=(8, 3.4 * len(solutions)))
    t = robot.timing.sample_times
    l, m = np.asarray(robot.params.lengths), np.asarray(robot.params.masses)
    for row, sol in enumerate(solutions):
        ax = fig.add_subplot(len(solutions), 1, row + 1)
        qd = sol.motion["q_des"]
        vel = np.gradient(qd, t, axis=0)
        acc = np.gradient(vel, t, axis=0)
        ax.plot(t, 1000 * sol.motion["zmp"], "C0", label="simulated (PD-tracked) motion")
        ax.plot(t, 1000 * chain_zmp(l, m, qd, vel, acc), "C1--", label="commanded spline")
        for y in robot.zmp_range:
            ax.axhline(1000 * y, color="r", ls=":", lw=1)
        ax.axvline(robot.constraint_start, color="0.5", ls="--", lw=0.8)
        ax.set_ylabel("ZMP from the ankle (mm)")
        ax.set_title(f"{sol.name}", fontsize=9)
        ax.legend(fontsize=8)
    ax.set_xlabel("t (s)")
    fig.suptitle("3-link ZMP of the robot's stand-up (thesis fig. 3.13); sole dotted, seat-off dashed")
    return fig


def plot_robot_torques(robot, solutions) -> Figure:
    """Fig. 3.14: the 3-link torques of each solution, with the +-9 N m limit."""
    fig = Figure(figsize=(8, 3.4 * len(solutions)))
    t = robot.timing.sample_times
    for row, sol in enumerate(solutions):
        ax = fig.add_subplot(len(solutions), 1, row + 1)
        for j in range(3):
            ax.plot(t, sol.motion["tau"][:, j], f"C{j}", label=_JOINTS[j])
        for y in (-robot.torque_limit, robot.torque_limit):
            ax.axhline(y, color="r", ls=":", lw=1)
        ax.axvline(robot.constraint_start, color="0.5", ls="--", lw=0.8)
        ax.set_ylabel("tau (N m)")
        ax.set_title(sol.name, fontsize=9)
        ax.legend(fontsize=8)
    ax.set_xlabel("t (s)")
    fig.suptitle("3-link torques of the robot's stand-up (thesis fig. 3.14)")
    return fig


def plot_robot_rewards(t, imitation, predicted, innovation, extra=()) -> Figure:
    """Fig. 3.15: imitation reward, predicted reward (eq. 3.13), innovation reward."""
    fig = Figure(figsize=(8, 4.2))
    ax = fig.add_subplot()
    ax.plot(t, imitation.motion["r"], "C0", label=f"imitation (mean {imitation.mean_reward:.3f})")
    ax.plot(t[::3], predicted[::3], "r.", ms=3, label="predicted, if it behaved like a human")
    ax.plot(t, innovation.motion["r"], "C2",
            label=f"innovation (mean {innovation.mean_reward:.3f})")
    for k, sol in enumerate(extra):
        ax.plot(t, sol.motion["r"], f"C{4 + k}", lw=0.8, ls="--",
                label=f"{sol.name} (mean {sol.mean_reward:.3f})")
    ax.set_ylim(0, 1)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("robot reward (eq. 3.26)")
    ax.set_title("robot reward profiles (thesis fig. 3.15)")
    ax.legend(fontsize=8)
    return fig


def write_learn_figures(result, demos, out_dir) -> list[Path]:
    """Every chapter-3 figure of a ``learn_standup`` result into ``out_dir`` (atomic)."""
    out_dir = Path(out_dir)
    paths = []
    tpl = result.template

    def save(fig, name):
        paths.append(save_figure_atomic(fig, out_dir / name))

    first = demos.participants[0]
    save(plot_human_zmp(tpl, first), "fig3_5_human_zmp.png")
    save(plot_human_torques(tpl, first), "fig3_6_human_torques.png")
    save(plot_reward_functions(), "fig3_7_reward_functions.png")
    save(plot_human_rewards(tpl), "fig3_8_human_rewards.png")
    save(plot_rtpm_pair(tpl.T_poly, tpl.T_gauss,
                        ("(a) polynomial reward, cubic w_zmp", "(b) gaussian-like, w = 1"),
                        "human RTPM (thesis fig. 3.11)"), "fig3_11_rtpm.png")
    sols = [result.imitation, result.innovation]
    save(plot_stick_figures(result.robot, sols), "fig3_12_stick_figures.png")
    save(plot_robot_zmp(result.robot, sols), "fig3_13_robot_zmp.png")
    save(plot_robot_torques(result.robot, sols), "fig3_14_robot_torques.png")
    extra = [s for s in (result.kl, result.combined) if s is not None]
    save(plot_robot_rewards(result.robot.timing.sample_times, result.imitation, result.predicted,
                            result.innovation, extra), "fig3_15_robot_rewards.png")
    hyp = result.hypothesis
    if hyp is not None and hyp.T_robot is not None:
        save(plot_rtpm_pair(tpl.T_poly, hyp.T_robot,
                            ("(a) human", f"(b) robot, {hyp.runs} stand-ups"),
                            f"RTPM human vs robot: e = {hyp.robot_e:.4f}, "
                            f"P_e = {100 * hyp.robot_pe:.4f} % (thesis fig. 3.17)"),
             "fig3_17_rtpm_human_robot.png")
    if hyp is not None and hyp.T_group1 is not None:
        save(plot_rtpm_pair(hyp.T_group1, hyp.T_group2,
                            ("(a) group 1: participants 3, 5, 6, 7",
                             "(b) group 2: participants 1, 2, 4, 8"),
                            f"RTPM of the two groups: e = {hyp.group_e:.4f}, "
                            f"P_e = {100 * hyp.group_pe:.4f} % (thesis fig. 3.18)"),
             "fig3_18_rtpm_groups.png")
    return paths


def write_identification_figure(result, out_dir) -> Path:
    return save_figure_atomic(plot_identification(result), Path(out_dir) / "fig3_4_identification.png")


def write_demos_figure(seed, markers, t, q, out_dir) -> Path:
    """A check of a generated set: one trial's markers (lab x-z) and its fitted angles."""
    fig = Figure(figsize=(10, 4))
    ax = fig.add_subplot(1, 2, 1)
    for name, xyz in markers.items():
        ax.plot(xyz[:, 0], xyz[:, 2], lw=0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("lab x (m)")
    ax.set_ylabel("lab z (m)")
    ax.set_title("21 markers of one synthetic trial", fontsize=9)
    ax = fig.add_subplot(1, 2, 2)
    for j, name in enumerate(("shank q1", "thigh q2", "trunk q3")):
        ax.plot(t, np.degrees(q[:, j]), label=name)
    ax.set_xlabel("t from the detected onset (s)")
    ax.set_ylabel("deg from vertical")
    ax.legend(fontsize=8)
    ax.set_title("3-link angles fitted to the markers", fontsize=9)
    fig.suptitle(f"synthetic demonstrations (seed {seed})")
    return save_figure_atomic(fig, Path(out_dir) / "demos_trial.png")
