"""`hoap-drake door demos|learn` end to end through the CLI entry point (reduced synthetic set)."""

import json
import math

import numpy as np
import pytest

from hoap_drake.cli import main
from hoap_drake.learning.door.plan import BEHAVIOURS, load_door_plan


@pytest.fixture(scope="module")
def learn_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("door_learn")
    code = main(["door", "learn", "--out", str(out), "--participants", "3", "--trials", "3",
                 "--quiet"])
    assert code == 0
    return out


def test_door_learn_writes_every_output(learn_out):
    out = learn_out
    for name in ("summary.json", "plan_imitation.json", "plan_innovation.json",
                 "selector.json", "plots/fig_4_7.png", "plots/fig_4_8.png", "plots/fig_4_9.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    assert s["demonstrations"]["trials"] >= 8 and s["demonstrations"]["participants"] == 3
    assert set(s["gmm_components"]["bm"]) == set(BEHAVIOURS)
    assert set(s["gmm_components"]["bic"]) == set(BEHAVIOURS)
    assert 0.5 < s["selector_agreement"] <= 1.0
    im, inn = np.array(s["reward_means"]["imitation"]), np.array(s["reward_means"]["innovation"])
    assert im.shape == inn.shape == (len(s["episodes"]),)
    assert s["innovation_episodes_at_least_imitation"] and np.all(inn >= im - 1e-9)
    assert inn.sum() > im.sum()
    assert s["J"] >= 0 and s["J_prime"] > 0
    assert s["door_angle_deg"]["innovation"] >= s["door_angle_deg"]["pass"] - 1e-6
    # The door scenario's learning keeps 6 cm of clearance (task.learning.pass_margin in
    # sims/door.yaml): 57.7 deg (49 deg with the simulation's 2 cm).
    assert 57 < s["door_angle_deg"]["pass"] < 58.5
    for which in ("imitation", "innovation"):
        plan = load_door_plan(out / f"plan_{which}.json")
        assert plan.source == which
        assert math.degrees(plan.door_angle) == pytest.approx(s["door_angle_deg"][which])
    sel = json.loads((out / "selector.json").read_text())
    assert sel  # the robot-scaled SelectorMatrix.to_dict


def test_bad_input_prints_one_line_and_fails(tmp_path, capsys):
    code = main(["door", "learn", str(tmp_path / "missing"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("hoap-drake: error:")
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["door", "learn", "--out", str(f)]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_door_demos_writes_the_synthetic_set(tmp_path, capsys):
    assert main(["door", "demos", "--out", str(tmp_path / "d"), "--seed", "1"]) == 0
    assert "synthetic" in capsys.readouterr().out
    assert any((tmp_path / "d").rglob("*.csv"))


def test_the_command_learns_with_the_scenarios_settings_and_seed(learn_out):
    """`door learn` reads the door scenario's task.learning and derives its seed from
    random_seed as the run's prepare step does (`door.learning_config`)."""
    import dataclasses

    from hoap_drake.cli.scenarios import load_with_overrides
    from hoap_drake.scenarios import door

    _, scenario = load_with_overrides("door", sets=["task.learning.demo_participants=3",
                                                    "task.learning.demo_trials=3"])
    summary = json.loads((learn_out / "summary.json").read_text())
    expected = dataclasses.asdict(door.learning_config(scenario))
    assert summary["learning_config"] == json.loads(json.dumps(expected))
    assert summary["learning_config"]["pass_margin"] == 0.06  # sims/door.yaml's, not a default
    assert summary["learning_seed"] != scenario.random_seed  # derived, not the root itself


@pytest.mark.slow
def test_the_command_learns_the_plan_the_scenario_learns(learn_out, tmp_path):
    """The plans of `door learn` and of the door scenario's prepare step, byte for byte."""
    from hoap_drake.cli.scenarios import load_with_overrides
    from hoap_drake.scenarios import door
    from hoap_drake.scenarios.prepare import PrepareContext

    _, scenario = load_with_overrides("door", sets=["task.learning.demo_participants=3",
                                                    "task.learning.demo_trials=3"])
    prepared = door.prepare(scenario, PrepareContext(simulate=None, cache_dir=None))
    for which in ("imitation", "innovation"):
        prepared.plans[which].save(tmp_path / f"{which}.json")
        assert (tmp_path / f"{which}.json").read_bytes() == \
            (learn_out / f"plan_{which}.json").read_bytes()


def test_a_config_without_a_door_task_is_refused(tmp_path, capsys):
    assert main(["door", "learn", "--out", str(tmp_path / "o"), "--config", "walk"]) == 2
    err = capsys.readouterr().err
    assert "door learn reads a scenario with task: !DoorTask, not !WalkTask" in err
