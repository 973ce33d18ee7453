"""Tuning that values robustness (issue 16): DE with a worst-case fitness over seeded mismatches.

- ``RobustFitnessConfig`` (YAML): the seeded mass and length mismatch cases
  (``mismatch_cases``) whose worst fitness DE minimises, beside the nominal model.
- Chapter 5's reduced-model tuning with that fitness: ``tune_region_robust`` (one region's
  full 3 x 3 gain matrices, the fitness ``max_c J_c`` over the cases' linearised loops, each
  ``J_c`` the ISE if the loop is stable at every stability posture, else the spectral-radius
  penalty of `hoap_drake.control.tuning.evaluate`).
- The decentralised joint controller the full robot uses: ``decentralised_gains`` maps
  per-joint gains ``k`` (ankle, knee, hip; PID or PI^lambda D^mu) to the pendulum's gain
  matrices ``K = S^T diag(k) S`` (``S``: absolute -> relative angles, ``u = S^-T Q``), i.e. a
  PID on each relative joint angle; on HOAP-3 each leg's joint gets ``k / 2``
  (docs/fractional_full.md#the-controller-on-six-joints). ``tune_decentralised_reduced`` tunes
  it on the 3-link model (worst case over regions and cases); ``solve_batch_de`` is the DE
  driver both tunings and the full-plant tuning share (`hoap_drake.optim.de.solve_de`, the
  population's costs from one batch call, the torque limits as a constraint).
- ``check_controller_orders``, ``check_band_for_period``: ConfigError for an order outside
  (-1, 1) or 0 and for an approximation band the controller period cannot represent
  (``w_hi`` at or above the Nyquist frequency ``pi / dt``).

Derivations and findings: docs/fractional_full.md

No ``from __future__ import annotations`` here: ``RobustFitnessConfig`` is loaded from YAML.
"""

import dataclasses
import math
import typing

import numpy as np
from pydrake.solvers import MathematicalProgram

from hoap_drake.control.controllers import ApproximationConfig, FopidGains
from hoap_drake.control.scheduling import operating_points
from hoap_drake.control.tuning import (
    TuningConfig,
    bounds as full_matrix_bounds,
    design_gains,
    encode,
    evaluate,
    region_problem,
)
from hoap_drake.errors import ConfigError, require_number
from hoap_drake.optim.de import (
    DeOptions,
    RowCache,
    add_vectorized_constraint,
    add_vectorized_cost,
    solve_de,
)
from hoap_drake.robot.reduced import TriplePendulumParams

__all__ = [
    "RobustFitnessConfig",
    "mismatch_cases",
    "RELATIVE_ANGLES",
    "decentralised_gains",
    "decentralised_bounds",
    "check_controller_orders",
    "check_band_for_period",
    "solve_batch_de",
    "tune_region_robust",
    "tune_decentralised_reduced",
]

#: ``S``: absolute link angles (q1, q2, q3) -> relative joint angles (ankle, knee, hip).
RELATIVE_ANGLES = np.array([[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]])
#: Names of the decentralised controller's channels, in order.
CHANNELS = ("ankle", "knee", "hip")


@dataclasses.dataclass
class RobustFitnessConfig:
    """The robustness term of the fitness: the worst case over the nominal model and seeded
    mismatches.

    Attributes:
      n_random: random mismatch cases, drawn from the DE seed's own stream.
      added_mass: [min, max] kg added to each link's mass in the random cases.
      length_scale: [min, max] factor on every link length in the random cases.
      overload: also the thesis' +1 kg on every link (a fixed case).
    """

    n_random: int = 2
    added_mass: list[float] = dataclasses.field(default_factory=lambda: [0.0, 1.5])
    length_scale: list[float] = dataclasses.field(default_factory=lambda: [0.9, 1.1])
    overload: bool = True

    def validate(self, where: str = "robust") -> None:
        require_number(self.n_random, f"{where}.n_random", 0, 20, integer=True)
        for name, lo in (("added_mass", 0.0), ("length_scale", 0.5)):
            r = getattr(self, name)
            if len(r) != 2:
                raise ConfigError(f"{where}.{name}: expected [min, max], got {r!r}")
            require_number(r[0], f"{where}.{name}[0]", lo, 5.0)
            require_number(r[1], f"{where}.{name}[1]", r[0], 5.0,
                           why="max must not be below min")


def mismatch_cases(nominal: TriplePendulumParams, config: RobustFitnessConfig,
                   seed: int) -> list[tuple[str, TriplePendulumParams]]:
    """``[(label, params)]``: the nominal model, +1 kg per link (``overload``), and
    ``n_random`` seeded draws of an added mass (the same on every link) and a length scale."""
    cases = [("nominal", nominal)]
    if config.overload:
        cases.append(("+1 kg per link", TriplePendulumParams(
            nominal.lengths, tuple(m + 1.0 for m in nominal.masses))))
    rng = np.random.default_rng(int(seed))
    for k in range(int(config.n_random)):
        dm = float(rng.uniform(*config.added_mass))
        sc = float(rng.uniform(*config.length_scale))
        cases.append((f"+{dm:.2f} kg x{sc:.2f}", TriplePendulumParams(
            tuple(v * sc for v in nominal.lengths), tuple(m + dm for m in nominal.masses))))
    return cases


# --------------------------------------------------------------------------------------------
# Checks (bad input)
# --------------------------------------------------------------------------------------------
def check_controller_orders(lam, mu, where: str = "controller") -> tuple[float, float]:
    """``(lambda, mu)`` if each is a fractional order in (-1, 1) other than 0, or exactly 1
    (the integer term); ConfigError naming the field otherwise."""
    out = []
    for name, v in (("lambda", lam), ("mu", mu)):
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if ok and v != 1.0:
            ok = -1.0 < v < 1.0 and v != 0.0
        if not ok:
            raise ConfigError(f"{where}.{name} = {v!r}: a fractional order must lie in (-1, 1) "
                              f"and not be 0 (1 is the integer-order term)")
        if v < 0:
            raise ConfigError(f"{where}.{name} = {v!r}: the PI^lambda D^mu takes positive orders "
                              f"(the integral is I^lambda = s^-lambda); give {abs(v):g}")
        out.append(float(v))
    return out[0], out[1]


def check_band_for_period(approximation: ApproximationConfig, dt: float,
                          where: str = "approximation") -> None:
    """ConfigError unless ``0 < dt`` and the band's top ``w_hi`` (rad/s) is below the
    Nyquist frequency ``pi / dt`` of the controller period (Tustin maps the whole axis into
    ``[0, pi / dt)``: a band reaching beyond it cannot be represented)."""
    require_number(dt, f"{where}: time step", 0.0, 1.0, lo_open=True, unit="s")
    nyquist = math.pi / dt
    if not approximation.w_hi < nyquist:
        raise ConfigError(
            f"{where}.w_hi = {approximation.w_hi:g} rad/s: at or above the Nyquist frequency "
            f"pi / dt = {nyquist:.0f} rad/s of the {dt * 1e3:g} ms controller period; lower "
            f"w_hi (e.g. {nyquist / 3:.0f}) or shorten the period")
    if approximation.prewarp is not None and not approximation.prewarp < nyquist:
        raise ConfigError(f"{where}.prewarp = {approximation.prewarp:g} rad/s: at or above the "
                          f"Nyquist frequency {nyquist:.0f} rad/s")


# --------------------------------------------------------------------------------------------
# The decentralised controller
# --------------------------------------------------------------------------------------------
def decentralised_gains(x, kind: str) -> FopidGains:
    """``x = [kp (3), ki (3), kd (3)]`` (+ ``[lambda, mu]`` for ``fopid``), per relative joint
    (ankle, knee, hip; N m/rad, N m/(rad s^lambda), N m s^mu/rad) -> the pendulum's
    ``FopidGains`` with ``K = S^T diag(k) S``."""
    x = np.asarray(x, dtype=float).reshape(-1)
    need = 11 if kind == "fopid" else 9
    if x.size != need:
        raise ConfigError(f"decentralised {kind} gains: expected {need} numbers, got {x.size}")
    S = RELATIVE_ANGLES
    kp, ki, kd = (S.T @ np.diag(x[3 * i:3 * i + 3]) @ S for i in range(3))
    if kind == "fopid":
        return FopidGains(kp, ki, kd, float(x[9]), float(x[10]))
    return FopidGains.pid(kp, ki, kd)


def decentralised_bounds(kind: str, kp_max: float, ki_max: float, kd_max: float,
                         lam_range, mu_range) -> list[tuple[float, float]]:
    """Box of the decentralised parameters: gains in ``[0, max]`` (a positive PID per joint),
    orders in their ranges."""
    b = [(0.0, kp_max)] * 3 + [(0.0, ki_max)] * 3 + [(0.0, kd_max)] * 3
    if kind == "fopid":
        b += [tuple(lam_range), tuple(mu_range)]
    return b


def _as_full_matrix_population(X: np.ndarray, kind: str) -> np.ndarray:
    """Decentralised population ``(S, 9|11)`` -> tuning's encoding ``(n_params, S)``."""
    cols = [encode(decentralised_gains(row, kind), kind) for row in X]
    return np.array(cols).T


# --------------------------------------------------------------------------------------------
# DE driver
# --------------------------------------------------------------------------------------------
def solve_batch_de(batch: typing.Callable[[np.ndarray], dict], bounds, *, seed: int,
                   population_size: int, generations: int, x0=None,
                   torque_limited: bool = False, description: str = "tuning",
                   progress: bool = False, checkpoint=None, mutation=(0.5, 1.0),
                   recombination: float = 0.7, strategy: str = "best1bin"):
    """DE over the box ``bounds`` with `hoap_drake.optim.de.solve_de`.

    ``batch(X)`` maps a population ``(S, d)`` to ``{"cost": (S,)}`` (and ``"torque_ratio":
    (S,)``, the peak commanded torque over the manual's peak, when ``torque_limited``: then
    ``torque_ratio <= 1`` is a constraint). Each candidate is evaluated once (``RowCache``).
    ``mutation``, ``recombination``, ``strategy``: as `DeOptions`. Returns the ``DeResult``
    (the best candidate even if it breaks the torque constraint: its ``feasible`` says so)."""
    lo = np.array([b[0] for b in bounds], dtype=float)
    hi = np.array([b[1] for b in bounds], dtype=float)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(len(bounds), "k")
    prog.AddBoundingBoxConstraint(lo, hi, z)
    cache = RowCache(batch)
    add_vectorized_cost(prog, lambda X: cache(X)["cost"], z, f"{description}: worst-case cost")
    if torque_limited:
        add_vectorized_constraint(prog, lambda X: cache(X)["torque_ratio"][:, None],
                                  [-np.inf], [1.0], z, f"{description}: torque / manual peak")
    options = DeOptions(seed=int(seed), population_size=int(population_size),
                        max_generations=int(generations),
                        x0=None if x0 is None else np.clip(np.asarray(x0, float), lo, hi),
                        description=description, progress=progress, checkpoint=checkpoint,
                        mutation=mutation, recombination=float(recombination),
                        strategy=strategy)
    return solve_de(prog, options, require_feasible=False)


def _worst_case(problems, kind: str, approximation: ApproximationConfig,
                tuning: TuningConfig, population: np.ndarray) -> np.ndarray:
    """``max`` over ``problems`` of tuning's fitness of ``population`` (n_params, S)."""
    worst = None
    for problem in problems:
        f = evaluate(problem, population, kind, approximation, tuning)[0]
        worst = f if worst is None else np.maximum(worst, f)
    return worst


def case_problems(setup, region: int, cases) -> list:
    """The region's tuning problem on each case's model (linearised at the nominal
    reference's operating posture of the region), `setup` an experiment ``Setup``."""
    a, b = setup.boundaries[region], setup.boundaries[region + 1]
    out = []
    for label, params in cases:
        point = operating_points(params, setup.reference, setup.boundaries)[region]
        out.append(region_problem(point, setup.reference, a, b, setup.dt,
                                  f"region {region}, {label}", params,
                                  setup.config.tuning.stability_points))
    return out


def tune_region_robust(setup, region: int, kind: str, cases, seed: int, *,
                       population_size: int | None = None, generations: int | None = None):
    """Chapter 5's DE of one region's full-matrix controller with the worst-case fitness.
    Returns ``(FopidGains, DeResult)``."""
    c = setup.config
    problems = case_problems(setup, region, cases)
    b = full_matrix_bounds(kind, c.tuning)
    start = encode(design_gains(setup.points[region], c.tuning.design_bandwidth, kind, c.tuning),
                   kind)

    def batch(X):
        return {"cost": _worst_case(problems, kind, c.approximation, c.tuning, X.T)}

    n = len(b)
    result = solve_batch_de(batch, b, seed=seed,
                            population_size=population_size or c.tuning.popsize * n,
                            generations=generations or c.tuning.maxiter, x0=start,
                            description=f"{kind} region {region} (robust)",
                            mutation=tuple(c.tuning.mutation) if len(c.tuning.mutation) == 2
                            else c.tuning.mutation[0],
                            recombination=c.tuning.recombination, strategy=c.tuning.strategy)
    from hoap_drake.control.tuning import decode

    kp, ki, kd, lam, mu = decode(result.x, kind, 3,
                                 c.tuning.order_resolution if c.approximation.method == "fit"
                                 else None)
    return FopidGains(kp[0], ki[0], kd[0], float(lam[0]), float(mu[0])), result


def tune_decentralised_reduced(setup, kind: str, cases, seed: int, bounds, x0, *,
                               population_size: int, generations: int):
    """The decentralised controller (one gain set for the whole stand-up) tuned on the 3-link
    model: fitness ``max`` over regions and cases. Returns ``(FopidGains, DeResult)``."""
    c = setup.config
    problems = [p for i in range(len(setup.points)) for p in case_problems(setup, i, cases)]
    res = c.tuning.order_resolution if c.approximation.method == "fit" else None

    def batch(X):
        X = np.array(X, dtype=float)
        if kind == "fopid" and res:
            X[:, 9:] = np.clip(np.round(X[:, 9:] / res) * res, res, 1.0)
        return {"cost": _worst_case(problems, kind, c.approximation, c.tuning,
                                    _as_full_matrix_population(X, kind))}

    result = solve_batch_de(batch, bounds, seed=seed, population_size=population_size,
                            generations=generations, x0=x0,
                            description=f"{kind} decentralised on the 3-link model")
    x = np.array(result.x, dtype=float)
    if kind == "fopid" and res:
        x[9:] = np.clip(np.round(x[9:] / res) * res, res, 1.0)
    return decentralised_gains(x, kind), result
