"""Inverse / forward dynamics of the full HOAP-3 (thesis 2.1): RNEA, CRBA, ABA.

Independent references: the analytic trajectory's own accelerations (the round trip
ID -> FD), the work-energy theorem d(T + V)/dt = v . tau (kinetic and potential energy from
Drake, differentiated numerically in time), the robot's weight (8.80 kg) carried by the base in
a static posture, and a welded-base plant against the floating one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces

from hoap_drake.errors import DataError, ModelError
from hoap_drake.robot.dynamics import (
    MakeHoap3DynamicsPlant,
    compare_forward_dynamics,
    forward_dynamics_aba,
    forward_dynamics_crba,
    inverse_dynamics,
    plot_forward_dynamics_comparison,
)
from hoap_drake.robot.hoap3 import AddHoap3, actuated_joints, posture, standing_base_pose


@pytest.fixture(scope="module")
def floating():
    return MakeHoap3DynamicsPlant()


@pytest.fixture(scope="module")
def welded():
    return MakeHoap3DynamicsPlant(weld_base=True)


def joint_trajectory(plant, model, t, seed=1):
    """Sinusoids about the standing posture: q, qd, qdd for the 28 joints, (N, 28) each."""
    rng = np.random.default_rng(seed)
    names = [j.name() for j in actuated_joints(plant, model)]
    stand = posture("standing")
    q0 = np.array([stand[n] for n in names])
    amp = rng.uniform(0.05, 0.15, q0.size)
    w = 2 * math.pi * rng.uniform(0.5, 1.5, q0.size)
    phi = rng.uniform(0, 2 * math.pi, q0.size)
    arg = np.outer(t, w) + phi
    return (q0 + amp * np.sin(arg), amp * w * np.cos(arg), -amp * w**2 * np.sin(arg))


def base_trajectory(t):
    """A floating-base motion with analytic velocities: rotation about a fixed axis, sway."""
    u = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    th = 0.2 * np.sin(2.0 * t + 0.3)
    thd = 0.4 * np.cos(2.0 * t + 0.3)
    thdd = -0.8 * np.sin(2.0 * t + 0.3)
    c = np.array([0.02, -0.01, 0.015])
    w = np.array([3.0, 5.0, 4.0])
    p = np.array([0.01, 0.0, 0.30]) + c * np.sin(np.outer(t, w))
    pd = c * w * np.cos(np.outer(t, w))
    pdd = -c * w**2 * np.sin(np.outer(t, w))
    quat = np.array([RotationMatrix(AngleAxis(a, u)).ToQuaternion().wxyz() for a in th])
    return quat, p, np.outer(thd, u), pd, np.outer(thdd, u), pdd


def floating_trajectory(plant, model, t):
    """Plant-wide q (N, 35), v (N, 34), vdot (N, 34) of an analytic floating-base motion."""
    qj, vj, aj = joint_trajectory(plant, model, t)
    quat, p, w, pd, alpha, pdd = base_trajectory(t)
    N = len(t)
    q = np.empty((N, plant.num_positions()))
    v = np.empty((N, plant.num_velocities()))
    a = np.empty((N, plant.num_velocities()))
    joints = actuated_joints(plant, model)
    for k in range(N):
        q[k, :7] = np.concatenate([quat[k], p[k]])
        v[k, :6] = np.concatenate([w[k], pd[k]])
        a[k, :6] = np.concatenate([alpha[k], pdd[k]])
        for i, j in enumerate(joints):
            q[k, j.position_start()] = qj[k, i]
            v[k, j.velocity_start()] = vj[k, i]
            a[k, j.velocity_start()] = aj[k, i]
    return q, v, a


def welded_trajectory(plant, model, t):
    qj, vj, aj = joint_trajectory(plant, model, t)
    nq = plant.num_positions()
    q, v, a = (np.empty((len(t), nq)) for _ in range(3))
    for i, j in enumerate(actuated_joints(plant, model)):
        q[:, j.position_start()] = qj[:, i]
        v[:, j.velocity_start()] = vj[:, i]
        a[:, j.velocity_start()] = aj[:, i]
    return q, v, a


def test_round_trip_floating_base(floating, tmp_path):
    plant, model = floating
    t = np.linspace(0.0, 2.0, 41)
    q, v, vdot = floating_trajectory(plant, model, t)
    tau = inverse_dynamics(plant, None, t, q, v, vdot)
    assert tau.shape == (41, 34)
    # The base must be pushed and twisted to follow that motion: nonzero base wrench.
    assert np.abs(tau[:, 3:6]).max() > 50.0
    result = compare_forward_dynamics(plant, q, v, tau, t=t, vdot_reference=vdot)
    scale = max(1.0, np.abs(vdot).max())
    assert result["max_abs_error_crba"] <= 1e-8 * scale
    assert result["max_abs_error_aba"] <= 1e-8 * scale
    assert result["max_rel_diff"] <= 1e-9
    out = plot_forward_dynamics_comparison(result, tmp_path / "plots" / "fig_2_20.png")
    assert out.is_file() and out.stat().st_size > 10_000
    assert sorted(p.name for p in out.parent.iterdir()) == ["fig_2_20.png"]  # no temp files left


def test_round_trip_welded_base_model_instance(welded):
    plant, model = welded
    t = np.linspace(0.0, 1.0, 21)
    q, v, vdot = welded_trajectory(plant, model, t)
    tau = inverse_dynamics(plant, model, t, q, v, vdot)
    ctx = plant.CreateDefaultContext()
    for k in range(len(t)):
        plant.SetPositions(ctx, q[k])
        plant.SetVelocities(ctx, v[k])
        a_crba = forward_dynamics_crba(plant, ctx, tau[k])
        a_aba = forward_dynamics_aba(plant, ctx, tau[k])
        assert np.abs(a_crba - vdot[k]).max() <= 1e-8 * max(1.0, np.abs(vdot[k]).max())
        assert np.abs(a_aba - vdot[k]).max() <= 1e-8 * max(1.0, np.abs(vdot[k]).max())
    # The peak joint torques of this gentle motion stay within the manual's peaks (4.5 N m).
    assert np.abs(tau).max() < 4.5


def test_crba_and_aba_agree_on_random_states(floating):
    plant, model = floating
    rng = np.random.default_rng(7)
    N = 25
    q = np.empty((N, plant.num_positions()))
    quat = rng.normal(size=(N, 4))
    q[:, :4] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    q[:, 4:7] = rng.uniform(-1, 1, (N, 3))
    q[:, 7:] = rng.uniform(-1.0, 1.0, (N, 28))
    v = rng.normal(size=(N, 34))
    tau = rng.normal(size=(N, 34))
    result = compare_forward_dynamics(plant, q, v, tau)
    assert result["max_rel_diff"] < 1e-9
    assert result["vdot_crba"].shape == (N, 34)
    assert result["velocity_names"][0].endswith("WAIST_LINK_wx")


def test_inverse_dynamics_obeys_work_energy_theorem(floating):
    """d(T + V)/dt = v . tau: power of the generalized forces (5-point stencil in time)."""
    plant, model = floating
    ctx = plant.CreateDefaultContext()
    h = 1e-3
    t0 = np.array([0.3, 0.9, 1.7])
    stencil = np.array([-2, -1, 1, 2]) * h
    weights = np.array([1, -8, 8, -1]) / (12 * h)
    for tk in t0:
        ts = tk + stencil
        q, v, _ = floating_trajectory(plant, model, ts)
        energy = []
        for k in range(4):
            plant.SetPositions(ctx, q[k])
            plant.SetVelocities(ctx, v[k])
            energy.append(plant.CalcKineticEnergy(ctx) + plant.CalcPotentialEnergy(ctx))
        dE = float(weights @ np.array(energy))
        q0, v0, a0 = floating_trajectory(plant, model, np.array([tk]))
        tau = inverse_dynamics(plant, None, [tk], q0, v0, a0)[0]
        power = float(v0[0] @ tau)
        assert abs(dE - power) <= 1e-8 * max(1.0, abs(power)), (tk, dE, power)


def test_static_base_wrench_is_the_weight(floating):
    plant, model = floating
    ctx = plant.CreateDefaultContext()
    angles = posture("standing")
    X_WB = standing_base_pose(plant, ctx, model, angles)
    plant.SetFreeBodyPose(ctx, plant.GetBodyByName("WAIST_LINK", model), X_WB)
    q = plant.GetPositions(ctx)[None, :]
    zeros = np.zeros((1, 34))
    tau = inverse_dynamics(plant, None, [0.0], q, zeros, zeros)[0]
    mass = plant.CalcTotalMass(ctx)
    assert mass == pytest.approx(8.8024, abs=1e-9)
    np.testing.assert_allclose(tau[3:6], [0, 0, mass * 9.81], atol=1e-12)
    # The base moment about its origin is the weight's: (p_Com - p_Bo) x (M g up).
    p_com = plant.CalcCenterOfMassPositionInWorld(ctx)
    np.testing.assert_allclose(tau[0:3], np.cross(p_com - X_WB.translation(),
                                                  [0, 0, mass * 9.81]), atol=1e-12)


def test_model_instance_in_a_shared_plant_and_external_forces(floating):
    """The robot's ID is the same when another robot shares the plant; external forces subtract."""
    plant1, model1 = floating
    plant2 = MultibodyPlant(0.0)
    AddHoap3(plant2)
    other = AddHoap3(plant2, name="hoap3_b")
    plant2.Finalize()
    t = np.linspace(0, 0.5, 6)
    q, v, vdot = floating_trajectory(plant1, model1, t)
    tau1 = inverse_dynamics(plant1, None, t, q, v, vdot)
    tau2 = inverse_dynamics(plant2, other, t, q, v, vdot)
    np.testing.assert_allclose(tau2, tau1, atol=1e-12)
    ext = np.random.default_rng(3).normal(size=tau1.shape)
    np.testing.assert_allclose(inverse_dynamics(plant1, None, t, q, v, vdot, external=ext),
                               tau1 - ext, atol=1e-12)
    forces = []
    for k in range(len(t)):
        f = MultibodyForces(plant1)
        f.mutable_generalized_forces()[:] = ext[k]
        forces.append(f)
    np.testing.assert_allclose(inverse_dynamics(plant1, None, t, q, v, vdot, external=forces),
                               tau1 - ext, atol=1e-12)


# ----------------------------------------------------------------------------------- bad input

def _sample(plant, model):
    t = np.array([0.0, 0.1])
    return (t, *floating_trajectory(plant, model, t))


@pytest.mark.parametrize("mutate, match", [
    (lambda t, q, v, a: (t, q[:, :-1], v, a), r"q has shape \(2, 34\)"),
    (lambda t, q, v, a: (t, q, v[:1], a), r"v has shape \(1, 34\)"),
    (lambda t, q, v, a: (t, q, v, a.ravel()), r"vdot has shape \(68,\)"),
    (lambda t, q, v, a: (t, q, v, np.where(np.eye(2, 34, 9) > 0, np.nan, a)),
     r"vdot\[0, 9\] is nan"),
    (lambda t, q, v, a: (t, np.where(np.eye(2, 35, 20) > 0, np.inf, q), v, a),
     r"q\[0, 20\] is inf"),
    (lambda t, q, v, a: (t[::-1].copy(), q, v, a), "t decreases at sample 1"),
    (lambda t, q, v, a: (np.array([0.0, np.nan]), q, v, a), r"t\[1\] is nan"),
    (lambda t, q, v, a: (t, np.hstack([2 * q[:, :4], q[:, 4:]]), v, a), "has norm 2"),
])
def test_inverse_dynamics_bad_input(floating, mutate, match):
    plant, model = floating
    args = mutate(*_sample(plant, model))
    with pytest.raises(DataError, match=match):
        inverse_dynamics(plant, None, *args)


def test_inverse_dynamics_bad_external_and_model(floating):
    plant, model = floating
    t, q, v, a = _sample(plant, model)
    with pytest.raises(DataError, match=r"external has shape \(2, 3\)"):
        inverse_dynamics(plant, None, t, q, v, a, external=np.zeros((2, 3)))
    with pytest.raises(DataError, match="external has 1 MultibodyForces for 2 samples"):
        inverse_dynamics(plant, None, t, q, v, a, external=[MultibodyForces(plant)])
    with pytest.raises(ModelError, match="model instance 9 is not in the plant"):
        inverse_dynamics(plant, type(model)(9), t, q, v, a)


def test_forward_dynamics_bad_input(floating):
    plant, model = floating
    ctx = plant.CreateDefaultContext()
    with pytest.raises(DataError, match=r"tau has shape \(33,\)"):
        forward_dynamics_crba(plant, ctx, np.zeros(33))
    with pytest.raises(DataError, match=r"tau\[4\] is nan"):
        forward_dynamics_aba(plant, ctx, np.where(np.arange(34) == 4, np.nan, 0.0))
    discrete, _ = MakeHoap3DynamicsPlant(time_step=1e-3)
    with pytest.raises(ModelError, match="needs a continuous plant"):
        forward_dynamics_aba(discrete, discrete.CreateDefaultContext(), np.zeros(34))
    fixed = plant.CreateDefaultContext()
    plant.get_desired_state_input_port(model).FixValue(fixed, np.zeros(56))
    with pytest.raises(ModelError, match="desired_state input of model hoap3"):
        forward_dynamics_aba(plant, fixed, np.zeros(34))
    t, q, v, a = _sample(plant, model)
    with pytest.raises(DataError, match=r"tau has shape \(2, 30\)"):
        compare_forward_dynamics(plant, q, v, np.zeros((2, 30)))
    unfinalized = MultibodyPlant(0.0)
    with pytest.raises(ModelError, match="not finalized"):
        forward_dynamics_crba(unfinalized, None, np.zeros(0))


def test_plot_bad_input(tmp_path):
    with pytest.raises(DataError, match="result has no 'vdot_aba'"):
        plot_forward_dynamics_comparison({"t": [], "vdot_crba": [], "velocity_names": []},
                                         tmp_path / "x.png")
