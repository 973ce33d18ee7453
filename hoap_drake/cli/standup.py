"""Command-line actions of chapter 3 (wired into ``hoap-drake`` by ``add_subcommands``).

    hoap-drake standup demos --out DIR [--seed N]
        write the synthetic demonstration set (8 participants x 20 trials, C3D) to DIR
    hoap-drake standup learn [DEMOS_DIR] --out DIR [--seed N] [--quiet] [--resume CKPT]
            [--executor serial|processes|dask] [--workers N] [--scheduler ADDR]
        human template (RTPM), imitation, innovation, KL and combined variants, hypothesis test,
        figures; with no DEMOS_DIR the synthetic set is generated first into DIR/demos;
        --resume keeps every DE run's state in CKPT and goes on from it; the executor runs the
        hypothesis test's stand-ups on its workers (the same result whichever)
    hoap-drake identify [FOLDER] --out DIR [--seed N] [--quiet] [--resume CKPT] [--executor ...]
        identify HOAP-3's 3-link model from the real stand-up recording (default: the shared
        folder, see ``hoap_drake.robot.recording``)

Each writes ``DIR/summary.json`` and ``DIR/plots/*.png`` atomically and returns exit code 0;
bad input raises a ``HoapDrakeError`` subclass (the CLI prints its one line and exits 2).
``learn`` also writes ``DIR/trajectories.npz`` (``standup.standup_trajectories(DIR)`` reads it).
"""

from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path

import numpy as np

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.io import check_output_dir, staged_dir, write_json_atomic, write_npz_atomic
from hoap_drake.parallel import add_executor_arguments, executor_from_args

__all__ = ["add_subcommands"]

_log = logging.getLogger(__name__)


def _deg(q) -> list[float]:
    return [round(math.degrees(float(v)), 3) for v in np.asarray(q).reshape(-1)]


def _out_dir(args) -> Path:
    if not args.out:
        raise ConfigError("--out DIR is required")
    # Creatable and writable, before any work starts.
    return check_output_dir(args.out, "--out")


def _cmd_demos(args) -> int:
    from hoap_drake.learning.demos.c3d import read_c3d_markers
    from hoap_drake.learning.demos.demonstrations import load_participant
    from hoap_drake.learning.standup.figures import write_demos_figure
    from hoap_drake.learning.demos.synthetic_standup import (
        SyntheticConfig,
        write_synthetic_demonstrations,
    )

    out = _out_dir(args)
    t0 = time.perf_counter()
    # The set is written into a fresh folder moved into place whole at the end: an interrupted
    # command leaves no half set (and an earlier set as it was).
    with staged_dir(out, "--out") as tmp:
        summary = write_synthetic_demonstrations(tmp, SyntheticConfig(seed=int(args.seed)))
        participant = load_participant(tmp / summary["participants"][0]["folder"])
        trial = participant.trials[0]
        markers = read_c3d_markers(trial.path)
        write_demos_figure(int(args.seed), markers.positions, trial.t, trial.q, tmp / "plots")
        n_trials = _standup_demos_summary(tmp, out, summary, args, t0)
    print(f"standup demos: {len(summary['participants'])} participants x "
          f"{n_trials // len(summary['participants'])} trials (synthetic) in {out}/")
    return 0


def _standup_demos_summary(tmp, out, summary, args, t0) -> int:
    n_trials = sum(len(p["trials"]) for p in summary["participants"])
    result = {
        "command": "standup demos",
        "synthetic": True,
        "description": summary["description"],
        "seed": int(args.seed),
        "folder": str(out),
        "participants": len(summary["participants"]),
        "trials": n_trials,
        "rate_hz": summary["rate_hz"],
        "occluded_trials": sum(1 for p in summary["participants"] for t in p["trials"]
                               if t["occluded"]),
        "wall_time_s": time.perf_counter() - t0,
    }
    write_json_atomic(tmp / "summary.json", result)
    return n_trials


def _solution_summary(robot, sol) -> dict:
    from hoap_drake.learning.standup.standup import motion_metrics

    out = {
        "via_point_deg": _deg(sol.q_via),
        "cost": sol.cost,
        "mean_reward": sol.mean_reward,
        "de_generations": sol.de_generations,
        "de_evaluations": sol.de_evaluations,
        "wall_time_s": sol.wall_time_s,
        "metrics": motion_metrics(robot, sol.motion),
    }
    if sol.delta is not None:
        out["delta_deg"] = _deg(sol.delta)
    if sol.refine is not None:
        out["nlp_refinement"] = sol.refine
    return out


def _is_synthetic(folder: Path) -> bool:
    meta = folder / "demonstrations.json"
    if meta.is_file():
        try:
            return bool(json.loads(meta.read_text()).get("synthetic", False))
        except (OSError, json.JSONDecodeError):
            return False
    return False


def _add_scale_out_arguments(parser, what: str) -> None:
    add_executor_arguments(parser, what)
    parser.add_argument("--resume", metavar="DIR",
                        help="keep every DE run's state in DIR (saved each generation) and go "
                             "on from what an earlier, interrupted run left there")


def _resume_dir(args) -> Path | None:
    if getattr(args, "resume", None) is None:
        return None
    return check_output_dir(args.resume, "--resume")


def _cmd_learn(args) -> int:
    from hoap_drake.learning.demos.demonstrations import load_demonstrations
    from hoap_drake.learning.standup.figures import write_learn_figures
    from hoap_drake.learning.standup.standup import THESIS_RTPM_ERRORS, LearnConfig, learn_standup
    from hoap_drake.learning.demos.synthetic_standup import (
        SyntheticConfig,
        write_synthetic_demonstrations,
    )

    out = _out_dir(args)
    resume = _resume_dir(args)
    t0 = time.perf_counter()
    if args.demos_dir is None:
        demos_dir = out / "demos"
        write_synthetic_demonstrations(demos_dir, SyntheticConfig(seed=int(args.seed)))
    else:
        demos_dir = Path(args.demos_dir)
    demos = load_demonstrations(demos_dir)
    config = LearnConfig(seed=int(args.seed), hypothesis_runs=int(args.hypothesis_runs))
    with executor_from_args(args) as executor:
        result = learn_standup(demos, config, progress=not args.quiet, executor=executor,
                               checkpoint=resume)
    robot = result.robot
    plots = write_learn_figures(result, demos, out / "plots")
    tpl = result.template
    im, inn = result.imitation, result.innovation
    im_m = _solution_summary(robot, im)
    inn_m = _solution_summary(robot, inn)
    hyp = result.hypothesis
    summary = {
        "command": "standup learn",
        "seed": int(args.seed),
        "demonstrations": {
            "folder": str(demos_dir),
            "synthetic": _is_synthetic(demos_dir),
            "participants": [{
                "participant": p.info.number, "weight_kg": p.info.weight_kg,
                "height_m": p.info.height_m, "trials_used": len(p.trials),
                "lengths_m": p.lengths.tolist(), "masses_kg": p.masses.tolist(),
                "foot_from_ankle_m": list(p.foot), "torque_limits_nm": p.torque_limits.tolist(),
                "fit_rms_m": float(np.mean([t.fit_rms_m for t in p.trials])),
                "gaps_filled": sum(len(t.gaps) for t in p.trials),
                "files_used": [t.path.name for t in p.trials],
            } for p in demos.participants],
            "trials_used": len(demos.trials),
            "rejected": [{"file": f, "reason": r} for f, r in demos.rejected],
        },
        "template": {
            "normalised_duration_s": tpl.duration, "samples": int(tpl.t.size),
            "rate_hz": 1.0 / robot.timing.sample_period, "n_bins": tpl.n_bins,
            "reward_reading": tpl.reading, "normalisation": config.normalisation,
            "human_mean_reward": float(tpl.rewards("poly").mean()),
        },
        "robot": {
            "q_seated_deg": _deg(robot.q_seated), "q_standing_deg": _deg(robot.q_standing),
            "t_via_s": robot.timing.t_via, "t_rise_s": robot.timing.t_rise,
            "t_end_s": robot.timing.t_end, "dt_s": robot.timing.dt,
            "kp": list(robot.gains.kp), "kd": list(robot.gains.kd),
            "constraints_from_s": robot.constraint_start,
            "zmp_range_from_ankle_m": list(robot.zmp_range), "torque_limit_nm": robot.torque_limit,
        },
        "imitation": im_m,
        "innovation": inn_m,
        "kl": None if result.kl is None else _solution_summary(robot, result.kl),
        "combined": None if result.combined is None else dict(
            _solution_summary(robot, result.combined), rho=config.rho),
        "findings": {
            "innovation_mean_reward_exceeds_imitation": inn.mean_reward > im.mean_reward,
            "innovation_leans_less": inn_m["metrics"]["max_trunk_lean_deg"]
            < im_m["metrics"]["max_trunk_lean_deg"],
            "innovation_reaches_less_forward": inn_m["metrics"]["max_tip_ahead_ratio"]
            < im_m["metrics"]["max_tip_ahead_ratio"],
            "innovation_zmp_closer_to_middle": inn_m["metrics"]["zmp_to_middle_mm"]
            < im_m["metrics"]["zmp_to_middle_mm"],
        },
        "hypothesis": None if hyp is None else {
            "robot_runs": hyp.runs, "failed_runs": len(hyp.failures),
            "robot_vs_human": None if hyp.robot_e is None else
            {"e": hyp.robot_e, "pe_percent": 100 * hyp.robot_pe,
             "e_rows_both_visited": hyp.robot_e_visited},
            "group1_vs_group2": None if hyp.group_e is None else
            {"e": hyp.group_e, "pe_percent": 100 * hyp.group_pe},
            "group_note": hyp.group_note,
            "thesis": {k: {"e": v[0], "pe_percent": v[1]} for k, v in THESIS_RTPM_ERRORS.items()},
            "posture_spread_deg": config.posture_spread_deg,
        },
        "timings_s": dict(result.timings, total=time.perf_counter() - t0),
        "plots": [str(p.relative_to(out)) for p in plots],
    }
    arrays = {"t": robot.timing.sample_times, "human_t": tpl.t,
              "human_T_poly": tpl.T_poly, "human_T_gauss": tpl.T_gauss,
              "human_rewards": tpl.rewards("poly"), "predicted_reward": result.predicted}
    for sol in (im, inn, result.kl, result.combined):
        if sol is None:
            continue
        arrays[f"{sol.name}_q_via"] = sol.q_via
        for key in ("q", "q_des", "tau", "zmp", "r"):
            arrays[f"{sol.name}_{key}"] = sol.motion[key]
    if hyp is not None and hyp.T_robot is not None:
        arrays["robot_T_poly"] = hyp.T_robot
    write_npz_atomic(out / "trajectories.npz", **arrays)
    write_json_atomic(out / "summary.json", summary)
    print(f"standup learn: mean reward imitation {im.mean_reward:.3f}, innovation "
          f"{inn.mean_reward:.3f}" + ("" if hyp is None or hyp.robot_e is None else
                                      f"; RTPM robot vs human e = {hyp.robot_e:.4f}")
          + f"; outputs in {out}/")
    return 0


def _cmd_identify(args) -> int:
    from hoap_drake.learning.standup.figures import write_identification_figure
    from hoap_drake.learning.standup.identification import identify_hoap3
    from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM

    out = _out_dir(args)
    resume = _resume_dir(args)
    with executor_from_args(args) as executor:
        res = identify_hoap3(args.folder, seed=int(args.seed), progress=not args.quiet,
                             executor=executor, checkpoint=resume)
    plot = write_identification_figure(res, out / "plots")
    summary = {
        "command": "identify",
        "seed": int(args.seed),
        "lengths_m": list(res.params.lengths),
        "masses_kg": list(res.params.masses),
        "raw_de_masses_kg": res.raw_masses.tolist(),
        "mass_scale_note": "the ZMP fixes only mass ratios; masses scaled so peak |tau| = 9 N m",
        "zmp_mae_m": res.zmp_mae_m,
        "peak_torque_nm": res.peak_torque_nm.tolist(),
        "thesis_table_3_1": {
            "lengths_m": list(HOAP3_TRIPLE_PENDULUM.lengths),
            "masses_kg": list(HOAP3_TRIPLE_PENDULUM.masses),
            "zmp_mae_m": res.thesis_zmp_mae_m,
            "peak_torque_nm": res.thesis_peak_torque_nm.tolist(),
        },
        "at_least_as_good_as_table_3_1": res.zmp_mae_m <= res.thesis_zmp_mae_m,
        "accepted": res.accepted,
        "problems": list(res.problems),
        "at_bounds": list(res.at_bounds),
        "zmp_constant_mae_m": res.zmp_constant_mae_m,
        "de": {"population": 15, "generations": res.de_generations,
               "evaluations": res.de_evaluations, "strategy": "best1exp", "F": 0.8, "CR": 0.8},
        "wall_time_s": res.wall_time_s,
        "plots": [str(plot.relative_to(out))],
    }
    write_json_atomic(out / "summary.json", summary)
    if not res.accepted:
        raise DataError(f"identify: the fit is refused ({'; '.join(res.problems)}); "
                        f"{out / 'summary.json'} says accepted: false")
    print(f"identify: ZMP MAE {1000 * res.zmp_mae_m:.2f} mm (table 3.1: "
          f"{1000 * res.thesis_zmp_mae_m:.2f} mm), l = "
          f"{np.round(res.params.lengths, 4).tolist()} m, m = "
          f"{np.round(res.params.masses, 4).tolist()} kg; outputs in {out}/")
    return 0


def add_subcommands(subparsers) -> None:
    """Add ``standup`` (``demos``, ``learn``) and ``identify`` to an argparse subparsers object."""
    standup = subparsers.add_parser(
        "standup", help="stand up from a chair by reward imitation and innovation (thesis ch. 3)")
    actions = standup.add_subparsers(dest="standup_action", required=True)

    demos = actions.add_parser("demos", help="write the synthetic C3D demonstration set")
    demos.add_argument("--out", required=True, help="output folder")
    demos.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    demos.set_defaults(func=_cmd_demos, staged=True)

    learn = actions.add_parser("learn", help="RTPM, imitation, innovation, hypothesis test, figures")
    learn.add_argument("demos_dir", nargs="?", default=None,
                       help="folder of demonstrations (default: generate the synthetic set)")
    learn.add_argument("--out", required=True, help="output folder")
    learn.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    learn.add_argument("--hypothesis-runs", type=int, default=35,
                       help="robot stand-ups for the hypothesis test (default 35; 0 skips it)")
    learn.add_argument("--quiet", action="store_true", help="no progress bars")
    _add_scale_out_arguments(learn, "the hypothesis test's stand-ups")
    learn.set_defaults(func=_cmd_learn)

    identify = subparsers.add_parser(
        "identify", help="identify HOAP-3's 3-link model from the real stand-up recording")
    identify.add_argument("folder", nargs="?", default=None,
                          help="folder of the recording (default: the shared hoap3-standup)")
    identify.add_argument("--out", required=True, help="output folder")
    identify.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    identify.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_scale_out_arguments(identify, "the DE population's fits")
    identify.set_defaults(func=_cmd_identify)
