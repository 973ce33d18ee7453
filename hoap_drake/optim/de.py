"""Differential Evolution over a Drake ``MathematicalProgram``, and Drake NLP refinement.

The thesis solves every optimisation of chapters 3-5 with Differential Evolution (Storn and
Price 1997). A problem is posed as a ``MathematicalProgram`` (bounded variables, costs,
constraints) and solved by scipy's Differential Evolution (its solver driven one generation at a
time, as ``differential_evolution`` drives it):

- ``solve_de(prog, DeOptions)`` -> ``DeResult``; raises ``InfeasibleProgramError`` when the
  best final candidate violates a constraint (``require_feasible=False`` returns it instead).
- ``add_vectorized_cost``, ``add_vectorized_constraint``: costs / constraints evaluated over a
  whole population in one call; ``RowCache`` memoises a shared simulation per candidate.
- ``program_bounds``, ``evaluate_population``: the search box and the population's costs and
  violations.
- ``refine_with_nlp``: SNOPT / IPOPT from the DE answer -> ``RefineResult``.
- ``DeOptions.checkpoint``: the run's state saved atomically every generation; a run resumes
  from it and ends bit for bit as the uninterrupted one.

Every variable needs finite bounds (``ConfigError`` otherwise); seeds are explicit.

Derivations and findings: docs/optimisation.md#differential-evolution-adapter,
docs/optimisation.md#checkpoint-and-resume
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import logging
import math
import os
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import NonlinearConstraint

from hoap_drake.errors import ConfigError, DataError, HoapDrakeError
from hoap_drake.io import write_bytes_atomic

__all__ = [
    "DeOptions",
    "DeResult",
    "RefineResult",
    "InfeasibleProgramError",
    "RowCache",
    "add_vectorized_cost",
    "add_vectorized_constraint",
    "program_bounds",
    "evaluate_population",
    "solve_de",
    "refine_with_nlp",
]

_log = logging.getLogger(__name__)

#: Attribute of a MathematicalProgram holding its batch functions by evaluator description.
_REGISTRY_ATTR = "_hoap_vectorized"
#: A constraint component counts as satisfied within this absolute tolerance.
FEASIBILITY_TOL = 1e-9


class InfeasibleProgramError(HoapDrakeError):
    """Differential Evolution ended without a candidate that satisfies every constraint."""


@dataclasses.dataclass(frozen=True)
class DeOptions:
    """Settings of one Differential Evolution run (scipy names in brackets).

    Attributes:
        seed: seeds the initial population and scipy's generator (``rng``); required.
        population_size: members of the population, exactly (drawn by Latin hypercube here).
        max_generations: generations after the initial population (``maxiter``).
        mutation: differential weight F, or a (min, max) dither range.
        recombination: crossover probability CR.
        strategy: scipy strategy name, e.g. ``best1bin``, ``best1exp`` (the thesis'), ``rand1bin``.
        tol, atol: scipy's convergence test on the population's cost spread (0: run all
            generations).
        x0: optional candidate placed in the initial population (e.g. a known feasible answer).
        progress: show a tqdm bar per generation.
        description: a name for messages (e.g. "imitation (eq. 3.14)").
        checkpoint: a folder for the run's state, saved atomically after every generation;
            a run that finds a state there goes on from it (another problem's: ConfigError).
    """

    seed: int
    population_size: int = 30
    max_generations: int = 100
    mutation: float | tuple[float, float] = (0.5, 1.0)
    recombination: float = 0.7
    strategy: str = "best1bin"
    tol: float = 0.0
    atol: float = 0.0
    x0: Sequence[float] | None = None
    progress: bool = False
    description: str = "program"
    checkpoint: str | os.PathLike | None = None

    def __post_init__(self):
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool):
            raise ConfigError(f"DeOptions.seed: expected an integer seed, got {self.seed!r}")
        if int(self.population_size) < 5:
            raise ConfigError(
                f"DeOptions.population_size: expected at least 5 members, got "
                f"{self.population_size}; DE needs 5 distinct members to mutate"
            )
        if int(self.max_generations) < 1:
            raise ConfigError(
                f"DeOptions.max_generations: expected a positive count, got {self.max_generations}"
            )
        if not 0.0 <= float(self.recombination) <= 1.0:
            raise ConfigError(
                f"DeOptions.recombination: expected a probability in [0, 1], got "
                f"{self.recombination}"
            )


@dataclasses.dataclass
class DeResult:
    """The outcome of ``solve_de``.

    Attributes:
        x: best candidate, ordered as ``prog.decision_variables()``.
        cost: total cost at ``x``.
        feasible: every constraint holds at ``x`` (within ``FEASIBILITY_TOL``).
        violations: largest violation of each constraint at ``x``, by description (0 if held).
        generations, evaluations: generations run and candidates evaluated.
        converged: scipy's convergence flag (``tol`` / ``atol`` met).
        message: scipy's message.
        wall_time_s: wall-clock time of the run.
        population, population_costs: final population and its costs (inf where infeasible).
        history: best cost after each generation (inf while no member is feasible).
    """

    x: np.ndarray
    cost: float
    feasible: bool
    violations: dict[str, float]
    generations: int
    evaluations: int
    converged: bool
    message: str
    wall_time_s: float
    population: np.ndarray
    population_costs: np.ndarray
    history: list[float]


@dataclasses.dataclass
class RefineResult:
    """The outcome of ``refine_with_nlp`` from a DE answer.

    ``improved`` is true when the NLP's answer is feasible and costs less than the start.
    """

    solver: str
    success: bool
    x: np.ndarray
    cost: float
    feasible: bool
    violations: dict[str, float]
    start_cost: float
    improved: bool
    wall_time_s: float
    message: str


# --------------------------------------------------------------------------------------------
# Vectorised costs and constraints attached to a program
# --------------------------------------------------------------------------------------------
def _registry(prog) -> dict:
    reg = getattr(prog, _REGISTRY_ATTR, None)
    if reg is None:
        reg = {}
        setattr(prog, _REGISTRY_ATTR, reg)
    return reg


def _unique_description(prog, description: str) -> str:
    if not isinstance(description, str) or not description:
        raise ConfigError("description: give each vectorised cost or constraint a non-empty name")
    if description in _registry(prog):
        raise ConfigError(
            f"description {description!r} is already used in this program; names must be "
            f"unique so the DE adapter can find each batch function"
        )
    return description


def _finite_difference_stencil(v: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    n = v.size
    h = step * np.maximum(1.0, np.abs(v))
    rows = np.repeat(v[None, :], 2 * n + 1, axis=0)
    idx = np.arange(n)
    rows[1 + idx, idx] += h
    rows[1 + n + idx, idx] -= h
    return rows, h


def _scalar_wrapper(batch_fn: Callable, n_out: int | None, fd_step: float):
    """One-candidate evaluator for Drake (float or AutoDiffXd) over a batch function.

    AutoDiffXd inputs get central finite differences, all 2n+1 stencil points in one batch,
    chained with the input's own gradient.
    """
    from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue

    def fn(z):
        z = np.asarray(z)
        if z.dtype == object:
            if not isinstance(z.flat[0], AutoDiffXd):
                raise ConfigError(
                    "vectorised cost/constraint: only float and AutoDiffXd inputs are "
                    "supported (symbolic evaluation is not)"
                )
            v = np.asarray(ExtractValue(z), dtype=float).ravel()
            dz = np.asarray(ExtractGradient(z), dtype=float).reshape(v.size, -1)
            rows, h = _finite_difference_stencil(v, fd_step)
            out = np.asarray(batch_fn(rows), dtype=float)
            out = out.reshape(rows.shape[0], -1)
            n = v.size
            grad = (out[1:1 + n] - out[1 + n:]) / (2.0 * h[:, None])  # (n, m)
            chained = grad.T @ dz  # (m, n_deriv)
            values = [AutoDiffXd(float(out[0, j]), chained[j]) for j in range(out.shape[1])]
            if n_out is None:
                return values[0]
            return np.array(values, dtype=object)
        out = np.asarray(batch_fn(np.asarray(z, dtype=float)[None, :]), dtype=float)
        if n_out is None:
            return float(out.reshape(-1)[0])
        return out.reshape(-1)

    return fn


def add_vectorized_cost(prog, batch_fn: Callable[[np.ndarray], np.ndarray], vars,
                        description: str, *, fd_step: float = 1e-6):
    """Add a cost whose values over a population come from one call ``batch_fn(X)``.

    ``batch_fn`` maps ``X`` of shape ``(S, len(vars))`` to costs ``(S,)``. The cost is also
    added to ``prog`` as an ordinary Python cost (one candidate at a time, AutoDiffXd by
    central finite differences of relative step ``fd_step``), so Drake's own solvers and
    ``binding.evaluator().Eval`` work on it. Returns the ``Binding[Cost]``.
    """
    name = _unique_description(prog, description)
    binding = prog.AddCost(_scalar_wrapper(batch_fn, None, fd_step), vars=vars, description=name)
    _registry(prog)[name] = batch_fn
    return binding


def add_vectorized_constraint(prog, batch_fn: Callable[[np.ndarray], np.ndarray], lb, ub, vars,
                              description: str, *, fd_step: float = 1e-6):
    """Add ``lb <= g(x) <= ub`` whose values over a population come from ``batch_fn(X)``.

    ``batch_fn`` maps ``(S, len(vars))`` to ``(S, m)`` with ``m = len(lb)``. Also added to
    ``prog`` as an ordinary Python constraint (see ``add_vectorized_cost``). Returns the
    ``Binding[Constraint]``.
    """
    lb = np.atleast_1d(np.asarray(lb, dtype=float))
    ub = np.atleast_1d(np.asarray(ub, dtype=float))
    if lb.shape != ub.shape or lb.ndim != 1:
        raise ConfigError(
            f"{description}: lb and ub must be 1-D of one length, got {lb.shape} and {ub.shape}"
        )
    if np.any(lb > ub):
        raise ConfigError(f"{description}: a lower bound exceeds its upper bound")
    name = _unique_description(prog, description)
    binding = prog.AddConstraint(_scalar_wrapper(batch_fn, lb.size, fd_step), lb, ub, vars=vars,
                                 description=name)
    _registry(prog)[name] = batch_fn
    return binding


class RowCache:
    """Memoise a batch function per candidate row, for costs and constraints sharing one run.

    ``cache(X)`` returns ``fn(X)`` (a dict of arrays with leading size ``S``, or an array),
    computing only rows not seen in the last ``capacity`` rows, all in one call of ``fn``.
    scipy's DE evaluates the constraints on a whole population and then the cost on its
    feasible subset; with this, each candidate is simulated once.
    """

    def __init__(self, fn: Callable[[np.ndarray], dict | np.ndarray], capacity: int = 4096):
        self._fn = fn
        self._capacity = int(capacity)
        self._rows: dict[bytes, object] = {}
        self.calls = 0
        self.rows_computed = 0

    def __call__(self, X: np.ndarray):
        X = np.ascontiguousarray(np.atleast_2d(np.asarray(X, dtype=float)))
        keys = [row.tobytes() for row in X]
        missing = [i for i, k in enumerate(keys) if k not in self._rows]
        if missing:
            # Unique missing rows only.
            uniq = {}
            for i in missing:
                uniq.setdefault(keys[i], i)
            idx = list(uniq.values())
            out = self._fn(X[idx])
            self.calls += 1
            self.rows_computed += len(idx)
            for j, i in enumerate(idx):
                self._rows[keys[i]] = _take(out, j)
            while len(self._rows) > self._capacity:
                self._rows.pop(next(iter(self._rows)))
        parts = [self._rows[k] for k in keys]
        return _stack(parts)


def _take(out, j):
    if isinstance(out, dict):
        return {k: v[j] for k, v in out.items()}
    return np.asarray(out)[j]


def _stack(parts):
    if isinstance(parts[0], dict):
        return {k: np.stack([p[k] for p in parts]) for k in parts[0]}
    return np.stack(parts)


# --------------------------------------------------------------------------------------------
# Reading a program
# --------------------------------------------------------------------------------------------
def _indices(prog, binding) -> np.ndarray:
    return np.asarray(prog.FindDecisionVariableIndices(binding.variables()), dtype=int)


def program_bounds(prog) -> tuple[np.ndarray, np.ndarray]:
    """The search box ``(lower, upper)`` from the program's bounding-box constraints.

    Raises ``ConfigError`` naming a variable whose bound is missing or infinite, or whose
    bounds cross.
    """
    n = prog.num_vars()
    if n == 0:
        raise ConfigError("the program has no decision variables; add some before solving")
    lower = np.full(n, -np.inf)
    upper = np.full(n, np.inf)
    for binding in prog.bounding_box_constraints():
        idx = _indices(prog, binding)
        ev = binding.evaluator()
        lower[idx] = np.maximum(lower[idx], ev.lower_bound())
        upper[idx] = np.minimum(upper[idx], ev.upper_bound())
    variables = prog.decision_variables()
    for i in range(n):
        if not (math.isfinite(lower[i]) and math.isfinite(upper[i])):
            raise ConfigError(
                f"decision variable {variables[i].get_name()}: bounds [{lower[i]}, {upper[i]}] "
                f"are not finite; Differential Evolution needs a finite box: add "
                f"prog.AddBoundingBoxConstraint(lo, hi, var)"
            )
        if lower[i] > upper[i]:
            raise ConfigError(
                f"decision variable {variables[i].get_name()}: lower bound {lower[i]} exceeds "
                f"upper bound {upper[i]}"
            )
    return lower, upper


def _cost_terms(prog):
    reg = _registry(prog)
    terms = []
    for k, binding in enumerate(prog.GetAllCosts()):
        ev = binding.evaluator()
        idx = _indices(prog, binding)
        name = ev.get_description() or f"cost {k} ({type(ev).__name__})"
        kind = type(ev).__name__
        if ev.get_description() in reg:
            fn = reg[ev.get_description()]
            terms.append((name, lambda X, fn=fn, idx=idx: np.asarray(fn(X[:, idx]), float).reshape(-1)))
        elif kind == "LinearCost":
            a, b = np.asarray(ev.a()), float(ev.b())
            terms.append((name, lambda X, a=a, b=b, idx=idx: X[:, idx] @ a + b))
        elif kind == "QuadraticCost":
            Q, b, c = np.asarray(ev.Q()), np.asarray(ev.b()), float(ev.c())
            terms.append((name, lambda X, Q=Q, b=b, c=c, idx=idx:
                          0.5 * np.einsum("si,ij,sj->s", X[:, idx], Q, X[:, idx])
                          + X[:, idx] @ b + c))
        else:
            terms.append((name, lambda X, ev=ev, idx=idx:
                          np.array([float(np.asarray(ev.Eval(x[idx])).reshape(-1)[0]) for x in X])))
    return terms


def _constraint_terms(prog):
    reg = _registry(prog)
    terms = []
    for k, binding in enumerate(prog.GetAllConstraints()):
        ev = binding.evaluator()
        kind = type(ev).__name__
        if kind == "BoundingBoxConstraint":
            continue
        idx = _indices(prog, binding)
        desc = ev.get_description()
        name = desc or f"constraint {k} ({kind})"
        lb = np.asarray(ev.lower_bound(), dtype=float)
        ub = np.asarray(ev.upper_bound(), dtype=float)
        if desc in reg:
            fn = reg[desc]
            m = lb.size
            g = (lambda X, fn=fn, idx=idx, m=m:
                 np.asarray(fn(X[:, idx]), float).reshape(X.shape[0], m))
        elif kind in ("LinearConstraint", "LinearEqualityConstraint"):
            A = np.asarray(ev.GetDenseA())
            g = lambda X, A=A, idx=idx: X[:, idx] @ A.T
        else:
            g = (lambda X, ev=ev, idx=idx:
                 np.array([np.asarray(ev.Eval(x[idx]), float).reshape(-1) for x in X]))
        terms.append((name, g, lb, ub))
    return terms


def _violation(g: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        below = np.where(np.isfinite(lb), lb - g, -np.inf)
        above = np.where(np.isfinite(ub), g - ub, -np.inf)
    v = np.maximum(np.maximum(below, above), 0.0)
    return np.where(np.isnan(g), np.inf, v)


def evaluate_population(prog, X) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Total cost ``(S,)`` and each constraint's largest violation ``(S,)`` over a population.

    ``X`` is ``(S, prog.num_vars())`` in ``prog.decision_variables()`` order, or one candidate
    ``(num_vars,)``. A cost that returns NaN counts as ``inf``.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if X.shape[1] != prog.num_vars():
        raise ConfigError(
            f"population: expected {prog.num_vars()} columns (the program's decision "
            f"variables), got {X.shape[1]}"
        )
    violations = {}
    for name, g, lb, ub in _constraint_terms(prog):
        violations[name] = _violation(g(X), lb, ub).max(axis=1)
    cost = np.zeros(X.shape[0])
    for _, fn in _cost_terms(prog):
        cost = cost + fn(X)
    cost = np.where(np.isnan(cost), np.inf, cost)
    return cost, violations


# --------------------------------------------------------------------------------------------
# Solving
# --------------------------------------------------------------------------------------------
def _latin_hypercube(rng: np.random.Generator, n: int, d: int) -> np.ndarray:
    """``n`` points in the unit cube, one in each of ``n`` strata per dimension."""
    cut = (np.arange(n)[:, None] + rng.random((n, d))) / n
    for j in range(d):
        cut[:, j] = cut[rng.permutation(n), j]
    return cut


def _infeasible_message(description, violations_best, population_violations) -> str:
    ranked = sorted(violations_best.items(), key=lambda kv: -kv[1])
    binding_name, amount = ranked[0]
    shares = ", ".join(
        f"{name!r} {100.0 * float(np.mean(v > FEASIBILITY_TOL)):.0f} %"
        for name, v in population_violations.items()
    )
    return (
        f"{description}: Differential Evolution found no feasible candidate; the binding "
        f"constraint is {binding_name!r} (violated by {amount:.4g} at the best candidate); share "
        f"of the final population violating each: {shares}; relax that constraint, widen the "
        f"variables' bounds or run more generations"
    )


def _scipy_solver():
    """scipy's ``DifferentialEvolutionSolver``: the engine of ``differential_evolution``, run
    here one generation at a time so that its state can be saved and restored between
    generations (``differential_evolution`` itself cannot resume)."""
    try:
        from scipy.optimize._differentialevolution import DifferentialEvolutionSolver
    except ImportError as e:  # pragma: no cover - scipy moved its private module
        raise ConfigError(f"this scipy ({e}) has no DifferentialEvolutionSolver; install the "
                          "scipy version pyproject.toml names") from e
    return DifferentialEvolutionSolver


#: scipy's messages (scipy.optimize._optimize._status_message).
_MESSAGE_MAXITER = "Maximum number of iterations has been exceeded."
_MESSAGE_CONVERGED = "Optimization terminated successfully."


def _fingerprint(prog, options: DeOptions, lower, upper, costs, constraints) -> str:
    """SHA-256 of what fixes a run: the options but ``progress`` / ``checkpoint``, the box,
    the costs' and constraints' names and bounds, and the program's cost and violations at the
    box's centre (so that the same program over other data differs too)."""
    centre = 0.5 * (lower + upper)
    cost, viol = evaluate_population(prog, centre)
    settings = {k: v for k, v in dataclasses.asdict(options).items()
                if k not in ("progress", "checkpoint")}
    settings["x0"] = None if options.x0 is None else [float(v).hex() for v in options.x0]
    settings["mutation"] = [float(v).hex() for v in np.atleast_1d(options.mutation)]
    doc = {
        "options": {k: (v if not isinstance(v, float) else v.hex()) for k, v in settings.items()},
        "lower": [float(v).hex() for v in lower], "upper": [float(v).hex() for v in upper],
        "costs": [name for name, _ in costs],
        "constraints": [[name, [float(v).hex() for v in lb], [float(v).hex() for v in ub]]
                        for name, _, lb, ub in constraints],
        "centre_cost": float(cost[0]).hex(),
        "centre_violations": {k: float(v[0]).hex() for k, v in viol.items()},
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


#: The file of a DE checkpoint folder (one .npz, replaced atomically every generation).
CHECKPOINT_FILE = "de_state.npz"


def _save_state(folder: Path, solver, meta: dict) -> None:
    # Everything of the solver a generation changes (checked against vars(solver)): the
    # population and its energies, feasibility and violations, the generator, the shuffled
    # index the samples are drawn from, the dithered F, the evaluation count.
    meta = dict(meta, rng=solver.random_number_generator.bit_generator.state,
                nfev=int(solver._nfev), scale=np.asarray(solver.scale, dtype=float).tolist())
    buf = io.BytesIO()
    try:
        np.savez_compressed(buf, population=solver.population,
                            random_population_index=solver._random_population_index,
                            population_energies=solver.population_energies,
                            feasible=solver.feasible,
                            constraint_violation=solver.constraint_violation,
                            meta=np.array(json.dumps(meta)))
    except Exception as e:
        # Ctrl-C / SIGTERM inside zipfile's writer surfaces as zipfile's own error when the
        # archive closes: raise the interruption itself (the CLI's one line, exit 130 / 143).
        context = e.__context__
        while context is not None:
            if not isinstance(context, Exception):
                raise context from None
            context = context.__context__
        raise
    write_bytes_atomic(folder / CHECKPOINT_FILE, buf.getvalue())


def _load_state(folder: Path, fingerprint: str, description: str) -> dict | None:
    path = folder / CHECKPOINT_FILE
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            state = {k: data[k] for k in ("population", "population_energies", "feasible",
                                          "constraint_violation", "random_population_index")}
            meta = json.loads(str(data["meta"]))
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as e:
        raise DataError(f"{path}: not a readable DE checkpoint ({type(e).__name__}: {e}); "
                        f"remove it to start {description} again") from e
    if meta.get("fingerprint") != fingerprint:
        raise ConfigError(f"{description}: the resume folder {folder} holds the state of another "
                          f"problem ({meta.get('description', '?')!r}: its program, options or "
                          f"seed differ); give a new folder, or the one this problem wrote")
    state["meta"] = meta
    return state


def solve_de(prog, options: DeOptions, *, require_feasible: bool = True) -> DeResult:
    """Minimise the program's total cost by Differential Evolution subject to its constraints.

    What is read from ``prog``: docs/optimisation.md#what-the-adapter-reads-from-the-program.
    With ``options.checkpoint`` (a folder) the state after every generation is saved there
    atomically, and a run finds it there and goes on from it: the result equals the
    uninterrupted run's bit for bit (docs/optimisation.md#checkpoint-and-resume). Raises
    ``InfeasibleProgramError`` (unless ``require_feasible`` is false) when the best final
    candidate violates a constraint, naming the binding constraint.
    """
    if not isinstance(options, DeOptions):
        raise ConfigError(f"options: expected a DeOptions, got {type(options).__name__}")
    lower, upper = program_bounds(prog)
    n = lower.size
    costs = _cost_terms(prog)
    if not costs:
        raise ConfigError(f"{options.description}: the program has no cost to minimise")
    constraints = _constraint_terms(prog)
    rng = np.random.default_rng(int(options.seed))
    pop = int(options.population_size)
    init = lower + _latin_hypercube(rng, pop, n) * (upper - lower)
    x0 = None
    if options.x0 is not None:
        x0 = np.asarray(options.x0, dtype=float).reshape(-1)
        if x0.size != n or np.any(x0 < lower) or np.any(x0 > upper):
            raise ConfigError(
                f"{options.description}: x0 must hold {n} values inside the variables' bounds"
            )
    evaluations = [0]

    def objective(Xt):
        X = np.atleast_2d(np.asarray(Xt, dtype=float).T) if np.ndim(Xt) == 2 else \
            np.asarray(Xt, dtype=float)[None, :]
        evaluations[0] += X.shape[0]
        if X.shape[0] == 0:  # scipy asks for the costs of an empty feasible subset
            return np.empty(0)
        total = np.zeros(X.shape[0])
        for _, fn in costs:
            total = total + fn(X)
        return np.where(np.isnan(total), np.inf, total)

    scipy_constraints = []
    for name, g, lb, ub in constraints:
        def fun(Xt, g=g, lb=lb):
            X = np.asarray(Xt, dtype=float)
            X = X.T if X.ndim == 2 else X[None, :]
            if X.shape[0] == 0:
                return np.empty((lb.size, 0))
            out = g(X)  # (S, m)
            out = np.where(np.isnan(out), np.inf, out)
            return out.T if np.ndim(Xt) == 2 else out[0]
        scipy_constraints.append(NonlinearConstraint(fun, lb, ub))

    folder = fingerprint = state = None
    if options.checkpoint is not None:
        folder = Path(options.checkpoint)
        fingerprint = _fingerprint(prog, options, lower, upper, costs, constraints)
        state = _load_state(folder, fingerprint, options.description)

    # What differential_evolution(..., polish=False, updating="deferred", vectorized=True)
    # does, one generation at a time.
    solver = _scipy_solver()(
        objective, list(zip(lower, upper)), strategy=options.strategy,
        maxiter=int(options.max_generations), popsize=1, tol=float(options.tol),
        atol=float(options.atol), mutation=options.mutation,
        recombination=float(options.recombination),
        rng=np.random.default_rng(rng.integers(2**63)), polish=False, init=init, x0=x0,
        updating="deferred", vectorized=True, constraints=scipy_constraints)
    history: list[float] = []
    generation, finished, converged, spent = 0, False, False, 0.0
    if state is not None:
        meta = state["meta"]
        solver.population = state["population"]
        solver.population_energies = state["population_energies"]
        solver.feasible = state["feasible"]
        solver.constraint_violation = state["constraint_violation"]
        solver._random_population_index = state["random_population_index"]
        solver._nfev = int(meta["nfev"])
        scale = meta["scale"]   # F, or the dither range until generation 1 draws one
        solver.scale = tuple(scale) if isinstance(scale, list) else float(scale)
        solver.random_number_generator.bit_generator.state = meta["rng"]
        generation, finished, converged = int(meta["generation"]), bool(meta["finished"]), \
            bool(meta["converged"])
        history = [float(v) for v in meta["history"]]
        evaluations[0] = int(meta["evaluations"])
        spent = float(meta["wall_time_s"])
        _log.info("%s: resumed from %s at generation %d", options.description, folder,
                  generation)
    maxiter = int(options.max_generations)
    bar = None
    if options.progress and not finished:
        from tqdm import tqdm
        bar = tqdm(total=maxiter, initial=generation, desc=options.description, unit="gen",
                   leave=False)
    start = time.perf_counter()

    def checkpoint():
        if folder is not None:
            _save_state(folder, solver, {
                "fingerprint": fingerprint, "description": options.description,
                "generation": generation, "finished": finished, "converged": converged,
                "history": history, "evaluations": evaluations[0],
                "wall_time_s": spent + time.perf_counter() - start})

    try:
        with solver:
            if generation == 0 and not finished:
                # The initial population's energies (feasible members only), as solve() does.
                if np.all(np.isinf(solver.population_energies)):
                    solver.feasible, solver.constraint_violation = (
                        solver._calculate_population_feasibilities(solver.population))
                    solver.population_energies[solver.feasible] = (
                        solver._calculate_population_energies(
                            solver.population[solver.feasible]))
                    solver._promote_lowest_energy()
                checkpoint()
            while not finished:
                next(solver)
                generation += 1
                history.append(float(solver.population_energies[0]))
                if bar is not None:
                    bar.update(1)
                converged = bool(solver.converged())
                finished = converged or generation >= maxiter
                checkpoint()
    finally:
        if bar is not None:
            bar.close()
    wall = spent + time.perf_counter() - start
    x = np.asarray(solver.x, dtype=float)
    message = _MESSAGE_CONVERGED if converged else _MESSAGE_MAXITER
    cost, viol = evaluate_population(prog, x)
    violations = {k: float(v[0]) for k, v in viol.items()}
    feasible = all(v <= FEASIBILITY_TOL for v in violations.values())
    if solver._wrapped_constraints:
        maxcv = float(np.max(np.concatenate([c.violation(x) for c in
                                             solver._wrapped_constraints])))
        if maxcv > 0:
            converged = False
            message = f"The solution does not satisfy the constraints, MAXCV = {maxcv}"
    population = np.asarray(solver._scale_parameters(solver.population), dtype=float)
    population_costs = np.asarray(solver.population_energies, dtype=float).copy()
    if not feasible and require_feasible:
        _, pop_viol = evaluate_population(prog, population)
        raise InfeasibleProgramError(
            _infeasible_message(options.description, violations, pop_viol)
        )
    result = DeResult(
        x=x,
        cost=float(cost[0]),
        feasible=feasible,
        violations=violations,
        generations=generation,
        evaluations=int(evaluations[0]),
        converged=converged if feasible else False,
        message=message,
        wall_time_s=wall,
        population=population,
        population_costs=population_costs,
        history=history,
    )
    _log.info("%s: DE cost %.6g after %d generations (%d evaluations, %.2f s), feasible %s",
              options.description, result.cost, result.generations, result.evaluations, wall,
              feasible)
    return result


def refine_with_nlp(prog, x_start, *, solver: str = "snopt", max_iterations: int = 200,
                    description: str = "program") -> RefineResult:
    """Refine a candidate (e.g. ``DeResult.x``) with a Drake NLP solver from that start.

    ``solver`` is ``"snopt"`` or ``"ipopt"``. Vectorised costs and constraints get gradients
    by central finite differences (``add_vectorized_cost``). Returns the solver's answer with
    its cost and feasibility as the adapter measures them, and whether it improved on the
    start (feasible and cheaper). Never raises for a failed solve: ``success`` says.
    """
    from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

    x_start = np.asarray(x_start, dtype=float).reshape(-1)
    if x_start.size != prog.num_vars():
        raise ConfigError(f"x_start: expected {prog.num_vars()} values, got {x_start.size}")
    options = SolverOptions()
    if solver == "snopt":
        impl = SnoptSolver()
        options.SetOption(impl.solver_id(), "Major iterations limit", int(max_iterations))
    elif solver == "ipopt":
        impl = IpoptSolver()
        options.SetOption(impl.solver_id(), "max_iter", int(max_iterations))
        options.SetOption(impl.solver_id(), "print_level", 0)
    else:
        raise ConfigError(f"solver: expected 'snopt' or 'ipopt', got {solver!r}")
    if not impl.available():
        raise ConfigError(f"solver {solver!r} is not available in this Drake build")
    start_cost, start_viol = evaluate_population(prog, x_start)
    t0 = time.perf_counter()
    result = impl.Solve(prog, x_start, options)
    wall = time.perf_counter() - t0
    x = np.asarray(result.GetSolution(prog.decision_variables()), dtype=float)
    lower, upper = program_bounds(prog)
    x = np.clip(x, lower, upper)
    cost, viol = evaluate_population(prog, x)
    violations = {k: float(v[0]) for k, v in viol.items()}
    feasible = all(v <= FEASIBILITY_TOL for v in violations.values())
    start_feasible = all(float(v[0]) <= FEASIBILITY_TOL for v in start_viol.values())
    improved = bool(feasible and (cost[0] < start_cost[0] or not start_feasible))
    status = result.get_solution_result()
    _log.info("%s: %s refinement %s, cost %.6g -> %.6g (%.2f s)", description, solver, status,
              start_cost[0], cost[0], wall)
    return RefineResult(
        solver=solver,
        success=bool(result.is_success()),
        x=x,
        cost=float(cost[0]),
        feasible=feasible,
        violations=violations,
        start_cost=float(start_cost[0]),
        improved=improved,
        wall_time_s=wall,
        message=str(status),
    )
