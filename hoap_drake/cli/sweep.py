"""``hoap-drake sweep``: a scenario over the Cartesian product of override grids, on one executor.

    hoap-drake sweep SCENARIO --grid FIELD=V1,V2,... [--grid ...] [--executor serial|processes|dask]
        [--workers N] [--scheduler tcp://HOST:8786] [--out DIR] [--resume DIR] [--metric NAME]
        [--quiet]

Each ``--grid`` is one scenario override (``--set``'s ``FIELD=VALUE``, typed like the file)
with several values, separated by commas (commas inside ``[...]`` / ``{...}`` stay in the value;
``A:B`` for integers is ``A, A+1, ..., B-1``, e.g. ``random_seed=0:10``). Every grid point's
scenario is loaded and validated before any run, so a field that does not exist or a value of
the wrong type is one line and nothing runs. Each run is a task of plain data sent to the
executor (`hoap_drake.parallel`): the scenario's name (or the file's absolute path), the
overrides and the run's output folder ``DIR/runs/NNNN/``; the worker loads the scenario, runs it
without the Meshcat recording and returns a row. As runs finish, ``DIR/sweep.json`` and
``DIR/sweep.csv`` are rewritten atomically, rows in run order: the run number, the overrides,
``success``, ``failure``, ``error`` (a task that raised: its exception; the sweep goes on),
the simulated and wall times and every metric flattened to scalars (``a.b`` for nested mappings,
``a.0`` for lists). ``DIR/sweep.png`` plots the success and ``--metric`` over the first two
grid axes (averaged over any others). ``--resume DIR`` reruns only the runs with no row or with
an error, and refuses a folder from a different scenario or grid. Exit status 0 when no task
raised, 1 otherwise (a run whose robot falls is a row, not an error).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import itertools
import json
import re
import time
from pathlib import Path

from hoap_drake.errors import ConfigError, HoapDrakeError
from hoap_drake.io import check_output_dir

__all__ = ["SweepTask", "parse_grid", "grid_points", "run_point", "flatten", "sweep"]

_RANGE = re.compile(r"^\s*(-?\d+)\s*:\s*(-?\d+)\s*$")
#: Row fields that depend on the machine, not on the run (left out when rows are compared).
TIMING_FIELDS = ("wall_time_s",)


def _split_values(text: str) -> list[str]:
    """``"0.1,[1, 2],x"`` -> ``["0.1", "[1, 2]", "x"]``: commas at bracket depth 0 split."""
    values, depth, current = [], 0, []
    for ch in text:
        if ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        if ch == "," and depth == 0:
            values.append("".join(current).strip())
            current = []
        else:
            current.append(ch)
    values.append("".join(current).strip())
    return values


def parse_grid(texts) -> list[tuple[str, list[str]]]:
    """``["FIELD=V1,V2", ...]`` -> ``[(FIELD, [V1, V2]), ...]`` (value texts, YAML later)."""
    grid = []
    for text in texts:
        field, sep, values = text.partition("=")
        field = field.strip()
        if not sep or not field or not values.strip():
            raise ConfigError(f"--grid {text!r}: expected FIELD=V1,V2,..., e.g. "
                              "task.gait.step_length=0.03,0.04 or random_seed=0:10")
        if field in (f for f, _ in grid):
            raise ConfigError(f"--grid {text!r}: {field} is already a grid axis")
        match = _RANGE.match(values)
        if match:
            a, b = int(match.group(1)), int(match.group(2))
            if b <= a:
                raise ConfigError(f"--grid {text!r}: the range {a}:{b} is empty")
            items = [str(v) for v in range(a, b)]
        else:
            items = _split_values(values)
        if any(not v for v in items):
            raise ConfigError(f"--grid {text!r}: an empty value")
        if len(set(items)) != len(items):
            raise ConfigError(f"--grid {text!r}: a value is repeated")
        grid.append((field, items))
    if not grid:
        raise ConfigError("sweep: give at least one --grid FIELD=V1,V2,...")
    return grid


def grid_points(grid) -> list[list[str]]:
    """The Cartesian product, the first axis varying slowest: each point a list of
    ``FIELD=VALUE`` overrides."""
    fields = [f for f, _ in grid]
    return [[f"{f}={v}" for f, v in zip(fields, combo)]
            for combo in itertools.product(*(values for _, values in grid))]


def flatten(value, prefix: str = "") -> dict:
    """Nested mappings and lists -> ``{"a.b": scalar, "a.0": scalar, ...}``."""
    out = {}
    if isinstance(value, dict):
        for k, v in value.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            out.update(flatten(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = value
    return out


@dataclasses.dataclass(frozen=True)
class SweepTask:
    """One run, as plain data: the scenario (a shipped name or a file's absolute path), its
    ``FIELD=VALUE`` overrides, the run number and output folder."""

    scenario: str
    overrides: tuple
    index: int
    out_dir: str


def run_point(task: SweepTask) -> dict:
    """In a worker: load the scenario with the overrides, run it unrecorded, return its row
    (without the run number and overrides, which the caller adds)."""
    from hoap_drake.cli.scenarios import load_with_overrides
    from hoap_drake.scenarios.runner import run_scenario

    name, scenario = load_with_overrides(task.scenario, sets=list(task.overrides))
    summary = run_scenario(scenario, name, Path(task.out_dir), quiet=True, record=False)
    return {"success": bool(summary["success"]), "failure": summary.get("failure"),
            "error": None, "sim_time_s": summary.get("sim_time_s"),
            "wall_time_s": summary.get("wall_time_s"),
            "metrics": flatten(summary.get("metrics") or {})}


def _value(text: str):
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def _row(index: int, grid, point: list[str], result) -> dict:
    overrides = {field: _value(text.partition("=")[2]) for (field, _), text in zip(grid, point)}
    row = {"run": index, "overrides": overrides}
    if isinstance(result, BaseException):
        message = " ".join(str(result).split()) or type(result).__name__
        row.update(success=False, failure=None, error=f"{type(result).__name__}: {message}",
                   sim_time_s=None, wall_time_s=None, metrics={})
    else:
        row.update(result)
    return row


def _csv_text(grid, rows: list[dict]) -> str:
    fields = [f for f, _ in grid]
    metric_keys = []
    for row in rows:
        for k in row["metrics"]:
            if k not in metric_keys:
                metric_keys.append(k)
    header = (["run"] + fields + ["success", "failure", "error", "sim_time_s", "wall_time_s"]
              + [f"metrics.{k}" for k in metric_keys])
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)

    def cell(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return repr(v)
        return v

    for row in rows:
        writer.writerow([row["run"]] + [cell(row["overrides"].get(f)) for f in fields]
                        + [cell(row[k]) for k in ("success", "failure", "error", "sim_time_s",
                                                  "wall_time_s")]
                        + [cell(row["metrics"].get(k)) for k in metric_keys])
    return buf.getvalue()


def _write(out: Path, header: dict, rows: dict) -> None:
    from hoap_drake.io import write_json_atomic, write_text_atomic

    ordered = [rows[i] for i in sorted(rows)]
    write_json_atomic(out / "sweep.json", {**header, "rows": ordered})
    write_text_atomic(out / "sweep.csv", _csv_text(header["grid"], ordered))


def _header(name: str, grid, executor: str) -> dict:
    return {"scenario": name, "grid": [[f, list(values)] for f, values in grid],
            "executor": executor}


def _resume_rows(out: Path, name: str, grid) -> dict:
    path = out / "sweep.json"
    if not path.is_file():
        raise ConfigError(f"--resume {out}: no sweep.json there (start with --out {out})")
    try:
        done = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ConfigError(f"--resume {out}: sweep.json is not readable: {e}") from e
    if done.get("scenario") != name:
        raise ConfigError(f"--resume {out}: that sweep is of scenario {done.get('scenario')!r}, "
                          f"not {name!r}")
    theirs = [[f, list(v)] for f, v in done.get("grid", [])]
    if theirs != [[f, list(v)] for f, v in grid]:
        shown = " ".join(f"--grid {f}={','.join(v)}" for f, v in theirs)
        raise ConfigError(f"--resume {out}: that sweep has a different grid ({shown})")
    return {row["run"]: row for row in done.get("rows", []) if not row.get("error")}


def validate_points(scenario: str, points) -> tuple[str, str]:
    """Loads and validates every grid point's scenario (ConfigError naming the point), checks
    what the task needs on this machine; returns (name, what a worker loads)."""
    from hoap_drake.cli.scenarios import load_with_overrides
    from hoap_drake.scenarios.config import resolve_scenario, shipped_scenarios
    from hoap_drake.scenarios.tasks import task_module

    name, path = resolve_scenario(scenario)
    source = name if scenario in shipped_scenarios() else str(Path(path).resolve())
    for point in points:
        try:
            _, loaded = load_with_overrides(source, sets=point)
        except HoapDrakeError as e:
            raise ConfigError(f"sweep grid point {' '.join(point)}: "
                              f"{' '.join(str(e).split())}") from None
        missing = task_module(loaded.task).needs(loaded)
        if missing:
            raise ConfigError(f"scenario {name} {missing}")
    return name, source


def sweep(scenario: str, grid_texts, *, out=None, resume=None, executor=None, workers=None,
          scheduler=None, metric=None, quiet=True) -> dict:
    """Runs the sweep (module docstring); returns ``{"out", "rows", "ran", "errors",
    "wall_time_s"}``. `executor` is a kind or a started `hoap_drake.parallel.Executor` (used
    as it is and left open)."""
    from tqdm import tqdm

    from hoap_drake.parallel import make_executor

    from hoap_drake.parallel import Executor
    from hoap_drake.scenarios.config import resolve_scenario

    grid = parse_grid(grid_texts)
    points = grid_points(grid)
    if resume is not None and out is not None and Path(out) != Path(resume):
        raise ConfigError(f"--out {out} and --resume {resume}: give one folder")
    name, _ = resolve_scenario(scenario)
    out = Path(resume if resume is not None else (out or Path("out") / f"sweep_{name}"))
    check_output_dir(out, "--resume" if resume is not None else "--out")
    rows = _resume_rows(out, name, grid) if resume is not None else {}
    if resume is None and (out / "sweep.json").exists():
        raise ConfigError(f"--out {out} already holds a sweep: --resume {out} to continue it, "
                          "or choose another folder")
    name, source = validate_points(scenario, points)
    given = executor if isinstance(executor, Executor) else None
    kind = given.kind if given else (executor or ("dask" if scheduler else "serial"))
    header = _header(name, grid, kind)
    tasks = [SweepTask(source, tuple(point), i, str((out / "runs" / f"{i:04d}").resolve()))
             for i, point in enumerate(points) if i not in rows]
    errors = 0
    start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        # The executor first: a scheduler that does not answer leaves nothing written.
        ex = given or (stack.enter_context(make_executor(kind, workers, scheduler)) if tasks
                       else None)
        out.mkdir(parents=True, exist_ok=True)
        _write(out, header, rows)
        if tasks:
            bar = stack.enter_context(tqdm(total=len(tasks), desc=f"sweep {name}",
                                           disable=quiet, leave=False))
            for j, result in ex.submit_all(run_point, tasks):
                task = tasks[j]
                rows[task.index] = _row(task.index, grid, task.overrides, result)
                errors += isinstance(result, BaseException)
                _write(out, header, rows)
                bar.update(1)
    ordered = [rows[i] for i in sorted(rows)]
    plot_sweep(grid, ordered, metric, out / "sweep.png")
    return {"out": out, "rows": ordered, "ran": len(tasks), "errors": errors,
            "wall_time_s": time.perf_counter() - start}


def plot_sweep(grid, rows: list[dict], metric: str | None, path: Path) -> Path:
    """Success (and `metric`, if given) over the first two grid axes, averaged over the rest:
    lines for one axis, heat maps for two."""
    import numpy as np
    from matplotlib.figure import Figure

    from hoap_drake.io import save_figure_atomic

    axes_used = grid[:2]
    shape = [len(values) for _, values in axes_used]
    panels = [("success rate", lambda r: float(bool(r["success"])))]
    if metric:
        panels.append((metric, lambda r: r["metrics"].get(metric)))
    fig = Figure(figsize=(5.0 * len(panels), 3.8))
    for k, (title, get) in enumerate(panels):
        total = np.zeros(shape)
        count = np.zeros(shape)
        for row in rows:
            v = get(row)
            if isinstance(v, bool):
                v = float(v)
            if not isinstance(v, (int, float)) or v is None or not np.isfinite(v):
                continue
            idx = tuple(values.index(_text(row["overrides"][f], values))
                        for f, values in axes_used)
            total[idx] += v
            count[idx] += 1
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        ax = fig.add_subplot(1, len(panels), k + 1)
        (f0, v0) = axes_used[0]
        if len(axes_used) == 1:
            ax.plot(range(len(v0)), mean, "o-")
            ax.set_xticks(range(len(v0)), v0)
            ax.set_xlabel(f0)
            ax.set_ylabel(title)
        else:
            (f1, v1) = axes_used[1]
            image = ax.imshow(mean.T, origin="lower", aspect="auto", cmap="viridis")
            fig.colorbar(image, ax=ax, label=title)
            ax.set_xticks(range(len(v0)), v0)
            ax.set_yticks(range(len(v1)), v1)
            ax.set_xlabel(f0)
            ax.set_ylabel(f1)
        ax.set_title(title)
    fig.tight_layout()
    return save_figure_atomic(fig, path)


def _text(value, values: list[str]) -> str:
    """The grid text of a row's parsed override value."""
    for text in values:
        if _value(text) == value:
            return text
    return str(value)


def _cmd_sweep(args) -> int:
    result = sweep(args.scenario, args.grid, out=args.out, resume=args.resume,
                   executor=args.executor, workers=args.workers, scheduler=args.scheduler,
                   metric=args.metric, quiet=args.quiet)
    rows = result["rows"]
    ok = sum(1 for r in rows if r["success"])
    errors = sum(1 for r in rows if r["error"])
    print(f"sweep: {len(rows)} runs ({result['ran']} run now): {ok} succeeded, "
          f"{len(rows) - ok - errors} failed, {errors} raised; in "
          f"{result['wall_time_s']:.1f} s; outputs in {result['out']}/")
    if args.metric and not any(args.metric in r["metrics"] for r in rows):
        print(f"sweep: no run has a metric {args.metric!r}; sweep.png shows the success only")
    return 1 if errors else 0


def add_subcommands(sub) -> None:
    from hoap_drake.parallel import add_executor_arguments

    p = sub.add_parser("sweep", help="run a scenario over a grid of overrides")
    p.add_argument("scenario", help="a shipped scenario name or a .yaml path")
    p.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2,...",
                   help="one override with several values (repeatable; the sweep is their "
                        "product; A:B for the integers A..B-1)")
    add_executor_arguments(p, "the runs")
    p.add_argument("--out", help="output folder (default: out/sweep_NAME)")
    p.add_argument("--resume", metavar="DIR", help="continue the sweep in DIR")
    p.add_argument("--metric", help="a metric to plot beside the success (flattened name)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)
