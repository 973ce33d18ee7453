"""Fall and divergence detection, shared by every scenario."""

import math

import numpy as np

from hoap_drake.scenarios.config import load_scenario, shipped_scenarios
from hoap_drake.scenarios.runner import BuildScenarioDiagram, run_scenario
from hoap_drake.scenarios.station import FallMonitor


def test_a_fall_stops_the_run_and_says_when_and_why(tmp_path):
    scenario = load_scenario(shipped_scenarios()["standing"])
    # A torso "fallen" below 0.35 m: the standing trunk frame is at 0.292 m, so the monitor
    # trips at the first step.
    scenario.fall.min_torso_height = 0.35
    summary = run_scenario(scenario, "standing", tmp_path, record=False)
    assert not summary["success"]
    assert summary["failure"].startswith("fell at t = 0.00")
    assert "below 0.350 m" in summary["failure"]
    assert summary["sim_time_s"] < 0.01
    assert (tmp_path / "summary.json").is_file()


def test_a_tilt_beyond_the_limit_is_a_fall(tmp_path):
    """A large shove of every joint (0.05 rad, seed 0) tips the trunk past a 5 degree limit."""
    scenario = load_scenario(shipped_scenarios()["standing"])
    scenario.fall.max_torso_tilt = math.radians(5.0)
    scenario.robot.initial_joint_noise = 0.05
    scenario.simulation_duration = 3.0
    summary = run_scenario(scenario, "standing", tmp_path, record=False)
    assert not summary["success"]
    assert summary["failure"].startswith("fell at t = ")
    assert "tilted" in summary["failure"] and "more than 5.0 deg" in summary["failure"]
    assert summary["sim_time_s"] < 3.0


def test_non_finite_state_is_divergence():
    scenario = load_scenario(shipped_scenarios()["standing"])
    handles = BuildScenarioDiagram(scenario)
    diagram = handles.diagram
    root = diagram.CreateDefaultContext()
    plant_context = handles.plant.GetMyMutableContextFromRoot(root)
    # Drake refuses NaN through SetPositions; write the state vector directly, as a diverging
    # integration would.
    state = plant_context.get_mutable_discrete_state_vector()
    x = state.CopyToVector()
    x[10] = np.nan
    state.SetFromVector(x)
    root.SetTime(1.25)
    monitor = FallMonitor(diagram, handles.plant, handles.model, scenario.fall)
    status = monitor(root)
    assert monitor.failure == "diverged at t = 1.250 s: the robot's state is not finite"
    assert monitor.failure_time == 1.25
    assert "not finite" in status.message()


def test_an_error_raised_mid_run_is_a_named_failure_with_its_time(tmp_path, monkeypatch):
    """A system that cannot go on (as the walking IK beyond a joint limit) fails the run at
    that time, with its reason; the outputs are still written."""
    from pydrake.systems.framework import EventStatus, LeafSystem

    from hoap_drake.errors import DataError
    from hoap_drake.scenarios import posture

    class Breaks(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclarePeriodicPublishEvent(0.05, 0.0, self._check)

        def _check(self, context):
            if context.get_time() >= 0.2:
                raise DataError("right foot: RLEG_JOINT6 (ankle roll) would be 24.04 deg")
            return EventStatus.Succeeded()

    build = posture.build

    def build_and_break(station, scenario, prepared):
        station.builder.AddSystem(Breaks())
        return build(station, scenario, prepared)

    monkeypatch.setattr(posture, "build", build_and_break)
    scenario = load_scenario(shipped_scenarios()["standing"])
    summary = run_scenario(scenario, "standing", tmp_path, record=False)
    assert not summary["success"]
    assert summary["failure"] == ("stopped at t = 0.200 s: right foot: RLEG_JOINT6 (ankle roll) "
                                  "would be 24.04 deg")
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "logs.npz").is_file()
