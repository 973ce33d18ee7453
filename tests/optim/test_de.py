"""The DE-over-MathematicalProgram adapter (hoap_drake.optim.de)."""

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram

from hoap_drake.errors import ConfigError
from hoap_drake.optim import (
    DeOptions,
    InfeasibleProgramError,
    RowCache,
    add_vectorized_constraint,
    add_vectorized_cost,
    evaluate_population,
    refine_with_nlp,
    solve_de,
)
from hoap_drake.optim.de import program_bounds


def _toy():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2, "x")
    prog.AddBoundingBoxConstraint(-2, 2, x)
    add_vectorized_cost(prog, lambda X: ((X - 1.0) ** 2).sum(axis=1), x, "distance to (1, 1)")
    add_vectorized_constraint(prog, lambda X: (X[:, 0] + X[:, 1])[:, None], [-np.inf], [1.0], x,
                              "x0 + x1 <= 1")
    return prog, x


def test_de_solves_a_constrained_quadratic():
    prog, _ = _toy()
    res = solve_de(prog, DeOptions(seed=3, population_size=20, max_generations=80))
    # The constrained optimum is the projection of (1, 1) on x0 + x1 = 1: (0.5, 0.5).
    np.testing.assert_allclose(res.x, [0.5, 0.5], atol=2e-3)
    assert res.feasible and res.violations["x0 + x1 <= 1"] == 0.0
    assert res.generations == 80 and len(res.history) == 80


def test_de_is_deterministic_for_a_seed():
    a = solve_de(_toy()[0], DeOptions(seed=7, population_size=10, max_generations=15))
    b = solve_de(_toy()[0], DeOptions(seed=7, population_size=10, max_generations=15))
    c = solve_de(_toy()[0], DeOptions(seed=8, population_size=10, max_generations=15))
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.x, c.x)


def test_population_evaluation_matches_drake_eval_for_every_cost_kind():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(3, "x")
    prog.AddBoundingBoxConstraint(-1, 1, x)
    prog.AddLinearCost(np.array([1.0, -2.0]), 0.5, x[:2])
    prog.AddQuadraticCost(np.diag([2.0, 1.0]), np.array([0.1, 0.2]), x[1:])
    prog.AddCost(lambda z: z[0] * z[1] ** 2, vars=[x[0], x[2]])  # generic, one at a time
    prog.AddLinearConstraint(x[0] - x[2] <= 0.3)
    X = np.random.default_rng(0).uniform(-1, 1, (7, 3))
    cost, viol = evaluate_population(prog, X)
    expected = [sum(float(np.asarray(b.evaluator().Eval(row[prog.FindDecisionVariableIndices(
        b.variables())])).reshape(-1)[0]) for b in prog.GetAllCosts()) for row in X]
    np.testing.assert_allclose(cost, expected, rtol=1e-12)
    (name, v), = viol.items()
    np.testing.assert_allclose(v, np.maximum(X[:, 0] - X[:, 2] - 0.3, 0.0), atol=1e-12)


def test_missing_bounds_name_the_variable():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2, "v")
    prog.AddBoundingBoxConstraint(-1, 1, x[0])
    add_vectorized_cost(prog, lambda X: X.sum(axis=1), x, "sum")
    with pytest.raises(ConfigError, match=r"v\(1\).*not finite"):
        program_bounds(prog)


def test_no_feasible_candidate_names_the_binding_constraint():
    prog = MathematicalProgram()
    y = prog.NewContinuousVariables(2, "y")
    prog.AddBoundingBoxConstraint(-2, 2, y)
    prog.AddQuadraticCost(np.eye(2), np.zeros(2), y)
    add_vectorized_constraint(prog, lambda X: (X ** 2).sum(axis=1)[:, None], [9.0], [np.inf], y,
                              "outside the radius-3 circle")
    add_vectorized_constraint(prog, lambda X: X[:, :1], [-np.inf], [5.0], y, "y0 <= 5")
    with pytest.raises(InfeasibleProgramError,
                       match=r"toy: .*binding constraint is 'outside the radius-3 circle'"):
        solve_de(prog, DeOptions(seed=1, population_size=10, max_generations=10,
                                 description="toy"))
    res = solve_de(prog, DeOptions(seed=1, population_size=10, max_generations=10),
                   require_feasible=False)
    assert not res.feasible and res.violations["outside the radius-3 circle"] > 0.9


def test_row_cache_computes_each_candidate_once():
    calls = []

    def fn(X):
        calls.append(X.shape[0])
        return {"a": X.sum(axis=1), "b": X * 2}

    cache = RowCache(fn)
    X = np.arange(12.0).reshape(4, 3)
    out = cache(X)
    np.testing.assert_array_equal(out["a"], X.sum(axis=1))
    sub = cache(X[[2, 0]])
    np.testing.assert_array_equal(sub["b"], 2 * X[[2, 0]])
    cache(np.vstack([X[1], [9.0, 9.0, 9.0]]))
    assert calls == [4, 1]


def test_vectorized_cost_gives_drake_gradients_by_finite_differences():
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2, "x")
    prog.AddBoundingBoxConstraint(-3, 3, x)
    binding = add_vectorized_cost(prog, lambda X: np.sin(X[:, 0]) * X[:, 1] ** 2, x, "f")
    z = np.array([0.3, -1.2])
    out = binding.evaluator().Eval(InitializeAutoDiff(z))
    grad = ExtractGradient(out).reshape(-1)
    np.testing.assert_allclose(grad, [np.cos(0.3) * 1.44, 2 * np.sin(0.3) * -1.2], rtol=1e-6)


def test_nlp_refinement_polishes_an_early_de_answer():
    prog, _ = _toy()
    res = solve_de(prog, DeOptions(seed=0, population_size=8, max_generations=3))
    ref = refine_with_nlp(prog, res.x, solver="snopt")
    assert ref.success and ref.feasible and ref.improved
    np.testing.assert_allclose(ref.x, [0.5, 0.5], atol=1e-5)


def test_bad_options_are_config_errors():
    with pytest.raises(ConfigError, match="population_size"):
        DeOptions(seed=0, population_size=3)
    with pytest.raises(ConfigError, match="seed"):
        DeOptions(seed=1.5)
    prog, _ = _toy()
    with pytest.raises(ConfigError, match="x0"):
        solve_de(prog, DeOptions(seed=0, x0=[5.0, 0.0]))
    with pytest.raises(ConfigError, match="already used"):
        add_vectorized_cost(prog, lambda X: X[:, 0], prog.decision_variables(),
                            "distance to (1, 1)")


def test_an_all_infeasible_generation_does_not_break_the_cost_call():
    # scipy evaluates the cost on the feasible subset only, which can be empty.
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1, "x")
    prog.AddBoundingBoxConstraint(-1, 1, x)
    seen = []

    def cost(X):
        seen.append(X.shape[0])
        assert X.shape[0] > 0
        return X[:, 0] ** 2

    add_vectorized_cost(prog, cost, x, "x^2")
    add_vectorized_constraint(prog, lambda X: X, [0.99], [np.inf], x, "x >= 0.99")
    res = solve_de(prog, DeOptions(seed=0, population_size=6, max_generations=30))
    assert res.feasible and res.x[0] == pytest.approx(0.99, abs=1e-3)
