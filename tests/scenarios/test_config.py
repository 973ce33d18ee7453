"""Bad scenario files and bad CLI input get a one-line error naming what and where."""

import re

import pytest

from hoap_drake import cli
from hoap_drake.errors import ConfigError
from pydrake.common.yaml import yaml_load_typed

from hoap_drake.robot.recording import shared_standup_dir
from hoap_drake.scenarios.config import (
    apply_overrides,
    dump_scenario,
    load_scenario,
    load_typed_file,
    resolve_scenario,
    Scenario,
    shipped_scenarios,
    validate_scenario,
)
from hoap_drake.scenarios.tasks import task_module

STANDING = shipped_scenarios()["standing"].read_text()


def _write(tmp_path, text, name="bad.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _replace(old, new):
    assert old in STANDING, old
    return STANDING.replace(old, new)


@pytest.mark.parametrize("name", sorted(shipped_scenarios()))
def test_every_shipped_scenario_loads(name):
    path = shipped_scenarios()[name]
    # stand_up and fractional_full (which stands up from the same chair) read the recording
    # when they load.
    if name in ("stand_up", "fractional_full") and not (
            shared_standup_dir() / "levantate_sinRs.csv").is_file():
        pytest.skip(f"the real stand-up recording is not in {shared_standup_dir()}")
    scenario = load_scenario(path)
    assert scenario.description
    assert task_module(scenario.task).describe(scenario) == scenario.description
    # The typed dump loads back to the same scenario.
    again = yaml_load_typed(schema=Scenario, data=dump_scenario(scenario), defaults=Scenario())
    assert dump_scenario(again) == dump_scenario(scenario)


@pytest.mark.parametrize("key, change", [
    ("walk", "move the `walk:` section under `task: !WalkTask`"),
    ("kind", "replace `kind: NAME`"),
    ("motion", "move the `motion:` keyframes under `task: !PostureTask`"),
])
def test_an_old_style_file_says_what_to_change(tmp_path, key, change):
    text = STANDING.replace("task: !PostureTask {}\n", "") + f"{key}: {{}}\n"
    with pytest.raises(ConfigError, match=r"bad.yaml, line \d+: old scenario format: "
                       + re.escape(change)):
        load_scenario(_write(tmp_path, text))


def test_an_unknown_task_tag_names_the_tag(tmp_path):
    path = _write(tmp_path, _replace("task: !PostureTask {}", "task: !TangoTask {}"))
    with pytest.raises(ConfigError, match="TangoTask"):
        load_scenario(path)


def test_overrides_are_typed_like_the_file():
    scenario = load_typed_file(shipped_scenarios()["walk"], Scenario)
    out = apply_overrides(scenario, ["task.gait.step_length=0.05", "random_seed=3",
                                     "robot.initial_xy=[0.1, 0.2]"])
    assert out.task.gait.step_length == 0.05 and out.random_seed == 3
    assert out.robot.initial_xy == [0.1, 0.2]
    assert out.task.gait.step_time == scenario.task.gait.step_time  # the rest kept
    assert scenario.task.gait.step_length == 0.04  # the input is not changed
    for bad, message in [("task.gait.step_length=long", "could not convert"),
                         ("task.gait.stride=0.05", "stride"),
                         ("random_seed", "expected FIELD=VALUE")]:
        with pytest.raises(ConfigError, match=message):
            apply_overrides(scenario, [bad])
    with pytest.raises(ConfigError, match="step_length"):
        validate_scenario(apply_overrides(scenario, ["task.gait.step_length=0.3"]), "--set")


def test_unknown_key_names_the_key_and_the_line(tmp_path):
    path = _write(tmp_path, STANDING + "bogus_key: 3\n")
    line = len(STANDING.splitlines()) + 1
    with pytest.raises(ConfigError, match=rf"bad.yaml, line {line}: .*bogus_key"):
        load_scenario(path)


def test_unknown_key_inside_a_drake_struct(tmp_path):
    path = _write(tmp_path, _replace("  time_step: 0.001\n", "  time_step: 0.001\n  tme_step: 2\n"))
    with pytest.raises(ConfigError, match=r"line \d+: .*tme_step"):
        load_scenario(path)


def test_wrong_type_names_the_value_and_the_line(tmp_path):
    path = _write(tmp_path, _replace("simulation_duration: 5.0", "simulation_duration: five"))
    with pytest.raises(ConfigError, match=r"bad.yaml, line 4: .*'five'"):
        load_scenario(path)


def test_missing_model_file(tmp_path):
    path = _write(tmp_path, _replace("package://hoap_drake/hoap3.urdf",
                                     "package://hoap_drake/hoap4.urdf"))
    with pytest.raises(ConfigError, match=r"directives\[0\].add_model.file: .*hoap4.urdf"):
        load_scenario(path)


def test_unknown_posture(tmp_path):
    path = _write(tmp_path, _replace("initial_posture: standing", "initial_posture: crouch"))
    with pytest.raises(ConfigError, match="robot.initial_posture 'crouch' is not one of"):
        load_scenario(path)


def test_motion_with_unknown_joint_or_angle_outside_limits(tmp_path):
    base = STANDING.replace("task: !PostureTask {}\n", "task: !PostureTask\n")
    bad_joint = base + "  motion:\n  - time: 1.0\n    offsets: {RLEG_JOINT9: 0.1}\n"
    with pytest.raises(ConfigError, match=r"motion\[0\].offsets names unknown joint 'RLEG_JOINT9'"):
        load_scenario(_write(tmp_path, bad_joint))
    too_far = base + "  motion:\n  - time: 1.0\n    offsets: {RLEG_JOINT2: 1.0}\n"
    with pytest.raises(ConfigError, match=r"motion\[0\]: joint RLEG_JOINT2 angle 57.30 deg is outside"):
        load_scenario(_write(tmp_path, too_far))
    backwards = base + "  motion:\n  - time: 2.0\n    offsets: {}\n  - time: 1.0\n    offsets: {}\n"
    with pytest.raises(ConfigError, match=r"motion\[1\].time 1.0 must be later"):
        load_scenario(_write(tmp_path, backwards))


def test_robot_model_must_be_added_by_a_directive(tmp_path):
    path = _write(tmp_path, _replace("  model_instance: hoap3", "  model_instance: hoap"))
    with pytest.raises(ConfigError, match="no directive adds the model 'hoap'"):
        load_scenario(path)


def test_nonpositive_duration(tmp_path):
    path = _write(tmp_path, _replace("simulation_duration: 5.0", "simulation_duration: -1"))
    with pytest.raises(ConfigError, match=re.escape("simulation_duration = -1.0: must be a "
                                                    "finite number in (0, 3600] s")):
        load_scenario(path)


def test_unknown_scenario_name():
    with pytest.raises(ConfigError, match="unknown scenario 'standin'; the shipped scenarios are"):
        resolve_scenario("standin")
    with pytest.raises(ConfigError, match="does not exist"):
        load_scenario("/nonexistent/standing.yaml")


def test_cli_prints_one_line_and_exits_nonzero(tmp_path, capsys):
    path = _write(tmp_path, STANDING + "bogus_key: 3\n")
    assert cli.main(["run", str(path), "--quiet", "--no-record"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith("hoap-drake: error: ") and "bogus_key" in err
    assert cli.main(["run", "standin"]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    assert cli.main(["run", "standing", "--duration", "-2", "--no-record"]) == 2
    assert "simulation_duration = -2.0: must be a finite number in (0, 3600] s" in \
        capsys.readouterr().err
    assert cli.main(["run", "standing", "--set", "task.motion=3", "--no-record"]) == 2
    assert "--set 'task.motion=3'" in capsys.readouterr().err


def test_cli_run_writes_the_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["run", "standing", "--out", str(out), "--duration", "0.2", "--quiet"]) == 0
    assert "standing: cut short at 0.20 s of 5.00 s" in capsys.readouterr().out
    for name in ("recording.html", "summary.json", "logs.npz", "plots/posture.png"):
        assert (out / name).is_file(), name


def test_cli_list_and_model_check(capsys):
    assert cli.main(["list"]) == 0
    assert "standing" in capsys.readouterr().out
    assert cli.main(["model", "--check"]) == 0


WALK = shipped_scenarios()["walk"].read_text()


def test_walk_step_beyond_reach(tmp_path):
    path = _write(tmp_path, WALK.replace("    step_length: 0.04", "    step_length: 0.30"))
    with pytest.raises(ConfigError, match="step_length = 0.3: must be nonzero and within"):
        load_scenario(path)


def test_walk_shorter_than_its_plan(tmp_path):
    path = _write(tmp_path, WALK.replace("simulation_duration: 12.0", "simulation_duration: 5.0"))
    with pytest.raises(ConfigError, match=r"shorter than the walk's plan \(11.76 s for 12 steps\)"):
        load_scenario(path)


def test_walk_unknown_planner_method(tmp_path):
    path = _write(tmp_path, WALK.replace("    method: preview", "    method: kajita"))
    with pytest.raises(ConfigError, match="task.planner.method 'kajita' must be"):
        load_scenario(path)
