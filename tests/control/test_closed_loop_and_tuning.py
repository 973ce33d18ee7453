"""The tuner's vectorised loop against the same loop as a Drake diagram; Differential
Evolution with explicit seeds; the model-based starting design."""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LinearSystem, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.control import closed_loop as cl
from hoap_drake.control import tuning as tu
from hoap_drake.control.controllers import (
    ApproximationConfig,
    FopidGains,
    FractionalPidController,
    controller_state_space,
)
from hoap_drake.control.reference import reference_from_knots
from hoap_drake.control.scheduling import operating_points
from hoap_drake.errors import ModelError
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM

DT = 1e-3
APPROX = ApproximationConfig(method="oustaloup")
# The shipped stand-up's knots (deg), so these tests do not need the recording.
KNOTS = np.radians([[27.54, -53.32, 11.52], [32.35, -40.52, 27.13], [32.38, -28.6, 23.02],
                    [27.68, -17.6, -0.68]])


@pytest.fixture(scope="module")
def setup():
    ref = reference_from_knots([0.0, 0.5, 1.0, 1.5], KNOTS)
    points = operating_points(HOAP3_TRIPLE_PENDULUM, ref, (0.0, 0.5, 1.0, 1.5))
    return ref, points


def test_vectorised_loop_equals_the_drake_diagram(setup):
    ref, points = setup
    point = points[0]
    problem = tu.region_problem(point, ref, 0.0, 0.5, DT, "region 0")
    gains = tu.design_gains(point, 20.0, "fopid")
    batch = cl.controller_batch([gains], APPROX, DT)
    res = cl.simulate_linear_loop(problem.Ad, problem.Bd, batch, problem.reference,
                                  problem.x_init, problem.u_init, DT, keep_signals=True)
    # Drake: the linearisation as a continuous LinearSystem, the same controller (sampled
    # form, offset u_init), the reference held over each period.
    builder = DiagramBuilder()
    plant = builder.AddSystem(LinearSystem(point.A, point.B, np.eye(6), np.zeros((6, 3))))
    ctrl = builder.AddSystem(FractionalPidController(gains, APPROX, DT, u_offset=problem.u_init))
    K = problem.reference.shape[0]
    times = DT * np.arange(K + 1)
    values = np.vstack([problem.reference, problem.reference[-1:]]).T
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, values)))
    builder.Connect(source.get_output_port(), ctrl.GetInputPort("reference"))
    builder.Connect(plant.get_output_port(), ctrl.GetInputPort("state"))
    builder.Connect(ctrl.GetOutputPort("torque"), plant.get_input_port())
    log = LogVectorOutput(plant.get_output_port(), builder, DT)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=2.5e-4,
                                         use_error_control=False), simulator)
    plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()).SetContinuousState(
        problem.x_init)
    ctrl.SetHeldTorque(simulator.get_mutable_context(), problem.u_init)
    simulator.AdvanceTo((K - 1) * DT)
    q = log.FindLog(simulator.get_context()).data()[0::2].T
    e_drake = problem.reference[:q.shape[0]] - q
    e_numpy = res.errors[0, :q.shape[0]]
    scale = np.max(np.abs(e_numpy))
    assert scale > 1e-5
    np.testing.assert_allclose(e_drake, e_numpy, atol=1e-4 * scale)
    assert res.ise[0] == pytest.approx(np.sum(e_numpy ** 2) * DT, rel=1e-3)


def test_closed_loop_matrix_matches_the_full_realisation(setup):
    _, points = setup
    point = points[1]
    Ad, Bd = cl.discretize_plant(point.A, point.B, DT)
    gains = [tu.design_gains(point, w, "fopid") for w in (5.0, 20.0)]
    batch = cl.controller_batch(gains, APPROX, DT)
    rho = cl.spectral_radius(cl.closed_loop_matrices(Ad, Bd, batch))
    for g, r in zip(gains, rho):
        ss = controller_state_space(g, APPROX, DT)
        S = np.zeros((3, 6))
        S[[0, 1, 2], [0, 2, 4]] = 1.0
        M = np.block([[Ad - Bd @ ss.D @ S, Bd @ ss.C], [-ss.B @ S, ss.A]])
        assert r == pytest.approx(np.max(np.abs(np.linalg.eigvals(M))), rel=1e-9)


def test_design_places_a_triple_pole(setup):
    _, points = setup
    point = points[0]
    w = 10.0
    g = tu.design_gains(point, w, "pid")
    Aq, Hinv = point.A[1::2][:, 0::2], point.B[1::2]
    M = np.block([[np.zeros((3, 3)), np.eye(3), np.zeros((3, 3))],
                  [Aq - Hinv @ g.kp, -Hinv @ g.kd, -Hinv @ g.ki],
                  [np.eye(3), np.zeros((3, 3)), np.zeros((3, 3))]])
    np.testing.assert_allclose(np.linalg.eigvals(M).real, -w, rtol=1e-3)


def test_unstable_candidates_are_penalised(setup):
    ref, points = setup
    problem = tu.region_problem(points[0], ref, 0.0, 0.5, DT, "region 0",
                                HOAP3_TRIPLE_PENDULUM, 3)
    assert len(problem.stability_plants) == 3
    config = tu.TuningConfig()
    good = tu.encode(tu.design_gains(points[0], 20.0, "pid"), "pid")
    bad = -good  # negative feedback gains: the inverted pendulum falls
    fitness, ise, rho = tu.evaluate(problem, np.stack([good, bad], axis=1), "pid", APPROX, config)
    assert rho[0] < 1.0 <= rho[1]
    assert fitness[0] == ise[0] < 1.0
    assert fitness[1] >= 2e3


def test_de_is_deterministic_for_a_seed_and_improves_the_start(setup):
    ref, points = setup
    problem = tu.region_problem(points[0], ref, 0.0, 0.5, DT, "region 0")
    config = tu.TuningConfig(maxiter=3, popsize=1)
    a = tu.tune(problem, "fopid", APPROX, config, seed=7)
    b = tu.tune(problem, "fopid", APPROX, config, seed=7)
    np.testing.assert_array_equal(a.gains.kp, b.gains.kp)
    assert a.fitness == b.fitness
    assert a.fitness <= a.start_fitness * (1 + 1e-9)  # the start is in the population
    assert a.n_evaluations == 29 * 4  # population 1 x 29 parameters, initial + 3 generations
    assert a.spectral_radius < 1.0
    assert len(a.history) == 3
    assert 0.1 <= a.gains.lam <= 0.99 and 0.1 <= a.gains.mu <= 0.99
    c = tu.tune(problem, "pid", APPROX, config, seed=8)
    assert c.gains.is_integer_order


def test_tuning_bad_input(setup):
    ref, points = setup
    problem = tu.region_problem(points[0], ref, 0.0, 0.5, DT)
    with pytest.raises(ModelError, match="controller kind"):
        tu.tune(problem, "lqr", APPROX, tu.TuningConfig(maxiter=1, popsize=1), seed=0)
    with pytest.raises(ModelError, match="lam_range"):
        tu.TuningConfig(lam_range=[0.5, 1.5]).validate()
    with pytest.raises(ModelError, match="maxiter"):
        tu.TuningConfig(maxiter=0).validate()
    assert isinstance(FopidGains.pid(np.eye(3), np.eye(3), np.eye(3)), FopidGains)
