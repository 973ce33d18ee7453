"""Footstep plans, phases, ZMP reference, support half-planes and swing trajectories (thesis 2.3).

Independent checks where possible: the support polygons against `robot.contact.support_polygon`
(built from RigidTransforms of the foot frames), the swing velocities by finite differences,
the soles' separation by sampling points of one sole against the other's edges.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw

from hoap_drake.errors import DataError, ModelError
from hoap_drake.robot import urdf
from hoap_drake.robot.contact import polygon_margin, support_polygon
from hoap_drake.walking.footstep_plans import lateral_plan, plan_along_path, straight_plan
from hoap_drake.walking.footsteps import (
    Footstep,
    FootstepPlan,
    GaitConfig,
    leg_reach_step_length,
    sole_centre_S,
    validate_plan,
    wrap_angle,
)
from hoap_drake.walking.support import support_halfplanes, zmp_reference
from hoap_drake.walking.swing import foot_trajectories

T = 0.005
HALF_WIDTH = urdf.SOLE_WIDTH / 2  # 36.5 mm: the sole centre's distance to the long edges


@pytest.fixture(scope="module")
def gait():
    return GaitConfig()


@pytest.fixture(scope="module")
def plan12(gait):
    return straight_plan(12, gait)


def halfplane_margin(H, p):
    """Smallest b - a.p over the used rows (positive inside), per sample."""
    used = np.any(H[:, :, :2] != 0, axis=2)
    slack = H[:, :, 2] - np.einsum("kmi,ki->km", H[:, :, :2], p)
    return np.min(np.where(used, slack, np.inf), axis=1)


def soles_apart(a: Footstep, b: Footstep) -> bool:
    """No sampled point of sole a lies inside sole b (and vice versa)."""
    u, v = np.meshgrid(np.linspace(0, 1, 25), np.linspace(0, 1, 17))
    for p, q in ((a, b), (b, a)):
        c = p.corners()
        pts = c[0] + u.ravel()[:, None] * (c[1] - c[0]) + v.ravel()[:, None] * (c[3] - c[0])
        if any(polygon_margin(x, q.corners()) > 1e-9 for x in pts):
            return False
    return True


def gap(a: Footstep, b: Footstep) -> float:
    """Approximate clearance between two soles (points along each boundary vs the other)."""
    best = math.inf
    for p, q in ((a, b), (b, a)):
        c = p.corners()
        pts = np.vstack([c[i] + np.linspace(0, 1, 40)[:, None] * (c[(i + 1) % 4] - c[i])
                         for i in range(4)])
        best = min(best, min(-polygon_margin(x, q.corners()) for x in pts))
    return best


def centre_of(f: Footstep, gait: GaitConfig) -> np.ndarray:
    """The path point a footstep was placed beside."""
    off = np.array([0.0, gait.step_width / 2 if f.side == "L" else -gait.step_width / 2])
    c, s = math.cos(f.yaw), math.sin(f.yaw)
    return f.xy - np.array([[c, -s], [s, c]]) @ off


# --------------------------------------------------------------------------------------------
# Gait and timing

def test_reach_limit_from_leg_geometry(gait):
    leg = urdf.THIGH + urdf.SHANK
    h, l_max = leg * math.cos(math.radians(25)), leg * math.cos(math.radians(10))
    assert gait.max_step_length == pytest.approx(2 * math.sqrt(l_max ** 2 - h ** 2))
    assert leg_reach_step_length() == pytest.approx(0.1618, abs=1e-4)


def test_durations_and_phase_fractions(plan12, gait):
    assert plan12.n_steps == 12
    assert plan12.duration == pytest.approx(1.0 + 12 * 0.8 + 0.16 + 1.0)  # 11.76 s
    phases = plan12.phases()
    assert phases[0].t0 == 0.0 and phases[-1].t1 == pytest.approx(plan12.duration)
    for a, b in zip(phases, phases[1:]):
        assert b.t0 == pytest.approx(a.t1)
    steps = [p for p in phases if p.step is not None]
    assert len(steps) == 24
    for i in range(12):
        ds, ss = steps[2 * i], steps[2 * i + 1]
        assert (ds.kind, ss.kind) == ("double", "single")
        assert ds.t1 - ds.t0 == pytest.approx(0.2 * gait.step_time)
        assert ss.t1 - ss.t0 == pytest.approx(0.8 * gait.step_time)
        assert ss.stance == (plan12.steps[i + 1].side,) and ss.swing == plan12.steps[i].side
        assert ss.swing_from == plan12.steps[i] and ss.swing_to == plan12.steps[i + 2]
        assert set(ds.stance) == {"R", "L"} and ds.swing is None
    hold0, final_ds, hold1 = phases[0], phases[-2], phases[-1]
    assert hold0.t1 == pytest.approx(gait.initial_hold) and hold0.kind == "double"
    assert final_ds.t1 - final_ds.t0 == pytest.approx(gait.double_support_time)
    assert hold1.t1 - hold1.t0 == pytest.approx(gait.final_hold)


def test_straight_plan_travels_and_alternates(plan12, gait):
    s = plan12.steps
    assert [f.side for f in s[:2]] == ["R", "L"]  # steps[0] swings first
    assert all(s[k].side != s[k + 1].side for k in range(len(s) - 1))
    L = gait.step_length
    # Steps 0..10 each put the swing foot L ahead of the other; step 11 closes the feet.
    assert [round(f.x / L, 9) for f in s[2:]] == [*range(1, 12), 11]
    for f in s:
        assert f.y == pytest.approx(-0.039 if f.side == "R" else 0.039) and f.yaw == 0.0
    a, b = plan12.final_feet()
    assert a.x == b.x == pytest.approx(11 * L)  # the feet travel (n - 1) * step_length
    mid0 = (s[0].xy + s[1].xy) / 2
    assert np.allclose((a.xy + b.xy) / 2 - mid0, [11 * L, 0.0])
    left = straight_plan(4, gait, first_swing="L", start=(1.0, 2.0, math.pi / 2))
    assert left.steps[0].side == "L" and left.steps[2].side == "L"
    final = {f.side: f.xy for f in left.final_feet()}  # facing +y: the left foot is at -x
    assert np.allclose(final["L"], [1.0 - 0.039, 2.0 + 3 * L])
    assert np.allclose(final["R"], [1.0 + 0.039, 2.0 + 3 * L])


def test_yaml_loading(gait):
    g = yaml_load_typed(schema=GaitConfig, data="step_length: 0.03\nstep_time: 0.6\n")
    assert (g.step_length, g.step_time, g.step_width) == (0.03, 0.6, 0.078)
    bad = yaml_load_typed(schema=GaitConfig, data="double_support_fraction: 1.5\n")
    with pytest.raises(ModelError, match="double_support_fraction"):
        bad.validate()
    with pytest.raises(ModelError, match="double_support_fraction"):
        straight_plan(2, bad)


# --------------------------------------------------------------------------------------------
# ZMP reference and support polygons

def test_zmp_reference(plan12, gait):
    t, zmp = zmp_reference(plan12, T)
    assert t.shape == (2353,) and zmp.shape == (2353, 2)
    assert np.allclose(np.diff(t), T) and t[-1] == pytest.approx(plan12.duration)
    s = plan12.steps
    centre = {k: f.sole_centre() for k, f in enumerate(s)}
    assert np.allclose(zmp[0], (centre[0] + centre[1]) / 2)
    assert np.allclose(zmp[-1], (centre[12] + centre[13]) / 2)
    # Continuous: the biggest jump is the smoothstep's peak rate (1.5 x mean) over one sample.
    longest = max(np.linalg.norm(centre[k + 1] - centre[k]) for k in range(len(s) - 1))
    assert np.max(np.linalg.norm(np.diff(zmp, axis=0), axis=1)) <= 1.5 * longest / \
        gait.double_support_time * T + 1e-9
    # At the stance sole centre in single support (14 mm ahead, 5 mm outboard of the ankle).
    assert np.allclose(sole_centre_S("R"), [0.014, -0.005]) and np.allclose(sole_centre_S("L"),
                                                                              [0.014, 0.005])
    for ph in plan12.phases():
        if ph.kind == "single":
            m = (t >= ph.t0 - 1e-9) & (t < ph.t1 - 1e-9)
            stance = s[ph.step + 1]
            assert np.allclose(zmp[m], stance.sole_centre(), atol=1e-12)


def test_zmp_inside_support_polygon(plan12):
    t, zmp = zmp_reference(plan12, T)
    H = support_halfplanes(plan12, T)
    assert H.shape == (t.size, 8, 3)
    used = np.any(H[:, :, :2] != 0, axis=2)
    assert np.allclose(np.linalg.norm(H[:, :, :2], axis=2)[used], 1.0)
    assert np.all(H[~used] == [0.0, 0.0, 1.0])
    margin = halfplane_margin(H, zmp)
    # The sole centre sits 36.5 mm (half the sole width) from the long edges; the double-support
    # path runs inside the hull of both soles, never closer.
    print(f"straight plan ZMP margin: {1e3 * margin.min():.1f} mm")
    assert margin.min() == pytest.approx(HALF_WIDTH, abs=1e-9)
    H10 = support_halfplanes(plan12, T, margin=0.010)
    assert halfplane_margin(H10, zmp).min() == pytest.approx(HALF_WIDTH - 0.010, abs=1e-9)
    with pytest.raises(DataError, match="margin"):
        support_halfplanes(plan12, T, margin=0.04)


def test_halfplanes_match_contact_support_polygon(plan12):
    """Each polygon's vertices from robot.contact (foot frames as RigidTransforms) lie on the
    boundary of our half-planes."""
    t, _ = zmp_reference(plan12, T)
    H = support_halfplanes(plan12, T)
    feet = {f.side: f for f in plan12.steps[:2]}
    for ph in plan12.phases():
        k = int(np.searchsorted(t, (ph.t0 + ph.t1) / 2))
        X = {f.side: RigidTransform(RollPitchYaw(0, 0, f.yaw), [f.x, f.y, urdf.ANKLE_TO_SOLE])
             for f in ph.support}
        poly = support_polygon(X)
        used = np.any(H[k, :, :2] != 0, axis=1)
        slack = H[k, used, 2][None, :] - poly @ H[k, used, :2].T
        assert slack.min() > -1e-12 and np.allclose(slack.min(axis=1), 0.0, atol=1e-12)
        assert used.sum() == len(poly)
        if ph.kind == "single":
            feet[ph.swing] = ph.swing_to


def test_sampling_when_period_does_not_divide(plan12):
    t, zmp = zmp_reference(plan12, 0.1)
    assert t[-2] < plan12.duration <= t[-1] + 1e-9 and np.allclose(np.diff(t), 0.1)
    assert np.allclose(zmp[-1], zmp[-2])  # the hold
    assert support_halfplanes(plan12, 0.1).shape == (t.size, 8, 3)
    with pytest.raises(DataError, match="sample period"):
        zmp_reference(plan12, 0.0)


# --------------------------------------------------------------------------------------------
# Swing feet

def check_foot_trajectories(plan, dt=0.001):
    g = plan.gait
    t, _ = zmp_reference(plan, dt)
    feet = foot_trajectories(plan, dt)
    phases = plan.phases()
    for side, tr in feet.items():
        assert tr.p.shape == (t.size, 3) and tr.yaw.shape == tr.in_contact.shape == (t.size,)
        assert tr.p[:, 2].min() >= 0.0  # never below the floor
        assert np.all(tr.p[tr.in_contact, 2] == 0.0)
        # Analytic rates agree with central differences.
        fd = (tr.p[2:] - tr.p[:-2]) / (2 * dt)
        assert np.max(np.abs(fd - tr.v[1:-1])) < 2e-3
        assert np.max(np.abs((tr.yaw[2:] - tr.yaw[:-2]) / (2 * dt) - tr.yaw_rate[1:-1])) < 2e-2
    for ph in phases:
        m = (t >= ph.t0 - 1e-9) & (t < ph.t1 - 1e-9)
        for side, tr in feet.items():
            swinging = ph.kind == "single" and ph.swing == side
            assert np.all(tr.in_contact[m] == (not swinging))
            if not swinging:
                assert np.ptp(tr.p[m], axis=0).max() == 0.0  # a foot in contact stays put
        if ph.kind != "single":
            continue
        tr = feet[ph.swing]
        k0, k1 = np.flatnonzero(m)[[0, -1]]
        k1 += 1  # touch-down sample
        assert np.allclose(tr.p[k0, :2], ph.swing_from.xy) and tr.p[k0, 2] == 0.0
        assert np.allclose(tr.p[k1], [*ph.swing_to.xy, 0.0])
        assert wrap_angle(tr.yaw[k1] - ph.swing_to.yaw) == pytest.approx(0.0, abs=1e-12)
        assert tr.p[k0:k1 + 1, 2].max() == pytest.approx(g.swing_height, rel=1e-4)
        # Zero velocity at lift-off and touch-down (one-sided differences, O(dt^2) small).
        peak = np.max(np.linalg.norm(np.diff(tr.p[k0:k1 + 1], axis=0), axis=1)) / dt
        v0 = np.linalg.norm(tr.p[k0 + 1] - tr.p[k0]) / dt
        v1 = np.linalg.norm(tr.p[k1] - tr.p[k1 - 1]) / dt
        assert v0 < 1e-3 and v1 < 1e-3 and peak > 0.05
        assert np.allclose(tr.v[[k0, k1]], 0.0)
    return feet


def test_swing_trajectories(plan12):
    feet = check_foot_trajectories(plan12)
    assert feet["R"].in_contact.sum() > 0 and not feet["L"].in_contact.all()


# --------------------------------------------------------------------------------------------
# Plans along paths, backwards, sideways

def check_path_plan(plan, tangent, path_end, end_yaw, yaw_tol, corners=()):
    """Yaw along the tangent (except while turning in place at a corner), equal arc steps,
    feet together at the end, soles apart."""
    g = plan.gait
    s = plan.steps
    for f in s[2:]:
        c = centre_of(f, g)
        if any(np.linalg.norm(c - q) < 1e-9 for q in corners):
            continue
        assert abs(wrap_angle(f.yaw - tangent(c))) < yaw_tol
    for k in range(1, len(s)):
        assert soles_apart(s[k - 1], s[k])
        if k >= 2:
            yaw = wrap_angle(s[k].yaw - s[k - 1].yaw)
            assert abs(yaw) <= g.max_step_yaw + 1e-9
            adv = np.linalg.norm(centre_of(s[k], g) - centre_of(s[k - 1], g))
            assert adv <= abs(g.step_length) + 1e-9
    a, b = plan.final_feet()
    assert a.yaw == b.yaw and abs(wrap_angle(a.yaw - end_yaw)) < yaw_tol
    assert np.allclose((a.xy + b.xy) / 2, path_end, atol=1e-12)
    assert np.linalg.norm(a.xy - b.xy) == pytest.approx(g.step_width)
    check_foot_trajectories(plan, dt=0.005)
    t, zmp = zmp_reference(plan, T)
    return halfplane_margin(support_halfplanes(plan, T), zmp).min()


def test_quarter_circle(gait):
    R = 0.4
    th = np.linspace(0, math.pi / 2, 200)
    path = np.c_[R * np.sin(th), R * (1 - np.cos(th))]
    plan = plan_along_path(path, gait)
    tangent = lambda p: math.atan2(p[0], R - p[1])  # noqa: E731  angle along the arc
    margin = check_path_plan(plan, tangent, path[-1], math.pi / 2, yaw_tol=0.01)
    assert margin >= HALF_WIDTH - 1e-9
    assert plan.steps[0].side == "L"  # a left turn: the left foot opens first
    assert plan.n_steps == math.ceil(R * math.pi / 2 / gait.step_length) + 1


def test_s_curve(gait):
    x = np.linspace(0, 1.2, 400)
    path = np.c_[x, 0.12 * np.sin(2 * math.pi * x / 1.2)]
    plan = plan_along_path(path, gait)
    k = 2 * math.pi / 1.2
    tangent = lambda p: math.atan(0.12 * k * math.cos(k * p[0]))  # noqa: E731
    margin = check_path_plan(plan, tangent, path[-1], tangent(path[-1]), yaw_tol=0.02)
    assert margin >= HALF_WIDTH - 1e-9
    yaws = np.array([f.yaw for f in plan.steps])
    assert yaws.max() > 0.5 and yaws.min() < -0.5  # it turns both ways


def test_corner_path_turns_in_place(gait):
    """An RRT-like polyline with a right angle, and a door approach facing +y."""
    path = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.3]])
    plan = plan_along_path(path, gait, final_yaw=math.pi)
    s = plan.steps
    # In place, each turning step opens: a foot turns only towards its own side of the stance
    # foot (left foot left, right foot right); the next step closes parallel.
    in_place = [(a, f) for a, f in zip(s[1:], s[2:])
                if np.allclose(centre_of(a, gait), centre_of(f, gait))]
    rel = [wrap_angle(f.yaw - a.yaw) for a, f in in_place]
    n_turn = math.ceil((math.pi / 2) / gait.max_step_yaw - 1e-9)
    assert sum(abs(r) > 1e-9 for r in rel) == 2 * n_turn  # the corner and the final turn
    for (a, f), r in zip(in_place, rel):
        assert r > -1e-9 if f.side == "L" else r < 1e-9
        assert gap(a, f) > 0.006
    a, b = plan.final_feet()
    assert wrap_angle(a.yaw - math.pi) == pytest.approx(0.0, abs=1e-12)
    assert np.allclose((a.xy + b.xy) / 2, path[-1])
    for k in range(1, len(s)):
        assert soles_apart(s[k - 1], s[k])
    # Turning in place about a path point that is no corner, from a start yaw.
    spin = plan_along_path(np.zeros((1, 2)), gait, start_yaw=0.3, final_yaw=-1.0)
    assert spin.steps[0].side == "R" and np.allclose(
        (spin.final_feet()[0].xy + spin.final_feet()[1].xy) / 2, 0.0)
    assert spin.final_feet()[0].yaw == pytest.approx(-1.0)


def test_walking_backwards(gait):
    back = GaitConfig(step_length=-0.04)
    plan = straight_plan(6, back)
    assert [round(f.x, 9) for f in plan.steps[2:]] == [-0.04, -0.08, -0.12, -0.16, -0.2, -0.2]
    assert all(f.yaw == 0.0 for f in plan.steps)
    check_foot_trajectories(plan)
    # Pulling a door: facing +x (the door) while the COM path goes to -x and bends left.
    path = np.array([[0.0, 0.0], [-0.25, 0.0], [-0.35, 0.1]])
    pulled = plan_along_path(path, back)
    assert abs(wrap_angle(pulled.steps[3].yaw)) < 1e-12  # faces +x, against the motion
    # Facing = direction of motion + pi: 0 on the first segment, -pi/4 on the second.
    tangent = lambda p: math.pi + (math.pi if p[0] > -0.25 else math.atan2(0.1, -0.1))  # noqa: E731
    margin = check_path_plan(pulled, tangent, path[-1], tangent(path[-1]), yaw_tol=1e-9,
                             corners=[path[1]])
    turns = [wrap_angle(b.yaw - a.yaw) for a, b in zip(pulled.steps[1:], pulled.steps[2:])]
    assert min(turns) < -0.1 and max(turns) < 1e-12  # a right turn (backwards, bending left)
    assert margin >= HALF_WIDTH - 1e-9


def test_lateral_plan(gait):
    plan = lateral_plan(6, gait, direction=+1)
    s = plan.steps
    assert s[0].side == "L"  # the leading foot first
    assert [round(f.y, 9) for f in s[2:]] == [0.079, 0.001, 0.119, 0.041, 0.159, 0.081]
    a, b = plan.final_feet()
    assert abs(a.y - b.y) == pytest.approx(gait.step_width)
    assert (a.y + b.y) / 2 == pytest.approx(0.12)
    check_foot_trajectories(plan)
    t, zmp = zmp_reference(plan, T)
    assert halfplane_margin(support_halfplanes(plan, T), zmp).min() >= HALF_WIDTH - 1e-9
    right = lateral_plan(2, gait, direction=-1, step=0.02)
    assert right.steps[0].side == "R" and right.steps[2].y == pytest.approx(-0.059)
    with pytest.raises(DataError, match="even"):
        lateral_plan(3, gait)


# --------------------------------------------------------------------------------------------
# Bad input

def feet0():
    return [Footstep("R", 0.0, -0.039, 0.0), Footstep("L", 0.0, 0.039, 0.0)]


def test_step_beyond_reach(gait):
    steps = [*feet0(), Footstep("R", 0.04, -0.039, 0.0), Footstep("L", 0.25, 0.039, 0.0)]
    with pytest.raises(DataError, match=r"step 1 \(L foot, t = 1\.80 s\): length 0\.210 m.*"
                                        r"max_step_length 0\.162"):
        validate_plan(FootstepPlan(steps, gait))
    with pytest.raises(ModelError, match="step_length"):
        GaitConfig(step_length=0.2)


def test_overlapping_and_crossed_feet(gait):
    overlap = [*feet0(), Footstep("R", 0.03, 0.02, 0.0)]
    with pytest.raises(DataError, match="step 0 .*overlaps the L stance sole"):
        validate_plan(FootstepPlan(overlap, gait))
    crossed = [*feet0(), Footstep("R", 0.0, -0.039, 0.0), Footstep("L", 0.05, -0.12, 0.0)]
    with pytest.raises(DataError, match="step 1 .*left foot is on the right of the right foot"):
        validate_plan(FootstepPlan(crossed, gait))
    start = [Footstep("R", 0.0, 0.0, 0.0), Footstep("L", 0.0, 0.05, 0.0)]
    with pytest.raises(DataError, match="initial feet.*overlaps"):
        validate_plan(FootstepPlan(start, gait))
    # Lift-off behind and touch-down ahead, both clear, but the straight swing crosses the
    # stance sole.
    sweep = [Footstep("R", -0.12, -0.01, 0.0), Footstep("L", 0.0, 0.039, 0.0),
             Footstep("R", 0.12, -0.01, 0.0)]
    with pytest.raises(DataError, match="step 0 .*passes over the L stance sole"):
        validate_plan(FootstepPlan(sweep, gait))


def test_yaw_too_large(gait):
    steps = [*feet0(), Footstep("R", 0.04, -0.045, -0.35)]
    with pytest.raises(DataError, match=r"step 0 .*yaw -0\.350 rad .*max_step_yaw 0\.200"):
        validate_plan(FootstepPlan(steps, gait))


def test_bad_structure(gait):
    with pytest.raises(DataError, match="alternate"):
        FootstepPlan([*feet0(), Footstep("L", 0.04, 0.039, 0.0)], gait).phases()
    with pytest.raises(DataError, match="both 'R'"):
        validate_plan(FootstepPlan([Footstep("R", 0, 0, 0), Footstep("R", 0, 0.1, 0)], gait))
    with pytest.raises(DataError, match="path_xy"):
        plan_along_path(np.zeros((3, 3)), gait)
    with pytest.raises(DataError, match="row 1"):
        plan_along_path([[0, 0], [np.nan, 1]], gait)


@pytest.mark.parametrize("field, value", [
    ("step_time", -0.8), ("step_width", 0.05), ("double_support_fraction", 0.0),
    ("swing_height", 0.0), ("initial_hold", -1.0), ("max_step_yaw", 2.0),
    ("max_step_length", 0.0), ("step_length", 0.0), ("final_hold", float("nan")),
])
def test_bad_gait_values(field, value):
    with pytest.raises(ModelError, match=f"GaitConfig.{field}"):
        GaitConfig(**{field: value})
