"""Command-line actions of chapter 4's learning half (``add_subcommands`` wires them in).

    hoap-drake door demos --out DIR [--seed N]
        write the synthetic door-opening demonstrations (9 participants x 10 trials) to DIR
    hoap-drake door learn [DEMOS_DIR] --out DIR [--config SCENARIO] [--seed N] [--set F=V]
            [--resume CKPT]
        GMR per behaviour (Binary Merging, BIC for comparison), the behaviour selector, the
        human reward profile, the robot's imitation and innovation, with the task.learning
        section and the seed (derived from random_seed) of a door scenario (default: the
        shipped `door`), so the command learns the plan that scenario's run learns; with no
        DEMOS_DIR (and no task.demos_dir) the synthetic set is generated first into DIR/demos

``learn`` writes DIR/summary.json, DIR/plan_imitation.json, DIR/plan_innovation.json
(``DoorPlan.save``), DIR/selector.json (the robot-scaled selector) and DIR/plots/fig_4_7.png
(states per behaviour), fig_4_8.png (selector matrix), fig_4_9.png (reward profiles: the human's
as a line with its spread, the imitation's episode means as boxes, the innovation's as crosses,
behaviour changes dotted; drawn by ``hoap_drake.learning.door.figures``). Bad input raises a
``HoapDrakeError`` (the CLI prints one line and exits 2).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from pathlib import Path

import numpy as np

from hoap_drake.errors import ConfigError
from hoap_drake.io import check_output_dir, staged_dir, write_json_atomic
from hoap_drake.learning.door.plan import BEHAVIOURS

__all__ = ["add_subcommands"]

_log = logging.getLogger(__name__)


def _out_dir(args) -> Path:
    # Creatable and writable, before any work starts.
    return check_output_dir(args.out, "--out")


def _cmd_demos(args) -> int:
    from hoap_drake.learning.demos.synthetic_door import generate_door_demonstrations

    out = _out_dir(args)
    t0 = time.perf_counter()
    # Into a fresh folder moved into place whole at the end: an interrupted command leaves no
    # half set that a later `door learn` would read as complete.
    with staged_dir(out, "--out") as tmp:
        paths = generate_door_demonstrations(tmp, seed=int(args.seed))
        write_json_atomic(tmp / "summary.json", {
            "command": "door demos", "synthetic": True, "seed": int(args.seed),
            "folder": str(out), "trials": len(paths),
            "files": [p.name for p in paths],
            "wall_time_s": time.perf_counter() - t0})
    print(f"door demos: {len(paths)} synthetic trials in {out}/ "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0


def _cmd_learn(args) -> int:
    from hoap_drake.learning.door.files import write_learned
    from hoap_drake.learning.door.learn import learn_door
    from hoap_drake.learning.door.figures import (
        plot_behaviour_states,
        plot_reward_profiles,
        plot_selector_matrix,
    )

    from hoap_drake.cli.scenarios import load_with_overrides
    from hoap_drake.scenarios.door import DoorTask, learning_config

    out = _out_dir(args)
    resume = None if args.resume is None else check_output_dir(args.resume, "--resume")
    sets = list(args.set)
    if args.participants is not None:
        sets.append(f"task.learning.demo_participants={int(args.participants)}")
    if args.trials is not None:
        sets.append(f"task.learning.demo_trials={int(args.trials)}")
    if args.generations is not None:
        sets += [f"task.learning.de_generations={int(args.generations)}",
                 f"task.learning.global_generations={int(args.generations)}"]
    name, scenario = load_with_overrides(args.config, seed=args.seed, sets=sets)
    if not isinstance(scenario.task, DoorTask):
        raise ConfigError(f"--config {args.config}: door learn reads a scenario with task: "
                          f"!DoorTask, not !{type(scenario.task).__name__}")
    config = learning_config(scenario)
    demos_dir = args.demos_dir or scenario.task.demos_dir or None
    t0 = time.perf_counter()
    res = learn_door(None if demos_dir is None else Path(demos_dir).expanduser(), config,
                     out_dir=out, quiet=args.quiet, checkpoint=resume)
    trajectories = res.trajectories
    plots = out / "plots"
    written = [plot_behaviour_states(trajectories, plots / "fig_4_7.png"),
               plot_selector_matrix(res.selector, plots / "fig_4_8.png"),
               plot_reward_profiles(res, plots / "fig_4_9.png")]
    write_learned(res, out)
    names = [b for b, _ in res.episodes]
    summary = {
        "command": "door learn",
        "config": name,
        "seed": scenario.random_seed,
        "learning_seed": config.seed,
        "learning_config": dataclasses.asdict(config),
        "demonstrations": res.info["demonstrations"],
        "selector_agreement": res.info["selector_agreement"],
        "gmm_components": res.info["gmm_components"],
        "episodes": [{"behaviour": b, "index": i} for b, i in res.episodes],
        "episodes_per_behaviour": res.info["episodes_per_behaviour"],
        "reward_means": {
            "human": [float(v) for v in np.concatenate(
                [res.human_profile[b][0] for b in BEHAVIOURS]).mean(axis=1)],
            "imitation": [float(v) for v in res.imitation_means],
            "innovation": [float(v) for v in res.innovation_means],
            "imitation_by_behaviour": res.imitation.reward_means,
            "innovation_by_behaviour": res.innovation.reward_means,
        },
        "innovation_episodes_at_least_imitation": bool(
            np.all(res.innovation_means >= res.imitation_means - 1e-9)),
        "J": res.J, "J_local": res.J_local, "J_prime": res.J_prime,
        "door_angle_deg": {"imitation": math.degrees(res.imitation.door_angle),
                           "innovation": math.degrees(res.innovation.door_angle),
                           "pass": math.degrees(res.alpha_pass)},
        "robot_body": res.info["robot_body"],
        "robot_door": res.info["robot_door"],
        "human_door": res.info["human_door"],
        "approach_goal": res.info["approach_goal"],
        "timings_s": res.info["timings_s"],
        "wall_time_s": time.perf_counter() - t0,
        "plots": [str(Path(p).relative_to(out)) for p in written],
        "behaviour_of_episode": names,
    }
    write_json_atomic(out / "summary.json", summary)
    print(f"door learn: J = {res.J:.4f}, J' = {res.J_prime:.4f}, door "
          f"{summary['door_angle_deg']['innovation']:.1f} deg (passes at "
          f"{summary['door_angle_deg']['pass']:.1f}); outputs in {out}/")
    return 0


def add_subcommands(subparsers) -> None:
    """Add ``door`` (``demos``, ``learn``) to an argparse subparsers object."""
    door = subparsers.add_parser(
        "door", help="open a door: GMR, behaviour selector, imitation and innovation (ch. 4)")
    actions = door.add_subparsers(dest="door_action", required=True)

    demos = actions.add_parser("demos", help="write the synthetic door demonstrations")
    demos.add_argument("--out", required=True, help="output folder")
    demos.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    demos.set_defaults(func=_cmd_demos, staged=True)

    learn = actions.add_parser("learn", help="GMR, selector, rewards, imitation, innovation")
    learn.add_argument("demos_dir", nargs="?", default=None,
                       help="folder of demonstrations (default: generate the synthetic set)")
    learn.add_argument("--out", required=True, help="output folder")
    learn.add_argument("--config", default="door",
                       help="the scenario whose task.learning section (and random_seed) to "
                            "learn with: a shipped name or a .yaml path (default: door), so "
                            "that the command learns the plan the scenario's run learns")
    learn.add_argument("--seed", type=int, default=None,
                       help="override the scenario's random_seed (the learning's seed is "
                            "derived from it)")
    learn.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                       help="override a field of the scenario, e.g. "
                            "task.learning.de_generations=5 (repeatable)")
    learn.add_argument("--participants", type=int, default=None,
                       help="synthetic set only: participants (default 9)")
    learn.add_argument("--trials", type=int, default=None,
                       help="synthetic set only: trials per participant (default 10)")
    learn.add_argument("--generations", type=int, default=None,
                       help="DE generations of every program (default: the config's)")
    learn.add_argument("--quiet", action="store_true", help="no progress bars")
    learn.add_argument("--resume", metavar="DIR",
                       help="keep every DE run's state in DIR (saved each generation) and go "
                            "on from what an earlier, interrupted run left there")
    learn.set_defaults(func=_cmd_learn)
