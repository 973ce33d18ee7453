"""Scenario files: typed YAML loaded into dataclasses that embed Drake's own config structs.

A scenario (``sims/NAME.yaml``) holds the seed and duration, Drake's `SimulatorConfig`,
`MultibodyPlantConfig`, `ModelDirective`s placing HOAP-3 and its world, Drake's
`VisualizationConfig`, the robot's start, fall detection, logging, and one ``task``: a tagged
variant (``task: !WalkTask {...}``), one of `TaskConfig`'s types, each defined by its task module.
Unknown keys, unknown tags and wrong types are errors (`yaml_load_typed`), reported on one line
with the file and line. `apply_overrides` sets any field from ``a.b.c=value`` text, type-checked
by the same loader.
"""

import dataclasses
import math
import re
import typing
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.multibody.parsing import ModelDirective, PackageMap
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.visualization import VisualizationConfig

from hoap_drake.errors import ConfigError, require_finite_fields, require_number
from hoap_drake.robot.hoap3 import MODELS_DIR, PACKAGE_NAME, POSTURES
from hoap_drake.scenarios.disturbances import Disturbance, validate_disturbances
from hoap_drake.scenarios.dance import DanceTask
from hoap_drake.scenarios.door import DoorTask
from hoap_drake.scenarios.fractional import FractionalTask
from hoap_drake.scenarios.fractional_full import FractionalFullTask
from hoap_drake.scenarios.perception import PerceptionTask
from hoap_drake.scenarios.posture import PostureTask
from hoap_drake.scenarios.stand_up import StandUpTask
from hoap_drake.scenarios.station import FLOOR_HALF_SIZE
from hoap_drake.scenarios.visualization import ViewConfig, validate_view
from hoap_drake.scenarios.walk import WalkTask
from hoap_drake.scenarios.whole_task import WholeTask

#: The task variants a scenario can hold, tagged in YAML by the class name (``!WalkTask``).
TaskConfig = typing.Union[PostureTask, WalkTask, StandUpTask, DoorTask, FractionalTask,
                          PerceptionTask, DanceTask, WholeTask, FractionalFullTask]
TASK_TYPES = typing.get_args(TaskConfig)

#: The ranges of the common fields (`validate_scenario`): the longest run, s; the plant's time
#: step, s; the initial position's bound (half the floor's side), m; the initial joint
#: perturbation's largest standard deviation, rad; the highest fall threshold of the trunk, m
#: (the trunk frame starts 0.292 m high in the `standing` posture, 0.251 m in `seated`).
MAX_DURATION = 3600.0
TIME_STEP = (1e-5, 0.01)
MAX_JOINT_NOISE = 0.1
MAX_FALL_HEIGHT = 0.25

#: The folder of shipped scenario files.
SIMS_DIR = Path(__file__).resolve().parents[2] / "sims"


@dataclasses.dataclass
class RobotConfig:
    """Which model instance is HOAP-3 and how it starts.

    Attributes:
      model_instance: the name its directive gives the robot.
      initial_posture: a named posture (`hoap_drake.robot.hoap3.POSTURES`).
      initial_xy: where the midpoint of the soles starts on the floor, m.
      initial_yaw: heading at the start, rad.
      initial_joint_noise: standard deviation of a Gaussian perturbation of every joint angle at
        the start, rad, drawn from the scenario's seed (the base pose is that of the unperturbed
        posture, so the soles start within a fraction of a millimetre of the floor).
    """

    model_instance: str = "hoap3"
    initial_posture: str = "standing"
    initial_xy: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    initial_yaw: float = 0.0
    initial_joint_noise: float = 0.0


@dataclasses.dataclass
class FallConfig:
    """When a run counts as fallen (checked at every simulator step).

    Attributes:
      min_torso_height: the trunk frame (on the waist axis) below this height, m.
      max_torso_tilt: the trunk's z axis further than this from the vertical, rad.
    """

    min_torso_height: float = 0.15
    max_torso_tilt: float = math.radians(45.0)


@dataclasses.dataclass
class Scenario:
    """One runnable simulation; see the module docstring and `sims/*.yaml`."""

    description: str = ""
    random_seed: int = 0
    simulation_duration: float = 5.0
    simulator_config: SimulatorConfig = dataclasses.field(default_factory=SimulatorConfig)
    plant_config: MultibodyPlantConfig = dataclasses.field(
        default_factory=lambda: MultibodyPlantConfig(time_step=0.001,
                                                     discrete_contact_approximation="sap"))
    directives: list[ModelDirective] = dataclasses.field(default_factory=list)
    visualization: VisualizationConfig = dataclasses.field(
        default_factory=lambda: VisualizationConfig(publish_period=1 / 32))
    view: ViewConfig = dataclasses.field(default_factory=ViewConfig)
    robot: RobotConfig = dataclasses.field(default_factory=RobotConfig)
    fall: FallConfig = dataclasses.field(default_factory=FallConfig)
    log_period: float = 0.005
    record: bool = True
    ground_model: str = "floor"
    disturbances: list[Disturbance] = dataclasses.field(default_factory=list)
    task: TaskConfig = dataclasses.field(default_factory=PostureTask)


#: Top-level keys of the old scenario format -> what to write instead.
_OLD_KEYS = {
    "kind": "replace `kind: NAME` and the kind's sections by `task: !FractionalTask {...}` or "
            "`task: !PerceptionTask {...}`",
    "walk": "move the `walk:` section under `task: !WalkTask`",
    "standup": "move the `standup:` section under `task: !StandUpTask`",
    "door": "move the `door:` section under `task: !DoorTask`",
    "motion": "move the `motion:` keyframes under `task: !PostureTask`",
}


def load_typed_file(path, schema):
    """A YAML file loaded into the dataclass `schema` with Drake's typed loader (unknown keys
    and wrong types are errors); ConfigError naming the file, the line and Drake's message.
    Before it: the file must be UTF-8 text, and no mapping may repeat a key (Drake's loader
    keeps the last)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"scenario file {path} does not exist; `hoap-drake list` shows the "
                          "shipped scenarios")
    text = read_yaml_text(path)
    try:
        return yaml_load_typed(schema=schema, filename=str(path), defaults=schema(),
                               allow_yaml_with_no_schema=False)
    except (RuntimeError, ValueError, TypeError, AssertionError) as e:
        message = " ".join(str(e).split())
        unknown = re.search(r"The fields \[([^\]]*)\] were unknown", message)
        if schema is Scenario and unknown:
            old = [k for k in re.findall(r"'([^']+)'", unknown.group(1)) if k in _OLD_KEYS]
            if old:
                raise ConfigError(f"{path}{_locate(text, repr(old[0]))}: old scenario format: "
                                  f"{_OLD_KEYS[old[0]]} (see sims/*.yaml)") from e
        raise ConfigError(f"{path}{_locate(text, message)}: {message}") from e


class _DuplicateKeyCheck(yaml.SafeLoader):
    """Composes a YAML document's nodes (any tag: nothing is constructed) and raises
    ConfigError at a mapping's repeated key, with its line and the first one's."""

    where = "<yaml>"

    def compose_node(self, parent, index):
        node = super().compose_node(parent, index)
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key, _ in node.value:
                if not isinstance(key, yaml.ScalarNode) or key.value == "<<":
                    continue
                line = key.start_mark.line + 1
                if key.value in seen:
                    raise ConfigError(f"{self.where}, line {line}: duplicate key {key.value!r} "
                                      f"(first at line {seen[key.value]}); keep one")
                seen[key.value] = line
        return node


def read_yaml_text(path) -> str:
    """The text of the YAML file `path`: ConfigError naming it if it is not UTF-8 text, not
    YAML, or repeats a key in a mapping."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not a UTF-8 text file (byte {e.start} is "
                          f"0x{e.object[e.start]:02x}); give a YAML scenario file") from e
    except OSError as e:
        raise ConfigError(f"{path}: cannot be read ({e.strerror or type(e).__name__})") from e
    if "\x00" in text:
        raise ConfigError(f"{path}: holds NUL bytes, not a YAML text file")
    loader = None
    try:
        # The reader refuses control characters already here.
        loader = _DuplicateKeyCheck(text)
        loader.where = str(path)
        loader.get_single_node()
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        line = f", line {mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or " ".join(str(e).split())
        raise ConfigError(f"{path}{line}: not valid YAML: {problem}") from e
    finally:
        if loader is not None:
            loader.dispose()
    return text


def load_scenario(path) -> Scenario:
    """Loads and checks a scenario file; ConfigError (naming the file and field) if invalid."""
    scenario = load_typed_file(path, Scenario)
    validate_scenario(scenario, where=str(path))
    return scenario


def _locate(text: str, message: str) -> str:
    """", line N" of the first line of the file's `text` holding a token quoted in Drake's
    `message`.

    Drake's typed-YAML errors name the offending key or value but not where it is.
    """
    tokens = re.findall(r"'([^']+)'", message)
    lines = text.splitlines()
    for token in tokens:
        for number, line in enumerate(lines, start=1):
            if re.search(rf"(^|[\s:\[{{,]){re.escape(token)}($|[\s:,\]}}])", line.split("#")[0]):
                return f", line {number}"
    return ""


def validate_scenario(s: Scenario, where: str) -> None:
    """Checks the values Drake's loader cannot: ranges, names, postures; then the task's own."""
    from hoap_drake.scenarios.tasks import task_module

    module = task_module(s.task)
    # Every number finite and in its range (`require_number`), the field named as in the file;
    # the task's own ranges are its module's `validate`, and then no number of the task may be
    # NaN or infinite (`require_finite_fields`).
    require_number(s.random_seed, f"{where}: random_seed", 0, 2**32 - 1, integer=True,
                   why="the one seed root of the run")
    require_number(s.simulation_duration, f"{where}: simulation_duration", 0.0,
                   MAX_DURATION, lo_open=module.USES_ROBOT, unit="s")
    require_number(s.plant_config.time_step, f"{where}: plant_config.time_step", *TIME_STEP,
                   unit="s", why="a discrete plant with contact")
    require_number(s.log_period, f"{where}: log_period", s.plant_config.time_step, 0.1,
                   unit="s", why="from plant_config.time_step to 0.1 s, so that the contact "
                                 "metrics have samples")
    require_number(s.visualization.publish_period, f"{where}: visualization.publish_period",
                   0.0, 1.0, lo_open=True, unit="s")
    validate_view(s.view, f"{where}: view")
    for name, lo, hi in (("penetration_allowance", 0.0, 0.1), ("stiction_tolerance", 0.0, 1.0),
                         ("sap_near_rigid_threshold", 0.0, 1e3)):
        require_number(getattr(s.plant_config, name), f"{where}: plant_config.{name}", lo, hi,
                       lo_open=True)
    c = s.simulator_config
    require_number(c.start_time, f"{where}: simulator_config.start_time", 0.0, 0.0, unit="s",
                   why="a run starts at t = 0")
    require_number(c.max_step_size, f"{where}: simulator_config.max_step_size", 0.0, 1.0,
                   lo_open=True, unit="s")
    require_number(c.accuracy, f"{where}: simulator_config.accuracy", 0.0, 1.0, lo_open=True)
    require_number(c.target_realtime_rate, f"{where}: simulator_config.target_realtime_rate",
                   0.0, 1e3, why="0: as fast as possible")
    if s.robot.initial_posture not in POSTURES:
        raise ConfigError(f"{where}: robot.initial_posture {s.robot.initial_posture!r} is not one "
                          f"of {', '.join(POSTURES)}")
    if len(s.robot.initial_xy) != 2:
        raise ConfigError(f"{where}: robot.initial_xy must have 2 entries (x, y in m), got "
                          f"{len(s.robot.initial_xy)}")
    for k, v in enumerate(s.robot.initial_xy):
        require_number(v, f"{where}: robot.initial_xy[{k}]", -FLOOR_HALF_SIZE, FLOOR_HALF_SIZE,
                       unit="m", why="on the 4 x 4 m floor of models/floor.sdf")
    require_number(s.robot.initial_yaw, f"{where}: robot.initial_yaw", -math.pi, math.pi,
                   unit="rad")
    require_number(s.robot.initial_joint_noise, f"{where}: robot.initial_joint_noise", 0.0,
                   MAX_JOINT_NOISE, unit="rad", why="a standard deviation; 0: none")
    require_number(s.fall.min_torso_height, f"{where}: fall.min_torso_height", 0.0,
                   MAX_FALL_HEIGHT, unit="m", why="below the trunk's starting height: 0.292 m "
                                                  "standing, 0.251 m seated")
    require_number(s.fall.max_torso_tilt, f"{where}: fall.max_torso_tilt", 0.0, math.pi,
                   lo_open=True, unit="rad")
    package_map = PackageMap()
    package_map.Add(PACKAGE_NAME, str(MODELS_DIR))
    for k, d in enumerate(s.directives):
        if d.add_model is None:
            continue
        try:
            package_map.ResolveUrl(d.add_model.file)
        except RuntimeError as e:
            raise ConfigError(f"{where}: directives[{k}].add_model.file: "
                              f"{' '.join(str(e).split()).removeprefix('error: ')}") from e
    if module.USES_ROBOT:
        names = model_names(s)
        if s.ground_model and s.ground_model not in names:
            raise ConfigError(f"{where}: ground_model {s.ground_model!r} is not added by a "
                              f"directive (the directives add {names}); name the floor's model, "
                              "or '' to count every contact")
        if s.robot.model_instance not in names:
            raise ConfigError(f"{where}: no directive adds the model {s.robot.model_instance!r} "
                              f"(robot.model_instance); the directives add {names}")
    validate_disturbances(s, where)
    try:
        module.validate(s, f"{where}: task")
    except ConfigError:
        raise
    except Exception:
        # A NaN or an infinity the task's own checks do not range may break them: name it.
        require_finite_fields(s.task, f"{where}: task")
        raise
    require_finite_fields(s.task, f"{where}: task")
    for name in module.references(s):
        try:
            load_scenario(resolve_scenario(name)[1])
        except ConfigError as e:
            raise ConfigError(f"{where}: task: the scenario {name!r} it uses: {e}") from e


def model_names(s: Scenario) -> list[str]:
    """The model instances the scenario's directives add, in order."""
    return [d.add_model.name for d in s.directives if d.add_model is not None]


def apply_overrides(scenario: Scenario, overrides: typing.Sequence[str],
                    where: str = "--set") -> Scenario:
    """The scenario with ``path.to.field=value`` overrides applied, each value read as YAML and
    type-checked by `yaml_load_typed` as in a file (``task.`` paths go into the scenario's task
    variant); ConfigError naming the override. Validate the result with `validate_scenario`."""
    out = scenario
    for text in overrides:
        key, sep, value = text.partition("=")
        path = key.strip().split(".")
        if not sep or not all(path):
            raise ConfigError(f"{where} {text!r}: expected FIELD=VALUE, e.g. "
                              "task.gait.step_length=0.05 or random_seed=3")
        try:
            parsed = yaml.safe_load(value) if value.strip() else ""
        except yaml.YAMLError as e:
            raise ConfigError(f"{where} {text!r}: the value is not YAML: "
                              f"{' '.join(str(e).split())}") from e
        node = parsed
        for name in reversed(path[1:]):
            node = {name: node}
        if path[0] == "task":
            tag = type(out.task).__name__
            body = yaml.safe_dump(node if len(path) > 1 else parsed, default_flow_style=True)
            data = f"task: !{tag} {body}"
        else:
            data = yaml.safe_dump({path[0]: node}, default_flow_style=True)
        try:
            out = yaml_load_typed(schema=Scenario, data=data, defaults=out,
                                  allow_yaml_with_no_schema=False)
        except (RuntimeError, ValueError, TypeError, AssertionError) as e:
            message = " ".join(str(e).split())
            expected = _field_type(out, path)
            if expected and path[-1] not in message:
                message = f"{path[-1]} must be {expected} (Drake's loader: {message})"
            raise ConfigError(f"{where} {text!r}: {message}") from e
    return out


def _field_type(scenario: Scenario, path: list[str]) -> str:
    """The type of the field at `path` of `scenario`, readable (``a RobotConfig mapping``,
    ``float``), or '' when the path does not name a dataclass field."""
    node, hint = scenario, None
    for name in path:
        if not dataclasses.is_dataclass(node):
            return ""
        hints = typing.get_type_hints(type(node))
        if name not in hints:
            return ""
        hint, node = hints[name], getattr(node, name, None)
    if dataclasses.is_dataclass(hint):
        return f"a {hint.__name__} mapping (its fields by name)"
    if typing.get_origin(hint) is typing.Union:
        return "a tagged task, e.g. !WalkTask {...}"
    return f"a {getattr(hint, '__name__', str(hint))}" if hint is not None else ""


def dump_scenario(scenario: Scenario) -> str:
    """The scenario as typed YAML text (loads back to an equal scenario)."""
    return yaml_dump_typed(scenario)


def set_robot_model_file(scenario: Scenario, url: str) -> None:
    """Points the directive that adds the robot (`robot.model_instance`) at another model file,
    e.g. ``package://hoap_drake/hoap3_point_feet.urdf``."""
    for d in scenario.directives:
        if d.add_model is not None and d.add_model.name == scenario.robot.model_instance:
            d.add_model.file = url
            return
    raise ConfigError(f"no directive adds the model {scenario.robot.model_instance!r}")


def shipped_scenarios() -> dict[str, Path]:
    """The scenario files in `sims/`, by name (the file's stem)."""
    return {p.stem: p for p in sorted(SIMS_DIR.glob("*.yaml"))}


def resolve_scenario(name_or_path: str):
    """A shipped scenario's name, or a path to a scenario file -> (name, path)."""
    shipped = shipped_scenarios()
    if name_or_path in shipped:
        return name_or_path, shipped[name_or_path]
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return path.stem, path
    raise ConfigError(f"unknown scenario {name_or_path!r}; the shipped scenarios are "
                      f"{', '.join(shipped) or '(none)'}, or give a path to a .yaml file")
