"""Issue 17's probes, run against the `hoap-drake` command line: bad inputs and faults, each with
the exit status and the last line on stderr it gets. Prints the markdown table of
docs/reliability.md and exits 1 if a probe gives a traceback or an exit status it should not.

    .venv/bin/python scripts/reliability_probes.py [--only WORD] [--keep DIR]

Exit statuses wanted: 2 (one line, `hoap-drake: error: ...`), 1 (a named fall or failure),
130 / 143 (an interruption line), 0 with the fault reported (a warning, a `rejected` entry).
Everything is made in a temporary folder (a small synthetic demonstration set, damaged copies,
a random "recording"); the real stand-up recording is read only where a probe names it.
12 minutes on a loaded 2-core machine (2026-12-20); most of it is process start-up and the
stand-up learning.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-c", "import sys; from hoap_drake.cli import main; sys.exit(main())"]


def run(argv, cwd, *, interrupt=None, wait_for=b"", timeout=900):
    """(exit status, stdout, stderr) of `hoap-drake argv`; `interrupt` = (signal, seconds
    after `wait_for` (bytes on stderr, or a callable turning true) or after the start)."""
    proc = subprocess.Popen(CLI + list(argv), cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    err = b""
    if interrupt is None:
        out, err = proc.communicate(timeout=timeout)
        return proc.returncode, out.decode(errors="replace"), err.decode(errors="replace")
    signum, delay = interrupt
    os.set_blocking(proc.stderr.fileno(), False)
    end = time.monotonic() + timeout
    def waiting():
        return not wait_for() if callable(wait_for) else wait_for not in err

    while wait_for and waiting() and proc.poll() is None and time.monotonic() < end:
        time.sleep(0.05)
        err += proc.stderr.read() or b""
    time.sleep(delay)
    proc.send_signal(signum)
    proc.wait(timeout=timeout)
    os.set_blocking(proc.stderr.fileno(), True)
    err += proc.stderr.read() or b""
    return proc.returncode, proc.stdout.read().decode(errors="replace"), \
        err.decode(errors="replace")


def last_line(err: str) -> str:
    lines = [ln.strip() for ln in err.replace("\r", "\n").splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def _scenario(tmp: Path, name: str, base: str, edit) -> str:
    text = (ROOT / "sims" / f"{base}.yaml").read_text()
    path = tmp / f"{name}.yaml"
    path.write_text(edit(text))
    return str(path)


def _demos(tmp: Path) -> Path:
    """A small synthetic set (2 participants x 3 trials), made once."""
    from hoap_drake.learning.demos.synthetic_standup import (
        TABLE_3_2,
        SyntheticConfig,
        write_synthetic_demonstrations,
    )

    out = tmp / "demos"
    if not out.exists():
        write_synthetic_demonstrations(out, SyntheticConfig(participants=TABLE_3_2[:2],
                                                            trials_per_participant=3, seed=11))
    return out


def _damaged_set(tmp: Path) -> str:
    """The small set with a C3D cut to half its bytes, one trial in mm labelled m, one ten
    times too small, and a participant folder without its participant.json (a third one)."""
    from hoap_drake.learning.demos.c3d import read_c3d_markers, write_c3d_markers

    out = tmp / "damaged"
    if out.exists():
        return str(out)
    shutil.copytree(_demos(tmp), out)
    p1 = out / "participant01"
    data = (p1 / "trial01.c3d").read_bytes()
    (p1 / "trial01.c3d").write_bytes(data[:len(data) // 2])
    for name, factor, unit in (("trial02.c3d", 1000.0, "m"), ("trial03.c3d", 0.1, "mm")):
        m = read_c3d_markers(out / "participant02" / name)
        write_c3d_markers(out / "participant02" / name, m.rate,
                          {k: v * factor for k, v in m.positions.items()}, subject=m.subject,
                          unit=unit)
    shutil.copytree(p1, out / "participant03")
    (out / "participant03" / "participant.json").unlink()
    return str(out)


def _random_recording(tmp: Path) -> str:
    out = tmp / "random_recording"
    if out.exists():
        return str(out)
    out.mkdir()
    rng = np.random.default_rng(0)
    n = 1486
    (out / "levantate_sinRs.csv").write_text("\n".join(
        "2;" + ";".join(str(v) for v in rng.integers(-20000, 20000, 24)) for _ in range(n)))
    for side in ("left", "right"):
        (out / f"ZMP_{side}_leg").write_text("\n".join(
            " ".join(f"{v:.4f}" for v in rng.uniform(-300, 300, 3)) for _ in range(n)))
    return str(out)


def _recording_with(tmp: Path, name: str, line: int, text: str) -> str:
    """A copy of a recording-shaped folder with line `line` of the encoder file replaced."""
    src = Path(_random_recording(tmp))
    out = tmp / name
    if not out.exists():
        shutil.copytree(src, out)
        lines = (out / "levantate_sinRs.csv").read_text().splitlines()
        lines[line - 1] = text
        (out / "levantate_sinRs.csv").write_text("\n".join(lines))
    return str(out)


def _file(tmp: Path, name: str, data: bytes) -> str:
    path = tmp / name
    path.write_bytes(data)
    return str(path)


def _door_demos_with_binary_csv(tmp: Path) -> str:
    from hoap_drake.learning.demos.skeleton import write_skeleton_trial
    from hoap_drake.learning.demos.synthetic_door import synthetic_door_recordings

    out = tmp / "door_demos"
    if not out.exists():
        for rec in synthetic_door_recordings(seed=0, n_participants=1, n_trials=2):
            write_skeleton_trial(out, rec)
        (out / "P01_T02.csv").write_bytes(b"\x80\x81 not text")
    return str(out)


def _damaged_summary(tmp: Path) -> str:
    """What `standup learn`'s summary.json says it used and dropped."""
    path = tmp / "learn_damaged" / "summary.json"
    if not path.is_file():
        return ""
    d = json.loads(path.read_text())["demonstrations"]
    used = ", ".join(f"participant {p['participant']}: {p['trials_used']}"
                     for p in d["participants"])
    return (f"summary.json: trials used {d['trials_used']} ({used}); rejected "
            f"{len(d['rejected'])}: " + "; ".join(Path(r["file"]).name for r in d["rejected"]))


def _big_clip(tmp: Path) -> str:
    """A dance clip whose second frame's duration is a 401-digit integer."""
    clip = tmp / "clip_big.txt"
    unit = [1, 0, 0, 0]
    frame = [0.03, 0, 0.85, 0] + unit * 3 + unit + [0] + unit + unit + [0] + unit + [0] + unit \
        + unit + [0]
    clip.write_text(json.dumps({"Loop": "none", "Frames": [frame, [10 ** 400] + frame[1:]]}))
    return str(clip)


def _files_staged(tmp: Path, name: str, n: int):
    """True once the staging folder of `--out tmp/name` holds `n` files."""
    def ready():
        return any(sum(1 for p in d.rglob("*") if p.is_file()) >= n
                   for d in tmp.glob(f".{name}.*.partial"))
    return ready


STAND = ["run", "standing", "--no-record", "--quiet", "--duration", "0.2"]


def probes(tmp: Path):
    """(group, what, argv or a callable giving it, expected statuses, interrupt, wait_for)."""
    f = tmp / "a_file"
    f.write_text("not a folder")
    ro = tmp / "read_only"
    ro.mkdir(exist_ok=True)
    ro.chmod(0o555)
    other = tmp / "my_folder"
    other.mkdir(exist_ok=True)
    (other / "thesis.tex").write_text("precious")
    earlier = tmp / "earlier_run"
    yield ("output", "`--out` is a file", STAND + ["--out", str(f)], {2})
    yield ("output", "`--out` below a file", STAND + ["--out", str(f / "sub")], {2})
    yield ("output", "`--out` not writable (/proc)", STAND + ["--out", "/proc/x"], {2})
    if os.geteuid() != 0:
        yield ("output", "`--out` in a read-only folder", STAND + ["--out", str(ro / "x")], {2})
        yield ("output", "`diagram` into a read-only folder",
               ["diagram", "standing", "--out-dir", str(ro / "d")], {2})
    yield ("output", "`--out` a folder of other files", STAND + ["--out", str(other)], {2})
    yield ("output", "`standup demos --out` a file", ["standup", "demos", "--out", str(f)], {2})
    yield ("output", "`door demos --out` a folder of other files",
           ["door", "demos", "--out", str(other)], {2})
    yield ("output", "`--duration inf`", STAND[:-2] + ["--duration", "inf", "--out",
                                                       str(tmp / "inf")], {2})
    yield ("interrupt", "Ctrl-C during a run (into an earlier run's folder)",
           lambda: (run(STAND + ["--out", str(earlier)], tmp),
                    ["run", "standing", "--no-record", "--duration", "60", "--out",
                     str(earlier)])[1], {130}, (signal.SIGINT, 0.5), b"simulating")
    yield ("interrupt", "SIGTERM during a run",
           ["run", "standing", "--no-record", "--duration", "60", "--out",
            str(tmp / "term")], {143}, (signal.SIGTERM, 0.5), b"simulating")
    for group, name in (("standup", "int_standup"), ("door", "int_door")):
        yield ("interrupt", f"Ctrl-C during `{group} demos`, 20 files into the set",
               [group, "demos", "--out", str(tmp / name)], {130},
               (signal.SIGINT, 0.0), _files_staged(tmp, name, 20))
    sets = [("fall.min_torso_height=.nan", "fall.min_torso_height: .nan"),
            ("fall.max_torso_tilt=.nan", "fall.max_torso_tilt: .nan"),
            ("fall.min_torso_height=-1", "a negative fall threshold"),
            ("robot.initial_joint_noise=.nan", "robot.initial_joint_noise: .nan"),
            ("log_period=.inf", "log_period: .inf"), ("log_period=100", "log_period: 100"),
            ("plant_config.time_step=.nan", "plant_config.time_step: .nan"),
            ("plant_config.time_step=.inf", "plant_config.time_step: .inf"),
            ("plant_config.time_step=10", "plant_config.time_step: 10"),
            ("robot.initial_xy=[.nan, 0]", "robot.initial_xy: [.nan, 0]"),
            ("robot=[1, 2]", "robot: [1, 2]")]
    for assignment, what in sets:
        yield ("scenario", f"`{what}`", STAND + ["--set", assignment, "--out",
                                                 str(tmp / "s")], {2})
    yield ("scenario", "`--seed -1`", STAND + ["--seed", "-1", "--out", str(tmp / "s")], {2})
    yield ("scenario", "a repeated key",
           ["run", _scenario(tmp, "dup", "standing", lambda t: t + "random_seed: 3\n"),
            "--no-record", "--out", str(tmp / "s")], {2})
    yield ("scenario", "a binary scenario file",
           ["run", _file(tmp, "binary.yaml", bytes(range(256))), "--out", str(tmp / "s")], {2})
    yield ("scenario", "a control character in a scenario file (fuzz)",
           ["run", _file(tmp, "ctrl.yaml", b"\x1fdescription: x\n"), "--out", str(tmp / "s")],
           {2})
    yield ("scenario", "`run walk --duration 3` (shorter than the walk's 12 s plan)",
           ["run", "walk", "--no-record", "--duration", "3", "--out", str(tmp / "w")], {0})
    yield ("demonstrations", "`standup learn` on a set with a cut C3D, a trial in mm labelled m, "
           "one 10x too small and a folder without participant.json",
           lambda: ["standup", "learn", _damaged_set(tmp), "--out", str(tmp / "learn_damaged"),
                    "--hypothesis-runs", "0", "--quiet"], {0})
    yield ("demonstrations", "`identify` on random data",
           lambda: ["identify", _random_recording(tmp), "--out", str(tmp / "id_random"),
                    "--quiet"], {2})
    yield ("demonstrations", "`identify` on the real recording",
           ["identify", "--out", str(tmp / "id_real"), "--quiet"], {0, 2})
    yield ("readers (fuzz)", "recording: a 25-digit encoder count",
           lambda: ["identify", _recording_with(tmp, "rec_big", 5, "2;" + "9" * 25 + ";0" * 23),
                    "--out", str(tmp / "id_big"), "--quiet"], {2})
    yield ("readers (fuzz)", "environment file not UTF-8 (`plan-path`)",
           lambda: ["plan-path", _file(tmp, "env.xml", b"\x80<environment/>"), "--start", "0",
                    "0", "--goal", "1", "0"], {2})
    yield ("readers (fuzz)", "environment JSON with `inliers: \"\"` (`plan-path`)",
           lambda: ["plan-path", _file(tmp, "env.json", json.dumps(
               {"version": 1, "floor": {"normal": [0, 0, 1], "offset": 0, "inliers": ""},
                "obstacles": []}).encode()), "--start", "0", "0", "--goal", "1", "0"], {2})
    yield ("readers (fuzz)", "dance clip with a 401-digit duration (`run dance`)",
           lambda: ["run", "dance", "--no-record", "--quiet", "--duration", "0.2", "--set",
                    f"task.clip={_big_clip(tmp)}", "--out", str(tmp / "dance")], {2})
    yield ("readers (fuzz)", "door trial CSV not UTF-8 (`door learn`)",
           lambda: ["door", "learn", _door_demos_with_binary_csv(tmp), "--out",
                    str(tmp / "door_learn"), "--quiet"], {2})


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", default="", help="run the probes whose text holds WORD")
    parser.add_argument("--keep", default=None, help="work in DIR and keep it")
    args = parser.parse_args()
    tmp = Path(args.keep or tempfile.mkdtemp(prefix="hoap-drake-probes."))
    tmp.mkdir(parents=True, exist_ok=True)
    rows, bad = [], 0
    try:
        for group, what, argv, expected, *extra in probes(tmp):
            if args.only and args.only not in what and args.only not in group:
                continue
            interrupt, wait_for = (extra + [None, b""])[:2]
            argv = argv() if callable(argv) else argv
            t0 = time.perf_counter()
            code, out, err = run(argv, tmp, interrupt=interrupt, wait_for=wait_for)
            line = last_line(err)
            ok = code in expected and "Traceback" not in err
            if code == 0:
                warnings = [ln for ln in err.splitlines() if ln.startswith("WARNING")]
                line = (f"{len(warnings)} warning(s), e.g. {warnings[0]}; stdout: "
                        if warnings else "stdout: ") + last_line(out)
            if "learn_damaged" in " ".join(argv):
                line = f"{line} -- {_damaged_summary(tmp)}"
            staging = sorted(p.name for p in tmp.glob(".*.partial"))
            if staging:  # a staged command left its fresh folder behind
                ok, line = False, f"{line} -- left {', '.join(staging)}"
                for p in tmp.glob(".*.partial"):
                    shutil.rmtree(p)
            bad += not ok
            rows.append((group, what, code, line, ok))
            print(f"{'ok ' if ok else 'BAD'} {code:>3} {time.perf_counter() - t0:5.1f} s  "
                  f"{what}: {line[:160]}", file=sys.stderr, flush=True)
    finally:
        ro = tmp / "read_only"
        if ro.exists():
            ro.chmod(0o755)
        if args.keep is None:
            shutil.rmtree(tmp, ignore_errors=True)
    print("| group | input or fault | exit | what it gets (last line on stderr) |")
    print("|---|---|---|---|")
    for group, what, code, line, ok in rows:
        text = line.replace("|", "\\|").replace(str(tmp), "$TMP")
        print(f"| {group} | {what} | {code}{'' if ok else ' (BAD)'} | {text} |")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
