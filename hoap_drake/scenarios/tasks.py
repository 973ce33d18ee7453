"""The task interface and the registry of task modules, by their config type.

A scenario's ``task`` is one config dataclass; its module (`task_module`) has the same small
interface (`TaskModule`), so the runner and the CLI never branch on the task:

- ``NAME``: the diagram's name; ``USES_ROBOT``: whether the scenario must add HOAP-3;
- ``validate(scenario, where)``: what the typed loader cannot check (ConfigError);
- ``describe(scenario) -> str``: one line for `hoap-drake list`;
- ``needs(scenario) -> str | None``: what a run needs that this machine may lack (e.g. the
  stand-up recording), or None; ``references(scenario) -> list``: other scenarios it loads
  (validated with it, handed over by `PrepareContext.load_scenario`);
- ``prepare(scenario, context) -> prepared``: work done before a diagram exists (identifying a
  model, learning a plan), cached on disk by `PrepareContext.cached`;
- in the station (``STANDALONE = False``): ``before_finalize(scenario, prepared)`` (a hook on the
  plant, or None), ``build(station, scenario, prepared) -> TaskHandles``,
  ``metrics(handles, logs) -> dict``, ``failure(handles, metrics) -> str | None``,
  ``plots(handles, logs, plots_dir) -> list``;
- standalone (``STANDALONE = True``, experiments without HOAP-3's station: fractional control on
  the triple pendulum, the perception front end on the room): ``run(scenario, name, out_dir,
  context, options) -> summary`` and ``build_diagram(scenario)`` for `hoap-drake diagram`.
"""

from __future__ import annotations

import types
from typing import Protocol

from hoap_drake.errors import ConfigError
from hoap_drake.scenarios import (
    dance,
    door,
    fractional,
    fractional_full,
    perception,
    posture,
    stand_up,
    walk,
    whole_task,
)


class TaskModule(Protocol):
    """The interface of the module docstring (a module, not a class, provides it)."""

    NAME: str
    USES_ROBOT: bool
    STANDALONE: bool

    def validate(self, scenario, where: str) -> None: ...

    def describe(self, scenario) -> str: ...

    def needs(self, scenario) -> str | None: ...

    def prepare(self, scenario, context): ...


#: Config type -> its task module.
TASK_MODULES: dict[type, types.ModuleType] = {
    posture.PostureTask: posture,
    walk.WalkTask: walk,
    stand_up.StandUpTask: stand_up,
    door.DoorTask: door,
    fractional.FractionalTask: fractional,
    fractional_full.FractionalFullTask: fractional_full,
    perception.PerceptionTask: perception,
    dance.DanceTask: dance,
    whole_task.WholeTask: whole_task,
}


def task_module(task) -> TaskModule:
    """The module of a task config (a `TaskConfig` value)."""
    try:
        return TASK_MODULES[type(task)]
    except KeyError:
        raise ConfigError(f"{type(task).__name__} is not a task type; the tasks are "
                          f"{', '.join(t.__name__ for t in TASK_MODULES)}") from None
