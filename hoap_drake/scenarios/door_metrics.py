"""Metrics and plots of the door task (thesis 4.3, fig. 4.10), from the diagram's logged outputs.

``door_metrics``: door angles against the pass angle, grasp times and distances, the hand-knob
distance while grasped, the online selector's behaviour sequence (runs shorter than
`MIN_RUN_S` left out) and its agreement with the executed behaviour, for the selector's temporal
model (the selected behaviour) and for the selector alone (``*_unfiltered``), the reward means per
behaviour and episode as the learning scored the plans (eq. 4.10) and of the executed motion
(eq. 4.15-4.18). ``door_plots``: the door angle and behaviours over time, the top view, the
selector's probabilities and the temporal model's belief. Definitions:
docs/chapter4.md#the-door-in-contact
"""

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hoap_drake.io import save_figure_atomic  # noqa: E402
from hoap_drake.learning.door.plan import BEHAVIOURS, DoorPlan  # noqa: E402

#: Online-selector runs shorter than this are left out of ``behaviour_sequence``, s.
MIN_RUN_S = 0.25
#: The door panel's width (models/door.sdf), m, for the top-view plot.
PANEL_WIDTH = 0.44


def _runs(labels: np.ndarray, t: np.ndarray) -> list[tuple[int, float, float]]:
    """Runs of equal labels: (label, start, end)."""
    out = []
    start = 0
    for k in range(1, len(labels) + 1):
        if k == len(labels) or labels[k] != labels[start]:
            out.append((int(labels[start]), float(t[start]), float(t[k - 1])))
            start = k
    return out


def behaviour_sequence(labels, t, min_run: float = MIN_RUN_S) -> list[str]:
    """The behaviours in order of a label series, runs shorter than `min_run` left out and
    repeats merged."""
    seq = []
    for b, t0, t1 in _runs(np.asarray(labels).astype(int), np.asarray(t)):
        if t1 - t0 < min_run:
            continue
        if not seq or seq[-1] != BEHAVIOURS[b]:
            seq.append(BEHAVIOURS[b])
    return seq


def door_metrics(handles, logs: dict) -> dict:
    """The door metrics of the module docstring."""
    door = handles.task
    t = logs["t"]
    alpha = logs["door_state"][:, 0]
    executed = np.rint(logs["behaviour_executed"][:, 0]).astype(int)
    g = door.grasp
    out = {
        "plan_source": door.plan.source,
        "plan_door_angle_deg": math.degrees(door.plan.door_angle),
        "door_angle_max_deg": float(np.degrees(alpha.max())),
        "door_angle_final_deg": float(np.degrees(alpha[-1])),
        "door_pass_angle_deg": math.degrees(door.pass_angle),
        "door_passable": bool(alpha[-1] >= door.pass_angle),
        "grasped": g.grasp_time is not None,
        "grasp_time_s": g.grasp_time,
        "grasp_distance_m": g.grasp_distance,
        "release_time_s": g.release_time,
        "timeline_s": {name: float(v) for name, v in zip(
            (*BEHAVIOURS, "end"), (door.timeline.approach, door.timeline.grasp,
                                   door.timeline.pull_back, door.timeline.release,
                                   door.timeline.end))},
        "imitation_reward_mean": _means(door.plans.get("imitation")),
        "innovation_reward_mean": _means(door.plans.get("innovation")),
    }
    if g.grasp_time is not None:
        held = (t >= g.grasp_time) & (t < (g.release_time if g.release_time else np.inf))
        gap = np.linalg.norm(logs["hand_position"] - _knob_positions(handles, logs), axis=1)
        out["hand_knob_max_distance_m"] = float(gap[held].max()) if held.any() else None
    if door.task is not None:
        out["executed_reward_mean"] = executed_rewards(door.task, logs, executed)
    for key, suffix in (("behaviour_selected", ""),
                        ("behaviour_selected_unfiltered", "_unfiltered")):
        if key in logs:
            out.update({k + suffix: v for k, v in
                        selection_metrics(logs[key][:, 0], executed, t).items()})
    return out


def selection_metrics(selected, executed, t) -> dict:
    """``behaviour_sequence`` (runs shorter than `MIN_RUN_S` left out), ``behaviour_sequence_raw``
    (every run), ``selector_agreement`` (the fraction of samples whose selected behaviour is the
    executed one) and ``selector_agreement_by_behaviour`` of a selected-behaviour series."""
    selected = np.rint(np.asarray(selected)).astype(int)
    return {
        "behaviour_sequence": behaviour_sequence(selected, t),
        "behaviour_sequence_raw": [BEHAVIOURS[b] for b, _, _ in _runs(selected, t)],
        "selector_agreement": float(np.mean(selected == executed)),
        "selector_agreement_by_behaviour": {
            BEHAVIOURS[b]: float(np.mean(selected[executed == b] == b))
            for b in range(4) if np.any(executed == b)},
    }


def executed_rewards(task, logs: dict, executed: np.ndarray) -> dict:
    """Per behaviour, the mean reward (eq. 4.15-4.18) of the simulated states while it was
    executed, scored as the learning scored the plan (`DoorTask.score_states`)."""
    xi, alpha = logs["xi"], logs["door_state"][:, 0]
    k_release = np.flatnonzero(executed == BEHAVIOURS.index("release"))
    released_at = float(alpha[k_release[0]]) if len(k_release) else 0.0
    out = {}
    for b, name in enumerate(BEHAVIOURS):
        m = executed == b
        if m.any():
            out[name] = float(np.mean(task.score_states(name, xi[m], alpha[m],
                                                         door_angle=released_at)))
    return out


def _means(plan: DoorPlan | None):
    """Per behaviour: the mean reward and each episode's, as the learning scored the plan."""
    if plan is None:
        return None
    return {k: {"mean": float(v), "episodes": list(plan.episode_reward_means.get(k, []))}
            for k, v in plan.reward_means.items()}


def _knob_positions(handles, logs) -> np.ndarray:
    """The knob's centre in World for each logged door angle."""
    plant, door = handles.plant, handles.task
    context = plant.CreateDefaultContext()
    knob = plant.GetFrameByName("knob", door.door_model)
    out = np.empty((len(logs["t"]), 3))
    for k, a in enumerate(logs["door_state"][:, 0]):
        door.hinge.set_angle(context, float(a))
        out[k] = knob.CalcPoseInWorld(context).translation()
    return out


def door_failure(metrics: dict) -> str | None:
    """Why a door run that did not fall still failed, or None."""
    if not metrics["grasped"]:
        return "never grasped the knob"
    if not metrics["door_passable"]:
        return (f"the door opened to {metrics['door_angle_final_deg']:.1f} deg, less than the "
                f"{metrics['door_pass_angle_deg']:.1f} deg HOAP-3 needs to pass")
    return None


def door_plots(handles, logs: dict, plots_dir: Path) -> list[Path]:
    """door_angle.png (angle and behaviours over time), door_top_view.png (COM path, hand, the
    panel at a few angles), door_selector.png (the online selector's probabilities)."""
    door = handles.task
    t = logs["t"]
    alpha = np.degrees(logs["door_state"][:, 0])
    tl = door.timeline
    starts = [tl.approach, tl.grasp, tl.pull_back, tl.release]
    paths = []

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, alpha, label="door angle")
    ax.axhline(math.degrees(door.pass_angle), color="k", ls="--", lw=0.8,
               label="angle to pass")
    for s, name in zip(starts, BEHAVIOURS):
        ax.axvline(s, color="0.6", ls=":", lw=0.8)
        ax.text(s, ax.get_ylim()[1], name, fontsize=7, va="top")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("door angle (deg)")
    ax.legend(loc="center left", fontsize=8)
    ax.set_title(f"door angle (max {alpha.max():.1f} deg, final {alpha[-1]:.1f} deg) and the "
                 "behaviours' start times (fig. 4.10)", fontsize=9)
    paths.append(save_figure_atomic(fig, plots_dir / "door_angle.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 5))
    xi = logs["xi"]
    ax.plot(xi[:, 0], xi[:, 1], label="COM (simulated)")
    ax.plot(xi[:, 3], xi[:, 4], label="hand (simulated)")
    for name in ("approach", "pull_back"):
        c = door.plan[name].sample(np.linspace(0, door.plan[name].duration, 100))
        ax.plot(c[:, 0], c[:, 1], "--", lw=0.8, label=f"COM plan ({name})")
    angles = np.linspace(0, max(alpha.max(), 1.0), 4)
    for k, a in enumerate(np.radians(angles)):
        end = PANEL_WIDTH * np.array([math.cos(a), math.sin(a)])
        ax.plot([0, end[0]], [0, end[1]], color="saddlebrown", lw=2, alpha=0.3 + 0.2 * k,
                label="door panel (hinge at the origin)" if k == 0 else None)
        ax.annotate(f"{angles[k]:.0f} deg", end, xytext=(4, 2), textcoords="offset points",
                    fontsize=7, color="saddlebrown")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, door frame)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7)
    ax.set_title("top view: COM and hand, simulated and planned; the panel at 4 angles",
                 fontsize=9)
    paths.append(save_figure_atomic(fig, plots_dir / "door_top_view.png"))
    plt.close(fig)

    if "behaviour_probabilities" in logs:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        for b, name in enumerate(BEHAVIOURS):
            ax.plot(t, logs["behaviour_probabilities"][:, b], label=name)
        # The behaviours (executed, selected) on their own axis, named.
        named = ax.twinx()
        named.step(t, logs["behaviour_executed"][:, 0], "k", lw=0.8, where="post",
                   label="executed behaviour (right axis)")
        if "behaviour_selected" in logs:
            named.step(t, logs["behaviour_selected"][:, 0], "r--", lw=0.8, where="post",
                       label="selected, HMM filter (right axis)")
        named.set_ylim(-0.3, len(BEHAVIOURS) - 0.7)
        named.set_yticks(range(len(BEHAVIOURS)), BEHAVIOURS, fontsize=7)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("P(b | s)")
        lines, labels = ax.get_legend_handles_labels()
        more, more_labels = named.get_legend_handles_labels()
        ax.legend(lines + more, labels + more_labels, fontsize=7, loc="center left")
        ax.set_title("online behaviour selector: probabilities (eq. 4.11-4.12) and behaviours",
                     fontsize=9)
        paths.append(save_figure_atomic(fig, plots_dir / "door_selector.png"))
        plt.close(fig)
    return paths
