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
- ``walk``: the realtime factor of the `walk` scenario (planner, walking controller, CoP,
  loggers, monitor; no recording) against the bare plant replaying the same desired states and
  feed-forward torques from C++ trajectory sources (the run's own logs), in the same round.
- ``preview_plan``: the preview COM plan of the 12-step walk's ZMP reference (2353 samples),
  against Drake's `ZmpPlanner` on the same reference.
- ``mpc_step``: one linear-MPC solve of the walk (the scenario's MPC settings), median.
- ``ik``: per sample, the analytic leg IK, the whole-body COM IK (warm) and Drake's
  `InverseKinematics` on the same targets (`hoap_drake.walking.ik.bench_ik`).

The machine is noisy (2 cores): every figure is the median of `repeats` runs.
"""

from __future__ import annotations

import copy
import importlib
import statistics
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.robot.hoap3 import posture, posture_vector
from hoap_drake.scenarios.config import load_scenario, set_robot_model_file, shipped_scenarios
from hoap_drake.scenarios.posture import AddScenarioPlant, ScenarioHandles
from hoap_drake.scenarios.runner import make_meshcat, set_initial_state, simulate
from hoap_drake.walking.ik import bench_ik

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


def _walk_rtfs(scenario) -> tuple[float, float]:
    """(project walk RTF, bare plant replaying the same references RTF)."""
    from hoap_drake.scenarios.metrics import collect_logs

    handles, simulator, monitor, wall = simulate(scenario, meshcat=None, quiet=True)
    if monitor.failure:
        raise RuntimeError(f"benchmark walk failed: {monitor.failure}")
    project = simulator.get_context().get_time() / wall
    logs = collect_logs(handles, simulator.get_context())
    t = logs["t"]
    builder = DiagramBuilder()
    plant, _, model = AddScenarioPlant(builder, scenario)
    for port, name in ((plant.get_desired_state_input_port(model), "desired_state"),
                       (plant.get_actuation_input_port(model), "feedforward_torque")):
        source = builder.AddSystem(TrajectorySource(
            PiecewisePolynomial.FirstOrderHold(t, logs[name].T)))
        builder.Connect(source.get_output_port(), port)
    bare = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(bare.get_mutable_context())
    plant.SetPositions(context, model, handles.initial_positions)
    bare.Initialize()
    start = time.perf_counter()
    bare.AdvanceTo(t[-1])
    return project, t[-1] / (time.perf_counter() - start)


def _planner_costs(scenario) -> dict:
    from hoap_drake.scenarios.walk import standing_com_height, walk_plan
    from hoap_drake.walking.drake_reference import drake_zmp_planner_com
    from hoap_drake.walking.footsteps import support_halfplanes, zmp_reference
    from hoap_drake.walking.mpc import mpc_com
    from hoap_drake.walking.preview import preview_com

    cfg = scenario.walk.planner
    plan = walk_plan(scenario)
    builder = DiagramBuilder()
    plant, _, model = AddScenarioPlant(builder, scenario)
    zc = standing_com_height(plant, model)
    t, ref = zmp_reference(plan, cfg.T)
    start = time.perf_counter()
    preview_com(ref, zc, cfg.T, cfg.preview_samples, Qe=cfg.Qe, R=cfg.R)
    preview = time.perf_counter() - start
    start = time.perf_counter()
    drake_zmp_planner_com(t, ref, zc, Qy=cfg.Qe, R=cfg.R)
    drake = time.perf_counter() - start
    result = mpc_com(ref, support_halfplanes(plan, cfg.T), zc, cfg.T, cfg.mpc_horizon,
                     mpc_period=cfg.mpc_period, substeps=cfg.mpc_substeps,
                     weight_jerk=cfg.mpc_weight_jerk, solver=cfg.mpc_solver)
    return {"preview_plan_s": preview, "drake_zmp_planner_s": drake,
            "mpc_step_s": float(np.median(result.solve_time_s)), "samples": len(t)}


def _triple_pendulum_cost(n: int = 100_000) -> float:
    from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, triple_pendulum_inverse_dynamics

    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-1, 1, (n, 3)) for _ in range(3))
    start = time.perf_counter()
    triple_pendulum_inverse_dynamics(HOAP3_TRIPLE_PENDULUM, q, qd, qdd)
    return (time.perf_counter() - start) / n


#: Chapter packages with benchmarks of their own (`run_benchmarks(repeats) -> dict` and
#: `table_rows(results) -> [(name, value, ratio)]`).
CHAPTER_BENCHMARKS = ("hoap_drake.bench.standup", "hoap_drake.bench.door",
                      "hoap_drake.control.bench", "hoap_drake.perception.bench")


def run_benchmarks(repeats: int = 3, quiet: bool = True) -> dict:
    """Runs every benchmark `repeats` times (interleaved); returns medians, ratios and raw runs."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    scenario = copy.deepcopy(load_scenario(shipped_scenarios()["standing"]))
    scenario.simulation_duration = BENCH_DURATION
    points = copy.deepcopy(scenario)
    set_robot_model_file(points, "package://hoap_drake/hoap3_point_feet.urdf")
    walk = load_scenario(shipped_scenarios()["walk"])
    raw = {"bare_plant_rtf": [], "standing_rtf": [], "standing_recorded_rtf": [],
           "standing_point_feet_rtf": [], "triple_pendulum_id_s_per_sample": [],
           "walk_rtf": [], "walk_bare_plant_rtf": [], "preview_plan_s": [],
           "drake_zmp_planner_s": [], "mpc_step_s": [], "ik_leg_s": [], "ik_whole_body_s": [],
           "ik_drake_s": []}
    for k in range(repeats):
        if not quiet:
            print(f"bench: round {k + 1} of {repeats}")
        raw["bare_plant_rtf"].append(_bare_standing_rtf(scenario))
        raw["standing_rtf"].append(_project_standing_rtf(scenario, record=False))
        raw["standing_recorded_rtf"].append(_project_standing_rtf(scenario, record=True))
        raw["standing_point_feet_rtf"].append(_project_standing_rtf(points, record=False))
        raw["triple_pendulum_id_s_per_sample"].append(_triple_pendulum_cost())
        project, bare = _walk_rtfs(walk)
        raw["walk_rtf"].append(project)
        raw["walk_bare_plant_rtf"].append(bare)
        costs = _planner_costs(walk)
        for key in ("preview_plan_s", "drake_zmp_planner_s", "mpc_step_s"):
            raw[key].append(costs[key])
        ik = bench_ik(200, drake_n=10, seed=0)  # the same targets each round
        raw["ik_leg_s"].append(ik["leg_ik_s"])
        raw["ik_whole_body_s"].append(ik["whole_body_s"])
        raw["ik_drake_s"].append(ik["drake_ik_s"])
    med = {k: statistics.median(v) for k, v in raw.items()}
    chapters = {}
    for module in CHAPTER_BENCHMARKS:
        if not quiet:
            print(f"bench: {module}")
        chapters[module] = importlib.import_module(module).run_benchmarks(repeats)
    return {
        "chapters": chapters,
        "repeats": repeats,
        "sim_duration_s": BENCH_DURATION,
        "median": med,
        "ratios": {
            "standing_over_bare": med["standing_rtf"] / med["bare_plant_rtf"],
            "recorded_over_bare": med["standing_recorded_rtf"] / med["bare_plant_rtf"],
            "point_feet_over_bare": med["standing_point_feet_rtf"] / med["bare_plant_rtf"],
            "walk_over_bare": med["walk_rtf"] / med["walk_bare_plant_rtf"],
            "preview_over_drake_zmp_planner": med["preview_plan_s"] / med["drake_zmp_planner_s"],
            "drake_ik_over_whole_body_ik": med["ik_drake_s"] / med["ik_whole_body_s"],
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
        ("walk, bare plant replaying its references", f"{med['walk_bare_plant_rtf']:.2f}x", "1.00"),
        ("walk scenario, no recording", f"{med['walk_rtf']:.2f}x",
         f"{ratios['walk_over_bare']:.2f}"),
        ("preview plan, 12-step walk", f"{med['preview_plan_s'] * 1e3:.1f} ms",
         f"{ratios['preview_over_drake_zmp_planner']:.2f}"),
        ("Drake ZmpPlanner, same reference", f"{med['drake_zmp_planner_s'] * 1e3:.1f} ms", "1.00"),
        ("linear MPC solve per step", f"{med['mpc_step_s'] * 1e3:.2f} ms", ""),
        ("analytic leg IK, per leg", f"{med['ik_leg_s'] * 1e6:.0f} us", ""),
        ("whole-body COM IK (warm), per sample", f"{med['ik_whole_body_s'] * 1e6:.0f} us", "1.00"),
        ("Drake InverseKinematics, per sample", f"{med['ik_drake_s'] * 1e3:.2f} ms",
         f"{ratios['drake_ik_over_whole_body_ik']:.1f}"),
    ]
    for module, chapter in results.get("chapters", {}).items():
        rows += [tuple(row) for row in importlib.import_module(module).table_rows(chapter)]
    print(f"median of {results['repeats']} runs, {results['sim_duration_s']} s simulated each")
    print(f"{'benchmark':48s} {'median':>10s} {'ratio':>8s}")
    for name, value, ratio in rows:
        print(f"{name:48s} {value:>10s} {ratio:>8s}")
