"""`hoap-drake bench`: speed figures measured in one run, as medians and ratios.

- ``standing``: the realtime factor of the `standing` scenario's diagram (our CoP system,
  loggers and fall monitor in the loop; no recording) against the same plant stepped bare (the
  same directives, plant config and in-plant PD, a constant desired state, nothing else), so
  the overhead of our systems is a ratio measured on the same machine in the same minute.
- ``standing_recorded``: the same with the Meshcat recording on.
- ``standing_point_feet``: the `standing` scenario with the corner-point soles
  (``hoap3_point_feet.urdf``) instead of the hydroelastic boxes, no recording.
- ``triple_pendulum_inverse_dynamics``: the cost per sample of the vectorised closed-form
  inverse dynamics (thesis eq. 2.34) on 100,000 samples.

The machine is noisy (2 cores): every figure is the median of `repeats` runs.
"""

from __future__ import annotations

import copy
import statistics
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hoap_drake.robot.hoap3 import posture, posture_vector
from hoap_drake.scenarios.config import load_scenario, set_robot_model_file, shipped_scenarios
from hoap_drake.scenarios.posture import AddScenarioPlant, ScenarioHandles
from hoap_drake.scenarios.runner import make_meshcat, set_initial_state, simulate

#: Simulated time per timed run, s.
BENCH_DURATION = 3.0


def _bare_standing_rtf(scenario) -> float:
    builder = DiagramBuilder()
    plant, _, model = AddScenarioPlant(builder, scenario)
    q = posture_vector(plant, model, posture(scenario.robot.initial_posture))
    source = builder.AddSystem(ConstantVectorSource(np.r_[q, np.zeros_like(q)]))
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(model))
    simulator = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    handles = ScenarioHandles(plant, None, model, q, [], None, {})
    set_initial_state(scenario, handles, context, np.random.default_rng(scenario.random_seed))
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(scenario.simulation_duration)
    return scenario.simulation_duration / (time.perf_counter() - start)


def _project_standing_rtf(scenario, record: bool) -> float:
    meshcat = make_meshcat() if record else None
    handles, simulator, monitor, wall = simulate(scenario, meshcat=meshcat, quiet=True)
    if monitor.failure:
        raise RuntimeError(f"benchmark run failed: {monitor.failure}")
    return simulator.get_context().get_time() / wall


def _triple_pendulum_cost(n: int = 100_000) -> float:
    from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, triple_pendulum_inverse_dynamics

    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-1, 1, (n, 3)) for _ in range(3))
    start = time.perf_counter()
    triple_pendulum_inverse_dynamics(HOAP3_TRIPLE_PENDULUM, q, qd, qdd)
    return (time.perf_counter() - start) / n


def run_benchmarks(repeats: int = 3, quiet: bool = True) -> dict:
    """Runs every benchmark `repeats` times (interleaved); returns medians, ratios and raw runs."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    scenario = copy.deepcopy(load_scenario(shipped_scenarios()["standing"]))
    scenario.simulation_duration = BENCH_DURATION
    points = copy.deepcopy(scenario)
    set_robot_model_file(points, "package://hoap_drake/hoap3_point_feet.urdf")
    raw = {"bare_plant_rtf": [], "standing_rtf": [], "standing_recorded_rtf": [],
           "standing_point_feet_rtf": [], "triple_pendulum_id_s_per_sample": []}
    for k in range(repeats):
        if not quiet:
            print(f"bench: round {k + 1} of {repeats}")
        raw["bare_plant_rtf"].append(_bare_standing_rtf(scenario))
        raw["standing_rtf"].append(_project_standing_rtf(scenario, record=False))
        raw["standing_recorded_rtf"].append(_project_standing_rtf(scenario, record=True))
        raw["standing_point_feet_rtf"].append(_project_standing_rtf(points, record=False))
        raw["triple_pendulum_id_s_per_sample"].append(_triple_pendulum_cost())
    med = {k: statistics.median(v) for k, v in raw.items()}
    return {
        "repeats": repeats,
        "sim_duration_s": BENCH_DURATION,
        "median": med,
        "ratios": {
            "standing_over_bare": med["standing_rtf"] / med["bare_plant_rtf"],
            "recorded_over_bare": med["standing_recorded_rtf"] / med["bare_plant_rtf"],
            "point_feet_over_bare": med["standing_point_feet_rtf"] / med["bare_plant_rtf"],
        },
        "raw": raw,
    }


def print_table(results: dict) -> None:
    med, ratios = results["median"], results["ratios"]
    rows = [
        ("bare plant, standing (realtime factor)", f"{med['bare_plant_rtf']:.2f}x", "1.00"),
        ("standing scenario, no recording", f"{med['standing_rtf']:.2f}x",
         f"{ratios['standing_over_bare']:.2f}"),
        ("standing scenario, Meshcat recording", f"{med['standing_recorded_rtf']:.2f}x",
         f"{ratios['recorded_over_bare']:.2f}"),
        ("standing scenario, point-contact soles", f"{med['standing_point_feet_rtf']:.2f}x",
         f"{ratios['point_feet_over_bare']:.2f}"),
        ("triple-pendulum inverse dynamics, per sample",
         f"{med['triple_pendulum_id_s_per_sample'] * 1e9:.0f} ns", ""),
    ]
    print(f"median of {results['repeats']} runs, {results['sim_duration_s']} s simulated each")
    print(f"{'benchmark':48s} {'median':>10s} {'vs bare':>8s}")
    for name, value, ratio in rows:
        print(f"{name:48s} {value:>10s} {ratio:>8s}")
