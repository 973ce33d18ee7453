"""The room the robot perceives and plans in: floor plane, obstacle boxes, bounds (thesis 6.2.4).

- `Plane`: n . p + d = 0 with |n| = 1 (eq. 6.4).
- `Obstacle`: an oriented box on the floor (``center``, ``size``, ``rotation`` R_WB,
  ``aabb_min`` / ``aabb_max``).
- `Environment`: the ``floor``, the ``obstacles`` and the room's ``bounds``
  (x_min, x_max, y_min, y_max), all in World, SI.

Plain data (dataclasses and numpy), shared by perception, which fills it, and planning, which
reads it. The files that hold it and its Drake geometry are in `hoap_drake.perception.environment`.
"""

import dataclasses
import math
from typing import Optional

import numpy as np

from hoap_drake.errors import DataError

__all__ = ["Plane", "Obstacle", "Environment"]


@dataclasses.dataclass(frozen=True)
class Plane:
    """The plane n . p + d = 0 (|n| = 1); ``inliers`` is how many points supported it."""

    normal: np.ndarray
    offset: float
    inliers: int = 0

    def __post_init__(self):
        n = np.asarray(self.normal, dtype=float).reshape(3)
        norm = np.linalg.norm(n)
        if not (np.all(np.isfinite(n)) and norm > 0 and math.isfinite(self.offset)):
            raise DataError(f"plane normal {n} / offset {self.offset} must be finite and nonzero")
        object.__setattr__(self, "normal", n / norm)
        object.__setattr__(self, "offset", float(self.offset) / norm)

    @property
    def coefficients(self) -> np.ndarray:
        """(A, B, C, D) of A x + B y + C z + D = 0 (eq. 6.4)."""
        return np.r_[self.normal, self.offset]

    def signed_distance(self, points) -> np.ndarray:
        return np.asarray(points, dtype=float) @ self.normal + self.offset

    def tilt(self) -> float:
        """Angle between the normal and World +z, rad."""
        return math.acos(min(1.0, abs(float(self.normal[2]))))


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """An oriented box on the floor: centre (3,), size (3,) along its axes, R_WB (3, 3)."""

    id: str
    center: np.ndarray
    size: np.ndarray
    rotation: np.ndarray
    aabb_min: np.ndarray
    aabb_max: np.ndarray
    n_points: int = 0

    def __post_init__(self):
        for name, shape in (("center", (3,)), ("size", (3,)), ("rotation", (3, 3)),
                            ("aabb_min", (3,)), ("aabb_max", (3,))):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise DataError(f"obstacle {self.id!r}: {name} must be finite with shape {shape}, "
                                f"got {value.tolist()}")
            object.__setattr__(self, name, value)
        if np.any(self.size < 0):
            raise DataError(f"obstacle {self.id!r}: size {self.size.tolist()} has a negative side")
        R = self.rotation
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise DataError(f"obstacle {self.id!r}: rotation is not a proper rotation matrix")

    @property
    def yaw(self) -> float:
        """Heading of the box's x axis about World z, rad."""
        return math.atan2(self.rotation[1, 0], self.rotation[0, 0])

    def footprint(self) -> np.ndarray:
        """The box's footprint on the floor, 4 x 2 corners (World x-y, counter-clockwise)."""
        hx, hy = self.size[0] / 2, self.size[1] / 2
        local = np.array([[hx, hy, 0], [-hx, hy, 0], [-hx, -hy, 0], [hx, -hy, 0]])
        return (local @ self.rotation.T + self.center)[:, :2]


@dataclasses.dataclass(frozen=True)
class Environment:
    """The floor, the obstacles and the room's interior bounds (x_min, x_max, y_min, y_max)."""

    floor: Plane
    obstacles: tuple = ()
    bounds: Optional[tuple] = None
    frame: str = "world"

    def __post_init__(self):
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if self.bounds is not None:
            b = tuple(float(v) for v in self.bounds)
            if len(b) != 4 or not all(math.isfinite(v) for v in b) or not (b[0] < b[1] and b[2] < b[3]):
                raise DataError(f"environment bounds {self.bounds} must be (x_min, x_max, y_min, "
                                "y_max) with min < max")
            object.__setattr__(self, "bounds", b)
        ids = [o.id for o in self.obstacles]
        if len(set(ids)) != len(ids):
            raise DataError(f"environment obstacles have repeated ids: {ids}")

    def obstacle(self, obstacle_id: str) -> Obstacle:
        for o in self.obstacles:
            if o.id == obstacle_id:
                return o
        raise KeyError(obstacle_id)
