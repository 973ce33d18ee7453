"""Chapter 5 (fractional control) benchmarks for ``hoap-drake bench``, medians over repeats.

- ``fopid_step_linear_system``: one 1 ms period of the region-sized PI^lambda D^mu (order-8 fits
  of s^-0.6 and s^0.5, 3 x 3 gains, 51 states) as the C++ ``LinearSystem`` of
  ``FractionalPidController``, constant inputs, us per step (goal <= 5 us);
- ``fopid_step_python_leaf``: the same as ``PyFractionalPidController`` (a Python LeafSystem,
  the same matrices); the ratio is Python / C++;
- ``scheduled_step``: the three-region ``GainScheduledController`` step, us;
- ``de_generation``: one DE generation (87 fractional candidates, 2 s at 1 ms, vectorised), s,
  against evaluating the same candidates one by one;
- ``de_region_tuning``: one region's fractional DE tuning, 10 generations of 87, s;
- ``sweep_run``: one 6 s nonlinear run of the mismatch sweep (serial), s, and the throughput of
  8 runs on a 2-process pool over serial (pool start-up included).
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hoap_drake.control.controllers import (
    ApproximationConfig,
    FopidGains,
    FractionalPidController,
    PyFractionalPidController,
)

__all__ = ["run_benchmarks", "table_rows", "controller_step_cost"]


def _bench_gains() -> FopidGains:
    kp = np.array([[404.7, -305.2, -782.6], [1887.7, -102.1, -6281.7], [1097.3, -13.2, 417.5]])
    ki = np.eye(3) * 1000.0
    kd = np.eye(3) * 20.0
    return FopidGains(kp, ki, kd, 0.6, 0.5)


def controller_step_cost(kind: str, steps: int = 3000, dt: float = 1e-3) -> float:
    """Seconds per controller period of the benchmark controller (``kind``: ``linear``,
    ``python`` or ``scheduled``), constant inputs, simulator overhead included."""
    from hoap_drake.control.scheduling import GainScheduledController, Schedule

    gains = _bench_gains()
    approx = ApproximationConfig(method="fit")
    builder = DiagramBuilder()
    if kind == "linear":
        ctrl = builder.AddSystem(FractionalPidController(gains, approx, dt))
    elif kind == "python":
        ctrl = builder.AddSystem(PyFractionalPidController(gains, approx, dt))
    elif kind == "scheduled":
        ctrl = builder.AddSystem(GainScheduledController([gains] * 3, Schedule((0.0, 1.0, 2.0, 3.0)),
                                                         approx, dt))
    else:
        raise ValueError(kind)
    ref = builder.AddSystem(ConstantVectorSource(np.array([0.01, -0.02, 0.03])))
    state = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(ref.get_output_port(), ctrl.GetInputPort("reference"))
    builder.Connect(state.get_output_port(), ctrl.GetInputPort("state"))
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    simulator.AdvanceTo(10 * dt)
    start = time.perf_counter()
    simulator.AdvanceTo((10 + steps) * dt)
    return (time.perf_counter() - start) / steps


def _de_generation() -> tuple[float, float]:
    """(vectorised s per generation, one-by-one s per generation) for 87 candidates."""
    from hoap_drake.control.reference import standup_reference
    from hoap_drake.control.scheduling import operating_points
    from hoap_drake.control.tuning import TuningConfig, bounds, evaluate, region_problem
    from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM

    ref = standup_reference()
    point = operating_points(HOAP3_TRIPLE_PENDULUM, ref, (0.0, 2.0, 4.0, 6.0))[0]
    problem = region_problem(point, ref, 0.0, 2.0, 1e-3, "region 0")
    config = TuningConfig()
    approx = ApproximationConfig(method="fit")
    b = np.array(bounds("fopid", config))
    rng = np.random.default_rng(0)
    pop = b[:, 0:1] + (b[:, 1:2] - b[:, 0:1]) * rng.random((b.shape[0], 87))
    evaluate(problem, pop, "fopid", approx, config)  # warm the approximation cache
    start = time.perf_counter()
    evaluate(problem, pop, "fopid", approx, config)
    vectorised = time.perf_counter() - start
    start = time.perf_counter()
    for k in range(10):
        evaluate(problem, pop[:, k:k + 1], "fopid", approx, config)
    one_by_one = (time.perf_counter() - start) / 10 * 87
    return vectorised, one_by_one


def _de_tuning(maxiter: int = 10) -> float:
    """Wall time of one region's fractional DE tuning (popsize 3, ``maxiter`` generations), s."""
    from hoap_drake.control.reference import standup_reference
    from hoap_drake.control.scheduling import operating_points
    from hoap_drake.control.tuning import TuningConfig, region_problem, tune
    from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM

    ref = standup_reference()
    point = operating_points(HOAP3_TRIPLE_PENDULUM, ref, (0.0, 2.0, 4.0, 6.0))[0]
    problem = region_problem(point, ref, 0.0, 2.0, 1e-3, "region 0", HOAP3_TRIPLE_PENDULUM, 3)
    result = tune(problem, "fopid", ApproximationConfig(method="fit"),
                  TuningConfig(maxiter=maxiter, popsize=3), seed=0)
    return result.wall_time


def _sweep_runs(n: int, workers: int) -> float:
    """Seconds per run of ``n`` nominal-gain sweep runs (serial if ``workers`` == 1)."""
    from hoap_drake.control import experiment as ex
    from hoap_drake.control.parallel import make_map
    from hoap_drake.control.tuning import design_gains

    config = ex.FractionalTask()
    config.sweep.added_mass = list(np.linspace(0.0, 2.0, max(1, n // 2)))
    config.sweep.length_scale = [1.0]
    setup = ex.prepare(config, seed=0)
    gains = {kind: [design_gains(p, 20.0, kind, config.tuning) for p in setup.points]
             for kind in ex.KINDS}
    mapper = make_map("process" if workers > 1 else "serial", workers)
    start = time.perf_counter()
    result = ex.run_sweep(setup, gains, mapper, quiet=True)
    return (time.perf_counter() - start) / result["n_runs"]


def run_benchmarks(repeats: int = 3) -> dict:
    """All benchmarks, each the median of ``repeats`` measurements."""
    repeats = max(1, int(repeats))

    def med(fn):
        return statistics.median(fn() for _ in range(repeats))

    linear = med(lambda: controller_step_cost("linear"))
    python = med(lambda: controller_step_cost("python"))
    scheduled = med(lambda: controller_step_cost("scheduled"))
    gens = [_de_generation() for _ in range(repeats)]
    de_vec = statistics.median(g[0] for g in gens)
    de_loop = statistics.median(g[1] for g in gens)
    de_tune = med(_de_tuning)
    serial = med(lambda: _sweep_runs(8, 1))
    pooled = med(lambda: _sweep_runs(8, 2))
    return {
        "fopid_step_linear_system_us": linear * 1e6,
        "fopid_step_python_leaf_us": python * 1e6,
        "fopid_python_over_linear": python / linear,
        "scheduled_step_us": scheduled * 1e6,
        "de_generation_vectorised_s": de_vec,
        "de_generation_one_by_one_s": de_loop,
        "de_vectorised_speedup": de_loop / de_vec,
        "de_region_tuning_10_generations_s": de_tune,
        "sweep_s_per_run_serial": serial,
        "sweep_s_per_run_pool2": pooled,
        "sweep_pool2_speedup": serial / pooled,
        "repeats": repeats,
    }


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    """(name, median value with unit, ratio or "") rows for the README table."""
    r = results
    return [
        ("PI^lambda D^mu step, Drake LinearSystem (goal <= 5 us)",
         f"{r['fopid_step_linear_system_us']:.2f} us", ""),
        ("PI^lambda D^mu step, Python LeafSystem", f"{r['fopid_step_python_leaf_us']:.2f} us",
         f"{r['fopid_python_over_linear']:.1f}x the LinearSystem"),
        ("gain-scheduled controller step (3 regions, bumpless)", f"{r['scheduled_step_us']:.2f} us",
         ""),
        ("DE generation, 87 fractional candidates x 2 s (vectorised)",
         f"{r['de_generation_vectorised_s']:.3f} s",
         f"{r['de_vectorised_speedup']:.1f}x faster than one by one"),
        ("DE tuning of one region's PI^lambda D^mu, 10 generations x 87",
         f"{r['de_region_tuning_10_generations_s']:.2f} s", ""),
        ("mismatch sweep, one 6 s nonlinear run (serial)", f"{r['sweep_s_per_run_serial']:.2f} s",
         f"{r['sweep_pool2_speedup']:.2f}x throughput with 2 processes"),
    ]
