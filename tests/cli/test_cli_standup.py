"""The chapter's CLI actions, through a parser built with add_subcommands."""

import argparse
import json

import pytest

from hoap_drake.errors import DataError, HoapDrakeError
from hoap_drake.cli import standup as commands
from hoap_drake.robot.recording import shared_standup_dir


def _parse(argv):
    parser = argparse.ArgumentParser(prog="hoap-drake")
    sub = parser.add_subparsers(dest="command", required=True)
    commands.add_subcommands(sub)
    return parser.parse_args(argv)


def test_parser_shapes():
    a = _parse(["standup", "learn", "--out", "o"])
    assert a.demos_dir is None and a.seed == 0 and not a.quiet and a.hypothesis_runs == 35
    b = _parse(["standup", "demos", "--out", "d", "--seed", "4"])
    assert b.seed == 4 and callable(b.func)
    c = _parse(["identify", "--out", "i"])
    assert c.folder is None
    with pytest.raises(SystemExit):
        _parse(["standup", "learn"])  # --out is required


def test_demos_writes_a_c3d_set(tmp_path):
    args = _parse(["standup", "demos", "--out", str(tmp_path / "d"), "--seed", "2"])
    assert args.func(args) == 0
    summary = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert summary["synthetic"] is True and summary["participants"] == 8
    assert summary["trials"] == 160
    assert len(list((tmp_path / "d").glob("participant*/trial*.c3d"))) == 160
    assert (tmp_path / "d" / "plots" / "demos_trial.png").is_file()


def test_bad_input_raises_a_project_error(tmp_path):
    args = _parse(["standup", "learn", str(tmp_path / "missing"), "--out", str(tmp_path / "o")])
    with pytest.raises(DataError, match="demonstrations folder not found"):
        args.func(args)
    args = _parse(["identify", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")])
    with pytest.raises(HoapDrakeError, match="folder of the HOAP-3 stand-up recording not found"):
        args.func(args)


@pytest.mark.skipif(not shared_standup_dir().is_dir(),
                    reason=f"the HOAP-3 stand-up recording is not at {shared_standup_dir()}")
def test_identify_summary(tmp_path):
    args = _parse(["identify", "--out", str(tmp_path), "--quiet"])
    assert args.func(args) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    for key in ("lengths_m", "masses_kg", "zmp_mae_m", "peak_torque_nm"):
        assert key in s
    assert s["zmp_mae_m"] <= s["thesis_table_3_1"]["zmp_mae_m"]
    assert (tmp_path / "plots" / "fig3_4_identification.png").is_file()


@pytest.mark.slow
def test_learn_end_to_end(tmp_path):
    args = _parse(["standup", "learn", "--out", str(tmp_path), "--quiet"])
    assert args.func(args) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["demonstrations"]["synthetic"] is True and s["hypothesis"]["robot_runs"] == 35
    assert len(s["plots"]) == 11  # fig. 3.5-3.8, 3.11-3.15, 3.17, 3.18 (3.4: identify)
