"""Issue 16 on the full HOAP-3 standing up from the chair: the controllers in the diagram, the
loads, and an unstable controller's named failure."""

import re

import numpy as np
import pytest

from hoap_drake.control.controllers import ApproximationConfig
from hoap_drake.control.robust_tuning import decentralised_gains
from hoap_drake.robot.recording import load_hoap3_standup
from hoap_drake.errors import HoapDrakeError

try:
    load_hoap3_standup()
    HAVE_RECORDING = True
except HoapDrakeError:
    HAVE_RECORDING = False

pytestmark = pytest.mark.skipif(not HAVE_RECORDING,
                                reason="needs the HOAP-3 stand-up recording (../shared/data)")

APPROX = ApproximationConfig(method="oustaloup", w_lo=0.01, w_hi=100.0)
START = [400.0, 400.0, 400.0, 800.0, 800.0, 800.0, 10.0, 10.0, 10.0]


def _case(ff, controller, load=None, tuning=True):
    return ff.RunCase("stand_up", controller, load or ff.Load(), APPROX, 1e-3, 20.0,
                      0.3 if tuning else None, 1.0 if tuning else None)


@pytest.fixture(scope="module")
def pd_run():
    from hoap_drake.scenarios import fractional_full as ff

    return ff.run_case(_case(ff, ff.ControllerSpec("pd")))


def _pid(ff, x, label="pid"):
    return ff.run_case(_case(ff, ff.ControllerSpec(label, (decentralised_gains(x, "pid"),))))


def test_unstable_gains_fail_by_name_with_the_time():
    from hoap_drake.scenarios import fractional_full as ff

    # Positive feedback on every joint (kp < 0): the loop runs away from the seated posture.
    r = _pid(ff, [-300.0] * 3 + [0.0] * 6, "unstable")
    m = re.match(r"controller unstable at t = (\d+\.\d+) s: commanded -?[\d.]+ N m on "
                 r"[RL]LEG_JOINT[345], more than 20 times its [\d.]+ N m peak", r["failure"] or "")
    assert m, r["failure"]
    assert float(m.group(1)) == pytest.approx(r["failure_time_s"], abs=1e-3)
    assert 0.0 < r["failure_time_s"] < 0.5 and not r["stood_up"]
    # It stopped there, not a hang; the command that tripped it is in the per-step peak.
    assert r["sim_time_s"] == pytest.approx(r["failure_time_s"], abs=1e-9)
    assert r["peak_commanded_torque_ratio"] > 20.0
    assert r["planned_duration_s"] > 4.0


def test_the_in_plant_pd_equivalent_pid_stands_up_like_the_pd(pd_run):
    from hoap_drake.scenarios import fractional_full as ff

    # The in-plant PD's gains (200 N m/rad, 5 N m s/rad per leg joint) as the decentralised
    # PID (pendulum units: twice that) through the actuation input: the same stand-up.
    pid = _pid(ff, [400.0] * 3 + [0.0] * 3 + [10.0] * 3)
    for r in (pd_run, pid):
        assert r["failure"] is None and r["stood_up"], r
        assert r["peak_applied_torque_ratio"] <= 1.0 + 1e-9  # the plant clamps at the peak
        assert r["cop_margin_min_after_seat_off_m"] > 0.0
    assert pid["seat_off_time_s"] == pytest.approx(pd_run["seat_off_time_s"], abs=0.1)
    for n in pid["rms_error_rad"]:
        assert pid["rms_error_rad"][n] == pytest.approx(pd_run["rms_error_rad"][n],
                                                        abs=np.radians(0.2)), n
    assert pid["peak_commanded_torque_ratio"] == pytest.approx(
        pd_run["peak_commanded_torque_ratio"], rel=0.15)
    # The in-plant PD has no commanded-torque port of its own: applied == commanded.
    assert pd_run["peak_commanded_torque_ratio"] == pd_run["peak_applied_torque_ratio"]


def test_the_start_pid_stands_hoap3_up_within_the_torque_peaks():
    from hoap_drake.scenarios import fractional_full as ff

    pid = _pid(ff, START)
    assert pid["failure"] is None and pid["stood_up"], pid
    assert pid["seat_off_time_s"] is not None
    assert pid["cop_margin_min_after_seat_off_m"] > 0.0
    # Its commanded torque stays under the manual's peaks and it tracks to ~1 deg RMS.
    assert pid["peak_commanded_torque_ratio"] < 1.0
    assert max(pid["rms_error_rad"].values()) < np.radians(1.0)


def test_a_load_is_carried_by_the_robot():
    from pydrake.systems.framework import DiagramBuilder

    from hoap_drake.scenarios import fractional_full as ff
    from hoap_drake.scenarios.station import AddPlantFromDirectives

    case = _case(ff, ff.ControllerSpec("pd"), ff.Load("+1 kg per link", per_link=1.0,
                                                      trunk=0.5))
    scenario = ff.chair_scenario(case)
    masses, dofs = [], []
    for load in (ff.Load(), case.load):
        plant, _, _ = AddPlantFromDirectives(
            DiagramBuilder(), scenario.plant_config, scenario.directives,
            before_finalize=lambda p, load=load: ff._add_load(
                p, p.GetModelInstanceByName("hoap3"), load))
        model = plant.GetModelInstanceByName("hoap3")
        masses.append(sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(model)))
        dofs.append(plant.num_positions())
    # 0.5 kg at each knee and hip, 1 kg + 0.5 kg on the trunk; welded: no new degrees of freedom.
    assert masses[1] - masses[0] == pytest.approx(3.5)
    assert dofs[0] == dofs[1]
