"""The fractional task (thesis ch. 5): PID against PI^lambda D^mu on the triple pendulum, and the
reduced-model gains on the full HOAP-3. A standalone task: the experiment runs on the reduced
model (`hoap_drake.control.experiment`), with its own outputs; this module gives it the task
interface, the seed, and the robot scenario of ``full_robot.scenario``. The scenario's
``simulation_duration`` is the stand-up's length (``--duration`` rescales it and its regions).
"""

from hoap_drake.control.experiment import FractionalTask, validate as validate_experiment
from hoap_drake.control import experiment
from hoap_drake.errors import ConfigError, HoapDrakeError
from hoap_drake.scenarios.task_defaults import no_preparation as prepare  # noqa: F401
from hoap_drake.seeds import derive_seeds

__all__ = ["FractionalTask"]

NAME = "fractional"
USES_ROBOT = False
STANDALONE = True


def validate(scenario, where: str) -> None:
    validate_experiment(scenario.task, where)


def references(scenario) -> list[str]:
    """The robot scenario of ``full_robot.scenario`` (a shipped name or a path), when enabled."""
    return [scenario.task.full_robot.scenario] if scenario.task.full_robot.enabled else []


def describe(scenario) -> str:
    c = scenario.task
    return scenario.description or (
        f"fractional-order vs PID control of the triple pendulum ({c.reference.duration:g} s "
        f"stand-up, +{c.load.added_mass[0]:g} kg per link)")


def needs(scenario) -> str | None:
    """The stand-up recording, when the reference's knots come from it."""
    if scenario.task.reference.knot_times:
        return None
    from hoap_drake.robot.recording import load_hoap3_standup

    try:
        load_hoap3_standup()
    except HoapDrakeError as e:
        return f"needs the HOAP-3 stand-up recording for its reference: {e}"
    return None


def run(scenario, name: str, out_dir, context, options) -> dict:
    """The experiment, its outputs written into `out_dir`; returns the summary."""
    c = scenario.task
    robot = context.load_scenario(c.full_robot.scenario) if c.full_robot.enabled else None
    duration = scenario.simulation_duration
    seeds = derive_seeds(scenario.random_seed)
    return experiment.run(c, name, out_dir, seed=seeds.fractional_tuning, robot_scenario=robot,
                          summary_seeds=seeds.as_dict(),
                          duration=None if duration == c.reference.duration else duration,
                          quiet=options.quiet, record=options.record)


def build_diagram(scenario):
    """No one diagram: the experiment builds many closed loops (ConfigError)."""
    raise ConfigError("the fractional task has no single system diagram to draw (it builds one "
                      "closed loop per controller, region and load)")
