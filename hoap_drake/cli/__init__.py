"""The `hoap-drake` command line.

    hoap-drake run [NAME|PATH] [--out DIR] [--seed N] [--duration S] [--no-record] [--quiet]
    hoap-drake list
    hoap-drake diagram NAME|PATH [--out-dir DIR]
    hoap-drake bench [--out FILE] [--repeats N]
    hoap-drake dynamics [--out DIR]
    hoap-drake model [--check]

Errors print one line (`hoap-drake: error: ...`) and exit with status 2; `--debug` shows the
traceback instead. A run that completes but whose robot falls exits with status 1.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import shutil
import subprocess
import sys
from pathlib import Path

from hoap_drake.errors import ConfigError, HoapDrakeError

#: The main job: the richest scenario that works today.
MAIN_SCENARIO = "door"

#: Chapter packages that add subcommands (`add_subcommands(subparsers)`).
COMMAND_MODULES = ("hoap_drake.learning.commands", "hoap_drake.control.commands",
                   "hoap_drake.perception.commands", "hoap_drake.learning.door_commands")


def _cmd_run(args) -> int:
    from hoap_drake.scenarios.config import load_scenario, resolve_scenario
    from hoap_drake.scenarios.kinds import ROBOT, kind_module, scenario_kind
    from hoap_drake.scenarios.runner import run_scenario

    name, path = resolve_scenario(args.scenario)
    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration must be positive, got {args.duration}")
    out = Path(args.out) if args.out else Path("out") / name
    record = False if args.no_record else None
    kind = scenario_kind(path)
    if kind == ROBOT:
        scenario = load_scenario(path)
        if args.seed is not None:
            scenario.random_seed = args.seed
        if args.duration is not None:
            scenario.simulation_duration = args.duration
        summary = run_scenario(scenario, name, out, quiet=args.quiet, record=record)
    else:
        module = kind_module(kind)
        summary = module.run(module.load(path), name, out, seed=args.seed,
                             duration=args.duration, quiet=args.quiet, record=record)
    status = "succeeded" if summary["success"] else f"FAILED: {summary['failure']}"
    timing = ""
    if "sim_time_s" in summary and "realtime_factor" in summary:
        timing = (f"; {summary['sim_time_s']:.2f} s simulated at "
                  f"{summary['realtime_factor']:.2f}x real time")
    print(f"{name}: {status}{timing}; outputs in {out}/")
    return 0 if summary["success"] else 1


def _cmd_list(args) -> int:
    from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
    from hoap_drake.scenarios.kinds import ROBOT, kind_module, scenario_kind

    for name, path in shipped_scenarios().items():
        kind = scenario_kind(path)
        try:
            if kind == ROBOT:
                description = load_scenario(path).description
            else:
                module = kind_module(kind)
                description = module.describe(module.load(path))
        except HoapDrakeError as e:
            # Listing goes on; running it reports the same error.
            description = f"(cannot run here: {e})"
        print(f"{name:12s} {description}")
    return 0


def _cmd_diagram(args) -> int:
    from hoap_drake.scenarios.config import load_scenario, resolve_scenario
    from hoap_drake.scenarios.kinds import ROBOT, kind_module, scenario_kind
    from hoap_drake.scenarios.runner import BuildScenarioDiagram, make_meshcat

    name, path = resolve_scenario(args.scenario)
    kind = scenario_kind(path)
    if kind == ROBOT:
        diagram, _ = BuildScenarioDiagram(load_scenario(path), make_meshcat())
    else:
        module = kind_module(kind)
        if not hasattr(module, "build_diagram"):
            raise ConfigError(f"scenario {name} (kind {kind}) has no system diagram to draw")
        diagram = module.build_diagram(module.load(path))
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    dot = out_dir / f"{name}.dot"
    dot.write_text(diagram.GetGraphvizString(max_depth=1))
    print(f"wrote {dot}")
    if shutil.which("dot"):
        svg = out_dir / f"{name}.svg"
        subprocess.run(["dot", "-Tsvg", str(dot), "-o", str(svg)], check=True)
        print(f"wrote {svg}")
    return 0


def _cmd_bench(args) -> int:
    from hoap_drake.bench import print_table, run_benchmarks
    from hoap_drake.io import write_json_atomic

    results = run_benchmarks(repeats=args.repeats, quiet=args.quiet)
    print_table(results)
    write_json_atomic(Path(args.out), results)
    print(f"wrote {args.out}")
    return 0


def _cmd_dynamics(args) -> int:
    from hoap_drake.robot.dynamics_demo import run_dynamics_demo

    out = Path(args.out)
    summary = run_dynamics_demo(out)
    print(f"dynamics: CRBA vs ABA max |diff| {summary['crba_aba_max_abs_diff']:.2e} rad/s^2, "
          f"vs the trajectory {summary['crba_max_abs_error_vs_reference']:.2e}; outputs in {out}/")
    return 0


def _cmd_model(args) -> int:
    from hoap_drake.robot.hoap3 import MODELS_DIR
    from hoap_drake.robot.urdf import URDF_FILES, hoap3_urdf_text, write_hoap3_urdfs

    if args.check:
        stale = [f for c, f in URDF_FILES.items()
                 if (MODELS_DIR / f).read_text() != hoap3_urdf_text(c)]
        if stale:
            raise HoapDrakeError(f"models {', '.join(stale)} differ from hoap_drake.robot.urdf; "
                                 "run `hoap-drake model` to rewrite them")
        print("models are up to date")
        return 0
    for path in write_hoap3_urdfs(MODELS_DIR):
        print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hoap-drake", description=__doc__.split("\n")[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario and write its outputs")
    run.add_argument("scenario", nargs="?", default=MAIN_SCENARIO,
                     help=f"a shipped scenario name or a .yaml path (default: {MAIN_SCENARIO})")
    run.add_argument("--out", help="output folder (default: out/NAME)")
    run.add_argument("--seed", type=int, help="override the scenario's random_seed")
    run.add_argument("--duration", type=float, help="override simulation_duration, s")
    run.add_argument("--no-record", action="store_true", help="skip the Meshcat recording")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=_cmd_run)

    sub.add_parser("list", help="list the shipped scenarios").set_defaults(func=_cmd_list)

    diagram = sub.add_parser("diagram", help="write a scenario's system diagram (DOT, SVG)")
    diagram.add_argument("scenario")
    diagram.add_argument("--out-dir", default="diagrams")
    diagram.set_defaults(func=_cmd_diagram)

    bench = sub.add_parser("bench", help="run the benchmarks, print a table, write JSON")
    bench.add_argument("--out", default="out/bench.json")
    bench.add_argument("--repeats", type=int, default=3)
    bench.add_argument("--quiet", action="store_true")
    bench.set_defaults(func=_cmd_bench)

    dynamics = sub.add_parser("dynamics", help="inverse / forward dynamics of arm circles "
                              "(thesis fig. 2.19, 2.20)")
    dynamics.add_argument("--out", default="out/dynamics")
    dynamics.set_defaults(func=_cmd_dynamics)

    for module in COMMAND_MODULES:
        importlib.import_module(module).add_subcommands(sub)

    model = sub.add_parser("model", help="rewrite models/hoap3*.urdf from the joint table")
    model.add_argument("--check", action="store_true", help="only check they are up to date")
    model.set_defaults(func=_cmd_model)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.debug else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not args.debug:
        # Drake's own INFO lines (the Meshcat URL) are noise in a headless run.
        import pydrake.common  # noqa: F401  (sets the "drake" logger up; then quieten it)

        logging.getLogger("drake").setLevel(logging.WARNING)
    try:
        return args.func(args)
    except HoapDrakeError as e:
        if args.debug:
            raise
        print(f"hoap-drake: error: {e}", file=sys.stderr)
        return 2
    except (RuntimeError, ValueError, SystemExit) as e:
        # Drake reports some failures as RuntimeError or, through its assertion handler,
        # SystemExit: report them on one line too, with how to see more.
        if args.debug or (isinstance(e, SystemExit) and e.code in (0, None)):
            raise
        message = " ".join(str(e).split()) or type(e).__name__
        print(f"hoap-drake: error: {type(e).__name__}: {message} (rerun with --debug for the "
              "traceback)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
