"""The robot's side of the door task (thesis 4.2.3, 4.3.4): ``DoorTask``, its episodes
(eq. 4.23-4.24: clamped cubics between via points), rewards (eq. 4.15-4.18) and feasibility
constraints, evaluated for a population of decision vectors at once (``rollout``); ``plan``
turns a decision vector into a ``DoorPlan`` (eq. 4.25). ``human_profile``: the human reward
profile on the robot's episode grid.

Derivations and findings: docs/chapter4.md#sequential-imitation-and-innovation
"""

import dataclasses

import numpy as np

from hoap_drake.errors import DataError
from hoap_drake.learning.door.config import DoorLearnConfig
from hoap_drake.learning.door.plan import BEHAVIOURS, BehaviourPlan, DoorPlan
from hoap_drake.learning.door.rewards import (
    BehaviourTask,
    DoorGeometry,
    RewardSettings,
    behaviour_reward,
    door_angle_from_hand,
    phase_profile,
)
from hoap_drake.learning.door.robot import RobotBody, in_D, panel_distance, pass_angle

__all__ = ["COM_BEHAVIOURS", "Episode", "DoorTask", "human_profile"]

#: The behaviours whose episodes are COM steps (the others move the hand).
COM_BEHAVIOURS = ("approach", "pull_back")


@dataclasses.dataclass(frozen=True)
class Episode:
    """One episode: its behaviour, kind ("com", "pull", "hand", "hand_fixed"), index within
    the behaviour, whether it is the behaviour's last, and its duration (s)."""

    behaviour: str
    kind: str
    index: int
    last: bool
    duration: float

    @property
    def n_decisions(self) -> int:
        return {"com": 3, "pull": 4, "hand": 3, "hand_fixed": 0}[self.kind]


class DoorTask:
    """The robot's side of the door task: episodes, references, rewards and constraints,
    evaluated for a population of decision vectors at once."""

    def __init__(self, config: DoorLearnConfig, body: RobotBody, door: DoorGeometry,
                 references: dict, com_goal, *, counts: dict, hand_boxes: dict,
                 start=None):
        self.config = config
        self.body = body
        self.door = door
        self.settings = config.reward_settings(scale=config.rho)
        self.references = {k: np.asarray(v, float) for k, v in references.items()}
        self.com_goal = np.asarray(com_goal, dtype=float)
        start = config.robot_start if start is None else start
        self.start_com = np.asarray(start, dtype=float)
        self.alpha_pass = pass_angle(body, door, config.pass_margin)
        self.hand_boxes = {k: (np.asarray(a, float), np.asarray(b, float))
                           for k, (a, b) in hand_boxes.items()}
        M = int(config.samples_per_episode)
        tau = np.arange(1, M + 1) / M
        self.smooth = 3 * tau ** 2 - 2 * tau ** 3
        self.episodes = []
        for name in BEHAVIOURS:
            n = int(counts[name])
            for i in range(n):
                if name in COM_BEHAVIOURS:
                    kind, dur = ("com" if name == "approach" else "pull"), config.step_time
                else:
                    fixed = i == n - 1  # the grasp ends on the knob, the release at rest
                    kind, dur = ("hand_fixed" if fixed else "hand"), config.hand_episode_time
                self.episodes.append(Episode(name, kind, i, i == n - 1, dur))
        self.offsets = np.cumsum([0] + [e.n_decisions for e in self.episodes])
        self.tasks = {name: BehaviourTask(name, self.references[name], door,
                                          com_goal=tuple(self.com_goal[:2])
                                          if name == "approach" else None)
                      for name in BEHAVIOURS}

    # -- states
    def start_state(self):
        com = self.start_com
        xi = np.concatenate([com, in_D(com, self.body.p_CH)])
        return xi, 0.0

    def counts(self) -> dict:
        return {b: sum(1 for e in self.episodes if e.behaviour == b) for b in BEHAVIOURS}

    def bounds(self, k: int):
        """Box (lo, hi) of episode k's decisions."""
        ep, c = self.episodes[k], self.config
        step, yaw = c.max_step_length, c.max_step_yaw
        if ep.kind == "com":
            return np.array([-step, -step, -yaw]), np.array([step, step, yaw])
        if ep.kind == "pull":
            return np.array([-step, -step, -yaw, 0.0]), np.array([step, step, yaw,
                                                                  c.max_door_step])
        if ep.kind == "hand":
            return self.hand_boxes[ep.behaviour]
        return np.zeros(0), np.zeros(0)

    def run_episode(self, k: int, xi0, alpha0, z):
        """States of episode k from (xi0 (S, 6), alpha0 (S,)) under decisions z (S, n):
        samples (S, M, 6), their door angles (S, M), and the end (xi (S, 6), alpha (S,))."""
        ep = self.episodes[k]
        S = xi0.shape[0]
        sm = self.smooth[None, :, None]
        alpha_s = np.repeat(alpha0[:, None], self.smooth.size, axis=1)
        if ep.kind in ("com", "pull"):
            com1 = xi0[:, :3] + z[:, :3]
            com = xi0[:, None, :3] + sm * (com1 - xi0[:, :3])[:, None, :]
            if ep.kind == "com":
                hand = in_D(com, self.body.p_CH)
                alpha1 = alpha0
            else:
                alpha1 = alpha0 + z[:, 3]
                alpha_s = alpha0[:, None] + self.smooth[None, :] * z[:, 3:4]
                hand = self.door.knob_at(alpha_s)
        else:
            if ep.kind == "hand":
                end = z[:, :3]
            elif ep.behaviour == "grasp":
                end = np.broadcast_to(np.asarray(self.door.knob_D), (S, 3))
            else:
                end = in_D(xi0[:, :3], self.body.p_CH)
            hand = xi0[:, None, 3:] + sm * (end - xi0[:, 3:])[:, None, :]
            com = np.repeat(xi0[:, None, :3], self.smooth.size, axis=1)
            alpha1 = alpha0
        samples = np.concatenate([com, hand], axis=-1)
        return samples, alpha_s, samples[:, -1], np.asarray(alpha1, float).reshape(S)

    def rewards(self, k: int, samples, alpha_s, door_angle=None):
        """Rewards (S, M) of episode k's samples (S, M, 6); door_angle (S,) or a scalar: the
        angle each candidate released the door at (release only: the knob's place)."""
        ep = self.episodes[k]
        task = self.tasks[ep.behaviour]
        if ep.behaviour == "release":
            angles = np.broadcast_to(np.asarray(door_angle, dtype=float), samples.shape[:1])
            return np.stack([behaviour_reward(dataclasses.replace(task, door_angle=float(a)),
                                              samples[i], self.settings)
                             for i, a in enumerate(angles)])
        return behaviour_reward(task, samples, self.settings,
                                alpha=alpha_s if ep.behaviour == "pull_back" else None)

    def score_states(self, behaviour: str, xi, alpha, *, door_angle: float = 0.0) -> np.ndarray:
        """The reward (eq. 4.15-4.18) of robot states xi (n, 6) in frame D with their door
        angles alpha (n,), rad, scored as the learning scores the plans' episodes (the same
        references and settings); door_angle: the angle the door was released at (release)."""
        if behaviour not in self.tasks:
            raise DataError(f"score_states: no behaviour {behaviour!r}; expected one of "
                            f"{tuple(self.tasks)}")
        task = self.tasks[behaviour]
        if behaviour == "release":
            task = dataclasses.replace(task, door_angle=float(door_angle))
        return behaviour_reward(task, np.asarray(xi, dtype=float), self.settings,
                                alpha=np.asarray(alpha, dtype=float)
                                if behaviour == "pull_back" else None)

    def constraints(self, k: int, samples, alpha_s, xi_end, alpha_end, z):
        """g (S, m) >= 0 of episode k (module docstring)."""
        ep, c, b = self.episodes[k], self.config, self.body
        g = []
        remaining = sum(1 for e in self.episodes[k + 1:] if e.behaviour == ep.behaviour)
        com = samples[..., :3]
        if ep.kind in ("com", "pull"):
            g.append(c.max_step_length - np.linalg.norm(z[:, :2], axis=1))
            g.append(np.min(com[..., 1], axis=1) - b.body_radius)
            g.append(np.min(panel_distance(com[..., :2], alpha_s, self.door), axis=1)
                     - b.body_radius - self.door.thickness / 2)
        if ep.kind == "com":
            if ep.last:
                d = np.linalg.norm(self.door.knob_D - in_D(xi_end[:, :3], b.p_CS), axis=1)
                g += [b.reach_max - d, d - b.reach_min]
            else:
                togo = np.linalg.norm(self.com_goal[:2] - xi_end[:, :2], axis=1)
                g.append(remaining * c.max_step_length - togo)
        else:
            # Hand episodes start or end at the rest pose (the arm hanging, nearly straight):
            # their samples stay within the arm's own length, their free via points within
            # the comfortable reach; pull_back keeps the comfortable reach throughout.
            top = b.reach_max if ep.kind == "pull" else b.arm_length
            d = np.linalg.norm(samples[..., 3:] - in_D(com, b.p_CS), axis=-1)
            g += [np.min(top - d, axis=1), np.min(d - b.reach_min, axis=1)]
            if ep.kind == "hand":
                g.append(b.reach_max - d[:, -1])
        if ep.kind == "pull":
            g.append(alpha_end + remaining * c.max_door_step - self.alpha_pass)
        return np.stack(g, axis=1)

    def rollout(self, X, *, upto: int | None = None):
        """Runs episodes 0..upto-1 (all by default) for decisions X (S, D): per-episode
        rewards (S, E, M), constraints (list of (S, m)), via points (S, E, 6), angles (S, E)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        S = X.shape[0]
        n = len(self.episodes) if upto is None else upto
        xi0, a0 = self.start_state()
        xi = np.repeat(xi0[None, :], S, axis=0)
        alpha = np.full(S, a0)
        R, G, V, A = [], [], [], []
        for k in range(n):
            z = X[:, self.offsets[k]:self.offsets[k + 1]]
            samples, alpha_s, xi, alpha_new = self.run_episode(k, xi, alpha, z)
            R.append(self.rewards(k, samples, alpha_s, door_angle=alpha))
            G.append(self.constraints(k, samples, alpha_s, xi, alpha_new, z))
            alpha = alpha_new
            V.append(xi)
            A.append(alpha)
        return {"r": np.stack(R, axis=1), "g": G, "via": np.stack(V, axis=1),
                "alpha": np.stack(A, axis=1)}

    def plan(self, x, *, source: str, reward_means: dict,
             episode_reward_means: dict | None = None) -> DoorPlan:
        """The DoorPlan of one decision vector x (D,)."""
        out = self.rollout(x[None, :])
        xi, a = self.start_state()
        xi, a = xi[None], np.array([a])
        tau = np.arange(1, self.smooth.size + 1) / self.smooth.size
        plans = []
        for name in BEHAVIOURS:
            ks = [k for k, e in enumerate(self.episodes) if e.behaviour == name]
            pts, t = [xi[0]], [0.0]
            for k in ks:
                z = x[None, self.offsets[k]:self.offsets[k + 1]]
                samples, _, xi, a = self.run_episode(k, xi, a, z)
                dur = self.episodes[k].duration
                if name in COM_BEHAVIOURS:
                    # One via point per step: the walking planner puts a footstep there.
                    pts.append(samples[0, -1])
                    t.append(t[-1] + dur)
                else:
                    # The hand's episodes keep their scored states as via points, so the
                    # spline follows what was scored (and constrained) closely.
                    pts.extend(samples[0])
                    t.extend(t[-1] + dur * tau)
            plans.append(BehaviourPlan(name, np.array(t), np.array(pts)))
        k_pull = max(k for k, e in enumerate(self.episodes) if e.behaviour == "pull_back")
        return DoorPlan(tuple(plans), hand="R", source=source,
                        door_angle=float(out["alpha"][0, k_pull]), reward_means=reward_means,
                        episode_reward_means=dict(episode_reward_means or {}))


def human_profile(trajectories: dict, references: dict, door: DoorGeometry, com_goal,
                  settings: RewardSettings, counts: dict, n_samples: int):
    """The human reward profile on the robot's episode grid: {behaviour: (mean (E_b, M),
    std (E_b, M))}. trajectories: {behaviour: [(t, xi, ...), ...]} in the human's units;
    references: {behaviour: (N, 6)} the human GMR paths; com_goal: the human approach goal."""
    out = {}
    end_alpha = []
    for t, xi, *_ in trajectories["pull_back"]:
        end_alpha.append(float(door_angle_from_hand(np.asarray(xi)[-1, 3:5], door)))
    alpha_release = float(np.mean(end_alpha)) if end_alpha else 0.0
    for name in BEHAVIOURS:
        if not trajectories.get(name):
            raise DataError(f"human demonstrations: no trajectory of behaviour {name!r}; every "
                            "behaviour must occur in the demonstrations")
        task = BehaviourTask(name, references[name], door,
                             com_goal=tuple(com_goal[:2]) if name == "approach" else None,
                             door_angle=alpha_release)
        profiles = [phase_profile(behaviour_reward(task, np.asarray(xi), settings),
                                  counts[name], n_samples)
                    for _, xi, *_ in trajectories[name]]
        P = np.stack(profiles)
        out[name] = (P.mean(axis=0), P.std(axis=0))
    return out
