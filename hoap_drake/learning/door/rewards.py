"""Reward profiles of the four door-opening behaviours (thesis 4.3.3, eq. 4.13-4.22).

``behaviour_reward(BehaviourTask, xi, RewardSettings)``: the mean of the imitation term
(eq. 4.13-4.14, ``imitation_reward``) and the behaviour's task term (``closeness_reward``,
``antiknob_reward``, ``alpha_reward``); ``DoorGeometry`` (``HUMAN_DOOR``),
``door_angle_from_hand``, ``generalised_kl``, ``phase_profile``.

Derivations and findings: docs/chapter4.md#door-rewards
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.door.plan import BEHAVIOURS, STATE_NAMES

__all__ = [
    "COM_DIMS",
    "HAND_DIMS",
    "DoorGeometry",
    "HUMAN_DOOR",
    "RewardSettings",
    "BehaviourTask",
    "door_angle_from_hand",
    "door_angle_printed",
    "imitation_reward",
    "closeness_reward",
    "antiknob_reward",
    "alpha_reward",
    "behaviour_reward",
    "generalised_kl",
    "phase_profile",
]

#: Indices of xi_com and xi_hand in STATE_NAMES.
COM_DIMS = (0, 1, 2)
HAND_DIMS = (3, 4, 5)
#: Which part of xi each behaviour's imitation term compares (thesis 4.3.1).
_IMITATION_DIMS = {"approach": COM_DIMS, "grasp": HAND_DIMS, "pull_back": COM_DIMS,
                   "release": HAND_DIMS}


@dataclasses.dataclass(frozen=True)
class DoorGeometry:
    """A hinged door in frame D: panel width and thickness (m), knob centre when closed (m)."""

    width: float
    knob_D: tuple
    thickness: float = 0.03
    height: float = 2.0

    def __post_init__(self):
        knob = tuple(float(v) for v in self.knob_D)
        if len(knob) != 3 or not all(math.isfinite(v) for v in knob):
            raise DataError(f"DoorGeometry.knob_D = {self.knob_D!r}: give (x, y, z) in m")
        if not (self.width > 0 and 0.0 < knob[0] <= self.width and knob[2] > 0):
            raise DataError(f"DoorGeometry: knob {knob} must lie over a panel of width "
                            f"{self.width} m (0 < x <= width, z > 0)")
        object.__setattr__(self, "knob_D", knob)

    @property
    def knob_radius(self) -> float:
        """l of eq. 4.21-4.22 (reading 6): the knob's horizontal distance from the hinge axis."""
        return math.hypot(self.knob_D[0], self.knob_D[1])

    @property
    def knob_phase(self) -> float:
        """phi_k: the knob's polar angle about the hinge when the door is closed, rad."""
        return math.atan2(self.knob_D[1], self.knob_D[0])

    def knob_at(self, alpha) -> np.ndarray:
        """The knob centre (..., 3) in D with the door open by alpha (rad, any shape)."""
        a = np.asarray(alpha, dtype=float)
        ang = a + self.knob_phase
        r = self.knob_radius
        return np.stack([r * np.cos(ang), r * np.sin(ang), np.full_like(ang, self.knob_D[2])],
                        axis=-1)

    def scaled(self, factor: float) -> "DoorGeometry":
        """The same door with every length multiplied by factor."""
        return DoorGeometry(self.width * factor, tuple(v * factor for v in self.knob_D),
                            self.thickness * factor, self.height * factor)


#: The demonstrators' door (issue 7): 0.90 x 2.00 m, knob 0.98 m high, 0.06 m in from the
#: latch edge, 0.06 m proud of the room-side face.
HUMAN_DOOR = DoorGeometry(width=0.90, knob_D=(0.84, 0.06, 0.98), thickness=0.04, height=2.0)


def door_angle_from_hand(p_hand, door: DoorGeometry) -> np.ndarray:
    """Door angle alpha (rad) from the grasping hand's position (..., >= 2) in D, eq. 4.20-4.22
    with the knob's offset handled as reading 6 of the module docstring."""
    p = np.asarray(p_hand, dtype=float)
    c, s = math.cos(door.knob_phase), math.sin(door.knob_phase)
    x = c * p[..., 0] + s * p[..., 1]
    y = -s * p[..., 0] + c * p[..., 1]
    l = door.knob_radius
    alpha_x = np.arccos(np.clip(x / l, -1.0, 1.0))
    alpha_y = np.arcsin(np.clip(y / l, -1.0, 1.0))
    return 0.5 * (alpha_x + alpha_y)


def door_angle_printed(p_hand, length: float) -> np.ndarray:
    """Eq. 4.20-4.22 as printed: l = length, no offset (for comparison; see reading 6)."""
    p = np.asarray(p_hand, dtype=float)
    return 0.5 * (np.arccos(np.clip(p[..., 0] / length, -1, 1))
                  + np.arcsin(np.clip(p[..., 1] / length, -1, 1)))


@dataclasses.dataclass(frozen=True)
class RewardSettings:
    """Parameters of eq. 4.13-4.19, in the human's units (reading 4).

    Attributes:
        W: diagonal of the weight matrix of eq. 4.13 (6,), 1/m^2 for positions, 1/rad^2 for theta.
        eps: eps of eq. 4.14, m^2 (the W-distance at which r_i = 1/2).
        door_scale, knob_scale: s_door, s_knob of reading 5, m.
        antiknob_distance, antiknob_width: d_0 and w of the sigmoid r_antiknob, m.
        alpha_max: alpha_max of eq. 4.19, rad.
        scale: lengths are multiplied by this before any distance (1 human, rho robot).
    """

    W: tuple = (1.0, 1.0, 0.1, 1.0, 1.0, 1.0)
    eps: float = 0.0025
    door_scale: float = 0.10
    knob_scale: float = 0.10
    antiknob_distance: float = 0.15
    antiknob_width: float = 0.03
    alpha_max: float = math.pi / 2
    scale: float = 1.0

    def __post_init__(self):
        W = np.asarray(self.W, dtype=float)
        if W.shape != (len(STATE_NAMES),) or np.any(~np.isfinite(W)) or np.any(W < 0):
            raise ConfigError(f"RewardSettings.W = {self.W!r}: give {len(STATE_NAMES)} "
                              f"non-negative weights, one per state {STATE_NAMES}")
        for name in ("eps", "door_scale", "knob_scale", "antiknob_width", "alpha_max", "scale"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"RewardSettings.{name} = {v!r}: must be positive")
        object.__setattr__(self, "W", tuple(float(w) for w in W))

    def with_scale(self, scale: float) -> "RewardSettings":
        return dataclasses.replace(self, scale=float(scale))


@dataclasses.dataclass(frozen=True)
class BehaviourTask:
    """What one behaviour's reward needs: its reference path and its goal.

    Attributes:
        name: one of BEHAVIOURS.
        reference: the GMR reference path xi* (N, 6) in D (robot's or human's units).
        door: the door being opened (its knob position and hinge).
        com_goal: (x, y) of p_door, the approach's goal (approach only), m.
        door_angle: the door's angle during the behaviour (release: where pull_back left it;
            r_antiknob is the distance to the knob there), rad.
    """

    name: str
    reference: np.ndarray
    door: DoorGeometry
    com_goal: tuple | None = None
    door_angle: float = 0.0

    def __post_init__(self):
        if self.name not in BEHAVIOURS:
            raise DataError(f"BehaviourTask.name = {self.name!r}: expected one of {BEHAVIOURS}")
        ref = np.asarray(self.reference, dtype=float)
        if ref.ndim != 2 or ref.shape[1] != len(STATE_NAMES) or ref.shape[0] < 2:
            raise DataError(f"behaviour {self.name!r}: reference path has shape {ref.shape}; "
                            f"expected (N >= 2, {len(STATE_NAMES)})")
        if not np.all(np.isfinite(ref)):
            raise DataError(f"behaviour {self.name!r}: reference path is not finite")
        if self.name == "approach" and self.com_goal is None:
            raise DataError("behaviour 'approach': give com_goal, the (x, y) from which the knob "
                            "is reached (r_door of eq. 4.15)")
        object.__setattr__(self, "reference", ref)


def imitation_reward(xi, reference, dims, settings: RewardSettings) -> np.ndarray:
    """eps / (eps + d) with d of eq. 4.13 to the nearest point of the reference (readings 1-2).

    xi (..., 6) and reference (N, 6) in the same units; dims: which states enter W.
    """
    dims = list(dims)
    w = np.asarray(settings.W, dtype=float)[dims]
    k = np.ones(len(dims))
    k[[i for i, d in enumerate(dims) if d != 2]] = settings.scale  # theta does not scale
    a = np.asarray(xi, dtype=float)[..., dims] * k
    b = np.asarray(reference, dtype=float)[:, dims] * k
    diff = a[..., None, :] - b  # (..., N, n)
    d = np.min((diff * diff * w).sum(axis=-1), axis=-1)
    return settings.eps / (settings.eps + d)


def closeness_reward(distance, scale: float) -> np.ndarray:
    """1 / (1 + (distance / scale)^2): 1 at the goal, 1/2 at distance = scale (reading 5)."""
    u = np.asarray(distance, dtype=float) / scale
    return 1.0 / (1.0 + u * u)


def antiknob_reward(distance, d0: float, width: float) -> np.ndarray:
    """The sigmoid r_antiknob of eq. 4.18: about 0 with the hand on the knob, 1 far from it."""
    return 1.0 / (1.0 + np.exp(-(np.asarray(distance, dtype=float) - d0) / width))


def alpha_reward(alpha, alpha_max: float) -> np.ndarray:
    """r_alpha = alpha / alpha_max (eq. 4.19), clipped to [0, 1]."""
    return np.clip(np.asarray(alpha, dtype=float) / alpha_max, 0.0, 1.0)


def behaviour_reward(task: BehaviourTask, xi, settings: RewardSettings, *,
                     alpha=None) -> np.ndarray:
    """The reward of each state xi (..., 6) in behaviour task.name (eq. 4.15-4.18, reading 3).

    alpha (same leading shape) is the door angle for pull_back; None computes it from the hand
    by eq. 4.20-4.22 (as for the human, whose door angle was not measured).
    """
    xi = np.asarray(xi, dtype=float)
    if xi.shape[-1] != len(STATE_NAMES):
        raise DataError(f"behaviour {task.name!r}: states have {xi.shape[-1]} columns; "
                        f"expected {len(STATE_NAMES)} {STATE_NAMES}")
    r_imit = imitation_reward(xi, task.reference, _IMITATION_DIMS[task.name], settings)
    s = settings.scale
    if task.name == "approach":
        dist = s * np.linalg.norm(xi[..., :2] - np.asarray(task.com_goal, dtype=float), axis=-1)
        r_task = closeness_reward(dist, settings.door_scale)
    elif task.name == "grasp":
        dist = s * np.linalg.norm(xi[..., 3:] - np.asarray(task.door.knob_D), axis=-1)
        r_task = closeness_reward(dist, settings.knob_scale)
    elif task.name == "pull_back":
        if alpha is None:
            alpha = door_angle_from_hand(xi[..., 3:5], task.door)
        r_task = alpha_reward(alpha, settings.alpha_max)
    else:
        knob = task.door.knob_at(task.door_angle)
        dist = s * np.linalg.norm(xi[..., 3:] - knob, axis=-1)
        r_task = antiknob_reward(dist, settings.antiknob_distance, settings.antiknob_width)
    return 0.5 * (r_imit + r_task)


def generalised_kl(p, q, *, floor: float = 1e-12) -> np.ndarray:
    """sum p log(p / q) - p + q over the last axis (reading 7): for non-negative profiles that
    share one normaliser; >= 0, and 0 only when p = q."""
    p = np.maximum(np.asarray(p, dtype=float), floor)
    q = np.maximum(np.asarray(q, dtype=float), floor)
    return (p * np.log(p / q) - p + q).sum(axis=-1)


def phase_profile(rewards, n_episodes: int, n_samples: int) -> np.ndarray:
    """A reward series (K,) over one behaviour resampled at the episode grid (n_episodes,
    n_samples): episode e's sample m at phase (e + (m + 1) / n_samples) / n_episodes, the
    phases at which door.task samples the robot's episodes."""
    r = np.asarray(rewards, dtype=float)
    if r.ndim != 1 or r.size < 2:
        raise DataError(f"phase_profile: need a reward series of at least 2 samples, got "
                        f"shape {r.shape}")
    if n_episodes < 1 or n_samples < 1:
        raise ConfigError("phase_profile: n_episodes and n_samples must be positive")
    u = np.linspace(0.0, 1.0, r.size)
    e = np.arange(n_episodes)[:, None]
    m = np.arange(n_samples)[None, :]
    return np.interp((e + (m + 1) / n_samples) / n_episodes, u, r)
