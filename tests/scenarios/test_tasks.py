"""Every task module has the task interface, and every shipped scenario's task has a module."""

import typing

import pytest

from hoap_drake.errors import ConfigError
from hoap_drake.scenarios.config import Scenario, TaskConfig, load_typed_file, shipped_scenarios
from hoap_drake.scenarios.tasks import TASK_MODULES, task_module

COMMON = ["NAME", "USES_ROBOT", "STANDALONE", "validate", "describe", "needs", "references",
          "prepare"]
IN_STATION = ["before_finalize", "build", "metrics", "failure", "plots"]
STANDALONE = ["run", "build_diagram"]


@pytest.mark.parametrize("config_type", typing.get_args(TaskConfig), ids=lambda t: t.__name__)
def test_each_task_module_has_the_interface(config_type):
    module = TASK_MODULES[config_type]
    wanted = COMMON + (STANDALONE if module.STANDALONE else IN_STATION)
    assert [name for name in wanted if not hasattr(module, name)] == []
    assert module.STANDALONE or module.USES_ROBOT  # a station task has a robot


def test_the_registry_covers_the_union_and_the_shipped_files():
    assert set(TASK_MODULES) == set(typing.get_args(TaskConfig))
    used = {type(load_typed_file(p, Scenario).task) for p in shipped_scenarios().values()}
    assert used == set(TASK_MODULES)  # every task has a shipped scenario
    with pytest.raises(ConfigError, match="is not a task type"):
        task_module(object())
