"""Footstep sequences and omnidirectional steps through body poses (the door task's walks).

Checks: a sequence's references equal the concatenation of its plans' references shifted in
time (an independent construction from the single plans); a sequence refuses plans that do not
start where the previous ended; `plan_through_poses` keeps every step within the gait's limits
(`validate_plan`), never lets the soles come closer than the step width when moving sideways
(measured on the footsteps themselves), and ends with the feet together at the last pose.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hoap_drake.errors import DataError
from hoap_drake.walking.footstep_plans import plan_through_poses, straight_plan
from hoap_drake.walking.footsteps import (
    FootstepSequence,
    GaitConfig,
)
from hoap_drake.walking.support import zmp_reference
from hoap_drake.walking.swing import foot_trajectories

T = 0.005


def _two_walks():
    gait = GaitConfig(final_hold=0.5)
    a = straight_plan(4, gait, start=(0.0, 0.0, 0.0))
    fa = a.final_feet()
    mid = 0.5 * (fa[0].xy + fa[1].xy)
    back = dataclasses.replace(gait, step_length=-0.04, initial_hold=0.4)
    b = plan_through_poses([(mid[0], mid[1], 0.0), (mid[0] - 0.12, mid[1], 0.0)], back,
                           first_swing="R")
    return a, b


def test_sequence_references_are_the_plans_in_turn():
    a, b = _two_walks()
    seq = FootstepSequence([a, b])
    assert seq.duration == pytest.approx(a.duration + b.duration)
    assert seq.n_steps == a.n_steps + b.n_steps
    t, z = zmp_reference(seq, T)
    ta, za = zmp_reference(a, T)
    tb, zb = zmp_reference(b, T)
    ka = len(ta) - 1  # the sample at a's end
    np.testing.assert_allclose(z[:ka], za[:ka], atol=1e-12)
    # b's samples, shifted by a's duration, on the sequence's grid
    shift = int(round(a.duration / T))
    n = min(len(zb), len(z) - shift)
    np.testing.assert_allclose(z[shift:shift + n], zb[:n], atol=1e-9)
    feet = foot_trajectories(seq, T)
    feet_b = foot_trajectories(b, T)
    for side in "RL":
        np.testing.assert_allclose(feet[side].p[shift:shift + n], feet_b[side].p[:n], atol=1e-9)
    phases = seq.phases()
    assert all(p.t1 == pytest.approx(q.t0) for p, q in zip(phases[:-1], phases[1:]))
    assert phases[-1].t1 == pytest.approx(seq.duration)


def test_sequence_refuses_a_plan_that_starts_elsewhere():
    a, _ = _two_walks()
    elsewhere = straight_plan(2, GaitConfig(), start=(0.5, 0.0, 0.0))
    with pytest.raises(DataError, match=r"plans\[1\]: its initial . foot .* is not where"):
        FootstepSequence([a, elsewhere])
    with pytest.raises(DataError, match="no plans"):
        FootstepSequence([])


@pytest.mark.parametrize("direction", [+1, -1])
def test_sideways_and_backwards_steps_keep_the_width(direction):
    """An arc about a hinge walked backwards, sideways and turning (the door's pull-back)."""
    gait = GaitConfig()
    c0 = np.array([0.5, 0.26])
    poses = []
    for a in np.linspace(0.0, direction * 1.0, 15):
        R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        poses.append((*(R @ c0), -math.pi / 2 + a))
    first = "R" if direction > 0 else "L"
    plan = plan_through_poses(np.array(poses), gait, first_swing=first)  # validate_plan inside
    s = plan.steps
    for i in range(plan.n_steps):
        stance, to = s[i + 1], s[i + 2]
        lateral = stance.to_local(to.xy)[1] * (1 if to.side == "L" else -1)
        assert lateral >= gait.step_width - 1e-9, f"step {i}: {lateral:.4f} m"
        advance = np.hypot(*(to.xy - s[i].xy))
        assert advance <= 2 * abs(gait.step_length) + gait.step_width * gait.max_step_yaw + 1e-9
        assert abs(to.yaw - s[i].yaw) <= 2 * gait.max_step_yaw + 1e-9
    a, b = plan.final_feet()
    mid = 0.5 * (a.xy + b.xy)
    np.testing.assert_allclose(mid, poses[-1][:2], atol=1e-9)
    assert a.yaw == pytest.approx(poses[-1][2]) and b.yaw == pytest.approx(poses[-1][2])


def test_poses_one_step_apart_cost_one_step_each():
    gait = GaitConfig()
    poses = [(0.0, 0.04 * k, math.pi / 2) for k in range(6)]  # forward along +y
    plan = plan_through_poses(poses, gait, first_swing="R")
    assert plan.n_steps == 5 + 1  # one per segment, and the closing step


def test_bad_poses_are_named():
    with pytest.raises(DataError, match="P x 3"):
        plan_through_poses(np.zeros((3, 2)))
    with pytest.raises(DataError, match="row 1 is not finite"):
        plan_through_poses([(0, 0, 0), (np.nan, 0, 0)])
