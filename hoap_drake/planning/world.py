"""What the decision module knows of the room: the objects an order can name and where the robot
stands to use them (thesis 6.5, fig. 6.1: the environment analysis feeding the skill
sequence).

- `Pose2`: a planar pose (x, y, yaw) in World, m, m, rad; ``compose`` (X_AB * X_BC) and
  ``in_world``.
- `WorldObject`: a named object (``door``, ``chair``) with its pose ``X_WO``, the pose the robot's
  COM takes to use it (``approach``: for the chair, standing in front of it after the stand-up;
  for the door, the start of the door plan's approach behaviour) and, where known, the pose
  after using it (``after_use``: the door plan's pull-back end).
- `World`: the objects, the perceived `Environment` (obstacles, for the COM path) and where it
  came from.
- `make_world(...)`: a World from the perceived environment, the door's pose X_WD with the door
  plan's approach (and pull-back end) poses in D, and the chair's pose X_WC with the standing
  pose in C. No constant places: every pose comes from the caller (the scene, the plan).

Plain data (the planning layer imports no learning or scenario code): the door plan's poses are
passed in as numbers by the caller (`hoap_drake.scenarios.order_world` reads them from a
`DoorPlan`). Derivations: docs/orders.md#the-world
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hoap_drake.environment import Environment
from hoap_drake.errors import DataError

__all__ = ["Pose2", "WorldObject", "World", "make_world", "OBJECT_KINDS"]

#: The kinds of object a skill applies to (`hoap_drake.planning.skills`).
OBJECT_KINDS = ("door", "chair")


@dataclasses.dataclass(frozen=True)
class Pose2:
    """A planar pose: position (x, y) in m and heading yaw in rad about World z."""

    x: float
    y: float
    yaw: float

    def __post_init__(self):
        for name in ("x", "y", "yaw"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v)):
                raise DataError(f"Pose2.{name} = {v!r}: must be a finite number")
            object.__setattr__(self, name, float(v))

    @classmethod
    def of(cls, value, where: str = "pose") -> "Pose2":
        """From a Pose2 or a sequence (x, y, yaw)."""
        if isinstance(value, Pose2):
            return value
        v = np.asarray(value, dtype=float).reshape(-1)
        if v.shape != (3,):
            raise DataError(f"{where}: expected (x, y, yaw) in m, m, rad, got {list(v)}")
        return cls(*v)

    def compose(self, other: "Pose2") -> "Pose2":
        """X_AC = X_AB * X_BC with self = X_AB and other = X_BC (yaw wrapped to (-pi, pi])."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        yaw = math.remainder(self.yaw + other.yaw, 2 * math.pi)
        return Pose2(self.x + c * other.x - s * other.y, self.y + s * other.x + c * other.y, yaw)

    def inverse(self) -> "Pose2":
        """X_BA of self = X_AB."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2(-c * self.x - s * self.y, s * self.x - c * self.y, -self.yaw)

    def distance(self, other: "Pose2") -> float:
        return math.hypot(other.x - self.x, other.y - self.y)

    def as_list(self) -> list:
        return [self.x, self.y, self.yaw]


@dataclasses.dataclass(frozen=True)
class WorldObject:
    """An object an order can name.

    Attributes:
        name: the noun an order uses ("door", "chair").
        kind: one of `OBJECT_KINDS` (which skills apply).
        X_WO: the object's pose in World (the door's frame D: hinge on the floor, x to the
            latch; the chair's frame C: x the way a seated robot faces).
        approach: the robot's COM pose to use the object, World.
        after_use: the robot's COM pose after using it (the door: the pull-back's end), or None.
    """

    name: str
    kind: str
    X_WO: Pose2
    approach: Pose2
    after_use: Pose2 | None = None

    def __post_init__(self):
        if self.kind not in OBJECT_KINDS:
            raise DataError(f"WorldObject {self.name!r}: kind {self.kind!r}; expected one of "
                            f"{OBJECT_KINDS}")
        object.__setattr__(self, "X_WO", Pose2.of(self.X_WO, f"{self.name}.X_WO"))
        object.__setattr__(self, "approach", Pose2.of(self.approach, f"{self.name}.approach"))
        if self.after_use is not None:
            object.__setattr__(self, "after_use",
                               Pose2.of(self.after_use, f"{self.name}.after_use"))

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "X_WO": self.X_WO.as_list(),
                "approach": self.approach.as_list(),
                "after_use": None if self.after_use is None else self.after_use.as_list()}


@dataclasses.dataclass(frozen=True)
class World:
    """The objects (by name), the perceived environment (or None) and a note of its source."""

    objects: tuple = ()
    environment: Environment | None = None
    source: str = ""

    def __post_init__(self):
        objects = tuple(self.objects)
        names = [o.name for o in objects]
        if len(set(names)) != len(names):
            raise DataError(f"World: repeated object names {names}")
        object.__setattr__(self, "objects", objects)

    def get(self, name: str) -> WorldObject | None:
        """The object called `name`, or None."""
        for o in self.objects:
            if o.name == name:
                return o
        return None

    def names(self) -> tuple:
        return tuple(o.name for o in self.objects)

    def to_dict(self) -> dict:
        env = self.environment
        return {"source": self.source, "objects": [o.to_dict() for o in self.objects],
                "obstacles": None if env is None else [o.id for o in env.obstacles]}


def make_world(environment: Environment | None, *, door_X_WD=None, door_approach_D=None,
               door_after_D=None, chair_X_WC=None, chair_standing_C=None,
               source: str = "") -> World:
    """A World from the perceived environment and the two objects' poses.

    Args:
        environment: the perceived (or true) room, or None.
        door_X_WD: the door's frame D in World (x, y, yaw); None: no door.
        door_approach_D: the door plan's approach start, the COM pose (x, y, theta) in D
            (``DoorPlan["approach"].com()[0]``); needed with a door.
        door_after_D: the door plan's pull-back end in D (``DoorPlan["pull_back"].com()[-1]``),
            or None.
        chair_X_WC: the chair's frame C in World; None: no chair.
        chair_standing_C: the robot's COM pose after the stand-up, in C; needed with a chair.
        source: where the poses came from (for the plan's JSON).
    """
    objects = []
    if door_X_WD is not None:
        if door_approach_D is None:
            raise DataError("make_world: a door needs door_approach_D, the door plan's approach "
                            "start in D (DoorPlan['approach'].com()[0])")
        X_WD = Pose2.of(door_X_WD, "door_X_WD")
        after = None if door_after_D is None else X_WD.compose(Pose2.of(door_after_D,
                                                                        "door_after_D"))
        objects.append(WorldObject("door", "door", X_WD,
                                   X_WD.compose(Pose2.of(door_approach_D, "door_approach_D")),
                                   after))
    if chair_X_WC is not None:
        if chair_standing_C is None:
            raise DataError("make_world: a chair needs chair_standing_C, the robot's pose after "
                            "the stand-up in the chair's frame")
        X_WC = Pose2.of(chair_X_WC, "chair_X_WC")
        objects.append(WorldObject("chair", "chair", X_WC,
                                   X_WC.compose(Pose2.of(chair_standing_C, "chair_standing_C"))))
    return World(tuple(objects), environment, source)
