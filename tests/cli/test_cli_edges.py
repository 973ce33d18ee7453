"""The CLI's edges (issue 18, item 6): global options after the command, an honest and aligned
`list`, `diagram` into out/diagrams/ with the same DOT for the same diagram, cut-short runs, the
final line with the task's result, progress lines, help text for every option."""

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hoap_drake import cli
from hoap_drake.cli.scenarios import DIAGRAM_DIR, canonical_dot, result_text, run_line
from hoap_drake.errors import ConfigError
from hoap_drake.robot.recording import STANDUP_ENV_VAR


def test_debug_is_accepted_after_the_command(capsys):
    assert cli.main(["run", "no_such_scenario"]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="unknown scenario"):
        cli.main(["run", "no_such_scenario", "--debug"])
    with pytest.raises(ConfigError, match="unknown scenario"):
        cli.main(["--debug", "run", "no_such_scenario"])
    with pytest.raises(ConfigError, match="unknown scenario"):
        cli.main(["diagram", "no_such_scenario", "--debug"])


def _all_options(parser, path=("hoap-drake",)):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield from _all_options(child, path + (name,))
        elif not isinstance(action, argparse._HelpAction):
            yield " ".join(path), action


def test_every_option_of_every_command_has_help_text():
    options = list(_all_options(cli.build_parser()))
    assert len(options) > 50
    missing = [(cmd, a.option_strings or a.dest) for cmd, a in options if not a.help]
    assert not missing
    # --debug everywhere, bench's options included.
    commands = {cmd for cmd, _ in options}
    with_debug = {cmd for cmd, a in options if "--debug" in a.option_strings}
    assert with_debug == commands
    assert {"--out", "--repeats", "--quiet"} <= {s for cmd, a in options if cmd ==
                                                  "hoap-drake bench" for s in a.option_strings}


def test_bench_help_describes_its_options(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["bench", "--help"])
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for action in (a for cmd, a in _all_options(cli.build_parser())
                   if cmd == "hoap-drake bench" and a.option_strings):
        assert " ".join(action.help.split()[:4]) in text, action.option_strings


def test_list_marks_every_scenario_that_needs_the_missing_recording(tmp_path, monkeypatch,
                                                                    capsys):
    monkeypatch.setenv(STANDUP_ENV_VAR, str(tmp_path / "no_recording_here"))
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    table, _, notes = out.partition("\n\n")
    rows = [ln for ln in table.splitlines() if ln and not ln.startswith(" ")]
    names = [r.split()[0] for r in rows]
    assert {"standing", "walk", "door", "perception", "stand_up", "stand_up_imitation",
            "stand_up_innovation", "fractional"} <= set(names)
    # Aligned: every description starts in the same column, continuation lines too.
    width = max(len(n) for n in names)
    for line in table.splitlines():
        assert line[width:width + 2] == "  " and line[width + 2] != " ", line
    marked = {r.split()[0] for r in rows if "[cannot run here]" in r}
    # The recording is what these four read (stand_up replays it; the learned ones identify
    # the 3-link model on it; fractional's reference knots come from it).
    assert {"stand_up", "stand_up_imitation", "stand_up_innovation", "fractional"} <= marked
    assert not {"standing", "sway", "walk", "walk_curve", "door", "perception"} & marked
    for name in ("stand_up_imitation", "stand_up_innovation"):
        assert re.search(rf"cannot run here: [^\n]*\b{name}\b", notes), notes
    assert "no_recording_here" in notes


def test_canonical_dot_ignores_id_counters_and_edge_order():
    a = ("digraph _301 {\nsubgraph cluster301diagram {\ns2 [label=plant]\ns154 [label=ctrl]\n"
         "s2:y0:e -> s154:u0:w\ns154:y0:e -> s2:u1:w\n}\n}\n")
    b = ("digraph _7 {\nsubgraph cluster7diagram {\ns40 [label=plant]\ns41 [label=ctrl]\n"
         "s41:y0:e -> s40:u1:w\ns40:y0:e -> s41:u0:w\n}\n}\n")
    assert canonical_dot(a) == canonical_dot(b)
    assert "s0 [label=plant]" in canonical_dot(a) and "cluster0diagram" in canonical_dot(a)
    c = b.replace("s41:y0:e -> s40:u1:w", "s41:y1:e -> s40:u1:w")
    assert canonical_dot(c) != canonical_dot(a)


def test_diagram_writes_into_out_diagrams_and_the_same_dot_twice(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["diagram", "standing"]) == 0
    first = (tmp_path / DIAGRAM_DIR / "standing.dot").read_text()
    # Another diagram built in between moves Drake's id counters.
    assert cli.main(["diagram", "sway", "--out", str(tmp_path / "other")]) == 0
    assert cli.main(["diagram", "standing"]) == 0
    assert (tmp_path / DIAGRAM_DIR / "standing.dot").read_text() == first
    assert "wrote out/diagrams/standing.dot" in capsys.readouterr().out
    assert not (tmp_path / "diagrams").exists()


def test_result_text_names_the_task_result():
    door = {"door_angle_max_deg": 52.14, "door_angle_final_deg": 50.3,
            "door_pass_angle_deg": 49.0, "footsteps_within_10mm": 17, "steps_planned": 17,
            "cop_margin_min_m": 0.0123}
    text = result_text(door)
    assert text.startswith("door opened to 52.1 deg (final 50.3, pass 49.0); 17 of 17 "
                           "footsteps within 10 mm")
    assert "CoP margin 12.3 mm" in text
    assert result_text({"zmp_planner_comparison": {}}) == ""
    assert result_text({"stood_up": False, "seat_off_time_s": 1.234}) == \
        "stood up: no, seat-off at 1.23 s"
    line = run_line("door", {"success": False, "failure": "the door opened to 12 deg",
                             "metrics": door, "sim_time_s": 34.0, "realtime_factor": 0.5},
                    "out/door")
    assert line.startswith("door: FAILED: the door opened to 12 deg; door opened to 52.1 deg")
    assert line.endswith("34.00 s simulated at 0.50x real time; outputs in out/door/")


def test_a_walk_cut_short_by_duration_says_so(tmp_path, capsys):
    out = tmp_path / "walk"
    status = cli.main(["run", "walk", "--duration", "1.5", "--no-record", "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    line = captured.out.strip()
    assert "\n" not in line
    assert line.startswith("walk: cut short at 1.50 s of ")
    assert "footsteps within 10 mm" in line
    summary = json.loads((out / "summary.json").read_text())
    assert summary["truncated"] is True and summary["success"] is True
    assert summary["sim_time_s"] == pytest.approx(1.5)
    assert summary["planned_duration_s"] > 11.0
    m = summary["metrics"]
    # 1.5 s of a 0.8 s-per-step walk: only the steps due by then are counted.
    assert m["steps_planned"] == 12 and m["steps_due"] < 12
    assert m["footsteps_within_10mm"] <= m["steps_taken"] <= m["steps_due"]
    assert summary["task_failure_at_stop"].startswith(
        f"{m['footsteps_within_10mm']} of 12 footsteps landed within 10 mm")
    # The phases longer than a second each said so on stderr (not with --quiet).
    for phase in ("walk: preparing", "walk: simulating 1.5 s", "walk: computing the metrics"):
        assert phase in captured.err, captured.err


def test_any_shorter_robot_run_is_cut_short_and_quiet_means_quiet(tmp_path, capsys):
    out = tmp_path / "standing"
    assert cli.main(["run", "standing", "--duration", "0.2", "--no-record", "--quiet", "--out",
                     str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("standing: cut short at 0.20 s of 5.00 s (--duration; "
                                   "truncated: true in summary.json); CoP margin ")
    assert captured.err == ""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["truncated"] is True and summary["planned_duration_s"] == 5.0
    assert summary["task_failure_at_stop"] is None and summary["success"] is True
    assert cli.main(["run", "walk", "--duration", "-1", "--no-record"]) == 2
    assert "simulation_duration = -1.0" in capsys.readouterr().err


def test_a_recorded_quiet_run_prints_only_its_last_line(tmp_path):
    """In a process of its own (Drake warns once per process): nothing on stderr; the floor is a
    box (models/floor.sdf), so neither Meshcat nor the deformable solver warns about a half
    space."""
    exe = Path(sys.executable).parent / "hoap-drake"
    proc = subprocess.run([str(exe), "run", "standing", "--duration", "0.05", "--quiet", "--out",
                           str(tmp_path / "run")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert proc.stdout.startswith("standing: cut short at 0.05 s") and \
        proc.stdout.count("\n") == 1
    assert (tmp_path / "run" / "recording.html").is_file()
