"""Issue 17, item 3: every number of a scenario finite and in a stated range, checked at load,
the message naming the field, its value and what is allowed; repeated YAML keys and binary files
refused with the file (and line) named."""

import math
import re

import pytest

from hoap_drake.errors import ConfigError, require_finite_fields, require_number
from hoap_drake.robot.recording import shared_standup_dir
from hoap_drake.scenarios.config import (
    apply_overrides,
    load_scenario,
    load_typed_file,
    Scenario,
    shipped_scenarios,
    validate_scenario,
)


def _overridden(name, *sets):
    path = shipped_scenarios()[name]
    scenario = apply_overrides(load_typed_file(path, Scenario), list(sets))
    validate_scenario(scenario, str(path))
    return scenario


# (scenario, override, the field and value the message names, what it says is allowed)
BAD_VALUES = [
    ("standing", "fall.min_torso_height=.nan", "fall.min_torso_height = nan", "[0, 0.25] m"),
    ("standing", "fall.min_torso_height=-1", "fall.min_torso_height = -1.0", "[0, 0.25] m"),
    ("standing", "fall.min_torso_height=0.5", "fall.min_torso_height = 0.5", "[0, 0.25] m"),
    ("standing", "fall.max_torso_tilt=.nan", "fall.max_torso_tilt = nan", "(0, 3.14159] rad"),
    ("standing", "fall.max_torso_tilt=0", "fall.max_torso_tilt = 0.0", "(0, 3.14159] rad"),
    ("standing", "robot.initial_joint_noise=.nan", "robot.initial_joint_noise = nan",
     "[0, 0.1] rad"),
    ("standing", "robot.initial_joint_noise=-0.1", "robot.initial_joint_noise = -0.1",
     "[0, 0.1] rad"),
    ("standing", "log_period=.inf", "log_period = inf", "[0.001, 0.1] s"),
    ("standing", "log_period=100", "log_period = 100.0", "[0.001, 0.1] s"),
    ("standing", "log_period=0", "log_period = 0.0", "[0.001, 0.1] s"),
    ("standing", "plant_config.time_step=.nan", "plant_config.time_step = nan", "[1e-05, 0.01] s"),
    ("standing", "plant_config.time_step=.inf", "plant_config.time_step = inf", "[1e-05, 0.01] s"),
    ("standing", "plant_config.time_step=10", "plant_config.time_step = 10.0", "[1e-05, 0.01] s"),
    ("standing", "robot.initial_xy=[.nan, 0]", "robot.initial_xy[0] = nan", "[-2, 2] m"),
    ("standing", "robot.initial_xy=[0, 50]", "robot.initial_xy[1] = 50.0", "[-2, 2] m"),
    ("standing", "robot.initial_yaw=.inf", "robot.initial_yaw = inf", "rad"),
    ("standing", "random_seed=-1", "random_seed = -1", "an integer in [0, 4294967295]"),
    ("standing", "simulation_duration=.inf", "simulation_duration = inf", "(0, 3600] s"),
    ("standing", "visualization.publish_period=.nan", "visualization.publish_period = nan",
     "(0, 1] s"),
    ("standing", "simulator_config.target_realtime_rate=.nan",
     "simulator_config.target_realtime_rate = nan", "[0, 1000]"),
    ("standing", "plant_config.penetration_allowance=.inf",
     "plant_config.penetration_allowance = inf", "(0, 0.1]"),
    ("sway", "task.motion=[{time: .nan}]", "task.motion[0].time = nan", "[0, 6] s"),
    ("sway", "task.motion=[{time: 1.0, offsets: {RLEG_JOINT2: .nan}}]",
     "task.motion[0].offsets.RLEG_JOINT2 = nan", "[-3.14159, 3.14159] rad"),
    ("walk", "task.n_steps=0", "task.n_steps = 0", "an integer in [1, 200]"),
    ("walk", "task.path=[[0, 0], [.nan, 1]]", "task.path[1][0] = nan", "[-2, 2] m"),
    ("walk", "task.planner.T=.inf", "task.planner.T = inf", "must be a finite number"),
    ("door", "task.grasp_tolerance=.nan", "task.grasp_tolerance = nan", "(0, 0.1] m"),
    ("door", "task.reach_settle=.inf", "task.reach_settle = inf", "(0, 60] s"),
    ("door", "task.pass_margin=-1", "task.pass_margin = -1.0", "(0, 0.5] m"),
]


@pytest.mark.parametrize("name, override, field, allowed", BAD_VALUES,
                         ids=[f"{n}:{o}" for n, o, _, _ in BAD_VALUES])
def test_a_bad_number_is_refused_at_load_naming_field_value_and_range(name, override, field,
                                                                      allowed):
    with pytest.raises(ConfigError) as info:
        _overridden(name, override)
    message = str(info.value)
    assert field in message, message
    assert allowed in message, message
    assert "\n" not in message


def test_stand_up_task_numbers(tmp_path):
    """The stand-up's validate (its checks run before the recording is needed)."""
    path = shipped_scenarios()["stand_up"]
    for override, field in (("task.cutoff_hz=.inf", "task.cutoff_hz = inf"),
                            ("task.end_hold=-1", "task.end_hold = -1.0"),
                            ("task.zmp_margin=.nan", "task.zmp_margin = nan")):
        scenario = apply_overrides(load_typed_file(path, Scenario), [override])
        with pytest.raises(ConfigError, match=re.escape(field)):
            validate_scenario(scenario, str(path))


def test_every_shipped_scenario_is_inside_the_ranges():
    for name, path in shipped_scenarios().items():
        if name == "stand_up":
            continue  # needs the recording; its fields are those of stand_up_imitation
        if name == "fractional_full" and not (
                shared_standup_dir() / "levantate_sinRs.csv").is_file():
            continue  # reads the recording when it loads (its stand-up is stand_up's)
        load_scenario(path)


def test_duplicate_keys_are_an_error_naming_key_and_line(tmp_path):
    text = shipped_scenarios()["standing"].read_text()
    first = text.splitlines().index("log_period: 0.01") + 1
    path = tmp_path / "dup.yaml"
    path.write_text(text + "log_period: 0.05\n")
    n = len(text.splitlines())
    with pytest.raises(ConfigError, match=rf"dup.yaml, line {n + 1}: duplicate key 'log_period' "
                       rf"\(first at line {first}\)"):
        load_scenario(path)
    # Nested, inside a tagged task.
    path.write_text(text.replace("task: !PostureTask {}",
                                 "task: !PostureTask\n  motion: []\n  motion: []"))
    with pytest.raises(ConfigError, match=r"duplicate key 'motion'"):
        load_scenario(path)


def test_a_binary_file_names_the_file(tmp_path):
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"random_seed: 0\n\xff\xfe\x00\x01garbage")
    with pytest.raises(ConfigError, match=r"binary.yaml: not a UTF-8 text file"):
        load_scenario(path)


def test_require_number_is_the_one_range_check():
    assert require_number(0.5, "x", 0, 1) == 0.5
    assert require_number(3, "n", 1, 5, integer=True) == 3
    for value, kwargs in ((math.nan, {}), (math.inf, {}), (1.5, {}), (0.0, {"lo_open": True}),
                          (True, {}), ("0.5", {}), (0.5, {"integer": True})):
        with pytest.raises(ConfigError, match=r"^f = "):
            require_number(value, "f", 0, 1, **kwargs)
    with pytest.raises(ConfigError, match=re.escape("f = 2: must be a finite number in [0, 1) m "
                                                    "(why)")):
        require_number(2, "f", 0, 1, hi_open=True, unit="m", why="why")


def test_require_finite_fields_names_the_nested_field():
    scenario = Scenario()
    scenario.robot.initial_xy = [0.0, math.nan]
    with pytest.raises(ConfigError, match=re.escape("s.robot.initial_xy[1] = nan")):
        require_finite_fields(scenario.robot, "s.robot")
