"""The HOAP-3 model against the manual's numbers (hoap3.md), parsed through Drake."""

import math

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from hoap_drake.errors import ModelError
from hoap_drake.robot.hoap3 import (
    MODELS_DIR,
    AddHoap3,
    complete_posture,
    posture,
    posture_vector,
    sagittal_posture,
    set_posture,
    standing_base_pose,
)
from hoap_drake.robot.joints import JOINT_NAMES, JOINTS, joint
from hoap_drake.robot.urdf import URDF_FILES, hoap3_urdf_text

MANUAL_NAMES = (
    [f"{s}LEG_JOINT{k}" for s in "RL" for k in range(1, 7)]
    + [f"{s}ARM_JOINT{k}" for s in "RL" for k in range(1, 7)]
    + ["BODY_JOINT1", "HEAD_JOINT1", "HEAD_JOINT2", "HEAD_JOINT3"]
)


@pytest.fixture(scope="module", params=sorted(URDF_FILES))
def robot(request):
    plant = MultibodyPlant(0.001)
    model = AddHoap3(plant, foot_contact=request.param)
    plant.Finalize()
    return plant, model


def _world_position(plant, model, angles, body):
    context = plant.CreateDefaultContext()
    X_WB = standing_base_pose(plant, context, model, angles)
    plant.SetFreeBodyPose(context, plant.GetBodyByName("WAIST_LINK", model), X_WB)
    return plant.GetBodyByName(body, model).EvalPoseInWorld(context).translation(), context


def test_joint_names_and_count(robot):
    plant, model = robot
    assert sorted(JOINT_NAMES) == sorted(MANUAL_NAMES)
    assert plant.num_actuators(model) == 28
    names = [plant.get_joint_actuator(a).joint().name() for a in plant.GetJointActuatorIndices(model)]
    assert sorted(names) == sorted(MANUAL_NAMES)
    # Floating base: 7 positions (quaternion + translation) and 6 velocities on top of 28 joints.
    assert plant.num_positions(model) == 35 and plant.num_velocities(model) == 34


def test_total_mass_within_one_percent(robot):
    plant, model = robot
    mass = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(model))
    assert mass == pytest.approx(8.80, rel=0.01)


def test_limits_efforts_and_gains_match_the_table(robot):
    plant, model = robot
    for a in plant.GetJointActuatorIndices(model):
        actuator = plant.get_joint_actuator(a)
        spec = joint(actuator.joint().name())
        j = actuator.joint()
        assert j.position_lower_limits()[0] == pytest.approx(math.radians(spec.manual_lower_deg + 1))
        assert j.position_upper_limits()[0] == pytest.approx(math.radians(spec.manual_upper_deg - 1))
        assert actuator.effort_limit() == pytest.approx(spec.torque_peak)
        assert j.velocity_upper_limits()[0] == pytest.approx(spec.velocity_limit)
        assert actuator.has_controller()
        gains = actuator.get_controller_gains()
        assert (gains.p, gains.d) == (spec.kp, spec.kd)


def test_manual_peak_torques():
    assert joint("RLEG_JOINT4").torque_peak == 4.5  # knee, motor type 3
    assert joint("LLEG_JOINT3").torque_peak == 3.0  # hip pitch, type 2 (not the thesis' 4.5)
    assert joint("BODY_JOINT1").torque_peak == 4.5
    assert joint("HEAD_JOINT2").torque_peak == 1.12
    assert joint("RARM_JOINT5").torque_peak == 0.36


def test_standing_heights_with_straight_legs(robot):
    """Manual: hips 0.250 m, waist axis 0.305 m, shoulders 0.430 m, head yaw 0.533 m."""
    plant, model = robot
    zero = posture("zero")
    for body, height in [("RLEG_LINK3", 0.250), ("LLEG_LINK3", 0.250), ("WAIST_LINK", 0.305),
                         ("RARM_LINK1", 0.430), ("HEAD_LINK1", 0.533)]:
        p, _ = _world_position(plant, model, zero, body)
        assert p[2] == pytest.approx(height, abs=1e-9), body


def test_link_lengths(robot):
    """Thigh and shank 0.105 m, ankles 78 mm apart, shoulders 0.222 m apart, upper arm 0.111 m."""
    plant, model = robot
    zero = posture("zero")
    hip, _ = _world_position(plant, model, zero, "RLEG_LINK3")
    knee, _ = _world_position(plant, model, zero, "RLEG_LINK4")
    ankle_r, _ = _world_position(plant, model, zero, "RLEG_LINK6")
    ankle_l, _ = _world_position(plant, model, zero, "LLEG_LINK6")
    assert np.linalg.norm(hip - knee) == pytest.approx(0.105)
    assert np.linalg.norm(knee - ankle_r) == pytest.approx(0.105)
    assert ankle_l[1] - ankle_r[1] == pytest.approx(0.078)
    sh_r, _ = _world_position(plant, model, zero, "RARM_LINK1")
    sh_l, _ = _world_position(plant, model, zero, "LARM_LINK1")
    elbow_r, _ = _world_position(plant, model, zero, "RARM_LINK4")
    assert sh_l[1] - sh_r[1] == pytest.approx(0.222)
    # Zero posture: the arm points forward, horizontally.
    assert elbow_r - sh_r == pytest.approx(np.array([0.111, 0.0, 0.0]))
    # Hips 35 mm behind the waist axis.
    waist, _ = _world_position(plant, model, zero, "WAIST_LINK")
    assert waist[0] - hip[0] == pytest.approx(0.035)


def test_sagittal_posture_reproduces_absolute_angles(robot):
    """The seated posture's shank, thigh and trunk make 27.5, -53.3, 11.5 degrees with the vertical."""
    plant, model = robot
    seated = posture("seated")
    ankle, context = _world_position(plant, model, seated, "RLEG_LINK6")
    knee = plant.GetBodyByName("RLEG_LINK4", model).EvalPoseInWorld(context).translation()
    hip = plant.GetBodyByName("RLEG_LINK3", model).EvalPoseInWorld(context).translation()
    R_trunk = plant.GetBodyByName("BODY_LINK", model).EvalPoseInWorld(context).rotation().matrix()

    def angle(a, b):  # of the segment a -> b from the vertical, positive forward (x = l sin q)
        d = b - a
        return math.degrees(math.atan2(d[0], d[2]))

    assert angle(ankle, knee) == pytest.approx(27.5, abs=1e-9)
    assert angle(knee, hip) == pytest.approx(-53.3, abs=1e-9)
    assert math.degrees(math.atan2(R_trunk[0, 2], R_trunk[2, 2])) == pytest.approx(11.5, abs=1e-9)


def test_standing_posture_com_is_over_the_soles(robot):
    """Knees bent 40 degrees, COM about 0.30 m high and within 5 mm of the sole's middle in x."""
    plant, model = robot
    standing = posture("standing")
    assert standing["RLEG_JOINT4"] == pytest.approx(math.radians(40))
    ankle, context = _world_position(plant, model, standing, "RLEG_LINK6")
    com = plant.CalcCenterOfMassPositionInWorld(context)
    sole_middle_x = ankle[0] + (0.068 - 0.040) / 2
    assert abs(com[0] - sole_middle_x) < 0.005
    assert abs(com[1]) < 0.001
    assert 0.28 < com[2] < 0.32


def test_soles_sit_on_the_floor(robot):
    plant, model = robot
    for name in ("standing", "seated", "zero"):
        _, context = _world_position(plant, model, posture(name), "WAIST_LINK")
        for sole in ("RLEG_SOLE", "LLEG_SOLE"):
            X = plant.GetFrameByName(sole, model).CalcPoseInWorld(context)
            assert X.translation()[2] == pytest.approx(0.0, abs=1e-12)
            assert np.allclose(X.rotation().matrix(), np.eye(3))


def test_committed_urdfs_are_what_the_generator_writes():
    for contact, filename in URDF_FILES.items():
        assert (MODELS_DIR / filename).read_text() == hoap3_urdf_text(contact), (
            f"models/{filename} is stale: run `hoap-drake model`")


def test_posture_vector_in_actuator_order(robot):
    plant, model = robot
    standing = posture("standing")
    q = posture_vector(plant, model, standing)
    context = plant.CreateDefaultContext()
    set_posture(plant, context, model, standing)
    for a, value in zip(plant.GetJointActuatorIndices(model), q):
        assert plant.get_joint_actuator(a).joint().get_angle(context) == value


def test_every_posture_is_inside_the_limits():
    for spec in JOINTS:
        for name in ("zero", "standing", "seated"):
            value = posture(name)[spec.name]
            assert spec.lower <= value <= spec.upper, (name, spec.name)


def test_bad_postures_are_reported_by_joint():
    with pytest.raises(ModelError, match="unknown joint 'RLEG_JOINT7'"):
        complete_posture({"RLEG_JOINT7": 0.1})
    with pytest.raises(ModelError, match=r"RLEG_JOINT4 angle -10.00 deg is outside its limits \[0.0, 129.0\]"):
        complete_posture({"RLEG_JOINT4": math.radians(-10)})
    with pytest.raises(ModelError, match="BODY_JOINT1 angle is nan"):
        complete_posture({"BODY_JOINT1": float("nan")})
    with pytest.raises(ModelError, match="unknown posture 'crouch'"):
        posture("crouch")
    with pytest.raises(ModelError, match="foot_contact 'mesh'"):
        AddHoap3(MultibodyPlant(0.001), foot_contact="mesh")
    # A hyperextended knee is outside the knee's limits.
    with pytest.raises(ModelError, match="RLEG_JOINT4"):
        complete_posture(sagittal_posture(-0.1, 0.1, 0.0))
