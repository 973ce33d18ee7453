"""The robot's door-opening plan: the hand-over from chapter 4's learning to the simulation.

``DoorPlan``: the via points xi* (eq. 4.23-4.25) of the four behaviours (``BehaviourPlan``,
``spline``), at the robot's scale; ``save`` / ``load_door_plan`` (JSON, what ``hoap-drake
door learn`` writes and the ``door`` scenario reads); ``BEHAVIOURS``, ``STATE_NAMES``.

Derivations and findings: docs/chapter4.md#door-plan
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from hoap_drake.errors import DataError

__all__ = [
    "BEHAVIOURS",
    "STATE_NAMES",
    "CONTINUITY_TOL",
    "BehaviourPlan",
    "DoorPlan",
    "load_door_plan",
]

#: The four behaviours of thesis 4.3.1, in execution order (b1 .. b4).
BEHAVIOURS = ("approach", "grasp", "pull_back", "release")
#: The state xi = [xi_com, xi_hand] (thesis 4.3.1), in frame D.
STATE_NAMES = ("x_com", "y_com", "theta_com", "x_hand", "y_hand", "z_hand")
#: Largest jump allowed between the end of one behaviour and the start of the next (m, rad).
CONTINUITY_TOL = 1e-6
#: The spline's end conditions: at rest at each behaviour's first and last via point.
_BC = "clamped"


@dataclasses.dataclass(frozen=True)
class BehaviourPlan:
    """Via points of one behaviour (eq. 4.23): times t (K,) s from 0, strictly increasing, and
    states xi (K, 6) in frame D (STATE_NAMES order)."""

    name: str
    t: np.ndarray
    xi: np.ndarray

    def __post_init__(self):
        if self.name not in BEHAVIOURS:
            raise DataError(f"BehaviourPlan.name = {self.name!r}: expected one of {BEHAVIOURS}")
        t = np.asarray(self.t, dtype=float)
        xi = np.asarray(self.xi, dtype=float)
        where = f"behaviour {self.name!r}"
        if t.ndim != 1 or t.size < 2:
            raise DataError(f"{where}: t has shape {t.shape}; give at least 2 via-point times (s)")
        if xi.shape != (t.size, len(STATE_NAMES)):
            raise DataError(f"{where}: xi has shape {xi.shape}; expected ({t.size}, "
                            f"{len(STATE_NAMES)}) = one row {STATE_NAMES} per via point")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(xi))):
            raise DataError(f"{where}: t and xi must be finite")
        if abs(t[0]) > 1e-12 or np.any(np.diff(t) <= 0):
            raise DataError(f"{where}: t must start at 0 and increase strictly, got {t.tolist()}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xi", xi)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def spline(self) -> CubicSpline:
        """The cubic spline of eq. 4.24-4.25 through the via points, at rest at both ends."""
        return CubicSpline(self.t, self.xi, axis=0, bc_type=_BC)

    def sample(self, t) -> np.ndarray:
        """xi at times t (clipped to [0, duration]), (len(t), 6)."""
        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        return self.spline()(tt)

    def com(self) -> np.ndarray:
        """The COM via points (K, 3): x, y, theta."""
        return self.xi[:, :3]

    def hand(self) -> np.ndarray:
        """The hand via points (K, 3): x, y, z."""
        return self.xi[:, 3:]


@dataclasses.dataclass(frozen=True)
class DoorPlan:
    """The robot's plan for the whole task: one BehaviourPlan per behaviour, in BEHAVIOURS order.

    Attributes:
        behaviours: the four behaviour plans.
        hand: the grasping hand, "R" or "L".
        source: what produced the plan, e.g. "imitation" or "innovation".
        door_angle: the door angle (rad) the plan expects at the end of pull_back.
        reward_means: each behaviour's mean reward as the learning scored it (may be empty).
        episode_reward_means: per behaviour, the mean reward of each of its episodes (may be
            empty).
    """

    behaviours: tuple
    hand: str = "R"
    source: str = "imitation"
    door_angle: float = 0.0
    reward_means: dict = dataclasses.field(default_factory=dict)
    episode_reward_means: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        names = tuple(b.name for b in self.behaviours)
        if names != BEHAVIOURS:
            raise DataError(f"DoorPlan: behaviours {names}; expected exactly {BEHAVIOURS} in order")
        if self.hand not in ("R", "L"):
            raise DataError(f"DoorPlan.hand = {self.hand!r}: expected 'R' or 'L'")
        if not math.isfinite(self.door_angle):
            raise DataError(f"DoorPlan.door_angle = {self.door_angle!r}: must be finite (rad)")
        for a, b in zip(self.behaviours[:-1], self.behaviours[1:]):
            jump = np.abs(a.xi[-1] - b.xi[0])
            if np.max(jump) > CONTINUITY_TOL:
                k = int(np.argmax(jump))
                raise DataError(f"DoorPlan: {STATE_NAMES[k]} jumps by {jump[k]:.3g} from the end "
                                f"of {a.name!r} to the start of {b.name!r}; the state must be "
                                "continuous across behaviours")

    def __getitem__(self, name: str) -> BehaviourPlan:
        if name not in BEHAVIOURS:
            raise DataError(f"DoorPlan: no behaviour {name!r}; the behaviours are {BEHAVIOURS}")
        return self.behaviours[BEHAVIOURS.index(name)]

    def to_dict(self) -> dict:
        return {
            "frame": "D (door: origin at the hinge on the floor, x to the latch, y to the room)",
            "state": list(STATE_NAMES),
            "hand": self.hand,
            "source": self.source,
            "door_angle_rad": float(self.door_angle),
            "reward_means": {k: float(v) for k, v in self.reward_means.items()},
            "episode_reward_means": {k: [float(x) for x in v]
                                     for k, v in self.episode_reward_means.items()},
            "behaviours": [{"name": b.name, "t": b.t.tolist(), "xi": b.xi.tolist()}
                           for b in self.behaviours],
        }

    @classmethod
    def from_dict(cls, d: dict, where: str = "door plan") -> "DoorPlan":
        try:
            if list(d["state"]) != list(STATE_NAMES):
                raise DataError(f"{where}: state {d['state']} differs from {list(STATE_NAMES)}")
            beh = tuple(BehaviourPlan(b["name"], b["t"], b["xi"]) for b in d["behaviours"])
            return cls(beh, hand=d["hand"], source=d["source"],
                       door_angle=float(d["door_angle_rad"]),
                       reward_means=dict(d.get("reward_means", {})),
                       episode_reward_means=dict(d.get("episode_reward_means", {})))
        except KeyError as e:
            raise DataError(f"{where}: missing field {e.args[0]!r}") from None
        except DataError as e:
            raise DataError(f"{where}: {e}") from None

    def save(self, path: Path) -> None:
        from hoap_drake.io import write_text_atomic
        write_text_atomic(Path(path), json.dumps(self.to_dict(), indent=1))


def load_door_plan(path: Path) -> DoorPlan:
    """Reads a DoorPlan written by `DoorPlan.save` (JSON); DataError names the file."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no door plan there; run `hoap-drake door learn --out DIR` "
                        "and point at DIR/plan_imitation.json or DIR/plan_innovation.json")
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise DataError(f"{path}: not JSON ({e})") from None
    return DoorPlan.from_dict(d, where=str(path))
