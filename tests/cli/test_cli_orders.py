"""`hoap-drake plan-order` through the CLI entry point: the plan as JSON, exit 0; an order it
cannot parse or carry out: one line on stderr, exit 2."""

import json

import pytest

from hoap_drake.cli import main


def _run(capsys, *argv):
    code = main(["plan-order", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_whole_task_prints_its_plan(capsys, tmp_path):
    code, out, err = _run(capsys, "stand up, walk to the door and open it", "--out",
                          str(tmp_path / "plan.json"))
    assert code == 0, err
    plan = json.loads(out)
    assert [s["name"] for s in plan["skills"]] == ["stand_up", "walk_to", "open_door"]
    assert plan["skills"][1]["arguments"]["place"] == "door"
    assert plan["start_posture"] == "seated" and plan["end_posture"] == "door_open"
    assert "ground-truth" in plan["world"]["source"]
    assert json.loads((tmp_path / "plan.json").read_text()) == plan


def test_from_another_posture(capsys):
    code, out, _ = _run(capsys, "open the door", "--from", "standing_by_door")
    assert code == 0
    assert [s["name"] for s in json.loads(out)["skills"]] == ["open_door"]


@pytest.mark.parametrize("argv, message", [
    (["sit down"], "cannot sit down: no skill for it"),
    (["open the window"], "cannot open the window: no such object in the environment"),
    (["stand up", "--from", "standing_by_door"], "cannot stand up: already standing"),
    (["opne the door"], "unknown word 'opne' (word 1, column 1); did you mean 'open'?"),
    (["door the open"], "did not expect 'door'"),
    (["open the door", "--scenario", "walk"], "no such object in the environment"),
])
def test_refusals_print_one_line_and_exit_2(capsys, argv, message):
    code, out, err = _run(capsys, *argv)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hoap-drake: error: ")
    assert message in lines[0]


def test_a_bad_posture_or_door_plan_exits_2(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        main(["plan-order", "stand up", "--from", "lying"])
    assert e.value.code == 2
    capsys.readouterr()
    code, _, err = _run(capsys, "open the door", "--door-plan", str(tmp_path / "none.json"))
    assert code == 2 and "no door plan there" in err
