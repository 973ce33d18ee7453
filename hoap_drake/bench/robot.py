"""Chapter 2 (the robot standing) benchmarks for ``hoap-drake bench``, medians of ``repeats``.

- ``standing``: the realtime factor of the `standing` scenario's station (CoP system, loggers,
  fall monitor; no recording), 3 s simulated, against the same plant stepped bare (the same
  directives, plant config and in-plant PD, a constant desired state, nothing else in the
  loop), in the same round: the overhead of our systems as a ratio measured in the same minute.
- ``standing_recorded``: the same with the Meshcat recording on.
- ``standing_point_feet``: the same with the corner-point soles (``hoap3_point_feet.urdf``)
  instead of the hydroelastic boxes, no recording.
- ``triple_pendulum_inverse_dynamics``: the cost per sample of the vectorised closed-form
  inverse dynamics (thesis eq. 2.34) on 100,000 samples.
"""

from __future__ import annotations

import copy
import statistics
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hoap_drake.robot.hoap3 import actuated_joints, posture, posture_vector
from hoap_drake.scenarios.config import load_scenario, set_robot_model_file, shipped_scenarios
from hoap_drake.scenarios.runner import simulate
from hoap_drake.scenarios.station import (
    AddPlantFromDirectives,
    ScenarioHandles,
    Station,
    TaskHandles,
    make_meshcat,
    set_initial_state,
)

__all__ = ["run_benchmarks", "table_rows", "BENCH_DURATION", "bare_standing_rtf",
           "scenario_rtf"]

#: Simulated time per timed standing run, s.
BENCH_DURATION = 3.0


def _standing_scenario():
    scenario = copy.deepcopy(load_scenario(shipped_scenarios()["standing"]))
    scenario.simulation_duration = BENCH_DURATION
    return scenario


def bare_standing_rtf(scenario) -> float:
    """Realtime factor of the scenario's plant alone: its directives and plant config, the
    in-plant PD holding the initial posture (a constant desired state), the same seeded
    initial state; no loggers, CoP system or monitor."""
    builder = DiagramBuilder()
    plant, scene_graph, _ = AddPlantFromDirectives(builder, scenario.plant_config,
                                                   scenario.directives)
    model = plant.GetModelInstanceByName(scenario.robot.model_instance)
    q = posture_vector(plant, model, posture(scenario.robot.initial_posture))
    source = builder.AddSystem(ConstantVectorSource(np.r_[q, np.zeros_like(q)]))
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(model))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    station = Station(builder, plant, scene_graph, model,
                      [j.name() for j in actuated_joints(plant, model)])
    handles = ScenarioHandles(diagram=diagram, station=station,
                              task=TaskHandles(q_desired=q, log_ports={}), loggers={},
                              monitor=None)
    set_initial_state(scenario, handles, context, np.random.default_rng(scenario.random_seed))
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(scenario.simulation_duration)
    return scenario.simulation_duration / (time.perf_counter() - start)


def scenario_rtf(scenario, record: bool = False) -> float:
    """Realtime factor of the scenario's whole station run (`runner.simulate`), recorded into
    a Meshcat when `record`; RuntimeError if the robot falls."""
    meshcat = make_meshcat() if record else None
    handles, simulator, wall = simulate(scenario, meshcat=meshcat, quiet=True)
    if handles.monitor.failure:
        raise RuntimeError(f"benchmark run failed: {handles.monitor.failure}")
    return simulator.get_context().get_time() / wall


def _triple_pendulum_cost(n: int = 100_000) -> float:
    from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, triple_pendulum_inverse_dynamics

    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-1, 1, (n, 3)) for _ in range(3))
    start = time.perf_counter()
    triple_pendulum_inverse_dynamics(HOAP3_TRIPLE_PENDULUM, q, qd, qdd)
    return (time.perf_counter() - start) / n


def run_benchmarks(repeats: int = 3) -> dict:
    """The figures of the module docstring, `repeats` interleaved rounds; medians, ratios, raw."""
    repeats = max(1, int(repeats))
    scenario = _standing_scenario()
    recorded = copy.deepcopy(scenario)
    recorded.record = True
    points = copy.deepcopy(scenario)
    set_robot_model_file(points, "package://hoap_drake/hoap3_point_feet.urdf")
    raw = {"bare_plant_rtf": [], "standing_rtf": [], "standing_recorded_rtf": [],
           "standing_point_feet_rtf": [], "triple_pendulum_id_s_per_sample": []}
    for _ in range(repeats):
        raw["bare_plant_rtf"].append(bare_standing_rtf(scenario))
        raw["standing_rtf"].append(scenario_rtf(scenario))
        raw["standing_recorded_rtf"].append(scenario_rtf(recorded, record=True))
        raw["standing_point_feet_rtf"].append(scenario_rtf(points))
        raw["triple_pendulum_id_s_per_sample"].append(_triple_pendulum_cost())
    med = {k: statistics.median(v) for k, v in raw.items()}
    bare = med["bare_plant_rtf"]
    return {
        "repeats": repeats,
        "sim_duration_s": BENCH_DURATION,
        "median": med,
        "ratios": {
            "standing_over_bare": med["standing_rtf"] / bare,
            "recorded_over_bare": med["standing_recorded_rtf"] / bare,
            "point_feet_over_bare": med["standing_point_feet_rtf"] / bare,
        },
        "raw": raw,
    }


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    """(name, median with unit, ratio or "") rows for the README table."""
    med, ratios = results["median"], results["ratios"]
    sim = f"{results['sim_duration_s']:g} s"
    return [
        (f"bare plant, standing {sim} (realtime factor)", f"{med['bare_plant_rtf']:.2f}x",
         "1.00"),
        ("standing scenario, no recording", f"{med['standing_rtf']:.2f}x",
         f"{ratios['standing_over_bare']:.2f}"),
        ("standing scenario, Meshcat recording", f"{med['standing_recorded_rtf']:.2f}x",
         f"{ratios['recorded_over_bare']:.2f}"),
        ("standing scenario, point-contact soles", f"{med['standing_point_feet_rtf']:.2f}x",
         f"{ratios['point_feet_over_bare']:.2f}"),
        ("triple-pendulum inverse dynamics, per sample",
         f"{med['triple_pendulum_id_s_per_sample'] * 1e9:.0f} ns", ""),
    ]
