"""HOAP-3's stand-up as Drake ``MathematicalProgram``s: imitation, KL, innovation, combined.

Thesis 3.2-3.4.2, algorithms 2 and 3: ``RobotStandup`` (postures, limits, model),
``StandupEvaluator`` (simulates and scores a population of via points);
``imitation_program`` (eq. 3.14), ``kl_program`` (eq. 3.1), ``innovation_program``
(eq. 3.16), ``combined_program`` (eq. 3.18, weight rho).

Derivations and findings: docs/chapter3.md#stand-up-programs
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np
from pydrake.solvers import MathematicalProgram

from hoap_drake.errors import ConfigError, ModelError
from hoap_drake.learning.standup.rewards import (
    HOAP3_TORQUE_LIMIT,
    HOAP3_ZMP_RANGE,
    RewardProfile,
    RewardSpec,
    hoap3_reward_spec,
    reward_profile,
)
from hoap_drake.learning.divergence import normalised_kl
from hoap_drake.learning.standup.rtpm import expected_next_reward, bin_index, reward_bins
from hoap_drake.learning.standup.simulation import PdGains, StandupTiming, simulate_pd
from hoap_drake.optim.de import RowCache, add_vectorized_constraint, add_vectorized_cost
from hoap_drake.robot.joints import joint
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, TriplePendulumParams

__all__ = [
    "JOINT_ROWS",
    "sagittal_angles_of_posture",
    "robot_joint_limits",
    "check_posture",
    "RobotStandup",
    "StandupEvaluator",
    "imitation_program",
    "kl_program",
    "innovation_program",
    "combined_program",
    "DEFAULT_MU",
    "DEFAULT_RHO",
    "DEFAULT_MAX_DELTA",
]

DEFAULT_MU = 10.0
DEFAULT_RHO = 0.5
#: Innovation search half-width around the imitation's via point, rad (20 degrees).
DEFAULT_MAX_DELTA = math.radians(20.0)

#: 3-link joint rows: name, HOAP-3 joint, row of A in ``joint = A q``.
JOINT_ROWS = (
    ("knee", "RLEG_JOINT4", (1.0, -1.0, 0.0)),
    ("hip pitch", "RLEG_JOINT3", (0.0, 1.0, 0.0)),
    ("ankle pitch", "RLEG_JOINT5", (-1.0, 0.0, 0.0)),
    ("waist", "BODY_JOINT1", (0.0, 0.0, 1.0)),
)


def sagittal_angles_of_posture(name: str) -> np.ndarray:
    """Absolute 3-link angles (rad) of a named HOAP-3 posture (``robot.hoap3.posture``).

    Inverts ``sagittal_posture``: ``q1 = -ankle pitch``, ``q2 = hip pitch``, ``q3 = waist``.
    """
    from hoap_drake.robot.hoap3 import posture

    p = posture(name)
    q = np.array([-p["RLEG_JOINT5"], p["RLEG_JOINT3"], p["BODY_JOINT1"]])
    if abs((q[0] - q[1]) - p["RLEG_JOINT4"]) > 1e-9:
        raise ModelError(f"posture {name!r} is not a sagittal (flat-sole) posture")
    return q


def robot_joint_limits() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A (4, 3), lower (4,), upper (4,))``: knee, hip, ankle, waist limits on ``A q``, rad."""
    A = np.array([row for _, _, row in JOINT_ROWS])
    lo = np.array([joint(j).lower for _, j, _ in JOINT_ROWS])
    hi = np.array([joint(j).upper for _, j, _ in JOINT_ROWS])
    return A, lo, hi


def check_posture(q, where: str = "posture") -> np.ndarray:
    """Raise ``ModelError`` naming the joint if the 3-link posture ``q`` (rad) breaks a limit."""
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.size != 3 or not np.all(np.isfinite(q)):
        raise ModelError(f"{where}: expected three finite link angles in rad, got {q!r}")
    A, lo, hi = robot_joint_limits()
    val = A @ q
    for (name, jname, _), v, a, b in zip(JOINT_ROWS, val, lo, hi):
        if not a - 1e-12 <= v <= b + 1e-12:
            raise ModelError(
                f"{where}: {name} ({jname}) = {math.degrees(v):.2f} deg is outside its limits "
                f"[{math.degrees(a):.1f}, {math.degrees(b):.1f}] deg (q = "
                f"{np.degrees(q).round(2).tolist()} deg); move the point inside"
            )
    return q


@dataclasses.dataclass(frozen=True)
class RobotStandup:
    """The robot side of the problem: model, PD, timing, end postures, limits.

    ``q_seated`` / ``q_standing`` default to HOAP-3's ``"seated"`` (the real recording's
    start) and ``"standing"`` postures. ``zmp_range`` is in m from the ankle,
    ``constraint_start`` (s) defaults to the via-point time; ``via_margin`` (rad) widens the
    via point's search box beyond the seated-standing range. ``zmp_margin`` (m) keeps the
    constrained ZMP that far inside both edges of the sole; ``constraint_models`` are further
    3-link models (``TriplePendulumParams``) on which the motion constraints must hold too
    (module docstring: robust constraints; ``params`` alone gives the reward).
    """

    params: TriplePendulumParams = HOAP3_TRIPLE_PENDULUM
    gains: PdGains = PdGains()
    timing: StandupTiming = StandupTiming()
    q_seated: tuple | None = None
    q_standing: tuple | None = None
    zmp_range: tuple = HOAP3_ZMP_RANGE
    torque_limit: float = HOAP3_TORQUE_LIMIT
    constraint_start: float | None = None
    via_margin: float = math.radians(30.0)
    zmp_margin: float = 0.0
    constraint_models: tuple = ()

    def __post_init__(self):
        seated = sagittal_angles_of_posture("seated") if self.q_seated is None else self.q_seated
        standing = (sagittal_angles_of_posture("standing") if self.q_standing is None
                    else self.q_standing)
        object.__setattr__(self, "q_seated", tuple(check_posture(seated, "seated posture")))
        object.__setattr__(self, "q_standing", tuple(check_posture(standing, "standing posture")))
        if self.constraint_start is None:
            object.__setattr__(self, "constraint_start", self.timing.t_via)
        if not 0.0 <= self.constraint_start <= self.timing.t_end:
            raise ConfigError(
                f"RobotStandup.constraint_start = {self.constraint_start} s must lie in "
                f"[0, {self.timing.t_end}] s"
            )
        if not (self.zmp_range[0] < self.zmp_range[1]):
            raise ConfigError(f"RobotStandup.zmp_range: expected (heel, toe), got {self.zmp_range}")
        if not self.torque_limit > 0:
            raise ConfigError("RobotStandup.torque_limit must be positive")
        if not self.via_margin > 0:
            raise ConfigError("RobotStandup.via_margin must be positive (rad)")
        if not (math.isfinite(self.zmp_margin) and self.zmp_margin >= 0.0
                and 2.0 * self.zmp_margin < self.zmp_range[1] - self.zmp_range[0]):
            raise ConfigError(
                f"RobotStandup.zmp_margin = {self.zmp_margin} m: expected 0 <= margin < half "
                f"the sole ({0.5 * (self.zmp_range[1] - self.zmp_range[0]):.3f} m)")
        models = tuple(self.constraint_models)
        for i, m in enumerate(models):
            if not isinstance(m, TriplePendulumParams):
                raise ConfigError(
                    f"RobotStandup.constraint_models[{i}]: expected TriplePendulumParams, got "
                    f"{type(m).__name__}")
        object.__setattr__(self, "constraint_models", models)

    @property
    def zmp_bounds(self) -> tuple[float, float]:
        """The ZMP constraint's range (m from the ankle): the sole less ``zmp_margin``."""
        return (self.zmp_range[0] + self.zmp_margin, self.zmp_range[1] - self.zmp_margin)

    @property
    def models(self) -> tuple:
        """Every 3-link model the motion constraints must hold on: ``params`` first."""
        return (self.params,) + self.constraint_models

    def via_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The via point's search box before the joint limits (see the module docstring)."""
        a, b = np.asarray(self.q_seated), np.asarray(self.q_standing)
        return np.minimum(a, b) - self.via_margin, np.maximum(a, b) + self.via_margin

    def reward_spec(self, kind: str = "polynomial", weights: str = "cubic",
                    reading: str = "symmetric") -> RewardSpec:
        return hoap3_reward_spec(kind, weights, self.timing.t_end, reading, self.zmp_range,
                                 self.torque_limit)


class StandupEvaluator:
    """Simulates and scores via points, memoised per candidate (``RowCache``).

    ``evaluate(Q)`` with ``Q`` ``(S, 3)`` via points returns a dict of arrays: ``q, qd, qdd,
    q_des, tau, zmp, r, r_zmp, r_tau`` (the motion on ``robot.params``), the constraint values
    ``zmp_min, zmp_max`` (after seat-off), ``tau_max`` ``(S, 3)`` (after seat-off),
    ``joint_min, joint_max`` ``(S, 4)``, each the worst case over ``robot.models``.
    ``executor`` (`hoap_drake.parallel`): simulate a population's rows in chunks on its
    workers, each building its own evaluator once from ``(robot, spec)``; the answers are the
    same bit for bit (each row's simulation is independent of the batch).
    """

    def __init__(self, robot: RobotStandup = RobotStandup(), spec: RewardSpec | None = None,
                 *, executor=None):
        self.robot = robot
        self.spec = spec or robot.reward_spec()
        self.executor = executor
        self.t = robot.timing.sample_times
        self.k0 = int(np.searchsorted(self.t, robot.constraint_start - 1e-12))
        self._A, self._lo, self._hi = robot_joint_limits()
        self._cache = RowCache(self._evaluate if executor is None else self._evaluate_on_workers)

    @property
    def cache(self) -> RowCache:
        return self._cache

    def _limits(self, m):
        """Constraint values of one model's simulated batch (after seat-off where it says)."""
        # Joint limits hold for the simulated motion and for the commanded spline.
        joints = np.einsum("ij,skj->ski", self._A, np.concatenate([m.q, m.q_des], axis=1))
        return {
            "zmp_min": m.zmp[:, self.k0:].min(axis=1),
            "zmp_max": m.zmp[:, self.k0:].max(axis=1),
            "tau_max": np.abs(m.tau[:, self.k0:]).max(axis=1),
            "joint_min": joints.min(axis=1),
            "joint_max": joints.max(axis=1),
        }

    def _evaluate(self, Q):
        r = self.robot
        with np.errstate(all="ignore"):
            runs = [simulate_pd(r.q_seated, Q, r.q_standing, params=p, gains=r.gains,
                                timing=r.timing) for p in r.models]
            m = runs[0]
            prof = reward_profile(self.spec, m.t, np.nan_to_num(m.zmp, nan=1e9),
                                  np.nan_to_num(m.tau, nan=1e9))
            bad = np.zeros(m.q.shape[0], dtype=bool)
            for run in runs:
                bad |= ~np.all(np.isfinite(run.q), axis=(1, 2))
            out = {
                "q": m.q, "qd": m.qd, "qdd": m.qdd, "q_des": m.q_des, "tau": m.tau,
                "zmp": m.zmp, "r": prof.r, "r_zmp": prof.r_zmp, "r_tau": prof.r_tau,
            }
            # Robust constraints (every model at once): the worst case over the models.
            limits = [self._limits(run) for run in runs]
            for key in ("zmp_min", "joint_min"):
                out[key] = np.min([lim[key] for lim in limits], axis=0)
            for key in ("zmp_max", "tau_max", "joint_max"):
                out[key] = np.max([lim[key] for lim in limits], axis=0)
        for key in ("zmp_min", "zmp_max", "tau_max", "joint_min", "joint_max"):
            out[key] = np.where(bad[(slice(None),) + (None,) * (out[key].ndim - 1)], np.nan,
                                out[key])
        out["r"] = np.where(bad[:, None], 0.0, out["r"])
        return out

    def _evaluate_on_workers(self, Q):
        from hoap_drake.parallel.population import map_rows

        return map_rows(self.executor, _worker_evaluator, (self.robot, self.spec),
                        _evaluate_rows, Q)

    def evaluate(self, Q) -> dict:
        """Simulate and score via points ``Q`` ``(S, 3)`` or ``(3,)`` (cached)."""
        return self._cache(np.atleast_2d(np.asarray(Q, dtype=float)))

    def profile(self, q_via) -> RewardProfile:
        """The full reward profile (with components) of one via point."""
        out = self.evaluate(q_via)
        m_tau = out["tau"][0]
        return reward_profile(self.spec, self.t, out["zmp"][0], m_tau)


def _worker_evaluator(spec) -> StandupEvaluator:
    """A worker's evaluator of ``(robot, reward spec)`` (built once per worker)."""
    return StandupEvaluator(*spec)


def _evaluate_rows(evaluator: StandupEvaluator, Q) -> dict:
    return evaluator._evaluate(Q)


def _add_via_limits(prog, x, offset: np.ndarray, lo_box, hi_box):
    """Via point ``offset + x`` inside the joint limits: box rows into ``lo_box / hi_box``
    (returned, intersected), the knee row as a LinearConstraint."""
    A, lo, hi = robot_joint_limits()
    # hip row -> q2, ankle row -> -q1, waist row -> q3.
    box_lo = np.array([-hi[2], lo[1], lo[3]]) - offset
    box_hi = np.array([-lo[2], hi[1], hi[3]]) - offset
    lo_box = np.maximum(lo_box, box_lo)
    hi_box = np.minimum(hi_box, box_hi)
    if np.any(lo_box > hi_box):
        raise ConfigError("the via point's search box lies outside the joint limits")
    prog.AddLinearConstraint(A[0:1], [lo[0] - A[0] @ offset], [hi[0] - A[0] @ offset], x) \
        .evaluator().set_description("via point knee limit")
    return lo_box, hi_box


def _add_motion_constraints(prog, x, evaluator: StandupEvaluator,
                            to_via: Callable[[np.ndarray], np.ndarray]):
    robot = evaluator.robot
    A, lo, hi = robot_joint_limits()

    def ev(X):
        return evaluator.evaluate(to_via(X))

    add_vectorized_constraint(
        prog, lambda X: np.column_stack([ev(X)["zmp_min"], ev(X)["zmp_max"]]),
        [robot.zmp_bounds[0], -np.inf], [np.inf, robot.zmp_bounds[1]], x,
        "ZMP inside the sole after seat-off")
    add_vectorized_constraint(
        prog, lambda X: ev(X)["tau_max"], np.full(3, -np.inf), np.full(3, robot.torque_limit), x,
        f"|torque| <= {robot.torque_limit:g} N m after seat-off")
    add_vectorized_constraint(
        prog, lambda X: np.column_stack([ev(X)["joint_min"], ev(X)["joint_max"]]),
        np.concatenate([lo, np.full(4, -np.inf)]), np.concatenate([np.full(4, np.inf), hi]), x,
        "joint limits along the motion")


def _via_program(evaluator: StandupEvaluator, name: str):
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(3, "q_via")
    lo, hi = _add_via_limits(prog, x, np.zeros(3), *evaluator.robot.via_box())
    prog.AddBoundingBoxConstraint(lo, hi, x)
    _add_motion_constraints(prog, x, evaluator, lambda X: X)
    return prog, x


def _imitation_error(evaluator: StandupEvaluator, T, steps: int = 1):
    edges, centres = reward_bins(T.shape[0])
    nxt = expected_next_reward(T, centres, steps)

    def err(r):
        pred = nxt[bin_index(r[:, :-steps], edges)]
        return ((pred - r[:, steps:]) ** 2).sum(axis=1)

    return err


def imitation_program(evaluator: StandupEvaluator, T, *, steps: int = 1):
    """Eq. 3.14 over the via point: returns ``(prog, q_via variables)``."""
    prog, x = _via_program(evaluator, "imitation")
    err = _imitation_error(evaluator, np.asarray(T), steps)
    add_vectorized_cost(prog, lambda X: err(evaluator.evaluate(X)["r"]), x,
                        "imitation (eq. 3.14)")
    return prog, x


def _on_robot_grid(evaluator: StandupEvaluator, human_t, human_r) -> np.ndarray:
    human_t = np.asarray(human_t, dtype=float)
    phase = evaluator.t / evaluator.t[-1]
    return np.interp(phase, human_t / human_t[-1], np.asarray(human_r, dtype=float))


def kl_program(evaluator: StandupEvaluator, human_t, human_mean_r):
    """Eq. 3.1 (the 2013 KL variant) over the via point: ``(prog, q_via variables)``."""
    prog, x = _via_program(evaluator, "kl")
    p = _on_robot_grid(evaluator, human_t, human_mean_r)

    def kl(X):
        return normalised_kl(p[None, :], evaluator.evaluate(X)["r"])

    add_vectorized_cost(prog, kl, x, "KL divergence (eq. 3.1)")
    return prog, x


def innovation_program(evaluator: StandupEvaluator, q_imitation, r_imitation, *,
                       mu: float = DEFAULT_MU, max_delta: float = DEFAULT_MAX_DELTA):
    """Eq. 3.16 over ``Delta q`` around the imitation's via point: ``(prog, Delta q vars)``."""
    q_imitation = check_posture(q_imitation, "imitation via point")
    r_imitation = np.asarray(r_imitation, dtype=float)
    if r_imitation.shape != evaluator.t.shape:
        raise ConfigError(
            f"r_imitation: expected {evaluator.t.size} samples (the robot's grid), got "
            f"{r_imitation.shape}"
        )
    if not (mu > 0 and max_delta > 0):
        raise ConfigError("innovation: mu and max_delta must be positive")
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(3, "delta_q")
    lo, hi = _add_via_limits(prog, x, q_imitation, np.full(3, -max_delta), np.full(3, max_delta))
    prog.AddBoundingBoxConstraint(lo, hi, x)
    to_via = lambda X: q_imitation[None, :] + X
    _add_motion_constraints(prog, x, evaluator, to_via)
    add_vectorized_cost(
        prog, lambda X: np.exp(-mu * (evaluator.evaluate(to_via(X))["r"] - r_imitation)).sum(axis=1),
        x, "innovation (eq. 3.16)")
    return prog, x


def combined_program(evaluator: StandupEvaluator, T, *, rho: float = DEFAULT_RHO,
                     steps: int = 1):
    """Eq. 3.18 (imitation and innovation with weight ``rho``): ``(prog, q_via vars)``."""
    if not 0.0 < rho < 1.0:
        raise ConfigError(f"rho: expected a weight in (0, 1), got {rho}")
    prog, x = _via_program(evaluator, "combined")
    err = _imitation_error(evaluator, np.asarray(T), steps)

    def cost(X):
        r = evaluator.evaluate(X)["r"]
        return (1.0 - rho) * err(r) + rho * (1.0 / np.maximum(r, 1e-3)).sum(axis=1)

    add_vectorized_cost(prog, cost, x, f"imitation + innovation, rho = {rho:g} (eq. 3.18)")
    return prog, x
