"""The same COM query through OMPL's RRTConnect, as an independent check (optional: the
``[bench]`` extra's ``ompl`` package, 2.x Python bindings).

`ompl_plan` plans with `FreeSpace.point_free` as OMPL's validity checker and verifies the raw
path with our exact motion test (``exact_valid``); ``simplify`` runs OMPL's path simplifier.
`ompl_plan_environment` does the same from an `Environment`. Only the first query of a process
is reproducible (OMPL's seed can be set only once).

Derivations and findings: docs/chapter6.md#ompl-check
"""

import math
import time

import numpy as np

from hoap_drake.planning.com_path import footprints, path_length
from hoap_drake.planning.free_space import FreeSpace
from hoap_drake.planning.rrt import PlanningError

_seeded = False


def ompl_available() -> bool:
    try:
        import ompl  # noqa: F401
    except ImportError:
        return False
    return True


def ompl_plan(space: FreeSpace, start, goal, *, seed: int = 0, time_limit: float = 1.0,
              step: float = 0.2, resolution: float = 0.002, simplify: bool = True) -> dict:
    """Plans with OMPL's RRTConnect; returns {path (K x 2), length_m, time_ms, simplify_ms,
    exact_valid, raw_length_m}. Raises PlanningError when OMPL finds no exact solution and
    ImportError when OMPL is not installed."""
    global _seeded
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    if not _seeded:
        try:
            ou.RNG.setSeed(int(seed) + 1)   # OMPL rejects seed 0
        except Exception:   # already started: the bindings print and go on
            pass
        _seeded = True
    if hasattr(ou, "setLogLevel"):
        ou.setLogLevel(ou.LOG_ERROR)
    x0, x1, y0, y1 = space.bounds
    R = space.radius
    state_space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, x0 + R)
    bounds.setHigh(0, x1 - R)
    bounds.setLow(1, y0 + R)
    bounds.setHigh(1, y1 - R)
    state_space.setBounds(bounds)
    ss = og.SimpleSetup(state_space)
    ss.setStateValidityChecker(lambda s: space.point_free((s[0], s[1])))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(resolution)
    a, b = state_space.allocState(), state_space.allocState()
    a[0], a[1] = float(start[0]), float(start[1])
    b[0], b[1] = float(goal[0]), float(goal[1])
    ss.setStartAndGoalStates(a, b)
    planner = og.RRTConnect(si)
    planner.setRange(step)
    ss.setPlanner(planner)
    t = time.perf_counter()
    solved = ss.solve(time_limit)
    solve_ms = (time.perf_counter() - t) * 1e3
    if not (solved and ss.haveExactSolutionPath()):
        raise PlanningError(f"OMPL RRTConnect found no exact path in {time_limit} s "
                            f"({solve_ms:.0f} ms)")
    raw = _states(ss.getSolutionPath())
    t = time.perf_counter()
    if simplify:
        ss.simplifySolution()
    simplify_ms = (time.perf_counter() - t) * 1e3
    path = _states(ss.getSolutionPath())
    exact = all(space.segment_free(p, q) for p, q in zip(path[:-1], path[1:]))
    return {"path": path, "length_m": path_length(path), "raw_length_m": path_length(raw),
            "time_ms": solve_ms, "simplify_ms": simplify_ms, "exact_valid": bool(exact),
            "clearance_min_m": float(min(space.segment_obstacle_distance(p, q)
                                         for p, q in zip(path[:-1], path[1:])))
            if len(space.centres) else math.inf}


def _states(path) -> np.ndarray:
    return np.array([[path.getState(i)[0], path.getState(i)[1]]
                     for i in range(path.getStateCount())])


def ompl_plan_environment(environment, start, goal, *, robot_radius: float, margin: float,
                          **kwargs) -> dict:
    """`ompl_plan` on an `Environment`."""
    space = FreeSpace(footprints(environment), environment.bounds, robot_radius + margin, 0.02)
    return ompl_plan(space, start, goal, **kwargs)
