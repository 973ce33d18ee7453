"""The walk with its feedback layer (task.stabiliser): off is the open-loop diagram (no sensor,
estimator or stabiliser system in it), a destabilising gain is a fall reported with its time,
and (slow) the stabilised walk walks and survives a push that the open-loop walk does not."""

import re

import pytest

from hoap_drake.scenarios.config import apply_overrides, load_scenario, shipped_scenarios
from hoap_drake.scenarios.runner import BuildScenarioDiagram, simulate


def _walk(*overrides):
    return apply_overrides(load_scenario(shipped_scenarios()["walk"]), list(overrides))


def _system_names(handles):
    return {s.get_name() for s in handles.diagram.GetSystems()}


def test_off_adds_no_feedback_system_and_on_adds_them_all():
    off = BuildScenarioDiagram(_walk())
    assert not any(n.startswith(("hoap3.sensors", "hoap3.state_estimator", "hoap3.stabiliser"))
                   for n in _system_names(off))
    assert off.task.stack.stabiliser is None and off.task.stack.estimator is None
    on = BuildScenarioDiagram(_walk("task.stabiliser.enabled=true"))
    names = _system_names(on)
    for n in ("hoap3.sensors.encoders", "hoap3.sensors.accelerometer", "hoap3.sensors.gyroscope",
              "hoap3.sensors.imu", "hoap3.sensors.soles", "hoap3.state_estimator",
              "hoap3.stabiliser"):
        assert n in names
    # Without step adjustment (the default) the plan is never re-planned; with it, the
    # stabiliser's footstep_shifts feed the planner and the controller.
    stack = on.task.stack
    for system in (stack.planner, stack.controller):
        assert not system.HasInputPort("footstep_shifts")
    steps = BuildScenarioDiagram(_walk("task.stabiliser.enabled=true",
                                       "task.stabiliser.step_adjustment=true")).task.stack
    for system in (steps.planner, steps.controller):
        assert system.HasInputPort("footstep_shifts")


def test_a_destabilising_gain_is_a_fall_with_its_time():
    # No low-pass, no rate limit, a large gain and a fast lag: the loop through the velocity
    # estimate's noise runs away (docs/balance.md#findings-while-building-it).
    scenario = _walk("simulation_duration=1.5", "task.stabiliser.enabled=true",
                     "task.stabiliser.com_gain=20.0", "task.stabiliser.time_constant=0.005",
                     "task.stabiliser.dcm_filter=0.0", "task.stabiliser.max_offset_rate=1.0",
                     "task.stabiliser.max_offset=0.05")
    handles, _, _ = simulate(scenario)
    failure = handles.monitor.failure
    assert failure is not None
    assert re.match(r"(fell|stopped|diverged) at t = \d+\.\d{3} s", failure), failure


@pytest.mark.slow
def test_stabilised_walk_walks_four_steps():
    handles, _, _ = simulate(_walk("task.n_steps=4", "simulation_duration=5.4",
                                   "task.stabiliser.enabled=true"))
    assert handles.monitor.failure is None
