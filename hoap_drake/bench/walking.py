"""Chapter 2 (walking) benchmarks for ``hoap-drake bench``, medians of ``repeats`` rounds.

- ``walk``: the realtime factor of the `walk` scenario's station (planner, walking controller,
  CoP, loggers, monitor; no recording) against the bare plant (same directives, plant config,
  floor and in-plant PD) replaying that run's logged desired states and feed-forward torques
  from C++ trajectory sources, nothing else in the loop, in the same round.
- ``preview_plan``: the preview COM plan of the 12-step walk's ZMP reference (2353 samples),
  against Drake's `ZmpPlanner` on the same reference.
- ``mpc_step``: one linear-MPC solve of the walk (the scenario's MPC settings), median.
- ``feedback``: the realtime factor of a 4-step walk open loop, with HOAP-3's sensors and the
  state estimator, and with the stabiliser (issue 13), as ratios to the open loop.
- ``ik``: per sample, the analytic leg IK, the whole-body COM IK (warm) and Drake's
  `InverseKinematics` on the same targets (`bench_ik`).
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.robot.hoap3 import posture, standing_com_height
from hoap_drake.robot.urdf import HIP_OFFSET
from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
from hoap_drake.scenarios.runner import simulate
from hoap_drake.scenarios.station import AddPlantFromDirectives
from hoap_drake.walking.ik import (
    leg_ik,
    leg_ik_batch,
    sole_pose,
)
from hoap_drake.walking.whole_body_ik import WholeBodyIK, drake_ik_reference

__all__ = ["run_benchmarks", "table_rows", "walk_rtfs", "feedback_rtfs", "planner_costs",
           "bench_ik"]


def _bare_plant(builder, scenario):
    plant, _, _ = AddPlantFromDirectives(builder, scenario.plant_config, scenario.directives)
    return plant, plant.GetModelInstanceByName(scenario.robot.model_instance)


def walk_rtfs(scenario) -> tuple[float, float]:
    """(the scenario's walk realtime factor, the bare plant replaying its references')."""
    from hoap_drake.scenarios.metrics import collect_logs

    handles, simulator, wall = simulate(scenario, meshcat=None, quiet=True)
    if handles.monitor.failure:
        raise RuntimeError(f"benchmark walk failed: {handles.monitor.failure}")
    project = simulator.get_context().get_time() / wall
    logs = collect_logs(handles, simulator.get_context())
    t = logs["t"]
    builder = DiagramBuilder()
    plant, model = _bare_plant(builder, scenario)
    for port, name in ((plant.get_desired_state_input_port(model), "desired_state"),
                       (plant.get_actuation_input_port(model), "feedforward_torque")):
        source = builder.AddSystem(TrajectorySource(
            PiecewisePolynomial.FirstOrderHold(t, logs[name].T)))
        builder.Connect(source.get_output_port(), port)
    bare = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(bare.get_mutable_context())
    plant.SetPositions(context, model, handles.task.initial_positions)
    bare.Initialize()
    start = time.perf_counter()
    bare.AdvanceTo(t[-1])
    return project, t[-1] / (time.perf_counter() - start)


def feedback_rtfs(scenario, n_steps: int = 4, duration: float = 5.4) -> dict:
    """Realtime factors of a short walk (`scenario` with `n_steps`, `duration` s), open loop, with the
    sensors and the estimator (``task.stabiliser.estimate``), and with the stabiliser
    (``enabled``), in that order in one round (issue 13's cost of the feedback)."""
    from hoap_drake.scenarios.config import apply_overrides

    out = {}
    for name, extra in (("open_loop", []), ("estimate", ["task.stabiliser.estimate=true"]),
                        ("stabiliser", ["task.stabiliser.enabled=true"])):
        s = apply_overrides(scenario, [f"task.n_steps={n_steps}",
                                       f"simulation_duration={duration}", *extra])
        handles, simulator, wall = simulate(s, meshcat=None, quiet=True)
        if handles.monitor.failure:
            raise RuntimeError(f"benchmark walk ({name}) failed: {handles.monitor.failure}")
        out[name] = simulator.get_context().get_time() / wall
    return out


def planner_costs(scenario) -> dict:
    """Wall times of the walk's preview plan, Drake's ZmpPlanner on the same ZMP reference,
    and the median linear-MPC solve, s (the scenario's planner settings)."""
    from hoap_drake.scenarios.walk import walk_plan
    from hoap_drake.walking.drake_reference import drake_zmp_planner_com
    from hoap_drake.walking.support import support_halfplanes, zmp_reference
    from hoap_drake.walking.mpc import mpc_com
    from hoap_drake.walking.preview import preview_com

    cfg = scenario.task.planner
    plan = walk_plan(scenario)
    builder = DiagramBuilder()  # kept alive while the plant is used
    plant, model = _bare_plant(builder, scenario)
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


def bench_ik(n: int = 200, *, drake_n: int = 10, seed: int = 0) -> dict:
    """Cost per sample (median over samples, s) of the IK routes on a walking-like COM sway.

    The COM sways 3 cm sideways and 1 cm fore-aft over the two flat soles (n samples, plus
    0.1 mm of noise); every route solves the same samples.

    - ``leg_ik_s``: one `leg_ik` call (one leg, scalar code);
    - ``leg_ik_batch_s_per_sample``: `leg_ik_batch` on the n samples, per sample and leg;
    - ``whole_body_s``: `WholeBodyIK.solve` warm-started sample to sample, with the mean
      iterations and Jacobian evaluations;
    - ``drake_ik_s`` / ``drake_ik_points_s``: `drake_ik_reference` (SNOPT) with
      ``orientation="constraint"`` / ``"points"`` on the first `drake_n` samples, each from the
      previous sample's Drake solution (the first from the analytic standing solution);
      ``drake_vs_analytic_max_abs_q*``: the largest |q_drake - q_analytic| (rad, or unit
      quaternion components) over those samples.
    """
    from hoap_drake.robot.dynamics import MakeHoap3DynamicsPlant

    rng = np.random.default_rng(seed)
    plant, model = MakeHoap3DynamicsPlant()
    wb = WholeBodyIK(plant, model)
    X_R = sole_pose([0.0, -HIP_OFFSET[1], 0.0], 0.0)
    X_L = sole_pose([0.0, HIP_OFFSET[1], 0.0], 0.0)
    s = np.linspace(0.0, 2.0 * math.pi, n)
    com = np.c_[0.012 + 0.01 * np.sin(s / 2), 0.03 * np.sin(s), 0.29 + 0.003 * np.cos(s)]
    com += rng.normal(0.0, 1e-4, com.shape)
    X0, q0 = wb.solve([0.012, 0.0, 0.29], X_R, X_L)
    q_start = wb.full_positions(X0, q0)
    times, its, jacs, sols = [], [], [], []
    for k in range(n):
        t0 = time.perf_counter()
        X_WP, qj = wb.solve(com[k], X_R, X_L)
        times.append(time.perf_counter() - t0)
        its.append(wb.iterations)
        jacs.append(wb.jacobian_evaluations)
        sols.append(wb.full_positions(X_WP, qj))
    p_WP = np.array([q[4:7] for q in sols])
    R_WP = np.tile(np.eye(3), (n, 1, 1))
    leg_times = []
    for k in range(n):
        X_WP = RigidTransform(p_WP[k])
        t0 = time.perf_counter()
        leg_ik("R", X_WP, X_R)
        leg_times.append(time.perf_counter() - t0)
    p_WS = np.tile(X_R.translation(), (n, 1))
    t0 = time.perf_counter()
    leg_ik_batch("R", p_WP, R_WP, p_WS, R_WP)
    batch = (time.perf_counter() - t0) / n
    std = posture("standing")
    out = {}
    for ori, key in (("constraint", "drake_ik"), ("points", "drake_ik_points")):
        guess, d_times, max_diff = q_start, [], 0.0
        for k in range(min(drake_n, n)):
            t0 = time.perf_counter()
            guess = drake_ik_reference(plant, model, com[k], X_R, X_L, 0.0, std, guess,
                                       orientation=ori)
            d_times.append(time.perf_counter() - t0)
            max_diff = max(max_diff, float(np.max(np.abs(guess - sols[k]))))
        out[f"{key}_s"] = statistics.median(d_times)
        out[f"drake_vs_analytic_max_abs_q{'_points' if ori == 'points' else ''}"] = max_diff
    return {
        "leg_ik_s": statistics.median(leg_times),
        "leg_ik_batch_s_per_sample": batch,
        "whole_body_s": statistics.median(times),
        "whole_body_mean_iterations": float(np.mean(its)),
        "whole_body_mean_jacobians": float(np.mean(jacs)),
        **out,
        "samples": n,
        "drake_samples": min(drake_n, n),
    }


def run_benchmarks(repeats: int = 3) -> dict:
    """The figures of the module docstring, `repeats` interleaved rounds; medians, ratios, raw."""
    repeats = max(1, int(repeats))
    walk = load_scenario(shipped_scenarios()["walk"])
    raw = {"walk_rtf": [], "walk_bare_plant_rtf": [], "preview_plan_s": [],
           "drake_zmp_planner_s": [], "mpc_step_s": [], "ik_leg_s": [], "ik_whole_body_s": [],
           "ik_drake_s": [], "walk4_rtf": [], "walk4_estimate_rtf": [],
           "walk4_stabiliser_rtf": []}
    for _ in range(repeats):
        feedback = feedback_rtfs(walk)
        raw["walk4_rtf"].append(feedback["open_loop"])
        raw["walk4_estimate_rtf"].append(feedback["estimate"])
        raw["walk4_stabiliser_rtf"].append(feedback["stabiliser"])
        project, bare = walk_rtfs(walk)
        raw["walk_rtf"].append(project)
        raw["walk_bare_plant_rtf"].append(bare)
        costs = planner_costs(walk)
        for key in ("preview_plan_s", "drake_zmp_planner_s", "mpc_step_s"):
            raw[key].append(costs[key])
        ik = bench_ik(200, drake_n=10, seed=0)  # the same targets each round
        raw["ik_leg_s"].append(ik["leg_ik_s"])
        raw["ik_whole_body_s"].append(ik["whole_body_s"])
        raw["ik_drake_s"].append(ik["drake_ik_s"])
    med = {k: statistics.median(v) for k, v in raw.items()}
    return {
        "repeats": repeats,
        "walk_duration_s": walk.simulation_duration,
        "zmp_samples": costs["samples"],
        "median": med,
        "ratios": {
            "walk_over_bare": med["walk_rtf"] / med["walk_bare_plant_rtf"],
            "preview_over_drake_zmp_planner": med["preview_plan_s"] / med["drake_zmp_planner_s"],
            "drake_ik_over_whole_body_ik": med["ik_drake_s"] / med["ik_whole_body_s"],
            "estimate_over_open_loop": med["walk4_estimate_rtf"] / med["walk4_rtf"],
            "stabiliser_over_open_loop": med["walk4_stabiliser_rtf"] / med["walk4_rtf"],
        },
        "raw": raw,
    }


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    """(name, median with unit, ratio or "") rows for the README table."""
    med, ratios = results["median"], results["ratios"]
    return [
        ("walk, bare plant replaying its references", f"{med['walk_bare_plant_rtf']:.2f}x",
         "1.00"),
        ("walk scenario, no recording", f"{med['walk_rtf']:.2f}x",
         f"{ratios['walk_over_bare']:.2f}"),
        ("preview plan, 12-step walk", f"{med['preview_plan_s'] * 1e3:.1f} ms",
         f"{ratios['preview_over_drake_zmp_planner']:.2f}"),
        ("Drake ZmpPlanner, same reference", f"{med['drake_zmp_planner_s'] * 1e3:.1f} ms",
         "1.00"),
        ("linear MPC solve per step", f"{med['mpc_step_s'] * 1e3:.2f} ms", ""),
        ("analytic leg IK, per leg", f"{med['ik_leg_s'] * 1e6:.0f} us", ""),
        ("whole-body COM IK (warm), per sample", f"{med['ik_whole_body_s'] * 1e6:.0f} us",
         "1.00"),
        ("Drake InverseKinematics, per sample", f"{med['ik_drake_s'] * 1e3:.2f} ms",
         f"{ratios['drake_ik_over_whole_body_ik']:.1f}"),
        ("walk, 4 steps, open loop", f"{med['walk4_rtf']:.2f}x", "1.00"),
        ("walk, 4 steps, + sensors and estimator", f"{med['walk4_estimate_rtf']:.2f}x",
         f"{ratios['estimate_over_open_loop']:.2f}"),
        ("walk, 4 steps, + stabiliser", f"{med['walk4_stabiliser_rtf']:.2f}x",
         f"{ratios['stabiliser_over_open_loop']:.2f}"),
    ]
