"""`hoap-drake bench push` (hoap_drake/bench/push.py): the pushed scenarios it builds, the LIPM
bound against a hand computation from the plan, and (slow) one bisection step on the robot."""

import math

import numpy as np
import pytest

from hoap_drake.bench import push as bench_push
from hoap_drake.robot.contact import sole_corners_F
from hoap_drake.robot.dynamics import MakeHoap3DynamicsPlant
from hoap_drake.robot.hoap3 import standing_com_height


def test_push_scenario_holds_one_push_at_the_case_time():
    s = bench_push.push_scenario("single", "lateral", 1.5, True)
    assert s.task.stabiliser.enabled
    (d,) = s.disturbances
    gait = s.task.gait
    ds = gait.step_time * gait.double_support_fraction
    # Mid single support of the first step.
    assert d.time == pytest.approx(gait.initial_hold + ds + (gait.step_time - ds) / 2)
    assert d.impulse == [0.0, 1.5, 0.0] and d.duration == bench_push.PUSH_DURATION
    assert d.body == "BODY_LINK"
    off = bench_push.push_scenario("standing", "forward", 0.0, False)
    assert off.disturbances == [] and not off.task.stabiliser.enabled


def test_lipm_bound_standing_is_m_omega_times_the_edge_distance():
    # Standing still in double support: v0 = 0 and the COM over the soles' midpoint, so the
    # bound is m omega d, d the distance from the COM to the left sole's outboard edge.
    plant, model = MakeHoap3DynamicsPlant()
    mass = plant.CalcTotalMass(plant.CreateDefaultContext(), [model])
    omega = math.sqrt(9.81 / standing_com_height(plant, model))
    got = bench_push.lipm_bound("standing", "lateral")
    scenario = bench_push.push_scenario("standing", "lateral", 0.0, False)
    from hoap_drake.scenarios.walk import walk_plan

    plan = walk_plan(scenario)
    left = next(f for f in plan.steps[:2] if f.side == "L")
    com_y = np.mean([f.sole_centre()[1] for f in plan.steps[:2]])
    edge_y = left.to_world(sole_corners_F("L")[:, :2])[:, 1].max()
    assert got["com_velocity_m_s"] == pytest.approx(0.0, abs=1e-4)
    assert got["bound_N_s"] == pytest.approx(mass * omega * (edge_y - com_y), rel=1e-3)
    # Single support is bounded by one sole: less than standing.
    assert bench_push.lipm_bound("single", "lateral")["bound_N_s"] < got["bound_N_s"]


def test_table_rows_show_off_on_and_the_bound():
    results = {"rows": [{"case": "single", "direction": "lateral",
                         "lipm": {"bound_N_s": 1.39}, "off": {"survived_N_s": 0.8},
                         "on": {"survived_N_s": 1.2}}]}
    assert bench_push.table_rows(results) == [
        ("push single lateral (stabiliser off / on)", "0.80 / 1.20 N s", "LIPM 1.39 N s")]


@pytest.mark.slow
def test_standing_survives_a_small_push_and_falls_from_a_big_one():
    _, failure = bench_push.survives(("standing", "lateral", 1.0, False, ()))
    assert failure is None
    _, failure = bench_push.survives(("standing", "lateral", 12.0, False, ()))
    assert failure is not None and "fell" in failure
