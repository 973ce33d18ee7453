"""Issue 16: the decentralised controller's maps, the robust fitness' cases, and the bad-input
errors (fractional orders, an approximation band past Nyquist)."""

import dataclasses
import math

import numpy as np
import pytest

from hoap_drake.control import full_robot as fr
from hoap_drake.control.controllers import ApproximationConfig
from hoap_drake.control.robust_tuning import (
    RELATIVE_ANGLES,
    RobustFitnessConfig,
    check_band_for_period,
    check_controller_orders,
    decentralised_gains,
    mismatch_cases,
)
from hoap_drake.errors import ConfigError
from hoap_drake.robot.hoap3 import actuated_joints
from hoap_drake.robot.recording import shared_standup_dir
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM


@pytest.fixture(scope="module")
def plant_and_model():
    from pydrake.systems.framework import DiagramBuilder

    from hoap_drake.scenarios.config import load_scenario, resolve_scenario
    from hoap_drake.scenarios.station import AddPlantFromDirectives

    # stand_up_imitation's chair scene and robot (stand_up's would need the recording to load).
    scenario = load_scenario(resolve_scenario("stand_up_imitation")[1])
    plant, _, _ = AddPlantFromDirectives(DiagramBuilder(), scenario.plant_config,
                                         scenario.directives)
    return plant, plant.GetModelInstanceByName("hoap3")


def test_decentralised_gains_are_a_pd_on_each_leg_joint(plant_and_model):
    # Independent reference: a P term of gain k_i / 2 on each leg's ankle, knee and hip pitch,
    # acting on the two legs' mean error (the 3-link model lumps the legs; both get the same
    # torque). Through the pendulum angle map D and the torque map T, K = S^T diag(k) S must
    # give exactly that torque for any joint error (the waist held at its reference).
    plant, model = plant_and_model
    k = np.array([300.0, 500.0, 700.0])
    g = decentralised_gains(np.r_[k, np.zeros(3), np.zeros(3)], "pid")
    D = fr._pendulum_state_map(plant, model)[0::2, :plant.num_positions()]
    T = fr._torque_map(plant, model)
    names = [j.name() for j in actuated_joints(plant, model)]
    rng = np.random.default_rng(3)
    dq = np.zeros(plant.num_positions())
    joint_err = {}
    for n in fr.DRIVEN_JOINTS:
        joint_err[n] = rng.normal(0.0, 0.05)
        dq[plant.GetJointByName(n, model).position_start()] = joint_err[n]
    tau = T @ (g.kp @ (D @ dq))  # e = q_ref - q = D dq for a reference dq ahead of q
    gain = {"5": k[0] / 2, "4": k[1] / 2, "3": k[2] / 2}
    for n in fr.DRIVEN_JOINTS:
        mean = 0.5 * (joint_err["R" + n[1:]] + joint_err["L" + n[1:]])
        assert tau[names.index(n)] == pytest.approx(gain[n[-1]] * mean, rel=1e-12)
    others = [i for i, n in enumerate(names) if n not in fr.DRIVEN_JOINTS]
    assert np.all(tau[others] == 0.0)
    # Symmetric positive definite in the pendulum's coordinates (a passive stiffness).
    assert np.allclose(g.kp, g.kp.T) and np.all(np.linalg.eigvalsh(g.kp) > 0)


def test_torque_map_is_minus_half_u_per_leg_and_does_the_pendulum_work_on_the_plant(
        plant_and_model):
    # tau = -u / 2 on each leg's ankle, knee, hip pitch, u = S^-T Q the relative-joint torques;
    # and through the plant's own actuation matrix B the joint torques do the work of Q on the
    # pendulum's angle rates: v^T B tau = Q^T (D v) for any motion v of the six driven joints.
    plant, model = plant_and_model
    T = fr._torque_map(plant, model)
    names = [j.name() for j in actuated_joints(plant, model)]
    rng = np.random.default_rng(5)
    Q = rng.normal(0.0, 2.0, 3)
    u = np.linalg.inv(RELATIVE_ANGLES).T @ Q
    tau = T @ Q
    for side in ("R", "L"):
        for k, joint in enumerate(("5", "4", "3")):  # ankle, knee, hip pitch
            assert tau[names.index(f"{side}LEG_JOINT{joint}")] == pytest.approx(-u[k] / 2)
    B = plant.MakeActuationMatrix()
    Dv = fr._pendulum_state_map(plant, model)[1::2, plant.num_positions():]
    for _ in range(5):
        v = np.zeros(plant.num_velocities())
        for n in fr.DRIVEN_JOINTS:
            v[plant.GetJointByName(n, model).velocity_start()] = rng.normal()
        assert v @ B @ tau == pytest.approx(Q @ (Dv @ v), rel=1e-12)


def test_desired_map_matches_the_measured_state_map(plant_and_model):
    plant, model = plant_and_model
    from hoap_drake.robot.hoap3 import sagittal_posture

    names = [j.name() for j in actuated_joints(plant, model)]
    q3 = np.array([0.3, 0.9, 0.2])
    angles = sagittal_posture(*q3)
    x = np.zeros(2 * len(names))
    for i, n in enumerate(names):
        x[i] = angles.get(n, 0.0)
    assert fr.desired_pendulum_map(plant, model) @ x == pytest.approx(q3, abs=1e-12)


def test_mismatch_cases_are_seeded_and_hold_the_overload():
    cfg = RobustFitnessConfig(n_random=3, added_mass=[0.0, 1.5], length_scale=[0.9, 1.1])
    a = mismatch_cases(HOAP3_TRIPLE_PENDULUM, cfg, seed=7)
    b = mismatch_cases(HOAP3_TRIPLE_PENDULUM, cfg, seed=7)
    assert [x[0] for x in a] == [x[0] for x in b]
    assert a[0][1] is HOAP3_TRIPLE_PENDULUM and len(a) == 5
    assert a[1][1].masses == tuple(m + 1.0 for m in HOAP3_TRIPLE_PENDULUM.masses)
    for _, p in a[2:]:
        scale = p.lengths[0] / HOAP3_TRIPLE_PENDULUM.lengths[0]
        assert 0.9 <= scale <= 1.1
        assert 0.0 <= p.masses[0] - HOAP3_TRIPLE_PENDULUM.masses[0] <= 1.5


@pytest.mark.parametrize("lam, mu", [(1.5, 0.5), (0.5, -1.0), (0.0, 0.5), (0.5, math.nan),
                                     (-0.5, 0.5), (0.5, True)])
def test_fractional_orders_outside_the_open_unit_interval_are_refused(lam, mu):
    with pytest.raises(ConfigError, match="order|positive orders"):
        check_controller_orders(lam, mu, "task.start_orders")


def test_fractional_orders_in_range_pass():
    assert check_controller_orders(0.6, 1.0) == (0.6, 1.0)


def test_a_band_beyond_nyquist_is_refused():
    dt = 1e-3
    with pytest.raises(ConfigError, match=r"Nyquist frequency pi / dt = 3142 rad/s"):
        check_band_for_period(ApproximationConfig(w_lo=0.1, w_hi=5000.0), dt)
    with pytest.raises(ConfigError, match="prewarp"):
        check_band_for_period(ApproximationConfig(w_hi=100.0, prewarp=4000.0), dt)
    with pytest.raises(ConfigError, match="time step"):
        check_band_for_period(ApproximationConfig(), 0.0)
    check_band_for_period(ApproximationConfig(w_hi=1000.0), dt)  # the thesis' band: fine


@pytest.mark.skipif(not (shared_standup_dir() / "levantate_sinRs.csv").is_file(),
                    reason="fractional_full reads the HOAP-3 stand-up recording when it loads "
                           "(../shared/data)")
def test_the_scenario_validates_its_fields():
    from hoap_drake.scenarios.config import load_scenario, resolve_scenario
    from hoap_drake.scenarios.fractional_full import validate_task

    scenario = load_scenario(resolve_scenario("fractional_full")[1])
    c = scenario.task
    validate_task(c)
    bad = dataclasses.replace(c, approximation=ApproximationConfig(w_lo=0.1, w_hi=4000.0))
    with pytest.raises(ConfigError, match="w_hi = 4000 rad/s"):
        validate_task(bad)
    with pytest.raises(ConfigError, match="lambda"):
        validate_task(dataclasses.replace(c, start_orders=[1.2, 0.5]))
    budget = dataclasses.replace(c.full_tuning, mu_range=[0.0, 0.9])
    with pytest.raises(ConfigError, match="mu_range"):
        validate_task(dataclasses.replace(c, full_tuning=budget))
