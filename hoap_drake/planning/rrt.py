"""Bi-directional RRT (RRT-Connect, Kuffner and LaValle 2000), thesis 6.3.1, algorithms 5-8.

EXTEND (algorithm 5), CONNECT (algorithm 7) and the planner (algorithm 8), with trees from the
start and the goal that swap roles each iteration.

`rrt_connect` is generic over a configuration space given by callables (sampling, point and
motion validity); randomness only through the `numpy.random.Generator` passed in, so a seed
gives the same path. Failure raises `PlanningError` with the statistics.

Derivations and findings: docs/chapter6.md#rrt-connect
"""

import dataclasses
import math
import time

import numpy as np

from hoap_drake.errors import HoapDrakeError

TRAPPED, ADVANCED, REACHED = "trapped", "advanced", "reached"


class PlanningError(HoapDrakeError):
    """No path: a start or goal in collision, or none found within the iteration budget.

    ``stats`` holds what the planner saw (iterations, tree sizes, closest approach, ...).
    """

    def __init__(self, message: str, stats: dict | None = None):
        super().__init__(message)
        self.stats = dict(stats or {})


class Tree:
    """Vertices (n x d) with parent links, in preallocated arrays."""

    def __init__(self, root, capacity: int = 1024):
        root = np.asarray(root, dtype=float)
        self.nodes = np.empty((capacity, root.size))
        self.parent = np.empty(capacity, dtype=np.int64)
        self.nodes[0] = root
        self.parent[0] = -1
        self.n = 1

    def add(self, q, parent: int) -> int:
        if self.n == len(self.nodes):
            self.nodes = np.concatenate([self.nodes, np.empty_like(self.nodes)])
            self.parent = np.concatenate([self.parent, np.empty_like(self.parent)])
        self.nodes[self.n] = q
        self.parent[self.n] = parent
        self.n += 1
        return self.n - 1

    def nearest(self, q) -> int:
        d = self.nodes[:self.n] - q
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def branch(self, i: int) -> np.ndarray:
        """The vertices from the root to vertex i."""
        out = []
        while i >= 0:
            out.append(self.nodes[i])
            i = int(self.parent[i])
        return np.array(out[::-1])


@dataclasses.dataclass
class RrtResult:
    """A path from start to goal (K x d) and the statistics of the search."""

    path: np.ndarray
    stats: dict
    trees: tuple


def extend(tree: Tree, q, step: float, motion_free) -> tuple[str, int]:
    """Algorithm 5: (status, index of q_new or -1)."""
    i = tree.nearest(q)
    q_near = tree.nodes[i]
    delta = q - q_near
    dist = math.sqrt(float(delta @ delta))
    if dist <= step:
        q_new, status = q, REACHED
    else:
        q_new, status = q_near + delta * (step / dist), ADVANCED
    if dist == 0.0:
        return REACHED, i
    if not motion_free(q_near, q_new):
        return TRAPPED, -1
    return status, tree.add(q_new, i)


def connect(tree: Tree, q, step: float, motion_free) -> tuple[str, int]:
    """Algorithm 7: EXTEND while it advances."""
    while True:
        status, i = extend(tree, q, step, motion_free)
        if status != ADVANCED:
            return status, i


def closest_approach(a: Tree, b: Tree) -> float:
    """The least distance between a vertex of `a` and one of `b`."""
    A, B = a.nodes[:a.n], b.nodes[:b.n]
    best = math.inf
    for k in range(0, len(A), 512):
        d = A[k:k + 512, None, :] - B[None]
        best = min(best, float(np.sqrt(np.einsum("ijk,ijk->ij", d, d).min())))
    return best


def rrt_connect(start, goal, sample, motion_free, *, step: float, max_iterations: int,
                rng: np.random.Generator) -> RrtResult:
    """Algorithm 8. `sample(rng)` draws a free configuration; `motion_free(a, b)` tells whether
    the straight motion a -> b is free. Raises PlanningError with the statistics on failure."""
    if not step > 0:
        raise PlanningError(f"RRT step must be > 0, got {step}")
    if max_iterations < 1:
        raise PlanningError(f"max_iterations must be >= 1, got {max_iterations}")
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    t0 = time.perf_counter()
    ta, tb = Tree(start), Tree(goal)
    a_is_start = True
    stats = {"iterations": 0}
    if motion_free(start, goal):
        stats.update(iterations=0, start_tree=1, goal_tree=1, direct=True,
                     time_ms=(time.perf_counter() - t0) * 1e3)
        return RrtResult(np.array([start, goal]), stats, (ta, tb))
    for k in range(1, max_iterations + 1):
        q_rand = sample(rng)
        status, i_new = extend(ta, q_rand, step, motion_free)
        if status != TRAPPED:
            q_new = ta.nodes[i_new].copy()
            status_b, j = connect(tb, q_new, step, motion_free)
            if status_b == REACHED:
                pa, pb = ta.branch(i_new), tb.branch(j)
                path = np.vstack([pa, pb[::-1][1:]])
                if not a_is_start:
                    path = path[::-1]
                trees = (ta, tb) if a_is_start else (tb, ta)
                stats.update(iterations=k, start_tree=trees[0].n, goal_tree=trees[1].n,
                             direct=False, time_ms=(time.perf_counter() - t0) * 1e3)
                return RrtResult(path, stats, trees)
        ta, tb = tb, ta
        a_is_start = not a_is_start
    trees = (ta, tb) if a_is_start else (tb, ta)
    stats.update(iterations=max_iterations, start_tree=trees[0].n, goal_tree=trees[1].n,
                 closest_approach_m=closest_approach(*trees), direct=False,
                 time_ms=(time.perf_counter() - t0) * 1e3)
    raise PlanningError(
        f"RRT-Connect found no path in {max_iterations} iterations: start tree "
        f"{trees[0].n} vertices, goal tree {trees[1].n}, closest approach "
        f"{stats['closest_approach_m']:.3f} m between them; raise max_iterations, or the free "
        "space may not connect start and goal (lower the margin or move an obstacle)", stats)
