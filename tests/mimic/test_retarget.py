"""Retargeting (hoap_drake.mimic.retarget): tags on HOAP-3, scaling, contacts, both retargeters."""

import numpy as np
import pytest

from hoap_drake.errors import SimulationError
from hoap_drake.mimic.clip import DATA_DIR, TAG_NAMES, read_clip, read_skeleton, tag_positions
from hoap_drake.mimic.retarget import (
    Hoap3Tags, PseudoInverseRetargeter, QpRetargeter, flights, foot_contacts, scale_tags,
    trunk_frames)
from hoap_drake.robot import urdf
from hoap_drake.robot.hoap3 import GRASP_POINT_H

I = {n: k for k, n in enumerate(TAG_NAMES)}


@pytest.fixture(scope="module")
def tags():
    return Hoap3Tags()


def _arm_motion(tags, n=90, dt=1 / 60):
    """A reachable motion: the standing robot swinging both arms (joint space), its tags."""
    t = np.arange(n) * dt
    q = np.repeat(tags.q_standing[None], n, axis=0)
    for name, amp in (("RARM_JOINT1", 0.6), ("LARM_JOINT1", -0.5), ("RARM_JOINT4", -0.5),
                      ("LARM_JOINT2", 0.4)):
        k = tags.joint_names.index(name)
        q[:, tags.q_index[k]] += amp * np.sin(np.pi * t / t[-1])
    return t, q, np.array([tags.positions(x) for x in q])


def test_tags_sit_on_the_model(tags):
    # HOAP-3's segments (robot/urdf.py): upper arm 111 mm, elbow to grasp point 171 + 45 mm,
    # thigh and shank 105 mm, hips 2 x 39 mm apart.
    assert tags.lengths[("r_shoulder", "r_elbow")] == pytest.approx(urdf.UPPER_ARM, abs=1e-9)
    assert tags.lengths[("l_elbow", "l_hand")] == pytest.approx(urdf.FOREARM + GRASP_POINT_H[0],
                                                                abs=1e-9)
    assert tags.leg_length == pytest.approx(urdf.THIGH + urdf.SHANK, abs=1e-9)
    assert tags.hip_width == pytest.approx(2 * urdf.HIP_OFFSET[1], abs=1e-9)
    # Standing: the ankles 40 mm above the floor, the shoulders above the hips.
    p = tags.p_standing
    assert p[[I["r_foot"], I["l_foot"]], 2] == pytest.approx([urdf.ANKLE_TO_SOLE] * 2, abs=1e-6)
    assert p[I["r_shoulder"], 2] > p[I["r_hip"], 2] + 0.15
    # The Jacobians agree with finite differences of the positions along a joint velocity.
    q = tags.q_standing.copy()
    J = tags.jacobians(q)
    v = np.zeros(J.shape[2])
    v[tags.v_index[tags.joint_names.index("RARM_JOINT1")]] = 1.0
    h = 1e-6
    q2 = q.copy()
    q2[tags.q_index[tags.joint_names.index("RARM_JOINT1")]] += h
    fd = (tags.positions(q2) - tags.positions(q)) / h
    assert np.allclose(J @ v, fd, atol=1e-5)


def test_scaling_keeps_directions_with_the_robots_lengths(tags):
    s = read_skeleton()
    P = tag_positions(read_clip(DATA_DIR / "humanoid3d_dance_b.txt"), s)
    R_P = trunk_frames(P)[1]
    yaw0 = np.arctan2(R_P[0, 1, 0], R_P[0, 0, 0])
    R = scale_tags(P, tags, start_yaw=yaw0)  # the human's heading kept: no rotation
    for a, b in (("r_shoulder", "r_elbow"), ("l_elbow", "l_hand"), ("r_hip", "r_knee"),
                 ("l_knee", "l_foot")):
        d_r = R[:, I[b]] - R[:, I[a]]
        d_h = P[:, I[b]] - P[:, I[a]]
        assert np.allclose(np.linalg.norm(d_r, axis=1), tags.lengths[(a, b)])
        cos = np.sum(d_r * d_h, axis=1) / np.linalg.norm(d_r, axis=1) / np.linalg.norm(d_h, axis=1)
        assert np.all(cos > 1 - 1e-9)
    # The pelvis travels the human's travel times the leg ratio (0.21 / 0.83 m).
    hips_h = 0.5 * (P[:, I["r_hip"]] + P[:, I["l_hip"]])
    hips_r = 0.5 * (R[:, I["r_hip"]] + R[:, I["l_hip"]])
    ratio = tags.leg_length / (1.686184 / 4 + 1.63948 / 4)
    assert np.allclose(hips_r - hips_r[0], ratio * (hips_h - hips_h[0]), atol=1e-9)


def test_contacts_of_the_walk_alternate_and_the_dance_has_a_jump():
    s = read_skeleton()
    c = read_clip(DATA_DIR / "humanoid3d_walk.txt")
    P = tag_positions(c, s)
    on = foot_contacts(c.t, P[:, [I["r_foot"], I["l_foot"]]])
    assert flights(c.t, on) == []
    assert 0.3 < on[:, 0].mean() < 0.8 and 0.3 < on[:, 1].mean() < 0.8
    # A walk has single-support phases of each foot.
    assert (on[:, 0] & ~on[:, 1]).any() and (on[:, 1] & ~on[:, 0]).any()
    c = read_clip(DATA_DIR / "humanoid3d_dance_b.txt")
    P = tag_positions(c, s)
    air = flights(c.t, foot_contacts(c.t, P[:, [I["r_foot"], I["l_foot"]]]))
    assert air, "dance B leaps"
    a, b = max(air, key=lambda r: r[1] - r[0])
    k = (c.t >= a) & (c.t <= b)
    # In the flight the pelvis is higher than it starts (a jump, not a tracking artefact).
    hips = 0.5 * (P[:, I["r_hip"], 2] + P[:, I["l_hip"], 2])
    assert hips[k].max() > hips[0] + 0.1


def test_pseudo_inverse_tracks_a_reachable_motion_within_the_limits(tags):
    t, q_true, P = _arm_motion(tags)
    r = PseudoInverseRetargeter(tags).run(t, P, np.gradient(P, t, axis=0))
    e = np.linalg.norm(r.p_robot - P, axis=-1)
    # The waist stays at its standing angle (the shoulders too); the elbows are left to the
    # null space (eq. 2.78), the hands tracked.
    assert e[:, [I["r_shoulder"], I["l_shoulder"]]].max() < 1e-6
    assert e[:, [I["r_hand"], I["l_hand"]]].max() < 0.005
    assert e[:, [I["r_hand"], I["l_hand"]]].mean() < 0.002
    assert np.median(r.solve_time) < 0.05  # a sanity bound, not the benchmark
    arm = [k for k, n in enumerate(tags.joint_names) if "ARM_JOINT" in n]
    assert np.all(r.joint_angles[:, arm] >= tags.position_lower[arm] - 1e-9)
    assert np.all(r.joint_angles[:, arm] <= tags.position_upper[arm] + 1e-9)
    rates = np.abs(np.diff(r.joint_angles[:, arm], axis=0)) / np.diff(t)[:, None]
    assert np.all(rates <= tags.velocity_limit[arm] + 1e-9)


def test_qp_keeps_feet_com_and_limits_while_tracking(tags):
    t, q_true, P = _arm_motion(tags)
    qp = QpRetargeter(tags)
    r = qp.run(t, P, np.ones((t.size, 2), dtype=bool))
    e = np.linalg.norm(r.p_robot - P, axis=-1)
    assert e.mean() < 0.01
    plant, ctx = tags.plant, tags.plant.CreateDefaultContext()
    feet0 = None
    for q in r.q:
        plant.SetPositions(ctx, q)
        feet = np.r_[[plant.GetBodyByName(f"{s}LEG_LINK6").EvalPoseInWorld(ctx).translation()
                      for s in "RL"]]
        feet0 = feet if feet0 is None else feet0
        assert np.allclose(feet, feet0, atol=2e-3)
        com = plant.CalcCenterOfMassPositionInWorld(ctx)[:2]
        n, b = qp._support(q, ["R", "L"])
        assert np.all(n @ com <= b + qp.com_margin + 1e-6)  # inside the soles' hull
    qj = r.joint_angles
    assert np.all(qj >= tags.position_lower - 1e-6) and np.all(qj <= tags.position_upper + 1e-6)
    rates = np.abs(np.diff(qj, axis=0)) / np.diff(t)[:, None]
    assert np.all(rates <= tags.velocity_limit * (1 + 1e-3) + 1e-6)
    with pytest.raises(SimulationError, match=r"no foot on the floor at t = 0.500 s"):
        c = np.ones((t.size, 2), dtype=bool)
        c[30:40] = False
        qp.run(t, P, c)
