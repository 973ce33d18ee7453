"""The stand-up programs: postures, limits, constraints, imitation and innovation."""

import math

import numpy as np
import pytest

from hoap_drake.errors import ConfigError, ModelError
from hoap_drake.learning.standup.problems import (
    RobotStandup,
    StandupEvaluator,
    check_posture,
    imitation_program,
    innovation_program,
    kl_program,
    combined_program,
    robot_joint_limits,
    sagittal_angles_of_posture,
)
from hoap_drake.learning.standup.rtpm import transition_matrix
from hoap_drake.optim import DeOptions, InfeasibleProgramError, evaluate_population, solve_de
from hoap_drake.optim.de import program_bounds
from hoap_drake.robot.hoap3 import complete_posture, posture, sagittal_posture
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM, TriplePendulumParams


def _template_matrix():
    # A stand-in human RTPM: rewards drifting upwards.
    rng = np.random.default_rng(0)
    profiles = [np.clip(np.linspace(0.3, 0.9, 300) + 0.02 * rng.standard_normal(300), 0, 1)
                for _ in range(5)]
    return transition_matrix(profiles)


def test_postures_round_trip_with_sagittal_posture():
    for name in ("seated", "standing"):
        q = sagittal_angles_of_posture(name)
        full = posture(name)
        for joint, value in sagittal_posture(*q).items():
            assert full[joint] == pytest.approx(value)
    np.testing.assert_allclose(np.degrees(sagittal_angles_of_posture("seated")), [27.5, -53.3, 11.5])


def test_a_via_point_outside_a_limit_names_the_joint():
    with pytest.raises(ModelError, match=r"knee \(RLEG_JOINT4\) = -10.00 deg is outside"):
        check_posture(np.radians([-20.0, -10.0, 10.0]), "via point")
    with pytest.raises(ModelError, match=r"waist \(BODY_JOINT1\)"):
        check_posture(np.radians([20.0, -20.0, -5.0]), "via point")
    with pytest.raises(ModelError, match="imitation via point"):
        innovation_program(StandupEvaluator(), np.radians([20.0, -20.0, 95.0]), np.zeros(301))
    with pytest.raises(ModelError, match="standing posture"):
        RobotStandup(q_standing=(0.0, 0.0, math.radians(-3.0)))


def test_program_structure_and_bounds():
    ev = StandupEvaluator()
    prog, x = imitation_program(ev, _template_matrix())
    names = [b.evaluator().get_description() for b in prog.GetAllConstraints()]
    for expected in ("ZMP inside the sole after seat-off", "|torque| <= 9 N m after seat-off",
                     "joint limits along the motion", "via point knee limit"):
        assert expected in names
    lo, hi = program_bounds(prog)
    A, jlo, jhi = robot_joint_limits()
    assert lo[1] >= jlo[1] and hi[1] <= jhi[1] and lo[2] >= jlo[3] and hi[2] <= jhi[3]
    for build in (lambda: kl_program(ev, np.linspace(0, 3, 50), np.linspace(0.3, 0.9, 50)),
                  lambda: combined_program(ev, _template_matrix(), rho=0.3)):
        p, _ = build()
        assert len(p.GetAllCosts()) == 1


def test_constraint_values_follow_the_simulation():
    ev = StandupEvaluator()
    prog, _ = imitation_program(ev, _template_matrix())
    Q = np.radians([[20.0, -43.0, 17.0], [55.0, -80.0, 40.0]])
    _, viol = evaluate_population(prog, Q)
    out = ev.evaluate(Q)
    k0 = ev.k0
    assert ev.t[k0] == pytest.approx(ev.robot.constraint_start)
    expected = np.maximum(np.abs(out["tau"][:, k0:]).max(axis=1) - 9.0, 0).max(axis=1)
    np.testing.assert_allclose(viol["|torque| <= 9 N m after seat-off"], expected)
    assert viol["ZMP inside the sole after seat-off"][1] > 0  # a via point that falls forward


def test_imitation_then_innovation_small_budget():
    ev = StandupEvaluator()
    prog, _ = imitation_program(ev, _template_matrix())
    res = solve_de(prog, DeOptions(seed=0, population_size=12, max_generations=8))
    assert res.feasible
    r_im = ev.evaluate(res.x)["r"][0]
    prog2, _ = innovation_program(ev, res.x, r_im)
    res2 = solve_de(prog2, DeOptions(seed=0, population_size=12, max_generations=5,
                                     x0=np.zeros(3)))
    # Delta q = 0 (the imitation, feasible) is in the population: DE can only improve on it.
    assert res2.feasible and res2.cost <= r_im.size + 1e-9
    out = ev.evaluate(res.x + res2.x)
    # The commanded spline is a valid HOAP-3 posture at every sample.
    for q in out["q_des"][0][::25]:
        complete_posture(sagittal_posture(*q))


def test_no_feasible_stand_up_names_the_torque_limit():
    ev = StandupEvaluator(RobotStandup(torque_limit=1.0))
    prog, _ = imitation_program(ev, _template_matrix())
    with pytest.raises(InfeasibleProgramError, match=r"binding constraint is '\|torque\| <= 1 N m"):
        solve_de(prog, DeOptions(seed=0, population_size=8, max_generations=3,
                                 description="imitation"))


def test_bad_problem_settings():
    with pytest.raises(ConfigError, match="rho"):
        combined_program(StandupEvaluator(), _template_matrix(), rho=1.0)
    with pytest.raises(ConfigError, match="constraint_start"):
        RobotStandup(constraint_start=10.0)
    with pytest.raises(ConfigError, match="r_imitation"):
        innovation_program(StandupEvaluator(), sagittal_angles_of_posture("standing"), np.zeros(5))


#: A second HOAP-3-sized 3-link model: the one identified on the simulated HOAP-3 (seed 0,
#: `scenarios.stand_up.identify_simulated_hoap3`), rounded; here only a different model.
SIMULATED_LIKE = TriplePendulumParams(lengths=(0.0853, 0.2786, 0.3549),
                                      masses=(9.373, 1.355, 2.727))


def test_robust_constraints_are_the_worst_case_over_both_models():
    """Eq. 3.15 on two models at once: each constraint value is the worst of the two; the motion
    (and so the reward, the cost's input) is the first model's alone."""
    Q = np.radians([[20.0, -43.0, 17.0], [38.4, -35.6, 29.8], [1.3, -21.4, 20.4]])
    a = StandupEvaluator(RobotStandup(params=SIMULATED_LIKE)).evaluate(Q)
    b = StandupEvaluator(RobotStandup()).evaluate(Q)
    ab = StandupEvaluator(RobotStandup(params=SIMULATED_LIKE,
                                       constraint_models=(HOAP3_TRIPLE_PENDULUM,))).evaluate(Q)
    for key in ("zmp_min", "joint_min"):
        np.testing.assert_array_equal(ab[key], np.minimum(a[key], b[key]))
    for key in ("zmp_max", "tau_max", "joint_max"):
        np.testing.assert_array_equal(ab[key], np.maximum(a[key], b[key]))
    for key in ("q", "zmp", "tau", "r"):
        np.testing.assert_array_equal(ab[key], a[key])
    # The simulated-model imitation that tips the contact-simulated HOAP-3 forwards: inside the
    # sole on its own model, far past the toe on table 3.1's; the robust program rejects it.
    assert a["zmp_max"][1] < 0.068 < b["zmp_max"][1] == ab["zmp_max"][1]
    prog, _ = imitation_program(StandupEvaluator(RobotStandup(
        params=SIMULATED_LIKE, constraint_models=(HOAP3_TRIPLE_PENDULUM,))), _template_matrix())
    _, viol = evaluate_population(prog, Q[1:2])
    assert viol["ZMP inside the sole after seat-off"][0] > 0.05


def test_robust_imitation_and_innovation_hold_on_both_models():
    """Algorithms 2 and 3 with the robust constraints: the solutions' simulated motions keep
    the ZMP in the sole and |tau| <= 9 N m after seat-off on table 3.1's model and on the
    second one, and the innovation's mean reward is not below the imitation's."""
    robot = RobotStandup(params=SIMULATED_LIKE, constraint_models=(HOAP3_TRIPLE_PENDULUM,))
    ev = StandupEvaluator(robot)
    prog, _ = imitation_program(ev, _template_matrix())
    res = solve_de(prog, DeOptions(seed=0, population_size=12, max_generations=8))
    r_im = ev.evaluate(res.x)["r"][0]
    prog2, _ = innovation_program(ev, res.x, r_im)
    res2 = solve_de(prog2, DeOptions(seed=0, population_size=12, max_generations=5,
                                     x0=np.zeros(3)))
    assert res.feasible and res2.feasible
    for q_via in (res.x, res.x + res2.x):
        for params in (HOAP3_TRIPLE_PENDULUM, SIMULATED_LIKE):
            alone = StandupEvaluator(RobotStandup(params=params))
            out = alone.evaluate(q_via)
            lo, hi = alone.robot.zmp_range
            assert lo <= out["zmp_min"][0] and out["zmp_max"][0] <= hi
            assert np.all(out["tau_max"][0] <= alone.robot.torque_limit)
    assert ev.evaluate(res.x + res2.x)["r"][0].mean() >= r_im.mean() - 1e-12


def test_zmp_margin_shrinks_the_constraint_not_the_reward():
    robot = RobotStandup(zmp_margin=0.01)
    assert robot.zmp_bounds == pytest.approx((-0.030, 0.058))
    assert robot.reward_spec() == RobotStandup().reward_spec()
    Q = np.radians([[20.0, -43.0, 17.0], [14.04, -41.41, 40.27]])
    out = StandupEvaluator(robot).evaluate(Q)
    _, viol = evaluate_population(imitation_program(StandupEvaluator(robot),
                                                    _template_matrix())[0], Q)
    expected = np.maximum(np.maximum(-0.030 - out["zmp_min"], out["zmp_max"] - 0.058), 0.0)
    np.testing.assert_allclose(viol["ZMP inside the sole after seat-off"], expected)
    # The table 3.1 imitation of seed 0 reaches 60.6 mm: inside the sole, not inside the margin.
    assert 0.058 < out["zmp_max"][1] < 0.068 and expected[1] > 0


def test_bad_robust_settings():
    with pytest.raises(ConfigError, match=r"zmp_margin = 0.06 m: expected 0 <= margin < half"):
        RobotStandup(zmp_margin=0.06)
    with pytest.raises(ConfigError, match="zmp_margin"):
        RobotStandup(zmp_margin=-0.001)
    with pytest.raises(ConfigError, match=r"constraint_models\[0\]: expected TriplePendulumParams"):
        RobotStandup(constraint_models=((0.1, 0.2, 0.3),))
