"""The DCM stabiliser's law (hoap_drake/walking/stabiliser.py) on the linear inverted pendulum,
where its behaviour has a closed form, and its clamp to the support polygon."""

import math

import numpy as np
import pytest

from hoap_drake.errors import ConfigError
from hoap_drake.walking.stabiliser import (
    GRAVITY,
    DcmStabiliser,
    StabiliserConfig,
    clamp_to_halfplanes,
    dcm_feedback,
    shifted_plan,
    step_shift,
)
from hoap_drake.walking.footstep_plans import straight_plan
from hoap_drake.walking.footsteps import GaitConfig
from hoap_drake.walking.support import polygon_halfplanes, support_halfplanes

ZC = 0.3
OMEGA = math.sqrt(GRAVITY / ZC)
#: A 10 x 6 cm support rectangle centred on the origin.
SQUARE = polygon_halfplanes(np.array([[-0.05, -0.03], [0.05, -0.03], [0.05, 0.03],
                                      [-0.05, 0.03]]))


def test_clamp_keeps_inside_points_and_stops_at_the_edge():
    p0 = np.zeros(2)
    assert np.allclose(clamp_to_halfplanes(p0, np.array([0.01, 0.02]), SQUARE), [0.01, 0.02])
    assert np.allclose(clamp_to_halfplanes(p0, np.array([0.0, 0.09]), SQUARE), [0.0, 0.03])
    assert np.allclose(clamp_to_halfplanes(p0, np.array([0.10, 0.03]), SQUARE), [0.05, 0.015])
    outside = np.array([0.2, 0.0])
    assert np.allclose(clamp_to_halfplanes(outside, np.zeros(2), SQUARE), outside)


def _lipm_with_feedback(v0, k, steps=400, T=0.001):
    """A LIPM whose ZMP is the stabiliser's p_d (reference: standing still at the origin),
    from the origin with velocity v0; returns times and DCM errors."""
    x, v = np.zeros(2), np.asarray(v0, float)
    t, errors = [], []
    for i in range(steps):
        p_d, _, e_xi = dcm_feedback(x, v, np.zeros(2), np.zeros(2), np.zeros(2), OMEGA, k,
                                    SQUARE)
        t.append(i * T)
        errors.append(e_xi)
        a = OMEGA ** 2 * (x - p_d)
        x, v = x + v * T + 0.5 * a * T * T, v + a * T
    return np.array(t), np.array(errors)


def test_dcm_error_decays_at_the_gain_rate_on_the_lipm():
    k = 4.0
    t, e = _lipm_with_feedback([0.0, 0.02], k)
    # xi' = omega (xi - p_d) with p_d = (1 + k / omega) xi: e(t) = e0 exp(-k t), exactly in
    # continuous time (the Euler steps of 1 ms add < 1 %).
    expected = e[0, 1] * np.exp(-k * t)
    assert np.allclose(e[:, 1], expected, rtol=0.02, atol=1e-6)
    assert e[0, 1] == pytest.approx(0.02 / OMEGA)


def test_a_push_beyond_the_support_is_not_recovered_by_the_zmp_alone():
    # The capture point beyond the edge (0.03 m): the ZMP saturates there and the DCM diverges,
    # as the LIPM says: v0 > omega * 0.03 = 0.17 m/s cannot be stopped without a step.
    _, e_small = _lipm_with_feedback([0.0, 0.9 * OMEGA * 0.03], 4.0)
    t, e_big = _lipm_with_feedback([0.0, 1.1 * OMEGA * 0.03], 4.0)
    assert abs(e_small[-1, 1]) < abs(e_small[0, 1])
    # With the ZMP held at the edge, xi - edge = (xi0 - edge) exp(omega t).
    assert e_big[-1, 1] - 0.03 == pytest.approx((e_big[0, 1] - 0.03) * np.exp(OMEGA * t[-1]),
                                                rel=0.03)




def test_step_shift_follows_the_capture_point_within_its_bounds():
    cfg = StabiliserConfig()
    # 5 mm of DCM error 0.2 s before touch-down: the LIPM's miss at touch-down.
    e = np.array([0.0, 0.005])
    shift = step_shift(e, OMEGA, 0.2, "L", [1.0, 0.0], cfg)
    assert shift == pytest.approx([0.0, 0.005 * math.exp(OMEGA * 0.2)])
    # Outwards up to max_step_shift, inwards (the left foot towards the right) max_inward_shift.
    assert step_shift([0.0, 0.5], OMEGA, 0.2, "L", [1.0, 0.0], cfg)[1] == pytest.approx(0.05)
    assert step_shift([0.0, -0.5], OMEGA, 0.2, "L", [1.0, 0.0], cfg)[1] == pytest.approx(-0.01)
    assert step_shift([0.0, -0.5], OMEGA, 0.2, "R", [1.0, 0.0], cfg)[1] == pytest.approx(-0.05)
    # Along a heading of 90 degrees, "forward" is +y.
    assert step_shift([0.0, 0.5], OMEGA, 0.2, "L", [0.0, 1.0], cfg) == pytest.approx([0.0, 0.04])


def test_shifted_plan_moves_footsteps_only():
    plan = straight_plan(4, GaitConfig())
    shifts = np.zeros((len(plan.steps), 2))
    shifts[3:] = [0.01, 0.02]
    moved = shifted_plan(plan, shifts)
    for a, b, d in zip(plan.steps, moved.steps, shifts):
        assert (b.x - a.x, b.y - a.y, b.yaw, b.side) == pytest.approx((d[0], d[1], a.yaw, a.side))


def test_stabiliser_system_ports_and_config_errors():
    plan = straight_plan(4, GaitConfig())
    support = support_halfplanes(plan, 0.005)
    system = DcmStabiliser(plan, support, 0.005, ZC, StabiliserConfig(enabled=True))
    names = [system.get_output_port(i).get_name() for i in range(system.num_output_ports())]
    assert names == ["com_state", "zmp_desired", "dcm_error", "com_offset", "footstep_shifts"]
    assert system.GetOutputPort("footstep_shifts").size() == 2 * len(plan.steps)
    with pytest.raises(ConfigError, match=r"stabiliser\.dcm_gain"):
        StabiliserConfig(dcm_gain=-1.0).validate()
    with pytest.raises(ConfigError, match=r"stabiliser\.latency_samples"):
        StabiliserConfig(latency_samples=1.5).validate()
