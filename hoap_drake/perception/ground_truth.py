"""Ground-truth boxes of a scene's obstacles, from the plant's collision geometry, and the
comparison of perceived boxes with them.

`true_obstacles`: a model's box spans every shape the camera sees, in its first body's frame;
`compare_boxes` -> `Accuracy`: one-to-one Hungarian matching on centre distance within
``gate``; `floor_errors`: the perceived floor against the true one.

Derivations and findings: docs/chapter6.md#ground-truth
"""

import dataclasses
import math

import numpy as np
from pydrake.geometry import Box, Cylinder, Role, Sphere
from scipy.optimize import linear_sum_assignment

from hoap_drake.environment import Environment, Obstacle
from hoap_drake.errors import ConfigError, ModelError


def _shape_points(shape) -> np.ndarray:
    """Points whose bounding box is the shape's, in the shape's frame."""
    if isinstance(shape, Box):
        h = np.array([shape.width(), shape.depth(), shape.height()]) / 2
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return signs * h
    if isinstance(shape, Cylinder):
        a = np.linspace(0, 2 * math.pi, 64, endpoint=False)
        ring = np.column_stack([shape.radius() * np.cos(a), shape.radius() * np.sin(a)])
        half = shape.length() / 2
        return np.vstack([np.column_stack([ring, np.full(len(a), z)]) for z in (-half, half)])
    if isinstance(shape, Sphere):
        r = shape.radius()
        return np.vstack([np.eye(3) * r, -np.eye(3) * r])
    raise ModelError(f"ground truth: shape {type(shape).__name__} is not supported (use boxes, "
                     "cylinders or spheres for obstacles)")


def true_obstacles(plant, scene_graph, plant_context, model_names) -> list[Obstacle]:
    """The true box of each named model instance (its id is the model's name)."""
    inspector = scene_graph.model_inspector()
    out = []
    for name in model_names:
        if not plant.HasModelInstanceNamed(name):
            raise ConfigError(f"ground truth: no model instance named {name!r} in the scene")
        model = plant.GetModelInstanceByName(name)
        bodies = [plant.get_body(b) for b in plant.GetBodyIndices(model)]
        X_WB0 = plant.EvalBodyPoseInWorld(plant_context, bodies[0])
        pts_B0 = []
        for body in bodies:
            X_B0B = X_WB0.inverse() @ plant.EvalBodyPoseInWorld(plant_context, body)
            frame_id = plant.GetBodyFrameIdOrThrow(body.index())
            for gid in inspector.GetGeometries(frame_id, Role.kPerception):
                X_BG = inspector.GetPoseInFrame(gid)
                local = _shape_points(inspector.GetShape(gid))
                X = X_B0B @ X_BG
                pts_B0.append(local @ X.rotation().matrix().T + X.translation())
        if not pts_B0:
            raise ModelError(f"ground truth: model {name!r} has no geometry the camera sees (perception role)")
        pts = np.vstack(pts_B0)
        lo, hi = pts.min(0), pts.max(0)
        R = X_WB0.rotation().matrix()
        centre = X_WB0 @ ((lo + hi) / 2)
        pts_W = pts @ R.T + X_WB0.translation()
        out.append(Obstacle(id=name, center=np.asarray(centre), size=hi - lo, rotation=R,
                            aabb_min=pts_W.min(0), aabb_max=pts_W.max(0)))
    return out


def _size_error(perceived: Obstacle, true: Obstacle) -> float:
    """Largest side difference, over the four headings that describe the same perceived box."""
    yaw_p, yaw_t = perceived.yaw, true.yaw
    best = math.inf
    for quarter in range(4):
        swap = quarter % 2 == 1
        sp = perceived.size[[1, 0, 2]] if swap else perceived.size
        dyaw = abs(math.remainder(yaw_p + quarter * math.pi / 2 - yaw_t, 2 * math.pi))
        if dyaw <= math.pi / 4 + 1e-9:
            best = min(best, float(np.max(np.abs(sp - true.size))))
    return best


@dataclasses.dataclass
class Accuracy:
    """Perceived against true boxes.

    Attributes:
      matches: (true id, perceived id, centre error m, size error m, yaw error rad) per match.
      missed: true ids with no perceived box within the gate.
      phantoms: perceived ids matching no true box.
    """

    matches: list
    missed: list
    phantoms: list

    @property
    def center_error_max(self) -> float:
        return max((m[2] for m in self.matches), default=math.nan)

    @property
    def size_error_max(self) -> float:
        return max((m[3] for m in self.matches), default=math.nan)


def compare_boxes(perceived, true, gate: float = 0.25) -> Accuracy:
    """Matches perceived to true obstacles by centre distance (at most `gate`, m)."""
    perceived, true = list(perceived), list(true)
    if not perceived or not true:
        return Accuracy([], [t.id for t in true], [p.id for p in perceived])
    D = np.linalg.norm(np.array([p.center for p in perceived])[:, None]
                       - np.array([t.center for t in true])[None], axis=2)
    rows, cols = linear_sum_assignment(np.where(D <= gate, D, 1e6))
    matches, used_p, used_t = [], set(), set()
    for r, c in zip(rows, cols):
        if D[r, c] > gate:
            continue
        p, t = perceived[r], true[c]
        yaw_err = abs(math.remainder(p.yaw - t.yaw, math.pi / 2))
        matches.append((t.id, p.id, float(D[r, c]), _size_error(p, t), yaw_err))
        used_p.add(r)
        used_t.add(c)
    return Accuracy(matches, [t.id for k, t in enumerate(true) if k not in used_t],
                    [p.id for k, p in enumerate(perceived) if k not in used_p])


def floor_errors(env: Environment, true_normal=(0.0, 0.0, 1.0), true_height: float = 0.0):
    """(normal error, rad; offset error, m) of the perceived floor against the plane
    n_true . p = true_height; the offset error is measured along the true normal at the
    room's centre."""
    n_true = np.asarray(true_normal, dtype=float)
    n_true = n_true / np.linalg.norm(n_true)
    n = env.floor.normal if env.floor.normal @ n_true >= 0 else -env.floor.normal
    d = env.floor.offset if env.floor.normal @ n_true >= 0 else -env.floor.offset
    angle = math.acos(min(1.0, float(n @ n_true)))
    if env.bounds is not None:
        cx, cy = (env.bounds[0] + env.bounds[1]) / 2, (env.bounds[2] + env.bounds[3]) / 2
    else:
        cx = cy = 0.0
    # The perceived plane's point above (cx, cy) on the true plane, along n_true.
    p0 = np.array([cx, cy, 0.0])
    p0 = p0 + (true_height - n_true @ p0) * n_true
    s = -(n @ p0 + d) / (n @ n_true)
    return angle, abs(float(s))
