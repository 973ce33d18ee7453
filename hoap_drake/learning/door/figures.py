"""Chapter 4's figures: fig. 4.7 (states per behaviour), 4.8 (the selector matrix) and 4.9
(the reward profiles of the human, the imitation and the innovation). Each is written
atomically (``hoap_drake.io.save_figure_atomic``) and returns its path."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib.figure import Figure

from hoap_drake.io import save_figure_atomic
from hoap_drake.learning.door.plan import BEHAVIOURS, STATE_NAMES
from hoap_drake.learning.door.selector import SelectorMatrix, _by_behaviour

__all__ = ["plot_behaviour_states", "plot_selector_matrix", "plot_reward_profiles"]

_LABELS = {"x_com": "x_com (m)", "y_com": "y_com (m)", "theta_com": "theta_com (rad)",
           "x_hand": "x_hand (m)", "y_hand": "y_hand (m)", "z_hand": "z_hand (m)"}


def plot_selector_matrix(selector: SelectorMatrix, path):
    """Fig. 4.8: rows = the sub-states of each state (state by state), columns = behaviours,
    colour = ``P(b | sub-state)``. Written atomically; returns the path."""
    n, z, m = selector.matrix.shape
    img = selector.matrix.reshape(n * z, m)
    fig = Figure(figsize=(4.8, 0.16 * n * z + 1.5))
    ax = fig.subplots()
    im = ax.imshow(img, aspect="auto", cmap="viridis", vmin=0.0, vmax=1.0,
                   interpolation="nearest")
    ax.set_xticks(range(m), [f"b{j + 1} {b}" for j, b in enumerate(BEHAVIOURS)],
                  rotation=30, ha="right")
    ax.set_yticks([i * z + (z - 1) / 2 for i in range(n)], list(STATE_NAMES))
    for i in range(1, n):
        ax.axhline(i * z - 0.5, color="white", lw=1.5)
    ax.set_title(f"behaviour selector matrix (z = {z}, rho = {selector.rho:.3g})")
    fig.colorbar(im, ax=ax, label="P(b | sub-state)")
    return save_figure_atomic(fig, path)


def _normalised(xi: np.ndarray, n: int = 101) -> np.ndarray:
    s = np.linspace(0.0, 1.0, xi.shape[0])
    u = np.linspace(0.0, 1.0, n)
    return np.column_stack([np.interp(u, s, xi[:, i]) for i in range(xi.shape[1])])


def plot_behaviour_states(trajectories_by_behaviour: Mapping, path, *, n_points: int = 101):
    """Fig. 4.7: mean and standard deviation of each state over normalised time, behaviour by
    behaviour (behaviour j spans [j, j + 1] on the time axis). Written atomically."""
    import matplotlib

    per_b = _by_behaviour(trajectories_by_behaviour)
    fig = Figure(figsize=(10, 8))
    axes = fig.subplots(3, 2, sharex=True)
    u = np.linspace(0.0, 1.0, int(n_points))
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, (b, trials) in enumerate(zip(BEHAVIOURS, per_b)):
        stack = np.stack([_normalised(x, int(n_points)) for x in trials])   # (T, n, 6)
        mean, std = stack.mean(axis=0), stack.std(axis=0)
        for i, ax in enumerate(axes.T.ravel()):
            ax.plot(j + u, mean[:, i], color=colours[j % len(colours)],
                    label=b if i == 0 else None)
            ax.fill_between(j + u, mean[:, i] - std[:, i], mean[:, i] + std[:, i],
                            color=colours[j % len(colours)], alpha=0.25, lw=0)
    for i, ax in enumerate(axes.T.ravel()):
        ax.set_ylabel(_LABELS[STATE_NAMES[i]])
        for j in range(1, len(BEHAVIOURS)):
            ax.axvline(j, color="0.6", lw=0.8, ls="--")
    for ax in axes[-1]:
        ax.set_xlabel("normalised time per behaviour")
    axes[0, 0].legend(fontsize=8, loc="best")
    fig.suptitle("human demonstrations: mean and std of the states (frame D)")
    fig.tight_layout()
    return save_figure_atomic(fig, path)


def plot_reward_profiles(result, path: Path) -> Path:
    """Fig. 4.9 from a DoorLearnResult: x = the episodes of the four behaviours in order."""
    fig = Figure(figsize=(10, 4))
    ax = fig.subplots()
    H = np.concatenate([result.human_profile[b][0] for b in BEHAVIOURS], axis=0)
    Hs = np.concatenate([result.human_profile[b][1] for b in BEHAVIOURS], axis=0)
    E, M = H.shape
    x = (np.arange(E)[:, None] + (np.arange(M)[None, :] + 1) / M).ravel()
    ax.plot(x, H.ravel(), color="tab:blue", lw=1.5, label="human reward profile")
    ax.fill_between(x, (H - Hs).ravel(), (H + Hs).ravel(), color="tab:blue", alpha=0.15,
                    lw=0, label="human +- 1 s.d.")
    centres = np.arange(E) + 0.5
    ax.plot(centres, result.imitation_means, "s", mfc="none", mec="black", ms=7,
            label="imitation: episode means")
    ax.plot(centres, result.innovation_means, "x", color="red", ms=7,
            label="innovation: episode means")
    edge = 0
    names = [b for b, _ in result.episodes]
    for b in BEHAVIOURS:
        n = names.count(b)
        ax.text(edge + n / 2, 1.02, b, ha="center", va="bottom", fontsize=9)
        edge += n
        if edge < E:
            ax.axvline(edge, color="grey", ls=":", lw=1)
    ax.set_xlim(0, E)
    ax.set_ylim(0, 1.1)
    ax.set_xlabel("episode (states of each behaviour)")
    ax.set_ylabel("reward")
    ax.set_title(f"reward profiles (fig. 4.9): J = {result.J:.4f}, J' = {result.J_prime:.4f}")
    ax.legend(loc="lower right", fontsize=8)
    return save_figure_atomic(fig, path)
