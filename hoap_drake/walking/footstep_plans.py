"""Footstep plan builders (thesis 2.3.4; omnidirectional steps, thesis 4.3.4).

- ``straight_plan`` (forwards, or backwards for a negative ``step_length``), ``lateral_plan``
  (side steps), ``plan_through_poses`` (through body poses x, y, yaw), ``plan_along_path``
  (carrying the feet's midpoint along a COM path).

Each returns a ``walking.footsteps.FootstepPlan`` checked by ``validate_plan``; a malformed
input or an infeasible plan raises DataError.

Derivations and findings: docs/chapter2.md#plans-through-poses,
docs/chapter2.md#plans-along-a-path
"""

import math

import numpy as np

from hoap_drake.errors import DataError
from hoap_drake.walking.footsteps import (SIDES, Footstep, FootstepPlan, GaitConfig, _rot,
                                          validate_plan, wrap_angle)


def _other_side(first_swing: str) -> str:
    if first_swing not in SIDES:
        raise DataError(f"first_swing = {first_swing!r}: must be 'R' or 'L'")
    return "L" if first_swing == "R" else "R"


def _foot_beside(side: str, centre, width: float) -> Footstep:
    """The foot of `side` at width / 2 beside a centre pose (x, y, yaw), across its yaw."""
    x, y, yaw = centre
    half = width / 2
    off = _rot(yaw) @ np.array([0.0, half if side == "L" else -half])
    return Footstep(side, float(x + off[0]), float(y + off[1]), float(yaw))


def _plan_from_centres(centres, gait: GaitConfig, first_swing: str) -> FootstepPlan:
    """Footsteps from centre poses (x, y, yaw): the feet stand at +-step_width / 2 beside them.

    centres[0] holds both initial feet; centres[j], j >= 1, the j-th placed footstep, whose
    side alternates starting with ``first_swing``.
    """
    other = _other_side(first_swing)

    def foot(side, c):
        return _foot_beside(side, c, gait.step_width)

    steps = [foot(first_swing, centres[0]), foot(other, centres[0])]
    for j, c in enumerate(centres[1:]):
        steps.append(foot(first_swing if j % 2 == 0 else other, c))
    return validate_plan(FootstepPlan(steps, gait))


def _start(start) -> tuple[float, float, float]:
    try:
        x, y, yaw = (float(v) for v in start)
    except (TypeError, ValueError):
        raise DataError(f"start = {start!r}: must be (x, y, yaw)") from None
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise DataError(f"start = {start!r}: must be finite")
    return x, y, yaw


def straight_plan(n_steps: int, gait: GaitConfig | None = None, *, start=(0.0, 0.0, 0.0),
                  first_swing: str = "R") -> FootstepPlan:
    """n_steps straight steps from feet side by side at ``start`` (x, y, yaw of their midpoint).

    Steps 0 .. n - 2 each put the swing foot ``step_length`` ahead of the other foot (behind,
    when negative: walking backwards, still facing ``yaw``); the last step brings the trailing
    foot beside the leading one. The feet travel (n_steps - 1) * step_length.
    """
    gait = (gait or GaitConfig()).validate()
    if int(n_steps) != n_steps or n_steps < 0:
        raise DataError(f"straight_plan: n_steps = {n_steps!r} must be a non-negative integer")
    x0, y0, yaw = _start(start)
    d = _rot(yaw) @ np.array([1.0, 0.0])
    centres = [(x0, y0, yaw)]
    for j in range(1, int(n_steps) + 1):
        k = min(j, int(n_steps) - 1)
        centres.append((x0 + k * gait.step_length * d[0], y0 + k * gait.step_length * d[1], yaw))
    return _plan_from_centres(centres, gait, first_swing)


def lateral_plan(n_steps: int, gait: GaitConfig | None = None, direction: int = +1, *,
                 start=(0.0, 0.0, 0.0), step: float | None = None) -> FootstepPlan:
    """Side steps: direction +1 to the left, -1 to the right; n_steps (even) swings.

    The leading foot (the one on the side of motion) swings first, ``step`` (default
    |step_length|) outwards; the trailing foot follows back to ``step_width``. The feet end
    together, (n_steps / 2) * step further to the side.
    """
    gait = (gait or GaitConfig()).validate()
    if int(n_steps) != n_steps or n_steps < 0 or n_steps % 2:
        raise DataError(f"lateral_plan: n_steps = {n_steps!r} must be an even non-negative "
                        "integer (each side step is a leading and a trailing swing)")
    if direction not in (+1, -1):
        raise DataError(f"lateral_plan: direction = {direction!r} must be +1 (left) or -1 (right)")
    dy = abs(gait.step_length) if step is None else float(step)
    if not (math.isfinite(dy) and dy > 0):
        raise DataError(f"lateral_plan: step = {step!r} must be a positive length, m")
    x0, y0, yaw = _start(start)
    d = _rot(yaw) @ np.array([0.0, float(direction)])
    centres = [(x0, y0, yaw)]
    for j in range(1, int(n_steps) + 1):
        k = (j + 1) // 2
        centres.append((x0 + k * dy * d[0], y0 + k * dy * d[1], yaw))
    return _plan_from_centres(centres, gait, "L" if direction > 0 else "R")


def _rows(name: str, value, ncols: int, hint: str) -> np.ndarray:
    """`value` as a finite (P, ncols) float array, P >= 1; DataError naming it otherwise."""
    P = np.asarray(value, dtype=float)
    if P.ndim != 2 or P.shape[1] != ncols or P.shape[0] < 1:
        raise DataError(f"{name} has shape {P.shape}; give {hint}")
    if not np.all(np.isfinite(P)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(P), axis=1))[0])
        raise DataError(f"{name} row {bad} is not finite")
    return P


def plan_through_poses(poses, gait: GaitConfig | None = None, *, first_swing: str = "R",
                       initial_feet=None) -> FootstepPlan:
    """Footsteps whose centres pass through body poses (P x 3: x, y, yaw in World), the body
    keeping each pose's own yaw (sideways, backwards, turning: omnidirectional steps).

    Thesis 4.3.4. Steps are spread evenly so that each keeps within ``step_length`` (half of it
    sideways) and ``max_step_yaw``; the feet stand at +-step_width / 2 across each centre's yaw,
    sides alternating from ``first_swing``, and a last step closes the feet at the final pose
    (docs/chapter2.md#plans-through-poses). ``initial_feet`` (two Footsteps, one per side), when
    given, replaces the feet placed around the first pose (e.g. where a previous plan left them).
    Raises DataError for a malformed pose list or an infeasible plan (`validate_plan` names
    the step).
    """
    gait = (gait or GaitConfig()).validate()
    P = _rows("plan_through_poses: poses", poses, 3, "P x 3 (x, y, yaw)").copy()
    P[:, 2] = np.unwrap(P[:, 2])
    stride, max_yaw = abs(gait.step_length), gait.max_step_yaw
    # Each segment's "effort" is the larger of its advance in strides and its turn in yaw
    # steps; the steps are spread evenly over the cumulative effort, so the count is the
    # fewest that respects both limits on every step.
    seg = np.diff(P, axis=0)
    # Sideways, the leading foot moves out by twice the centre's advance before the trailing
    # one closes: half a stride sideways per step keeps the widest stance at step_width + stride.
    lateral = np.abs(-np.sin(P[:-1, 2]) * seg[:, 0] + np.cos(P[:-1, 2]) * seg[:, 1])
    effort = np.maximum.reduce([np.hypot(seg[:, 0], seg[:, 1]) / stride,
                                np.abs(seg[:, 2]) / max_yaw, lateral / (0.5 * stride)])
    E = np.r_[0.0, np.cumsum(effort)]
    n = math.ceil(E[-1] - 1e-9) if E[-1] > 1e-12 else 0
    centres = [tuple(P[0])]
    for k in range(1, n + 1):
        e = E[-1] * k / n
        i = int(np.clip(np.searchsorted(E, e, side="left") - 1, 0, len(seg) - 1))
        f = (e - E[i]) / effort[i] if effort[i] > 0 else 1.0
        centres.append(tuple(P[i] + f * seg[i]))
    if len(centres) > 1:
        centres.append(centres[-1])  # bring the feet together
    other = _other_side(first_swing)

    def foot(side, c):
        return _foot_beside(side, c, gait.step_width)

    steps = [foot(first_swing, centres[0]), foot(other, centres[0])]
    if initial_feet is not None:
        by_side = {f.side: f for f in initial_feet}
        if set(by_side) != set(SIDES):
            raise DataError("plan_through_poses: initial_feet must be one right and one left "
                            "Footstep")
        steps = [by_side[first_swing], by_side[other]]
    for j, c in enumerate(centres[1:]):
        f = foot(first_swing if j % 2 == 0 else other, c)
        stance = steps[-1]
        local = stance.to_local(f.xy)
        sign = 1.0 if f.side == "L" else -1.0
        if sign * local[1] < gait.step_width:  # stepping towards the stance foot: stop at width
            local[1] = sign * gait.step_width
            xy = stance.to_world(local)
            f = Footstep(f.side, float(xy[0]), float(xy[1]), f.yaw)
        steps.append(f)
    return validate_plan(FootstepPlan(steps, gait))


def plan_along_path(path_xy, gait: GaitConfig | None = None, *, start_yaw: float | None = None,
                    final_yaw: float | None = None, first_swing: str | None = None
                    ) -> FootstepPlan:
    """Footsteps that carry the feet's midpoint along a COM path (P x 2, World x-y, m).

    The feet start side by side around path[0] facing ``start_yaw`` (default: along the first
    segment; against it for a negative ``step_length``, which walks backwards) and end together
    facing ``final_yaw`` (default: the last segment). The path is cut at corners sharper than
    ``max_step_yaw`` and walked in equal steps of at most |step_length|; at corners the feet turn
    in place, the foot on the side of the turn opening first
    (docs/chapter2.md#plans-along-a-path). ``first_swing`` defaults to the side of the first
    turn, else "R". Raises DataError for a malformed path or an infeasible plan.
    """
    gait = (gait or GaitConfig()).validate()
    P = _rows("plan_along_path: path_xy", path_xy, 2, "P x 2 points (m)")
    for name, v in (("start_yaw", start_yaw), ("final_yaw", final_yaw)):
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise DataError(f"plan_along_path: {name} = {v!r} must be a finite angle (rad)")
    # Drop repeated points, then describe the polyline by its segments.
    keep = np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9]
    P = P[keep]
    seg = np.diff(P, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    S = np.r_[0.0, np.cumsum(seg_len)]
    back = gait.step_length < 0
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]) + (math.pi if back else 0.0))
    if len(seg):  # continuous along the path, the first in [-pi, pi)
        heading = heading + float(wrap_angle(heading[0])) - heading[0]
    max_yaw = gait.max_step_yaw
    stride = abs(gait.step_length)

    def at(s):
        """Point and heading at arc length s (a station on a vertex takes the incoming one)."""
        i = int(np.clip(np.searchsorted(S, s, side="left") - 1, 0, len(seg) - 1))
        return P[i] + (s - S[i]) / seg_len[i] * seg[i], heading[i]

    yaw0 = float(start_yaw) if start_yaw is not None else (float(heading[0]) if len(seg) else 0.0)
    centres = [(float(P[0, 0]), float(P[0, 1]), yaw0)]
    if first_swing is None:  # the side of the first turn
        first_swing = "R"
        turns = [float(wrap_angle(heading[0] - yaw0)), *np.diff(heading)] if len(seg) else []
        if final_yaw is not None:
            turns.append(float(wrap_angle(final_yaw - (heading[-1] if len(seg) else yaw0))))
        for d in turns:
            if abs(d) > 1e-9:
                first_swing = "L" if d > 0 else "R"
                break
    if first_swing not in SIDES:
        raise DataError(f"first_swing = {first_swing!r}: must be 'R', 'L' or None")
    other = "L" if first_swing == "R" else "R"

    def due() -> str:
        """The side of the next placed footstep."""
        return first_swing if len(centres) % 2 == 1 else other

    def turn_in_place(target):
        """Turn about the current centre: in each increment the foot on the side of the turn
        opens first, then the other closes beside it (parallel)."""
        cx, cy, cyaw = centres[-1]
        d = float(wrap_angle(target - cyaw))
        if abs(d) <= 1e-12:
            return
        n = math.ceil(abs(d) / max_yaw - 1e-9)
        if due() != ("L" if d > 0 else "R"):
            centres.append((cx, cy, cyaw))  # the closing foot steps up beside the other first
        for k in range(1, n + 1):
            centres.extend([(cx, cy, cyaw + d * k / n)] * 2)

    def step_to(pos, target):
        """A centre at pos facing target, turning in place first if one step cannot."""
        d = float(wrap_angle(target - centres[-1][2]))
        if abs(d) > max_yaw:
            turn_in_place(centres[-1][2] + d - math.copysign(max_yaw, d))
        cyaw = centres[-1][2]
        d = float(wrap_angle(target - cyaw))
        centres.append((float(pos[0]), float(pos[1]), cyaw + d))

    if len(seg):
        turn_in_place(heading[0])
        turns = np.abs(np.diff(heading))
        corners = [0, *(np.flatnonzero(turns > max_yaw) + 1).tolist(), len(seg)]
        for a, b in zip(corners, corners[1:]):
            length = S[b] - S[a]
            n = math.ceil(length / stride - 1e-9)
            # Shorten the strides until no step turns by more than max_step_yaw (bounded).
            for _ in range(64):
                s = S[a] + length * np.arange(1, n + 1) / n
                h = np.array([centres[-1][2], *(at(v)[1] for v in s)])
                if np.max(np.abs(np.diff(h))) <= max_yaw + 1e-12:
                    break
                n += max(1, n // 4)
            for j, v in enumerate(s):
                pos, hj = at(v) if j < n - 1 else (P[b], at(S[b])[1])
                step_to(pos, hj)
            if b < len(seg):
                turn_in_place(heading[b])
    if final_yaw is not None:
        turn_in_place(float(final_yaw))
    if len(centres) > 1 and centres[-1] != centres[-2]:
        centres.append(centres[-1])  # bring the feet together
    return _plan_from_centres(centres, gait, first_swing)

