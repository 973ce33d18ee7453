"""``hoap-drake run | list | diagram``: the scenario commands.

- ``run [NAME|PATH] [--out DIR] [--seed N] [--duration S] [--set FIELD=VALUE ...] [--no-record]
  [--no-cache] [--quiet]``: a shipped scenario or a file, overrides type-checked and validated
  like the file; writes the run's outputs (DESIGN.md) and prints one line.
- ``list``: the shipped scenarios, and which cannot run on this machine and why.
- ``diagram NAME|PATH [--out-dir DIR]``: the scenario's system diagram (DOT, SVG with GraphViz).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from hoap_drake.errors import ConfigError, HoapDrakeError
from hoap_drake.io import check_output_dir, write_text_atomic

#: The main job: the richest scenario that works today.
MAIN_SCENARIO = "door"


def load_with_overrides(name_or_path: str, *, seed=None, duration=None, sets=()):
    """(name, scenario): the file, then ``--set`` overrides, ``--seed`` and ``--duration``
    (the same as ``--set random_seed=N`` and ``--set simulation_duration=S``), validated
    once, as a file is."""
    from hoap_drake.scenarios.config import (
        apply_overrides,
        load_typed_file,
        Scenario,
        resolve_scenario,
        validate_scenario,
    )

    name, path = resolve_scenario(name_or_path)
    scenario = load_typed_file(path, Scenario)
    overrides = list(sets)
    if seed is not None:
        overrides.append(f"random_seed={seed}")
    if duration is not None:
        overrides.append(f"simulation_duration={duration}")
    scenario = apply_overrides(scenario, overrides)
    where = str(path) + (f" (with {' '.join(overrides)})" if overrides else "")
    validate_scenario(scenario, where)
    return name, scenario


def _cmd_run(args) -> int:
    from hoap_drake.scenarios.runner import RunOptions, run_scenario
    from hoap_drake.scenarios.tasks import task_module

    name, scenario = load_with_overrides(args.scenario, seed=args.seed, duration=args.duration,
                                         sets=args.set)
    missing = task_module(scenario.task).needs(scenario)
    if missing:
        raise ConfigError(f"scenario {name} {missing}")
    out = Path(args.out) if args.out else Path("out") / name
    check_output_dir(out, "--out", replace=True)
    options = RunOptions(quiet=args.quiet, record=False if args.no_record else None)
    if args.no_cache:
        options.cache_dir = None
    summary = run_scenario(scenario, name, out, quiet=args.quiet, options=options)
    status = "succeeded" if summary["success"] else f"FAILED: {summary['failure']}"
    timing = ""
    if "sim_time_s" in summary and "realtime_factor" in summary:
        timing = (f"; {summary['sim_time_s']:.2f} s simulated at "
                  f"{summary['realtime_factor']:.2f}x real time")
    print(f"{name}: {status}{timing}; outputs in {out}/")
    return 0 if summary["success"] else 1


def _cmd_list(args) -> int:
    from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
    from hoap_drake.scenarios.tasks import task_module

    rows = []
    for name, path in shipped_scenarios().items():
        try:
            scenario = load_scenario(path)
            module = task_module(scenario.task)
            description = module.describe(scenario)
            missing = module.needs(scenario)
            if missing:
                description = f"(cannot run here: {missing}) {description}"
        except HoapDrakeError as e:
            # Listing goes on; running it reports the same error.
            description = f"(cannot run here: {e})"
        rows.append((name, description))
    width = max((len(n) for n, _ in rows), default=0)
    for name, description in rows:
        print(f"{name:{width}s}  {description}")
    return 0


def _cmd_diagram(args) -> int:
    from hoap_drake.scenarios.runner import BuildScenarioDiagram
    from hoap_drake.scenarios.station import make_meshcat
    from hoap_drake.scenarios.tasks import task_module

    name, scenario = load_with_overrides(args.scenario)
    out_dir = check_output_dir(args.out_dir, "--out-dir")
    module = task_module(scenario.task)
    if module.STANDALONE:
        diagram = module.build_diagram(scenario)
    else:
        diagram = BuildScenarioDiagram(scenario, make_meshcat()).diagram
    dot = write_text_atomic(out_dir / f"{name}.dot", diagram.GetGraphvizString(max_depth=1))
    print(f"wrote {dot}")
    if shutil.which(DOT):
        svg = out_dir / f"{name}.svg"
        _render_svg(dot, svg)
        print(f"wrote {svg}")
    return 0


#: GraphViz's renderer (a module variable, so tests can point it at a failing one).
DOT = "dot"


def _render_svg(dot: Path, svg: Path) -> None:
    """`dot -Tsvg` into a temporary file, renamed to `svg`; HoapDrakeError on one line if it
    fails."""
    from hoap_drake.io import write_atomic

    def render(tmp):
        try:
            subprocess.run([DOT, "-Tsvg", str(dot), "-o", tmp], check=True,
                           capture_output=True, text=True, timeout=300)
        except subprocess.CalledProcessError as e:
            lines = (e.stderr or "").strip().splitlines()
            raise HoapDrakeError(f"`{DOT} -Tsvg {dot}` failed with status {e.returncode}"
                                 + (f": {lines[-1]}" if lines else "")
                                 + f"; {dot} is written, {svg} is not") from e
        except (OSError, subprocess.TimeoutExpired) as e:
            raise HoapDrakeError(f"`{DOT} -Tsvg {dot}` could not run ({e}); {dot} is written, "
                                 f"{svg} is not") from e

    write_atomic(svg, render, suffix=".svg")


def add_subcommands(sub) -> None:
    run = sub.add_parser("run", help="run a scenario and write its outputs")
    run.add_argument("scenario", nargs="?", default=MAIN_SCENARIO,
                     help=f"a shipped scenario name or a .yaml path (default: {MAIN_SCENARIO})")
    run.add_argument("--out", help="output folder (default: out/NAME)")
    run.add_argument("--seed", type=int, help="override the scenario's random_seed")
    run.add_argument("--duration", type=float, help="override simulation_duration, s")
    run.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                     help="override any field, e.g. task.gait.step_length=0.05 (repeatable; "
                          "type-checked like the file)")
    run.add_argument("--no-record", action="store_true", help="skip the Meshcat recording")
    run.add_argument("--no-cache", action="store_true",
                     help="recompute the prepare step (identification, learning) instead of "
                          "reusing its cached result")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=_cmd_run)

    sub.add_parser("list", help="list the shipped scenarios").set_defaults(func=_cmd_list)

    diagram = sub.add_parser("diagram", help="write a scenario's system diagram (DOT, SVG)")
    diagram.add_argument("scenario")
    diagram.add_argument("--out-dir", default="diagrams")
    diagram.set_defaults(func=_cmd_diagram)
