"""The shipped scenarios' metrics stored as baselines (tests/baselines/NAME.json), and their
comparison: the refactors keep behaviour, so a run's metrics equal its baseline's.

A baseline holds the scenario's name, the ``--set`` overrides of its (short) run, ``success``,
``failure`` and the metrics without wall-clock timings. Write them with
``python tests/scenarios/baselines.py NAME...`` (the run goes through `hoap-drake run`'s own
loading); a baseline changes only in a commit that says why.
"""

import json
import math
import sys
from pathlib import Path

BASELINES_DIR = Path(__file__).resolve().parents[1] / "baselines"
#: Per scenario, the overrides of its baseline run (short where the full run is long).
OVERRIDES = {
    "dance": ["simulation_duration=2.0"],
    "fractional": ["task.tuning.maxiter=3", "task.tuning.popsize=1",
                   "task.sweep.added_mass=[0.0, 1.0]", "task.sweep.length_scale=[1.0]",
                   "task.parallel.map=serial"],
}
#: Equal to rounding: the same computation on the same machine, up to the order of floating
#: point reductions in the linear-algebra libraries.
RTOL, ATOL = 1e-6, 1e-9


def is_timing(key: str) -> bool:
    """Wall-clock measurements, which differ from run to run."""
    return ("wall" in key or key.endswith("_ms") or "_ms_" in key or key == "realtime_factor"
            or key.endswith("per_s"))


def strip_timings(x):
    if isinstance(x, dict):
        return {k: strip_timings(v) for k, v in x.items() if not is_timing(k)}
    if isinstance(x, list):
        return [strip_timings(v) for v in x]
    return x


def baseline_of(name: str, summary: dict) -> dict:
    return {"scenario": name, "overrides": OVERRIDES.get(name, []),
            "success": summary["success"], "failure": summary["failure"],
            "metrics": strip_timings(summary["metrics"])}


def differences(expected, actual, path="metrics", exact=False) -> list[str]:
    """Where `actual` differs from `expected` (floats within RTOL/ATOL unless exact)."""
    out = []
    if isinstance(expected, dict):
        if not isinstance(actual, dict):
            return [f"{path}: expected a mapping, got {actual!r}"]
        for k in sorted(set(expected) | set(actual)):
            if k not in actual:
                out.append(f"{path}.{k}: missing")
            elif k not in expected:
                out.append(f"{path}.{k}: not in the baseline")
            else:
                out += differences(expected[k], actual[k], f"{path}.{k}", exact)
    elif isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            return [f"{path}: expected {expected!r}, got {actual!r}"]
        for k, (e, a) in enumerate(zip(expected, actual)):
            out += differences(e, a, f"{path}[{k}]", exact)
    elif isinstance(expected, float) and isinstance(actual, (int, float)) \
            and not isinstance(actual, bool):
        close = expected == actual if exact else math.isclose(expected, actual, rel_tol=RTOL,
                                                              abs_tol=ATOL)
        if not close:
            out.append(f"{path}: expected {expected!r}, got {actual!r}")
    elif expected != actual:
        out.append(f"{path}: expected {expected!r}, got {actual!r}")
    return out


def load_baseline(name: str) -> dict:
    return json.loads((BASELINES_DIR / f"{name}.json").read_text())


def write_baseline(name: str, summary: dict) -> Path:
    path = BASELINES_DIR / f"{name}.json"
    path.write_text(json.dumps(baseline_of(name, summary), indent=1) + "\n")
    return path


if __name__ == "__main__":
    import tempfile

    from hoap_drake.cli import main

    for name in sys.argv[1:]:
        with tempfile.TemporaryDirectory() as out:
            args = ["run", name, "--out", out, "--no-record", "--no-cache", "--quiet"]
            for o in OVERRIDES.get(name, []):
                args += ["--set", o]
            main(args)
            summary = json.loads((Path(out) / "summary.json").read_text())
        print("wrote", write_baseline(name, summary))
