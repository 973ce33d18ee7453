"""Issue 17, items 1, 2 and 5: the output folder checked before any work, a run's outputs
written as a set, Ctrl-C and SIGTERM as one line (130 / 143), `model` written atomically, no
Drake noise on stderr, unexpected exceptions not swallowed."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hoap_drake import cli
from hoap_drake.errors import HoapDrakeError, Terminated

ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False
CLI = [sys.executable, "-c", "import sys; from hoap_drake.cli import main; sys.exit(main())"]


def _one_error_line(capsys, *needles):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("hoap-drake: error: "), err
    for needle in needles:
        assert needle in err, err
    return err


@pytest.fixture
def nothing_may_run(monkeypatch):
    """Every command's work raises: a check that fails must come before it."""
    def forbidden(*args, **kwargs):
        raise AssertionError("the command started its work before checking the output folder")

    import hoap_drake.learning.demos.synthetic_door as synthetic_door
    import hoap_drake.learning.door.learn as door_learn
    import hoap_drake.scenarios.runner as runner

    monkeypatch.setattr(runner, "run_scenario", forbidden)
    monkeypatch.setattr(runner, "BuildScenarioDiagram", forbidden)
    monkeypatch.setattr(synthetic_door, "generate_door_demonstrations", forbidden)
    monkeypatch.setattr(door_learn, "learn_door", forbidden)
    import hoap_drake.learning.demos.synthetic_standup as synthetic_standup
    import hoap_drake.learning.standup.standup as standup

    monkeypatch.setattr(synthetic_standup, "write_synthetic_demonstrations", forbidden)
    monkeypatch.setattr(standup, "learn_standup", forbidden)


COMMANDS = {
    "run": ["run", "standing", "--no-record", "--quiet", "--out"],
    "diagram": ["diagram", "standing", "--out-dir"],
    "standup demos": ["standup", "demos", "--out"],
    "standup learn": ["standup", "learn", "--out"],
    "door demos": ["door", "demos", "--out"],
    "door learn": ["door", "learn", "--quiet", "--out"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_output_path_that_is_a_file_is_refused_first(tmp_path, capsys, nothing_may_run,
                                                        command):
    a_file = tmp_path / "f"
    a_file.write_text("not a folder")
    assert cli.main(COMMANDS[command] + [str(a_file)]) == 2
    _one_error_line(capsys, str(a_file), "is not a folder")
    # Below a file.
    assert cli.main(COMMANDS[command] + [str(a_file / "sub")]) == 2
    _one_error_line(capsys, "is a file, not a folder")


@pytest.mark.skipif(ROOT, reason="root writes into read-only folders")
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_read_only_output_folder_is_refused_first(tmp_path, capsys, nothing_may_run, command):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert cli.main(COMMANDS[command] + [str(locked / "out")]) == 2
        _one_error_line(capsys, "cannot write in", str(locked))
    finally:
        locked.chmod(0o755)


def test_an_unwritable_output_folder_is_refused_first(capsys, nothing_may_run):
    """/proc is read-only even for root."""
    assert cli.main(COMMANDS["run"] + ["/proc/hoap_drake_out"]) == 2
    _one_error_line(capsys, "cannot write in /proc")


def test_a_folder_of_other_files_is_not_replaced(tmp_path, capsys, nothing_may_run):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "thesis.tex").write_text("precious")
    assert cli.main(COMMANDS["run"] + [str(folder)]) == 2
    _one_error_line(capsys, "not an earlier run's outputs")
    assert (folder / "thesis.tex").read_text() == "precious"


def test_dot_failing_is_one_line(tmp_path, capsys, monkeypatch):
    from hoap_drake.cli import scenarios

    fake = tmp_path / "fake-dot"
    fake.write_text("#!/bin/sh\necho 'Error: syntax error in line 1' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setattr(scenarios, "DOT", str(fake))
    out = tmp_path / "diagrams"
    assert cli.main(["diagram", "standing", "--out-dir", str(out)]) == 2
    _one_error_line(capsys, "-Tsvg", "failed with status 3", "syntax error in line 1")
    assert (out / "standing.dot").is_file()
    assert not (out / "standing.svg").exists()
    assert [p.name for p in out.iterdir()] == ["standing.dot"]  # no temporary file left


def _run(out, *extra):
    return cli.main(["run", "standing", "--duration", "0.1", "--no-record", "--quiet",
                     "--out", str(out), *extra])


def test_a_failed_run_leaves_the_earlier_folder_whole(tmp_path, capsys, monkeypatch):
    """The last output (summary.json) fails after the plots and logs are written."""
    from hoap_drake.scenarios import runner

    out = tmp_path / "run"
    assert _run(out) == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert Path("summary.json") in before and Path("plots/posture.png") in before

    def broken(*args, **kwargs):
        raise HoapDrakeError("the summary broke")

    monkeypatch.setattr(runner, "write_json_atomic", broken)
    assert _run(out, "--seed", "3") == 2
    _one_error_line(capsys, "the summary broke")
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no staging folder left


def test_a_new_run_replaces_the_earlier_folder_as_a_whole(tmp_path):
    out = tmp_path / "run"
    assert _run(out) == 0
    (out / "plots" / "stale.png").write_bytes(b"from an earlier run")
    assert _run(out, "--seed", "2") == 0
    assert not (out / "plots" / "stale.png").exists()
    assert json.loads((out / "summary.json").read_text())["seed"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


class _Process:
    """A `hoap-drake` subprocess whose stderr is read as it comes (tqdm writes \\r, not \\n)."""

    def __init__(self, args, cwd):
        self.proc = subprocess.Popen(CLI + args, cwd=cwd, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE)
        self.err = b""
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        while chunk := os.read(self.proc.stderr.fileno(), 4096):
            self.err += chunk

    def wait_for(self, text: bytes, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if text in self.err:
                return True
            if self.proc.poll() is not None:
                return text in self.err
            time.sleep(0.05)
        return False

    def finish(self, timeout: float = 120):
        code = self.proc.wait(timeout=timeout)
        self._reader.join(timeout=10)
        return code, self.err.decode(errors="replace")


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_run_prints_one_line_and_writes_nothing(tmp_path, signum, status):
    out = tmp_path / "run"
    out.mkdir()
    old = {"scenario": "standing", "success": True}
    (out / "summary.json").write_text(json.dumps(old))
    process = _Process(["run", "standing", "--duration", "60", "--no-record", "--out", str(out)],
                       cwd=tmp_path)
    try:
        if not process.wait_for(b"simulating", timeout=180):
            process.proc.kill()
            pytest.skip(f"the run did not reach its simulation in time: {process.err[-300:]!r}")
        time.sleep(0.3)  # well inside the 60 s of simulation
        process.proc.send_signal(signum)
        code, err = process.finish()
    finally:
        if process.proc.poll() is None:
            process.proc.kill()
    last = err.replace("\r", "\n").strip().splitlines()[-1]
    assert code == status, err
    assert last.startswith("hoap-drake: interrupted at t = ") and last.endswith(
        " s; nothing written"), err
    assert "Traceback" not in err
    assert json.loads((out / "summary.json").read_text()) == old
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_quiet_run_prints_nothing_on_stderr(tmp_path):
    """In a process of its own (Drake warns once per process): no Drake warning either; the
    floor is a box, so nothing warns about a half space (docs/architecture.md#the-floor)."""
    proc = subprocess.run(CLI + ["run", "standing", "--duration", "0.05", "--no-record",
                                 "--quiet", "--out", str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == ""


def test_model_rewrites_the_urdfs_atomically(tmp_path, monkeypatch, capsys):
    import hoap_drake.io as io
    import hoap_drake.robot.hoap3 as hoap3
    from hoap_drake.robot.urdf import URDF_FILES, hoap3_urdf_text

    monkeypatch.setattr(hoap3, "MODELS_DIR", tmp_path)
    for filename in URDF_FILES.values():
        (tmp_path / filename).write_text("OLD")

    def interrupted(src, dst):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(io.os, "replace", interrupted)
        assert cli.main(["model"]) == 130
    for filename in URDF_FILES.values():  # each file old, or new: never half-written
        assert (tmp_path / filename).read_text() == "OLD"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(URDF_FILES.values())
    capsys.readouterr()
    assert cli.main(["model"]) == 0
    for contact, filename in URDF_FILES.items():
        assert (tmp_path / filename).read_text() == hoap3_urdf_text(contact)


def test_unexpected_exceptions_are_not_could_not_draw_a_posture(monkeypatch):
    from hoap_drake.learning.standup import standup

    def bug(q, where):
        raise TypeError("a bug, not a joint limit")

    monkeypatch.setattr(standup, "check_posture", bug)
    with pytest.raises(TypeError, match="a bug"):
        standup._perturbed_posture(np.random.default_rng(0), np.zeros(3), 4.0, "test")


# Issue 17, item 4: `identify` refuses a fit the data did not make.

def _chain_stand_up(seconds=3.0, rate=500.0):
    """Smooth 3-link angles and the exact ZMP of a known chain (eq. 2.55) for them."""
    from hoap_drake.learning.demos.chain import chain_zmp
    from hoap_drake.robot.recording import smooth_derivatives

    t = np.arange(0.0, seconds, 1.0 / rate)
    u = 0.5 - 0.5 * np.cos(np.pi * t / seconds)
    q = np.column_stack([0.3 * (1 - u) + 0.05 * np.sin(3 * t),
                         -1.2 * (1 - u) + 0.1 * np.sin(2 * t),
                         0.6 * np.sin(np.pi * u) + 0.1 * (1 - u)])
    qs, qd, qdd = smooth_derivatives(t, q)
    return t, q, chain_zmp(np.array([0.16, 0.23, 0.26]), np.array([0.3, 1.0, 3.9]), qs, qd, qdd)


def test_a_fit_of_a_chains_own_zmp_is_accepted():
    from hoap_drake.learning.standup.identification import identify_chain

    t, q, zmp = _chain_stand_up()
    res = identify_chain(t, q, zmp, seed=0, max_generations=20)
    assert res.accepted, res.problems
    assert res.zmp_mae_m < 0.2 * res.zmp_constant_mae_m
    assert res.zmp_constant_mae_m == pytest.approx(np.mean(np.abs(zmp - np.median(zmp))))


def test_a_fit_of_random_data_is_refused():
    from hoap_drake.learning.standup.identification import MAX_ERROR_RATIO, identify_chain

    t, q, _ = _chain_stand_up()
    zmp = np.random.default_rng(1).uniform(-0.3, 0.3, t.size)
    res = identify_chain(t, q, zmp, seed=0, max_generations=20)
    assert not res.accepted
    assert res.zmp_mae_m > MAX_ERROR_RATIO * res.zmp_constant_mae_m
    assert any("does not explain the measured ZMP" in p for p in res.problems)


def test_parameters_at_their_bounds_are_named():
    from hoap_drake.learning.standup.identification import IDENTIFICATION_BOUNDS, fit_problems

    lo, hi = IDENTIFICATION_BOUNDS
    zmp = np.linspace(-0.05, 0.05, 101)
    inside = 0.5 * (lo + hi)
    assert fit_problems(inside, IDENTIFICATION_BOUNDS, 0.001, zmp)[::2] == ((), ())
    x = inside.copy()
    x[3] = lo[3]  # one mass at its bound: the other two still set the ratios
    assert fit_problems(x, IDENTIFICATION_BOUNDS, 0.001, zmp)[::2] == (("m1",), ())
    x[[1, 4]] = hi[1], hi[4]
    at, _, problems = fit_problems(x, IDENTIFICATION_BOUNDS, 0.001, zmp)
    assert at == ("l2", "m1", "m2")
    assert len(problems) == 2 and "l2 at the bound" in problems[0] and "m1, m2" in problems[1]


def _random_recording(folder, samples=600, seed=0):
    rng = np.random.default_rng(seed)
    folder.mkdir()
    rows = ["2;" + ";".join(str(v) for v in rng.integers(-20000, 20000, 24))
            for _ in range(samples)]
    (folder / "levantate_sinRs.csv").write_text("\n".join(rows) + "\n")
    for side in ("left", "right"):
        (folder / f"ZMP_{side}_leg").write_text("\n".join(
            " ".join(f"{v:.4f}" for v in rng.uniform(-300, 300, 3)) for _ in range(samples)))
    return folder


def test_identify_refuses_random_data_and_marks_its_outputs(tmp_path, capsys):
    folder = _random_recording(tmp_path / "random")
    out = tmp_path / "out"
    assert cli.main(["identify", str(folder), "--out", str(out), "--quiet"]) == 2
    _one_error_line(capsys, "the fit is refused", "does not explain the measured ZMP",
                    "accepted: false")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["accepted"] is False and summary["problems"]


# Issue 17, item 2: an interrupted `standup demos` / `door demos` leaves no half set.

def _interrupt_after(monkeypatch, module, name, calls):
    """`module.name` raises KeyboardInterrupt at its `calls`-th call (in the middle of the
    set), as Ctrl-C would."""
    original = getattr(module, name)
    count = {"n": 0}

    def wrapped(*args, **kwargs):
        count["n"] += 1
        if count["n"] == calls:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapped)
    return count


@pytest.mark.parametrize("command", ["standup demos", "door demos"])
def test_an_interrupted_demos_command_leaves_no_half_set(tmp_path, capsys, monkeypatch, command):
    import hoap_drake.learning.demos.synthetic_door as synthetic_door
    import hoap_drake.learning.demos.synthetic_standup as synthetic_standup

    if command == "standup demos":
        count = _interrupt_after(monkeypatch, synthetic_standup, "write_c3d_markers", 30)
    else:
        count = _interrupt_after(monkeypatch, synthetic_door, "write_skeleton_trial", 30)
    new = tmp_path / "new"
    assert cli.main(COMMANDS[command] + [str(new)]) == 130
    assert count["n"] == 30  # interrupted in the middle: 29 trials had been written
    assert capsys.readouterr().err == f"hoap-drake: interrupted while running `{command}`; " \
        "nothing written\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no folder, no staging left
    # Over an earlier set: left as it was.
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "summary.json").write_text('{"command": "%s"}' % command)
    (earlier / "P01_T01.csv").write_text("an earlier set")
    count["n"] = 0
    assert cli.main(COMMANDS[command] + [str(earlier)]) == 130
    assert sorted(p.name for p in earlier.iterdir()) == ["P01_T01.csv", "summary.json"]
    assert (earlier / "P01_T01.csv").read_text() == "an earlier set"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["earlier"]


def test_door_demos_writes_a_whole_set_that_learn_reads(tmp_path, capsys):
    from hoap_drake.learning.demos.skeleton import read_skeleton_trial

    out = tmp_path / "door"
    assert cli.main(["door", "demos", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    csvs = sorted(p.name for p in out.glob("*.csv"))
    assert summary["trials"] == len(csvs) == 90 and summary["files"] == csvs
    assert read_skeleton_trial(out / csvs[-1]).participant == 9
    assert sorted(p.name for p in tmp_path.iterdir()) == ["door"]
    # Again into the same folder: replaced as a whole.
    (out / "P99_T99.csv").write_text("stale")
    assert cli.main(["door", "demos", "--out", str(out), "--seed", "1"]) == 0
    assert not (out / "P99_T99.csv").exists()
    assert json.loads((out / "summary.json").read_text())["seed"] == 1


def test_an_interruption_while_starting_is_one_line(monkeypatch, capsys):
    """The imports take seconds: Ctrl-C / SIGTERM there, and an extension module's
    initialisation interrupted (pybind11 raises ImportError from the KeyboardInterrupt)."""
    def interrupted_import():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as e:
            raise ImportError("initialization failed") from e

    for fault, status in ((KeyboardInterrupt, 130), (Terminated, 143),
                          (interrupted_import, 130)):
        def build_parser(fault=fault):
            if isinstance(fault, type):
                raise fault()
            fault()
        monkeypatch.setattr(cli, "build_parser", build_parser)
        assert cli.main(["list"]) == status
        assert capsys.readouterr().err == \
            "hoap-drake: interrupted while starting; nothing written\n"

    def broken_import():
        raise ImportError("No module named 'not_installed'")
    monkeypatch.setattr(cli, "build_parser", broken_import)
    with pytest.raises(ImportError, match="not_installed"):  # a real ImportError stays one
        cli.main(["list"])


def test_an_import_interrupted_inside_a_command_is_the_interruption_line(monkeypatch, capsys):
    from hoap_drake.cli import robot

    def interrupted(args):  # a command's lazy import of an extension module, interrupted
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as e:
            raise ImportError("initialization failed") from e

    monkeypatch.setattr(robot, "_cmd_model", interrupted)
    assert cli.main(["model"]) == 130
    assert capsys.readouterr().err.startswith("hoap-drake: interrupted while running `model`")
