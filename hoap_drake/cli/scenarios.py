"""``hoap-drake run | list | diagram``: the scenario commands.

- ``run [NAME|PATH] [--out DIR] [--seed N] [--duration S] [--set FIELD=VALUE ...] [--no-record]
  [--no-cache] [--quiet]``: a shipped scenario or a file, overrides type-checked and validated
  like the file; writes the run's outputs (DESIGN.md) and prints one line.
- ``list``: the shipped scenarios, and which cannot run on this machine and why (each task's
  ``needs``), aligned and wrapped to the terminal.
- ``diagram NAME|PATH [--out DIR]``: the scenario's system diagram (DOT, SVG with GraphViz) in
  ``out/diagrams/`` by default; the DOT is canonical (`canonical_dot`), so the same diagram
  gives the same file.
"""

from __future__ import annotations

import contextlib
import json
import logging
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

from hoap_drake.errors import ConfigError, HoapDrakeError
from hoap_drake.io import check_output_dir, write_text_atomic
from hoap_drake.parallel import add_executor_arguments

#: The main job: the richest scenario that works today.
MAIN_SCENARIO = "whole_task"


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

    if args.layouts is not None:
        return _cmd_run_layouts(args)
    name, scenario = load_with_overrides(args.scenario, seed=args.seed, sets=args.set)
    if args.order is not None:
        if not hasattr(scenario.task, "order"):
            raise ConfigError(f"--order: scenario {name}'s task ({type(scenario.task).__name__})"
                              " takes no order; give whole_task")
        # The order is text: given as a YAML string, whatever it holds (quotes, colons).
        args.set = [*args.set, "task.order=" + json.dumps(args.order)]
        name, scenario = load_with_overrides(args.scenario, seed=args.seed, sets=args.set)
    module = task_module(scenario.task)
    stop_at = None
    if args.duration is not None:
        if not module.STANDALONE and 0 < args.duration < scenario.simulation_duration:
            # Shorter than the scenario: the scenario stays as it is (a walk's or the door's
            # plan needs its whole duration), the simulation stops early, the summary says so.
            stop_at = args.duration
        else:
            # Longer (or a standalone experiment, whose duration is a parameter: the
            # perception's frames, the fractional reference's length): an override, validated.
            name, scenario = load_with_overrides(args.scenario, seed=args.seed,
                                                 duration=args.duration, sets=args.set)
    missing = module.needs(scenario)
    if missing:
        raise ConfigError(f"scenario {name} {missing}")
    out = Path(args.out) if args.out else Path("out") / name
    check_output_dir(out, "--out", replace=True)
    options = RunOptions(quiet=args.quiet, record=False if args.no_record else None,
                         stop_at=stop_at)
    if args.no_cache:
        options.cache_dir = None
    with _progress_lines(name, not args.quiet):
        summary = run_scenario(scenario, name, out, quiet=args.quiet, options=options)
    print(run_line(name, summary, out))
    return 0 if summary["success"] else 1


def _cmd_run_layouts(args) -> int:
    """``run whole_task --layouts N --seed S``: N rooms drawn from seed S (the scenario's own
    random_seed, which seeds the learning, stays), run through the executor."""
    from hoap_drake.parallel import executor_from_args
    from hoap_drake.scenarios.layouts import run_layouts
    from hoap_drake.scenarios.whole_task import WholeTask

    name, scenario = load_with_overrides(args.scenario, sets=args.set)
    if not isinstance(scenario.task, WholeTask):
        raise ConfigError(f"--layouts: scenario {name} is not a whole task (its task is "
                          f"{type(scenario.task).__name__}); give whole_task")
    if args.duration is not None:
        raise ConfigError("--layouts: --duration cannot cut layout runs short; remove it")
    out = Path(args.out) if args.out else Path("out") / f"{name}_layouts"
    check_output_dir(out, "--out", replace=True)

    def progress(row):
        if not args.quiet:
            print(f"layout {row['layout']}: "
                  + ("succeeded" if row["success"] else f"FAILED: {row.get('failure') or row.get('error')}"),
                  file=sys.stderr, flush=True)

    with executor_from_args(args) as executor:
        summary = run_layouts(scenario, out, args.layouts, args.seed or 0, executor,
                              progress=progress)
    ok = sum(1 for r in summary["rows"] if r["success"])
    print(f"{name}: {ok} of {args.layouts} layouts succeeded (success rate "
          f"{summary['success_rate']:.0%}); tables in {out}/layouts.csv and layouts.json")
    return 0


@contextlib.contextmanager
def _progress_lines(name: str, show: bool):
    """The runner's phases (``hoap_drake.progress``) as ``NAME: phase ...`` lines on stderr."""
    logger = logging.getLogger("hoap_drake.progress")
    if not show:
        yield
        return
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"{name}: %(message)s ..."))
    level, propagate = logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.propagate = propagate


#: The metrics that state a task's result, in the order the final line gives them: (keys,
#: format). A run shows those whose keys its summary holds.
RESULT_METRICS = (
    (("skills_succeeded", "skills_planned", "order"), "{} of {} skills done of {!r}"),
    (("door_angle_max_deg", "door_angle_final_deg", "door_pass_angle_deg"),
     "door opened to {:.1f} deg (final {:.1f}, pass {:.1f})"),
    (("footsteps_within_10mm", "steps_planned"), "{} of {} footsteps within 10 mm"),
    (("distance_m",), "{:.2f} m travelled"),
    (("stood_up", "seat_off_time_s"), "stood up: {}, seat-off at {:.2f} s"),
    (("obstacles_found", "obstacles_true"), "{} of {} obstacles found"),
    (("path_length_m",), "COM path {:.2f} m"),
    (("cop_margin_min_m",), "CoP margin {:.1f} mm", 1e3),
)


def result_text(metrics: dict) -> str:
    """The task's result from its metrics (`RESULT_METRICS`), e.g. "door opened to 52.1 deg
    (final 50.3, pass 49.0); 17 of 17 footsteps within 10 mm"."""
    parts = []
    for entry in RESULT_METRICS:
        keys, text = entry[0], entry[1]
        scale = entry[2] if len(entry) > 2 else None
        values = [metrics.get(k) for k in keys]
        if any(v is None or isinstance(v, (dict, list)) for v in values):
            continue
        if scale is not None:
            values = [v * scale for v in values]
        values = [("yes" if v else "no") if isinstance(v, bool) else v for v in values]
        try:
            parts.append(text.format(*values))
        except (TypeError, ValueError):
            continue
    return "; ".join(parts)


def run_line(name: str, summary: dict, out: Path) -> str:
    """The one line a run ends with: the verdict (or that it was cut short), the task's result,
    the simulated time and the outputs."""
    if summary.get("truncated"):
        status = (f"cut short at {summary.get('sim_time_s', 0.0):.2f} s of "
                  f"{summary['planned_duration_s']:.2f} s (--duration; truncated: true in "
                  "summary.json)")
        if not summary["success"]:
            status += f", and FAILED: {summary['failure']}"
    else:
        status = "succeeded" if summary["success"] else f"FAILED: {summary['failure']}"
    result = result_text(summary.get("metrics", {}))
    timing = ""
    if "sim_time_s" in summary and "realtime_factor" in summary:
        timing = (f"; {summary['sim_time_s']:.2f} s simulated at "
                  f"{summary['realtime_factor']:.2f}x real time")
    return f"{name}: {status}{'; ' + result if result else ''}{timing}; outputs in {out}/"


def _cmd_list(args) -> int:
    from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
    from hoap_drake.scenarios.tasks import task_module

    rows, reasons = [], {}
    for name, path in shipped_scenarios().items():
        try:
            scenario = load_scenario(path)
            module = task_module(scenario.task)
            description = module.describe(scenario)
            missing = module.needs(scenario)
        except HoapDrakeError as e:
            # Listing goes on; running it reports the same error.
            description, missing = "", str(e) or type(e).__name__
        if missing:
            reasons.setdefault(missing, []).append(name)
        rows.append((name, description, missing))
    width = max((len(n) for n, _, _ in rows), default=0)
    mark = "[cannot run here] "
    columns = max(shutil.get_terminal_size((100, 24)).columns, width + 40)
    for name, description, missing in rows:
        text = (mark if missing else "") + description
        lines = textwrap.wrap(text, columns - width - 2, break_on_hyphens=False) or [""]
        print(f"{name:{width}s}  {lines[0]}")
        for line in lines[1:]:
            print(f"{'':{width}s}  {line}")
    for reason, names in reasons.items():
        print()
        print("\n".join(textwrap.wrap(f"cannot run here: {', '.join(names)}: {reason}", columns,
                                       subsequent_indent="    ")))
    return 0


_DOT_ID = re.compile(r"\bs(\d+)\b")
_DOT_EDGE = re.compile(r"^\S+ -> \S+")


def canonical_dot(dot: str) -> str:
    """Drake's GraphViz text with its run-dependent parts made canonical: system ids (``s154``,
    ``cluster301``, ``_301``: counters of the process) renumbered in order of first appearance,
    and each block of edge lines (in the order of an unordered map) sorted."""
    systems: dict[str, str] = {}

    def system(m):
        return "s" + systems.setdefault(m.group(1), str(len(systems)))

    clusters: dict[str, str] = {}

    def cluster(m):
        return m.group(1) + clusters.setdefault(m.group(2), str(len(clusters)))

    out, edges = [], []
    for line in dot.splitlines():
        line = re.sub(r"(cluster|digraph _)(\d+)", cluster, line)
        if _DOT_EDGE.match(line):
            edges.append(line)
            continue
        if edges:
            out.extend(sorted(edges))
            edges = []
        out.append(line)
    out.extend(sorted(edges))
    # Ids in order of first appearance in the canonical (sorted) text, then the edges re-sorted
    # under the new ids.
    text = _DOT_ID.sub(system, "\n".join(out))
    final, edges = [], []
    for line in text.splitlines():
        if _DOT_EDGE.match(line):
            edges.append(line)
            continue
        if edges:
            final.extend(sorted(edges))
            edges = []
        final.append(line)
    final.extend(sorted(edges))
    return "\n".join(final) + "\n"


#: Where `diagram` writes unless --out says otherwise.
DIAGRAM_DIR = Path("out") / "diagrams"


def _cmd_diagram(args) -> int:
    from hoap_drake.scenarios.runner import BuildScenarioDiagram
    from hoap_drake.scenarios.station import make_meshcat
    from hoap_drake.scenarios.tasks import task_module

    name, scenario = load_with_overrides(args.scenario)
    out_dir = check_output_dir(args.out, "--out")
    module = task_module(scenario.task)
    if module.STANDALONE:
        diagram = module.build_diagram(scenario)
    else:
        diagram = BuildScenarioDiagram(scenario, make_meshcat()).diagram
    dot = write_text_atomic(out_dir / f"{name}.dot",
                            canonical_dot(diagram.GetGraphvizString(max_depth=1)))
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
    run.add_argument("--duration", type=float,
                     help="simulated time, s. Shorter than the scenario's "
                          "simulation_duration, a robot run is cut short there: exit 0 unless "
                          "the robot falls, truncated: true in summary.json, the task's verdict "
                          "at the cut in task_failure_at_stop. Longer, or for a standalone "
                          "experiment (perception, fractional), it overrides "
                          "simulation_duration")
    run.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                     help="override any field, e.g. task.gait.step_length=0.05 (repeatable; "
                          "type-checked like the file)")
    run.add_argument("--no-record", action="store_true", help="skip the Meshcat recording")
    run.add_argument("--no-cache", action="store_true",
                     help="recompute the prepare step (identification, learning) instead of "
                          "reusing its cached result")
    run.add_argument("--quiet", action="store_true",
                     help="no progress bar and no phase lines (only the final line)")
    run.add_argument("--order", metavar="TEXT",
                     help="whole_task only: what the robot is told, e.g. \"open the door\" "
                          "(the same as --set task.order=TEXT)")
    run.add_argument("--layouts", type=int, metavar="N",
                     help="whole_task only: run N rooms drawn at random (obstacles moved, a "
                          "passage kept; --seed S seeds the draw), writing layouts.csv / .json")
    add_executor_arguments(run, "the layouts' runs")
    run.set_defaults(func=_cmd_run)

    sub.add_parser("list", help="list the shipped scenarios").set_defaults(func=_cmd_list)

    diagram = sub.add_parser("diagram", help="write a scenario's system diagram (DOT, SVG)")
    diagram.add_argument("scenario", help="a shipped scenario name or a .yaml path")
    diagram.add_argument("--out", "--out-dir", dest="out", default=str(DIAGRAM_DIR),
                         help=f"folder for NAME.dot (and NAME.svg with GraphViz; default "
                              f"{DIAGRAM_DIR}/; the tracked diagrams/ is regenerated with "
                              "--out diagrams)")
    diagram.set_defaults(func=_cmd_diagram)
