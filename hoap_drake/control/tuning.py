"""Tuning the region controllers by Differential Evolution (thesis 5.4.2).

DE picks each region's 3 x 3 gain matrices (and lambda, mu for the fractional controller)
minimising the ISE of the region's loop on its linearisation (eq. 5.15), the whole population
at once; unstable loops (checked at ``stability_points`` postures over the region) score by
their spectral radius instead.

- ``TuningConfig`` (YAML-loadable; no ``from __future__ import annotations``),
  ``region_problem`` -> ``TuningProblem``, ``tune`` -> ``TuningResult``.
- ``design_gains``: the model-based triple-pole starting design (``kp = 3 w^2 H0 + H0 A_qq``,
  ``ki = w^3 H0``, ``kd = 3 w H0``).

Derivations and findings: docs/chapter5.md#tuning-by-differential-evolution
"""

import dataclasses
import logging
import math
import time
import typing

import numpy as np
import scipy.optimize

from hoap_drake.control.closed_loop import (
    closed_loop_matrices,
    controller_batch,
    discretize_plant,
    equilibrium_input,
    simulate_linear_loop,
    spectral_radius,
)
from hoap_drake.control.controllers import ApproximationConfig, FopidGains
from hoap_drake.control.scheduling import OperatingPoint
from hoap_drake.errors import ModelError

__all__ = [
    "TuningConfig",
    "TuningProblem",
    "TuningResult",
    "region_problem",
    "design_gains",
    "decode",
    "evaluate",
    "tune",
]

log = logging.getLogger(__name__)

CONTROLLER_KINDS = ("pid", "fopid")


@dataclasses.dataclass
class TuningConfig:
    """Differential Evolution settings (scipy ``differential_evolution``).

    Attributes:
      maxiter: generations (the thesis: 50).
      popsize: population = popsize x number of parameters (27 for the PID, 29 for the
        fractional controller).
      mutation: DE's differential weight F, or a dithering range [F_min, F_max].
      recombination: crossover probability CR.
      strategy: a scipy DE strategy name.
      kp_max, ki_max, kd_max: bound on |entry| of Kp (N m/rad), Ki (N m/(rad s^lambda)), Kd
        (N m s^mu/rad).
      lam_range, mu_range: [min, max] of the fractional orders, within (0, 1].
      start_design: add the model-based decentralised design to the initial population.
      design_bandwidth: its triple-pole frequency w, rad/s.
      require_stable: score unstable loops by their spectral radius
        (docs/chapter5.md#stability-in-the-fitness).
      order_resolution: lambda and mu are rounded to this with the ``fit`` approximation.
      stability_points: postures spread over the region (ends included) at which the loop
        must be stable; 1 checks the operating point only.
    """

    maxiter: int = 50
    popsize: int = 3
    mutation: list[float] = dataclasses.field(default_factory=lambda: [0.5, 1.0])
    recombination: float = 0.7
    strategy: str = "best1bin"
    kp_max: float = 3000.0
    ki_max: float = 30000.0
    kd_max: float = 150.0
    lam_range: list[float] = dataclasses.field(default_factory=lambda: [0.1, 0.99])
    mu_range: list[float] = dataclasses.field(default_factory=lambda: [0.1, 0.99])
    start_design: bool = True
    design_bandwidth: float = 20.0
    require_stable: bool = True
    order_resolution: float = 0.01
    stability_points: int = 3

    def validate(self, where: str = "tuning") -> None:
        if not isinstance(self.maxiter, int) or self.maxiter < 1:
            raise ModelError(f"{where}.maxiter: expected a positive integer, got {self.maxiter!r}")
        if not isinstance(self.popsize, int) or self.popsize < 1:
            raise ModelError(f"{where}.popsize: expected a positive integer, got {self.popsize!r}")
        if len(self.mutation) not in (1, 2) or not all(0 <= m <= 2 for m in self.mutation):
            raise ModelError(f"{where}.mutation: expected F or [F_min, F_max] within [0, 2]")
        if not 0 <= self.recombination <= 1:
            raise ModelError(f"{where}.recombination: expected a value in [0, 1]")
        for name in ("kp_max", "ki_max", "kd_max", "design_bandwidth", "order_resolution"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ModelError(f"{where}.{name}: expected a positive number, got {v!r}")
        if not isinstance(self.stability_points, int) or self.stability_points < 1:
            raise ModelError(f"{where}.stability_points: expected a positive integer, got "
                             f"{self.stability_points!r}")
        for name in ("lam_range", "mu_range"):
            r = getattr(self, name)
            if len(r) != 2 or not 0 < r[0] <= r[1] <= 1:
                raise ModelError(f"{where}.{name}: expected [min, max] with 0 < min <= max <= 1, "
                                 f"got {r!r}")


@dataclasses.dataclass(frozen=True, eq=False)
class TuningProblem:
    """One region's tuning problem (see ``region_problem``).

    Attributes:
      point: the region's operating point (linearisation).
      reference: (K, n) reference angles in deviation coordinates (``q_ref - q0``), rad.
      x_init: (2n,) initial deviation state; u_init: (n,) initial torque deviation, N m.
      dt: controller period, s. Ad, Bd: the plant discretised at dt.
      name: a label (e.g. "region 0").
      stability_plants: discretised linearisations ``(Ad, Bd)`` at postures over the region,
        on which the loop must be stable (empty: the operating point's alone).
    """

    point: OperatingPoint
    reference: np.ndarray
    x_init: np.ndarray
    u_init: np.ndarray
    dt: float
    Ad: np.ndarray
    Bd: np.ndarray
    name: str = ""
    stability_plants: tuple = ()


def region_problem(point: OperatingPoint, reference, t_start: float, t_end: float,
                   dt: float, name: str = "", params=None,
                   stability_points: int = 1) -> TuningProblem:
    """The problem of the region ``[t_start, t_end)`` of ``reference`` (a ``StandupReference``)
    around ``point``. With ``params`` (the nominal ``TriplePendulumParams``) and
    ``stability_points > 1``, the plant is also linearised at that many postures spread
    evenly over ``[t_start, t_end]`` for the stability check."""
    from hoap_drake.control.scheduling import linearize_triple_pendulum

    k = int(round((t_end - t_start) / dt))
    if k < 1:
        raise ModelError(f"region [{t_start}, {t_end}] s is shorter than one period {dt} s")
    t = t_start + dt * np.arange(k)
    q = reference.sample(t)[0] - point.q0[None, :]
    x_init = reference.state(t_start) - point.x0
    u_init = equilibrium_input(point.A, point.B, x_init)
    Ad, Bd = discretize_plant(point.A, point.B, dt)
    plants = []
    if params is not None and stability_points > 1:
        for tk in np.linspace(t_start, t_end, int(stability_points)):
            A, B, _ = linearize_triple_pendulum(params, reference.sample([tk])[0][0])
            plants.append(discretize_plant(A, B, dt))
    return TuningProblem(point, q, x_init, u_init, dt, Ad, Bd, name, tuple(plants))


def n_parameters(kind: str, n: int = 3) -> int:
    return 3 * n * n + (2 if kind == "fopid" else 0)


def _check_kind(kind: str) -> None:
    if kind not in CONTROLLER_KINDS:
        raise ModelError(f"controller kind {kind!r} is not one of {', '.join(CONTROLLER_KINDS)}")


def bounds(kind: str, config: TuningConfig, n: int = 3) -> list[tuple[float, float]]:
    _check_kind(kind)
    out = ([(-config.kp_max, config.kp_max)] * (n * n) + [(-config.ki_max, config.ki_max)] * (n * n)
           + [(-config.kd_max, config.kd_max)] * (n * n))
    if kind == "fopid":
        out += [tuple(config.lam_range), tuple(config.mu_range)]
    return out


def decode(x: np.ndarray, kind: str, n: int = 3, order_resolution: float | None = None):
    """Parameter matrix ``(n_params, S)`` -> (kp, ki, kd (S, n, n), lam, mu (S,))."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    s = x.shape[1]
    nn = n * n
    kp = x[:nn].T.reshape(s, n, n)
    ki = x[nn:2 * nn].T.reshape(s, n, n)
    kd = x[2 * nn:3 * nn].T.reshape(s, n, n)
    if kind == "fopid":
        lam, mu = x[3 * nn], x[3 * nn + 1]
        if order_resolution:
            lam = np.clip(np.round(lam / order_resolution) * order_resolution, order_resolution, 1.0)
            mu = np.clip(np.round(mu / order_resolution) * order_resolution, order_resolution, 1.0)
    else:
        lam = np.ones(s)
        mu = np.ones(s)
    return kp, ki, kd, lam, mu


def encode(gains: FopidGains, kind: str) -> np.ndarray:
    parts = [gains.kp.ravel(), gains.ki.ravel(), gains.kd.ravel()]
    if kind == "fopid":
        parts.append([gains.lam, gains.mu])
    return np.concatenate(parts)


def design_gains(point: OperatingPoint, bandwidth: float, kind: str,
                 config: TuningConfig | None = None) -> FopidGains:
    """The decentralised triple-pole design on ``point``'s linearisation.

    ``kp = 3 w^2 H0 + H0 A_qq``, ``ki = w^3 H0``, ``kd = 3 w H0`` make every mode's characteristic
    polynomial ``(s + w)^3`` (docs/chapter5.md#model-based-starting-design). Clipped to the
    bounds of ``config``.
    """
    config = config or TuningConfig()
    w = float(bandwidth)
    H0 = point.H0
    a_qq = point.A[1::2][:, 0::2]
    kp = np.clip(3 * w * w * H0 + H0 @ a_qq, -config.kp_max, config.kp_max)
    ki = np.clip(w ** 3 * H0, -config.ki_max, config.ki_max)
    kd = np.clip(3 * w * H0, -config.kd_max, config.kd_max)
    if kind == "fopid":
        return FopidGains(kp, ki, kd, config.lam_range[1], config.mu_range[1])
    return FopidGains.pid(kp, ki, kd)


def evaluate(problem: TuningProblem, x: np.ndarray, kind: str, approximation: ApproximationConfig,
             config: TuningConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fitness of a population ``x`` ((n_params, S)): ``(fitness, ise, spectral radius)``."""
    n = problem.point.q0.size
    res = config.order_resolution if approximation.method == "fit" else None
    kp, ki, kd, lam, mu = decode(x, kind, n, res)
    gains = [FopidGains(kp[i], ki[i], kd[i], lam[i], mu[i]) for i in range(kp.shape[0])]
    batch = controller_batch(gains, approximation, problem.dt)
    rho = spectral_radius(closed_loop_matrices(problem.Ad, problem.Bd, batch))
    for Ad, Bd in problem.stability_plants:
        rho = np.maximum(rho, spectral_radius(closed_loop_matrices(Ad, Bd, batch)))
    sim = simulate_linear_loop(problem.Ad, problem.Bd, batch, problem.reference, problem.x_init,
                               problem.u_init, problem.dt)
    ise = sim.ise
    fitness = ise.copy()
    bad = ~np.isfinite(ise)
    if config.require_stable:
        bad |= ~(rho < 1.0)
    penalty = 1e3 * (1.0 + np.where(np.isfinite(rho), rho, 1e3))
    fitness[bad] = penalty[bad]
    return fitness, ise, rho


@dataclasses.dataclass(frozen=True, eq=False)
class TuningResult:
    """What ``tune`` found.

    Attributes:
      kind: ``pid`` or ``fopid``; name: the problem's label.
      gains: the best ``FopidGains``.
      fitness: its fitness (the ISE when stable), rad^2 s; ise; spectral_radius (the largest
        over the stability postures).
      start_fitness: fitness of the model-based starting design (NaN without it).
      history: best fitness after each generation.
      n_evaluations: candidate loops simulated; n_generations: DE generations. wall_time: s.
      seed: the DE seed.
    """

    kind: str
    name: str
    gains: FopidGains
    fitness: float
    ise: float
    spectral_radius: float
    start_fitness: float
    history: list
    n_evaluations: int
    n_generations: int
    wall_time: float
    seed: int

    def as_dict(self) -> dict:
        return {
            "kind": self.kind, "region": self.name, "gains": self.gains.as_dict(),
            "fitness": self.fitness, "ise": self.ise, "spectral_radius": self.spectral_radius,
            "start_fitness": self.start_fitness, "history": list(self.history),
            "n_evaluations": self.n_evaluations, "n_generations": self.n_generations,
            "wall_time_s": self.wall_time, "seed": self.seed,
        }


def tune(problem: TuningProblem, kind: str, approximation: ApproximationConfig,
         config: TuningConfig, seed: int) -> TuningResult:
    """Differential Evolution of one region's controller; deterministic for a given seed."""
    _check_kind(kind)
    config.validate()
    approximation.validate()
    n = problem.point.q0.size
    b = bounds(kind, config, n)
    x0 = None
    start_fitness = float("nan")
    if config.start_design:
        start = design_gains(problem.point, config.design_bandwidth, kind, config)
        x0 = encode(start, kind)
        start_fitness = float(evaluate(problem, x0[:, None], kind, approximation, config)[0][0])
    history: list[float] = []

    def fitness(x):
        return evaluate(problem, x, kind, approximation, config)[0]

    def callback(intermediate_result):
        history.append(float(intermediate_result.fun))

    mutation = tuple(config.mutation) if len(config.mutation) == 2 else config.mutation[0]
    start = time.perf_counter()
    result = scipy.optimize.differential_evolution(
        fitness, b, strategy=config.strategy, maxiter=config.maxiter, popsize=config.popsize,
        tol=0.0, atol=0.0, mutation=mutation, recombination=config.recombination,
        rng=np.random.default_rng(seed), callback=callback, polish=False,
        init="latinhypercube", updating="deferred", vectorized=True, x0=x0)
    wall = time.perf_counter() - start
    res = config.order_resolution if approximation.method == "fit" else None
    kp, ki, kd, lam, mu = decode(result.x, kind, n, res)
    gains = FopidGains(kp[0], ki[0], kd[0], float(lam[0]), float(mu[0]))
    fit, ise, rho = evaluate(problem, result.x[:, None], kind, approximation, config)
    log.info("%s %s: fitness %.4g (start %.4g) in %d evaluations, %.1f s", kind, problem.name,
             fit[0], start_fitness, result.nfev, wall)
    # scipy counts calls of a vectorised fitness; count candidate evaluations instead.
    n_candidates = int(result.population.shape[0]) * (int(result.nit) + 1)
    return TuningResult(kind, problem.name, gains, float(fit[0]), float(ise[0]), float(rho[0]),
                        start_fitness, history, n_candidates, int(result.nit), wall, int(seed))


#: Convenient alias for type hints of callers.
TuneTask = typing.Tuple[TuningProblem, str, ApproximationConfig, TuningConfig, int]
__all__.append("TuneTask")
