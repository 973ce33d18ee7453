"""Whole-body IK (thesis 2.3.4): the closed-form legs against Drake's forward kinematics, the
COM Newton iteration against Drake's COM, and both against Drake's InverseKinematics."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from hoap_drake.errors import DataError
from hoap_drake.robot.dynamics import MakeHoap3DynamicsPlant
from hoap_drake.robot.hoap3 import SOLE_FRAMES, posture, standing_base_pose
from hoap_drake.robot.joints import joint, leg_joint_names
from hoap_drake.walking.ik import (
    leg_ik,
    leg_ik_batch,
    sole_pose,
)
from hoap_drake.walking.whole_body_ik import WholeBodyIK, drake_ik_reference

HALF = 0.039  # half hip width: the soles under the hips


@pytest.fixture(scope="module")
def robot():
    plant, model = MakeHoap3DynamicsPlant()
    return plant, model, plant.CreateDefaultContext()


@pytest.fixture(scope="module")
def wbik(robot):
    plant, model, _ = robot
    return WholeBodyIK(plant, model)


def _sole_in_world(plant, model, context, side):
    return plant.GetFrameByName(SOLE_FRAMES[side], model).CalcPoseInWorld(context)


def _set_leg(plant, context, side, q):
    for name, v in zip(leg_joint_names(side), q):
        plant.GetJointByName(name).set_angle(context, v)


# ---------------------------------------------------------------------------------------------
# closed-form legs

def test_leg_ik_round_trip_against_forward_kinematics(robot):
    plant, model, context = robot
    base = plant.GetBodyByName("WAIST_LINK", model)
    rng = np.random.default_rng(7)
    worst_q, worst_p, worst_R = 0.0, 0.0, 0.0
    batch = {s: ([], [], [], [], []) for s in "RL"}
    for _ in range(100):
        X_WP = RigidTransform(RollPitchYaw(rng.uniform(-0.3, 0.3, 3)), rng.normal(0.0, 0.5, 3))
        plant.SetFreeBodyPose(context, base, X_WP)
        for side in "RL":
            names = leg_joint_names(side)
            q = np.array([rng.uniform(joint(n).lower, joint(n).upper) for n in names])
            # Keep the knee off its straight limit, where acos loses half the digits.
            q[3] = rng.uniform(0.05, joint(names[3]).upper)
            _set_leg(plant, context, side, q)
            X_WS = _sole_in_world(plant, model, context, side)
            q_ik = leg_ik(side, X_WP, X_WS)
            worst_q = max(worst_q, np.abs(q_ik - q).max())
            # Reconstruct the sole from the solved angles.
            _set_leg(plant, context, side, q_ik)
            X = _sole_in_world(plant, model, context, side)
            worst_p = max(worst_p, np.abs(X.translation() - X_WS.translation()).max())
            worst_R = max(worst_R, np.abs(X.rotation().matrix() - X_WS.rotation().matrix()).max())
            for lst, v in zip(batch[side], (X_WP.translation(), X_WP.rotation().matrix(),
                                            X_WS.translation(), X_WS.rotation().matrix(), q)):
                lst.append(v)
    assert worst_q < 1e-9
    assert worst_p < 1e-12 and worst_R < 1e-12
    for side, (p_WP, R_WP, p_WS, R_WS, q) in batch.items():
        q_b = leg_ik_batch(side, np.array(p_WP), np.array(R_WP), np.array(p_WS), np.array(R_WS))
        assert np.abs(q_b - np.array(q)).max() < 1e-9


def test_leg_ik_of_the_standing_posture(robot):
    plant, model, context = robot
    std = posture("standing")
    X_WP = standing_base_pose(plant, context, model, std)
    plant.SetFreeBodyPose(context, plant.GetBodyByName("WAIST_LINK", model), X_WP)
    for side in "RL":
        q = leg_ik(side, X_WP, _sole_in_world(plant, model, context, side))
        np.testing.assert_allclose(np.degrees(q), [0, 0, -20, 40, -20, 0], atol=1e-10)


def test_leg_ik_straight_leg_is_reachable():
    X_WS = RigidTransform([-0.035, -HALF, -0.055 - 0.21 - 0.040])
    q = leg_ik("R", RigidTransform(), X_WS)
    np.testing.assert_allclose(q, 0.0, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# whole body

def _yawed(p, yaw):
    return RotationMatrix.MakeZRotation(yaw) @ np.asarray(p, dtype=float)


TARGETS = {
    # name: (COM, right sole, left sole, pelvis yaw or None)
    "centre": ([0.012, 0.0, 0.29], sole_pose([0, -HALF, 0], 0), sole_pose([0, HALF, 0], 0), None),
    "over_right_foot": ([0.012, -0.036, 0.288], sole_pose([0, -HALF, 0], 0),
                        sole_pose([0, HALF, 0], 0), None),
    "forward_step": ([0.035, 0.0, 0.29], sole_pose([0.04, -HALF, 0], 0),
                     sole_pose([0.0, HALF, 0], 0), None),
    "lowered": ([0.012, 0.0, 0.25], sole_pose([0, -HALF, 0], 0), sole_pose([0, HALF, 0], 0), None),
    "yawed": (_yawed([0.012, 0.01, 0.285], 0.3), sole_pose(_yawed([0, -HALF, 0], 0.3), 0.3),
              sole_pose(_yawed([0, HALF, 0], 0.3), 0.3), None),
    "turning_swing": ([0.01, -0.03, 0.285], sole_pose([0, -HALF, 0], 0.0),
                      sole_pose([0.02, 0.045, 0.02], 0.4), 0.1),
}


def _check_solution(plant, model, wbik, target, X_WP, q_joints):
    com, X_R, X_L, yaw = target
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, wbik.full_positions(X_WP, q_joints))
    p_com = plant.CalcCenterOfMassPositionInWorld(context, [model])
    assert np.abs(p_com - com).max() < 1e-8
    for side, X in (("R", X_R), ("L", X_L)):
        X_fk = _sole_in_world(plant, model, context, side)
        assert np.abs(X_fk.translation() - X.translation()).max() < 1e-12
        assert np.abs(X_fk.rotation().matrix() - X.rotation().matrix()).max() < 1e-12
    rpy = RollPitchYaw(X_WP.rotation())
    assert abs(rpy.roll_angle()) < 1e-15 and abs(rpy.pitch_angle()) < 1e-15
    if yaw is not None:
        assert rpy.yaw_angle() == pytest.approx(yaw, abs=1e-15)
    upper = wbik.upper_body
    for name, v in zip(wbik.joint_names, q_joints):
        if "LEG" not in name:
            assert v == upper[name]


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_whole_body_ik_meets_com_and_soles(robot, wbik, name):
    plant, model, _ = robot
    target = TARGETS[name]
    com, X_R, X_L, yaw = target
    wbik.reset()
    X_WP, q = wbik.solve(com, X_R, X_L, pelvis_yaw=yaw)
    assert q.shape == (28,)
    assert wbik.iterations <= 8
    _check_solution(plant, model, wbik, target, X_WP, q)
    if yaw is None:  # the default pelvis yaw is the soles' mean yaw
        y_R = RollPitchYaw(X_R.rotation()).yaw_angle()
        y_L = RollPitchYaw(X_L.rotation()).yaw_angle()
        assert RollPitchYaw(X_WP.rotation()).yaw_angle() == pytest.approx((y_R + y_L) / 2)


def test_whole_body_ik_centre_is_the_standing_legs(wbik):
    # The standing posture's own COM gives back its legs (hip -20, knee 40, ankle -20 deg).
    plant, model = wbik.plant, wbik.model
    context = plant.CreateDefaultContext()
    std = posture("standing")
    X = standing_base_pose(plant, context, model, std)
    plant.SetFreeBodyPose(context, plant.GetBodyByName("WAIST_LINK", model), X)
    com = plant.CalcCenterOfMassPositionInWorld(context, [model])
    X_R, X_L = (_sole_in_world(plant, model, context, s) for s in "RL")
    X_WP, q = wbik.solve(com, X_R, X_L)
    np.testing.assert_allclose(X_WP.translation(), X.translation(), atol=1e-8)
    for name, v in zip(wbik.joint_names, q):
        assert v == pytest.approx(std[name], abs=1e-7)


def test_solve_trajectory_warm_started(robot, wbik):
    plant, model, _ = robot
    K = 60
    t = np.linspace(0.0, 1.2, K)
    s = 2 * math.pi * t / 1.2
    com = np.c_[0.012 + 0.01 * s / s[-1], 0.03 * np.sin(s), 0.29 - 0.005 * (1 - np.cos(s))]
    feet = {"R": (np.tile([0.0, -HALF, 0.0], (K, 1)), np.zeros(K)),
            "L": (np.tile([0.0, HALF, 0.0], (K, 1)), np.zeros(K))}
    wbik.reset()
    base_q, q = wbik.solve_trajectory(com, feet, t=t)
    assert base_q.shape == (K, 7) and q.shape == (K, 28)
    context = plant.CreateDefaultContext()
    for k in range(K):
        X_WP = RigidTransform(RotationMatrix(np.eye(3)), base_q[k, 4:])
        np.testing.assert_allclose(base_q[k, :4], [1, 0, 0, 0])
        plant.SetPositions(context, wbik.full_positions(X_WP, q[k]))
        assert np.abs(plant.CalcCenterOfMassPositionInWorld(context, [model]) - com[k]).max() < 1e-8
    # Warm-started: a few chord steps per sample and (almost) no Jacobian.
    assert wbik.iterations <= 4 and wbik.jacobian_evaluations <= 1


# ---------------------------------------------------------------------------------------------
# against Drake's InverseKinematics

@pytest.mark.parametrize("name", ["over_right_foot", "forward_step", "lowered", "turning_swing"])
def test_agrees_with_drake_inverse_kinematics(robot, wbik, name):
    plant, model, _ = robot
    com, X_R, X_L, yaw = TARGETS[name]
    wbik.reset()
    X_WP, q = wbik.solve(com, X_R, X_L, pelvis_yaw=yaw)
    q_ours = wbik.full_positions(X_WP, q)
    yaw = RollPitchYaw(X_WP.rotation()).yaw_angle()
    # The guess: the standing posture over the soles' midpoint.
    X0, q0 = wbik.solve(TARGETS["centre"][0], TARGETS["centre"][1], TARGETS["centre"][2])
    guess = wbik.full_positions(X0, q0)
    std = posture("standing")
    # Well-conditioned pose constraints: agreement to the COM tolerance (1e-9 m).
    q_pts = drake_ik_reference(plant, model, np.asarray(com), X_R, X_L, yaw, std, guess,
                               orientation="points")
    assert np.abs(q_pts - q_ours).max() < 1e-6
    # OrientationConstraint(theta = 0) has a zero gradient at its solution, so SNOPT stops with
    # angle errors up to about sqrt(feasibility tolerance): about 1e-6 rad (see the docstring).
    q_ori = drake_ik_reference(plant, model, np.asarray(com), X_R, X_L, yaw, std, guess,
                               orientation="constraint")
    assert np.abs(q_ori - q_ours).max() < 2e-5


# ---------------------------------------------------------------------------------------------
# bad input

def test_sole_out_of_reach_names_the_foot_and_the_time(wbik):
    K = 11
    t = np.linspace(0.0, 1.0, K)
    com = np.tile([0.012, 0.0, 0.29], (K, 1))
    p_L = np.tile([0.0, HALF, 0.0], (K, 1))
    p_L[5, 2] = -0.08  # a hole in the floor at t = 0.5 s
    feet = {"R": (np.tile([0.0, -HALF, 0.0], (K, 1)), np.zeros(K)), "L": (p_L, np.zeros(K))}
    wbik.reset()
    with pytest.raises(DataError, match=r"left foot at t = 0\.500 s: sole out of reach"):
        wbik.solve_trajectory(com, feet, t=t)
    with pytest.raises(DataError, match=r"right foot at t = 2\.5 s: sole out of reach, "
                                        r"hip-ankle distance 0\.3\d+ m > 0\.210 m"):
        leg_ik("R", RigidTransform([0, 0, 0.4]), sole_pose([0, -HALF, 0], 0), where="t = 2.5 s")


def test_batch_out_of_reach_names_the_time():
    K = 5
    p_WP = np.tile([0.035, 0.0, 0.29], (K, 1))
    p_WP[3, 2] = 0.5
    R = np.tile(np.eye(3), (K, 1, 1))
    p_WS = np.tile([0.0, HALF, 0.0], (K, 1))
    with pytest.raises(DataError, match=r"left foot at t = 0\.300 s: sole out of reach"):
        leg_ik_batch("L", p_WP, R, p_WS, R, t=np.arange(K) * 0.1)


def test_nan_inputs_are_refused(wbik):
    X_R, X_L = TARGETS["centre"][1], TARGETS["centre"][2]
    with pytest.raises(DataError, match=r"COM target.*at t = 1\.000 s.*NaN"):
        wbik.solve([0.01, np.nan, 0.29], X_R, X_L, where="t = 1.000 s")
    with pytest.raises(DataError, match="pelvis_yaw"):
        wbik.solve([0.01, 0.0, 0.29], X_R, X_L, pelvis_yaw=float("nan"))
    K = 3
    p = np.tile([0.0, -HALF, 0.0], (K, 1))
    p[1, 0] = np.nan
    feet = {"R": (p, np.zeros(K)), "L": (np.tile([0.0, HALF, 0.0], (K, 1)), np.zeros(K))}
    with pytest.raises(DataError, match="right sole positions.*NaN"):
        wbik.solve_trajectory(np.tile([0.012, 0.0, 0.29], (K, 1)), feet)
    with pytest.raises(DataError, match="NaN"):
        leg_ik("L", RigidTransform([np.nan, 0, 0.29]), X_L)
    with pytest.raises(DataError, match="NaN"):
        leg_ik_batch("L", np.full((2, 3), np.nan), np.tile(np.eye(3), (2, 1, 1)),
                     np.zeros((2, 3)), np.tile(np.eye(3), (2, 1, 1)))


def test_joint_beyond_its_limit_is_refused(wbik):
    # The right toe turned 40 deg to the left under a straight pelvis: hip yaw limit is 30 deg.
    X_R = sole_pose([0.0, -HALF, 0.0], math.radians(40.0))
    X_L = sole_pose([0.0, HALF, 0.0], 0.0)
    wbik.reset()
    with pytest.raises(DataError, match=r"right foot at t = 0\.250 s: RLEG_JOINT1 \(hip yaw\) "
                                        r"would be 40\.00 deg, outside its limits "
                                        r"\[-90\.0, 30\.0\]"):
        wbik.solve([0.012, 0.0, 0.29], X_R, X_L, pelvis_yaw=0.0, where="t = 0.250 s")
    # A sole rolled 30 deg: the ankle roll (limit 24 deg) refuses it.
    X_L = RigidTransform(RotationMatrix.MakeXRotation(math.radians(30.0)), [0.0, HALF, 0.0])
    with pytest.raises(DataError, match=r"left foot: LLEG_JOINT6 \(ankle roll\)"):
        leg_ik("L", RigidTransform([0.035, 0.0, 0.29]), X_L)


def test_unreachable_com_is_refused(wbik):
    X_R, X_L = TARGETS["centre"][1], TARGETS["centre"][2]
    wbik.reset()
    with pytest.raises(DataError, match=r"at t = 3\.000 s"):
        wbik.solve([0.012, 0.25, 0.29], X_R, X_L, where="t = 3.000 s")
    with pytest.raises(DataError, match=r"COM closer than .* \(the right leg straightens"):
        wbik.solve([0.1, 0.0, 0.29], X_R, X_L)
    # The solver recovers afterwards.
    X_WP, q = wbik.solve(TARGETS["centre"][0], X_R, X_L)
    assert np.isfinite(q).all()
