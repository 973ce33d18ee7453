"""The whole task's benchmarks for ``hoap-drake bench`` (issue 12, 5).

- ``whole_task``: one run of `sims/whole_task.yaml` (no recording; the prepare step from the
  cache when warm, its stages timed either way): the wall time split by stage (stand-up learning,
  door learning, perception, the order's plan, the path and footsteps) and by skill in the
  simulation (stand-up, walk, door), and the simulation's realtime factor against the bare plant
  (same directives and plant, in-plant PD) replaying the run's logged desired states and
  feed-forward torques from trajectory sources, from the run's first state, in the same round.
A whole run is 60-80 s of simulated time: ``repeats`` rounds of it are minutes each.
"""

from __future__ import annotations

import statistics
import time

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
from hoap_drake.scenarios.station import AddPlantFromDirectives

__all__ = ["run_benchmarks", "table_rows", "bare_replay_rtf", "whole_task_round"]

STAGES = ("stand_up_learning", "door_learning", "perception", "order", "path_and_footsteps")


def bare_replay_rtf(scenario, logs) -> float:
    """The bare plant's realtime factor replaying the logged ``desired_state`` and
    ``feedforward_torque`` from the logged first state."""
    t = logs["t"]
    builder = DiagramBuilder()
    plant, _, _ = AddPlantFromDirectives(builder, scenario.plant_config, scenario.directives)
    model = plant.GetModelInstanceByName(scenario.robot.model_instance)
    for port, name in ((plant.get_desired_state_input_port(model), "desired_state"),
                       (plant.get_actuation_input_port(model), "feedforward_torque")):
        source = builder.AddSystem(TrajectorySource(
            PiecewisePolynomial.FirstOrderHold(t, logs[name].T)))
        builder.Connect(source.get_output_port(), port)
    bare = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(bare.get_mutable_context())
    plant.SetPositionsAndVelocities(context, model, logs["state"][0])
    bare.Initialize()
    start = time.perf_counter()
    bare.AdvanceTo(t[-1])
    return float(t[-1] / (time.perf_counter() - start))


def whole_task_round(scenario) -> dict:
    """One run: its stage and skill wall times (s), its realtime factor and the bare plant's."""
    from hoap_drake.scenarios.metrics import collect_logs
    from hoap_drake.scenarios.runner import simulate

    handles, simulator, wall = simulate(scenario, meshcat=None, quiet=True)
    if handles.monitor.failure:
        raise RuntimeError(f"benchmark whole_task failed: {handles.monitor.failure}")
    root = simulator.get_context()
    logs = collect_logs(handles, root)
    monitor = next(m for m in handles.task.monitors if hasattr(m, "wall_times"))
    skills = dict(zip([s.label for s in handles.task.schedule],
                      monitor.wall_times(time.perf_counter())))
    return {"stages_s": dict(handles.task.prepared.timings), "skills_s": skills,
            "rtf": root.get_time() / wall, "bare_rtf": bare_replay_rtf(scenario, logs),
            "sim_time_s": root.get_time()}


def run_benchmarks(repeats: int = 1) -> dict:
    """`repeats` rounds (module docstring); medians and raw figures."""
    scenario = load_scenario(shipped_scenarios()["whole_task"])
    rounds = [whole_task_round(scenario) for _ in range(max(1, int(repeats)))]

    def median(get):
        values = [get(r) for r in rounds]
        values = [v for v in values if v is not None]
        return statistics.median(values) if values else None

    labels = list(rounds[0]["skills_s"])
    med = {"rtf": median(lambda r: r["rtf"]), "bare_rtf": median(lambda r: r["bare_rtf"]),
           "stages_s": {k: median(lambda r, k=k: r["stages_s"].get(k)) for k in STAGES},
           "skills_s": {k: median(lambda r, k=k: r["skills_s"].get(k)) for k in labels}}
    return {"repeats": len(rounds), "sim_time_s": rounds[0]["sim_time_s"], "median": med,
            "ratios": {"whole_task_over_bare": med["rtf"] / med["bare_rtf"]}, "raw": rounds}


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    med = results["median"]
    rows = [("whole task, bare plant replaying it", f"{med['bare_rtf']:.2f}x", "1.00"),
            ("whole task simulation, no recording", f"{med['rtf']:.2f}x",
             f"{results['ratios']['whole_task_over_bare']:.2f}")]
    for k, v in med["stages_s"].items():
        if v is not None:
            rows.append((f"whole task: {k.replace('_', ' ')} (prepare)", f"{v:.2f} s", ""))
    for k, v in med["skills_s"].items():
        if v is not None:
            rows.append((f"whole task: {k} (simulated, wall)", f"{v:.1f} s", ""))
    return rows
