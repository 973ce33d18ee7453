"""The door learning (thesis 4.2-4.3): ``learn_door`` runs the whole of chapter 4's learning,
demonstrations -> GMR per behaviour -> behaviour selector -> human reward profile -> the
robot's imitation and innovation (``DoorLearnResult``: two ``DoorPlan``s and their indices J,
J'); ``learn_from_trajectories`` is its core from human trajectories and GMR paths.

Derivations and findings: docs/chapter4.md#sequential-imitation-and-innovation
"""

import dataclasses
import logging
import math
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.door.config import DoorLearnConfig
from hoap_drake.learning.door.files import door_demonstrations
from hoap_drake.learning.door.gmm_selection import fit_behaviour_dynamics
from hoap_drake.learning.door.plan import BEHAVIOURS, STATE_NAMES, DoorPlan
from hoap_drake.learning.door.rewards import COM_DIMS, HAND_DIMS, HUMAN_DOOR, DoorGeometry
from hoap_drake.learning.door.robot import (
    adapt_reference,
    approach_goal,
    in_D,
    pass_angle,
    robot_body,
    robot_door,
)
from hoap_drake.learning.door.search import imitate, innovate
from hoap_drake.learning.door.segmentation import behaviour_trajectories
from hoap_drake.learning.door.selector import SelectorMatrix
from hoap_drake.learning.door.task import COM_BEHAVIOURS, DoorTask, human_profile

__all__ = ["DoorLearnResult", "learn_from_trajectories", "learn_door"]

_log = logging.getLogger(__name__)


@dataclasses.dataclass
class DoorLearnResult:
    """What ``learn_door`` returns (and ``door learn`` writes).

    Attributes:
        imitation, innovation: the robot's DoorPlans.
        selector: the robot-scaled SelectorMatrix (None from learn_from_trajectories).
        human_profile: {behaviour: (mean (E_b, M), std (E_b, M))}.
        imitation_profile, innovation_profile: the robot's (E, M) profiles.
        imitation_means, innovation_means: per-episode means (E,).
        episodes: (behaviour, index) of each episode.
        J: eq. 4.8 (global normalised KL, human vs imitation); J_local: the local sum.
        J_prime: eq. 4.9 (innovation vs imitation); alpha_pass: the angle HOAP-3 passes at, rad.
        info: extra facts (robot body, door, K per behaviour, selector agreement, timings).
        wall_time_s: the whole learn.
        trajectories: the human demonstrations per behaviour, (t, xi, xi_dot) per trial
            (set by ``learn_door``; None from learn_from_trajectories).
        task: the robot's `DoorTask` (references, rewards), e.g. to score an executed motion
            with `DoorTask.score_states`.
    """

    imitation: DoorPlan
    innovation: DoorPlan
    selector: object
    human_profile: dict
    imitation_profile: np.ndarray
    innovation_profile: np.ndarray
    imitation_means: np.ndarray
    innovation_means: np.ndarray
    episodes: list
    J: float
    J_local: float
    J_prime: float
    alpha_pass: float
    info: dict
    wall_time_s: float
    trajectories: dict = None  # {behaviour: [(t, xi, xi_dot)]} of the humans (learn_door)
    task: object = None  # the robot's DoorTask the plans were scored on


def _path_length(path, dims):
    return float(np.linalg.norm(np.diff(np.asarray(path)[:, list(dims)], axis=0), axis=1).sum())


def learn_from_trajectories(trajectories: dict, human_references: dict, config: DoorLearnConfig,
                            *, human_door: DoorGeometry = HUMAN_DOOR,
                            door: DoorGeometry | None = None,
                            progress: bool = False, checkpoint=None) -> DoorLearnResult:
    """The learning core: human trajectories and GMR paths (human units, frame D) in, the
    robot's imitation and innovation out (selector left None).

    trajectories: {behaviour: [(t, xi (N, 6), ...), ...]}; human_references: {behaviour:
    (N, 6) GMR reproduction}. checkpoint: a folder where every DE run of the searches keeps its
    state (`search.sequential_search`), resumed from when present."""
    t0 = time.perf_counter()
    config.validate()
    door = robot_door() if door is None else door
    body = robot_body(config)
    rho = float(config.rho)
    sc = np.array([1 / rho, 1 / rho, 1.0, 1 / rho, 1 / rho, 1 / rho])
    ref_r = {k: np.asarray(v, float) * sc for k, v in human_references.items()}
    start = np.asarray(config.robot_start, float)
    # Where the robot's approach ends: the human goal, scaled, moved to where the knob is in reach.
    goal = approach_goal(ref_r["approach"][-1, :3], body, door, config.W)
    refs = {}
    xi_start = np.concatenate([start, in_D(start, body.p_CH)])
    xi_goal = np.concatenate([goal, in_D(goal, body.p_CH)])
    refs["approach"] = adapt_reference(ref_r["approach"], xi_start, xi_goal, COM_DIMS)
    xi_knob = np.concatenate([goal, door.knob_D])
    refs["grasp"] = adapt_reference(ref_r["grasp"], xi_goal, xi_knob, HAND_DIMS)
    d_pull = ref_r["pull_back"][-1] - ref_r["pull_back"][0]
    refs["pull_back"] = adapt_reference(ref_r["pull_back"], xi_knob, xi_knob + d_pull, COM_DIMS)
    d_rel = ref_r["release"][-1] - ref_r["release"][0]
    rel0 = refs["pull_back"][-1].copy()
    refs["release"] = adapt_reference(ref_r["release"], rel0, rel0 + d_rel, HAND_DIMS)
    alpha_pass = pass_angle(body, door, config.pass_margin)
    cap = int(config.max_episodes)
    n_a = int(np.clip(math.ceil(_path_length(refs["approach"], (0, 1)) / config.step_length),
                      math.ceil(np.linalg.norm(goal[:2] - start[:2]) / config.max_step_length) + 1,
                      cap))
    n_p = int(np.clip(max(math.ceil(_path_length(refs["pull_back"], (0, 1)) / config.step_length),
                          math.ceil(alpha_pass / config.max_door_step) + 1), 1, cap))
    if n_p * config.max_door_step < alpha_pass:
        raise ConfigError(f"DoorLearnConfig: {n_p} pull_back steps of at most "
                          f"{config.max_door_step} rad cannot open the door to "
                          f"{math.degrees(alpha_pass):.1f} deg; raise max_episodes or "
                          "max_door_step")
    counts = {"approach": n_a, "grasp": config.hand_via_points + 1, "pull_back": n_p,
              "release": config.hand_via_points + 1}
    boxes = {}
    for name in ("grasp", "release"):
        pts = refs[name][:, 3:]
        boxes[name] = (pts.min(axis=0) - 0.15, pts.max(axis=0) + 0.15)
    task = DoorTask(config, body, door, refs, goal, counts=counts, hand_boxes=boxes)
    human_goal = np.asarray(human_references["approach"][-1, :3])
    hp = human_profile(trajectories, human_references, human_door, human_goal,
                       config.reward_settings(1.0), counts, int(config.samples_per_episode))
    H = np.concatenate([hp[b][0] for b in BEHAVIOURS], axis=0)
    imi = imitate(task, H, seed=int(config.seed), progress=progress, checkpoint=checkpoint)
    inn = innovate(task, imi, seed=int(config.seed) + 5000, progress=progress,
                   checkpoint=checkpoint)
    names = [e.behaviour for e in task.episodes]

    def means(R):
        return {b: float(np.mean([R[k].mean() for k in range(len(names)) if names[k] == b]))
                for b in BEHAVIOURS}

    def per_episode(R):
        return {b: [float(R[k].mean()) for k in range(len(names)) if names[k] == b]
                for b in BEHAVIOURS}

    plan_i = task.plan(imi.x, source="imitation", reward_means=means(imi.profile),
                       episode_reward_means=per_episode(imi.profile))
    plan_n = task.plan(inn.x, source="innovation", reward_means=means(inn.profile),
                       episode_reward_means=per_episode(inn.profile))
    info = {"robot_body": dataclasses.asdict(body),
            "robot_door": dataclasses.asdict(door),
            "approach_goal": goal.tolist(),
            "episodes_per_behaviour": counts,
            "imitation_wall_time_s": imi.wall_time_s,
            "innovation_wall_time_s": inn.wall_time_s}
    _log.info("door learning: J = %.4g, J' = %.4g, door %.1f deg (pass %.1f deg)",
              imi.index, inn.index, math.degrees(plan_n.door_angle), math.degrees(alpha_pass))
    return DoorLearnResult(
        imitation=plan_i, innovation=plan_n, selector=None, human_profile=hp,
        imitation_profile=imi.profile, innovation_profile=inn.profile,
        imitation_means=imi.episode_means, innovation_means=inn.episode_means,
        episodes=[(e.behaviour, e.index) for e in task.episodes], J=imi.index,
        J_local=imi.local_index, J_prime=inn.index, alpha_pass=alpha_pass, info=info,
        wall_time_s=time.perf_counter() - t0, task=task)


def _human_door(demos) -> DoorGeometry:
    first = demos[0]
    knob = tuple(float(v) for v in np.asarray(first.knob_D).reshape(-1)[:3])
    width = float(first.width)
    for d in demos[1:]:
        if (abs(float(d.width) - width) > 1e-6
                or np.max(np.abs(np.asarray(d.knob_D).reshape(-1)[:3] - knob)) > 1e-6):
            raise DataError(f"participant {d.participant}, trial {d.trial}: the door differs "
                            f"from participant {first.participant}, trial {first.trial}'s "
                            "(width or knob); learn from recordings of one door")
    return DoorGeometry(width=width, knob_D=knob, thickness=HUMAN_DOOR.thickness,
                        height=float(first.height))


def _reproduce(model, trajectories, dims):
    starts = np.array([np.asarray(x)[0, list(dims)] for _, x, *_ in trajectories])
    goals = np.array([np.asarray(x)[-1, list(dims)] for _, x, *_ in trajectories])
    durations = [float(np.asarray(t)[-1] - np.asarray(t)[0]) for t, *_ in trajectories]
    goal = goals.mean(axis=0)
    scale = float(np.linalg.norm(starts.mean(axis=0) - goal))
    _, path = model.reproduce(starts.mean(axis=0), goal, dt=0.02,
                              t_max=10.0 * max(durations), tol=max(1e-3, 0.01 * scale))
    full = np.zeros((path.shape[0], len(STATE_NAMES)))
    mean_state = np.mean([np.asarray(x).mean(axis=0) for _, x, *_ in trajectories], axis=0)
    full[:] = mean_state
    full[:, list(dims)] = path
    return full


def learn_door(demos_dir: Path | None, config: DoorLearnConfig, *, out_dir: Path | None = None,
               quiet: bool = True, checkpoint=None) -> DoorLearnResult:
    """Door demonstrations (a folder, or None: the synthetic set, generated in memory and also
    written to out_dir/demos when out_dir is given) -> GMR per behaviour (BM, and BIC for
    comparison), the robot-scaled behaviour selector, the human reward profile, and the robot's
    imitation and innovation. quiet: no progress bars (else: one over the GMM fits, one per
    search over its episodes). checkpoint: see `learn_from_trajectories`."""
    t0 = time.perf_counter()
    config.validate()
    demos, demos_dir = door_demonstrations(demos_dir, config, out_dir=out_dir)
    if not demos:
        raise DataError(f"{demos_dir}: no door demonstrations found")
    human_door = _human_door(demos)
    trajectories = {b: behaviour_trajectories(demos, b) for b in BEHAVIOURS}
    timings = {"load_s": time.perf_counter() - t0}
    refs, k_bm, k_bic = {}, {}, {}
    t1 = time.perf_counter()
    for b in tqdm(BEHAVIOURS, desc="GMM/GMR (BM and BIC)", unit="behaviour", disable=quiet,
                  leave=False):
        dims = COM_DIMS if b in COM_BEHAVIOURS else HAND_DIMS
        model = fit_behaviour_dynamics(trajectories[b], dims, method=config.gmm_method,
                                       seed=int(config.seed),
                                       max_components=int(config.gmm_max_components))
        other = "bic" if config.gmm_method == "bm" else "bm"
        model_o = fit_behaviour_dynamics(trajectories[b], dims, method=other,
                                         seed=int(config.seed),
                                         max_components=int(config.gmm_max_components))
        (k_bm if config.gmm_method == "bm" else k_bic)[b] = model.n_components
        (k_bic if config.gmm_method == "bm" else k_bm)[b] = model_o.n_components
        refs[b] = _reproduce(model, trajectories[b], dims)
    timings["gmr_s"] = time.perf_counter() - t1
    selector = SelectorMatrix.fit(trajectories, n_substates=int(config.selector_substates))
    hits = total = 0
    for j, b in enumerate(BEHAVIOURS):
        for _, xi, *_ in trajectories[b]:
            sel = np.asarray(selector.select(np.asarray(xi))).reshape(-1)
            hits += int(np.sum(sel == j))
            total += sel.size
    result = learn_from_trajectories(trajectories, refs, config, human_door=human_door,
                                     progress=not quiet, checkpoint=checkpoint)
    result.selector = selector.for_robot(float(config.rho))
    result.info.update({
        "demonstrations": {"folder": None if demos_dir is None else str(demos_dir),
                           "trials": len(demos),
                           "participants": len({d.participant for d in demos})},
        "human_door": dataclasses.asdict(human_door),
        "gmm_components": {"bm": k_bm, "bic": k_bic, "used": config.gmm_method},
        "selector_agreement": hits / total,
        "human_references": {b: refs[b].tolist() for b in BEHAVIOURS},
        "timings_s": dict(timings, learn_s=result.wall_time_s),
    })
    result.trajectories = trajectories
    result.wall_time_s = time.perf_counter() - t0
    return result
