"""DE checkpoint and resume (hoap_drake.optim.de, ``DeOptions.checkpoint``): a run stopped
after some generations and resumed from its folder ends with exactly the uninterrupted run's
result; a folder of another problem, options or seed is a one-line error."""

import dataclasses

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.optim import DeOptions, InfeasibleProgramError, add_vectorized_constraint, \
    add_vectorized_cost, solve_de
from hoap_drake.optim.de import CHECKPOINT_FILE


class Stop(Exception):
    """Stands for an interruption (Ctrl-C, a killed job) in the middle of a generation."""


def _program(target=1.0, stop_after=None):
    """A constrained Rosenbrock-like program; the cost raises Stop on call ``stop_after``."""
    calls = [0]
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(3, "x")
    prog.AddBoundingBoxConstraint(-2, 2, x)

    def cost(X):
        calls[0] += 1
        if stop_after is not None and calls[0] == stop_after:
            raise Stop
        return (100.0 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (target - X[:, :-1]) ** 2).sum(axis=1)

    add_vectorized_cost(prog, cost, x, "rosenbrock")
    add_vectorized_constraint(prog, lambda X: X.sum(axis=1)[:, None], [-np.inf], [2.5], x,
                              "sum <= 2.5")
    return prog, calls


OPTIONS = DeOptions(seed=11, population_size=12, max_generations=40, mutation=(0.5, 1.0))


def _same(a, b):
    np.testing.assert_array_equal(a.x, b.x)
    assert a.cost == b.cost
    np.testing.assert_array_equal(a.population, b.population)
    np.testing.assert_array_equal(a.population_costs, b.population_costs)
    assert a.history == b.history
    assert (a.generations, a.evaluations, a.converged, a.message) == \
        (b.generations, b.evaluations, b.converged, b.message)


def test_a_checkpointed_run_equals_a_plain_one(tmp_path):
    plain = solve_de(_program()[0], OPTIONS)
    saved = solve_de(_program()[0], dataclasses.replace(OPTIONS, checkpoint=tmp_path / "de"))
    _same(plain, saved)
    assert (tmp_path / "de" / CHECKPOINT_FILE).is_file()


@pytest.mark.parametrize("stop_after", [1, 2, 9, 30])
def test_resume_after_an_interruption_is_bit_for_bit_the_uninterrupted_run(tmp_path, stop_after):
    reference = solve_de(_program()[0], OPTIONS)
    options = dataclasses.replace(OPTIONS, checkpoint=tmp_path)
    prog, _ = _program(stop_after=stop_after)
    with pytest.raises(Stop):
        solve_de(prog, options)
    # A new process would build the program again: a fresh one, with an empty cache.
    prog, calls = _program()
    resumed = solve_de(prog, options)
    _same(reference, resumed)
    # Only the generations after the last saved one are computed again. Cost calls: the
    # centre probe, the initial population, one per generation, the final answer; the run
    # stopped in call k had saved generation k - 3 (none when it stopped before gen. 0's end).
    saved = stop_after - 3
    again = (1 + OPTIONS.max_generations) if saved < 0 else OPTIONS.max_generations - saved
    assert calls[0] == 1 + again + 1


def test_a_finished_run_is_read_back_without_evaluating(tmp_path):
    options = dataclasses.replace(OPTIONS, checkpoint=tmp_path)
    first = solve_de(_program()[0], options)
    prog, calls = _program()
    again = solve_de(prog, options)
    _same(first, again)
    assert calls[0] <= 2   # the centre probe and the final answer, no generation


def test_a_folder_of_another_problem_is_a_one_line_error(tmp_path):
    options = dataclasses.replace(OPTIONS, checkpoint=tmp_path)
    solve_de(_program()[0], dataclasses.replace(options, max_generations=3))
    for prog, opts in ((_program()[0], dataclasses.replace(options, max_generations=3, seed=12)),
                       (_program()[0], options),
                       (_program(target=0.5)[0], dataclasses.replace(options,
                                                                      max_generations=3))):
        with pytest.raises(ConfigError, match="holds the state of another problem") as e:
            solve_de(prog, opts)
        assert "\n" not in str(e.value)


def test_a_corrupt_checkpoint_names_the_file(tmp_path):
    (tmp_path / CHECKPOINT_FILE).write_bytes(b"not a checkpoint")
    with pytest.raises(DataError, match=CHECKPOINT_FILE):
        solve_de(_program()[0], dataclasses.replace(OPTIONS, checkpoint=tmp_path))


def test_an_infeasible_run_resumes_to_the_same_error(tmp_path):
    def program():
        prog = MathematicalProgram()
        x = prog.NewContinuousVariables(2, "x")
        prog.AddBoundingBoxConstraint(-1, 1, x)
        add_vectorized_cost(prog, lambda X: (X ** 2).sum(axis=1), x, "norm")
        add_vectorized_constraint(prog, lambda X: X.sum(axis=1)[:, None], [3.0], [np.inf], x,
                                  "sum >= 3")
        return prog

    options = DeOptions(seed=0, population_size=6, max_generations=5, checkpoint=tmp_path)
    with pytest.raises(InfeasibleProgramError) as first:
        solve_de(program(), options)
    with pytest.raises(InfeasibleProgramError) as again:
        solve_de(program(), options)
    assert str(first.value) == str(again.value)


def test_an_interruption_while_saving_is_raised_as_itself(tmp_path, monkeypatch):
    # Ctrl-C inside numpy's zip writer makes zipfile fail to close; the interruption, not
    # zipfile's ValueError, reaches the caller, and the state saved before stays whole.
    import numpy.lib.format as npformat

    options = dataclasses.replace(OPTIONS, max_generations=2, checkpoint=tmp_path)
    solve_de(_program()[0], options)
    before = (tmp_path / CHECKPOINT_FILE).read_bytes()
    real = npformat.write_array
    calls = [0]

    def interrupted(*args, **kwargs):
        calls[0] += 1
        if calls[0] == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(npformat, "write_array", interrupted)
    with pytest.raises(KeyboardInterrupt):
        solve_de(_program()[0], dataclasses.replace(options, checkpoint=tmp_path / "new"))
    monkeypatch.setattr(npformat, "write_array", real)
    assert not (tmp_path / "new" / CHECKPOINT_FILE).exists()
    assert (tmp_path / CHECKPOINT_FILE).read_bytes() == before
