"""The dance's motion, before any diagram: clip -> tags -> tracker -> filter -> HOAP-3 (thesis 2.4).

`dance_motion(task, seed, start)` is the dance task's prepare step:

1. each clip's tags by forward kinematics (`hoap_drake.mimic.clip`), seen by the tracker model
   (`hoap_drake.mimic.tracker.track`, seeded from ``dance_tracking``), filtered by the project's
   Kalman filter (`hoap_drake.learning.demos.kalman`, constant velocity, RTS-smoothed) and the
   third-order spline (`spline_smooth`); the filtered tags' error against the clean FK;
2. for each period (a primitive's window, or the whole clip of ``task.clip``): the tags scaled
   to HOAP-3 (`scale_tags`), the foot contacts, the footsteps (each landing of a foot: the
   dancer's scaled step from its own stance foot, clipped to the dance's step limits and taken
   from the robot's stance foot; a scaled step beyond `refuse_beyond`, or a flight in a
   ``steps`` period, is a refusal), the arms and waist by eq. 2.76-2.79
   (`PseudoInverseRetargeter`), the time scale (the largest of 1, the arm joints' speed over
   their limits, and the steps' count times ``min_step_time`` over the window), and the same
   targets through the `QpRetargeter` for the comparison;
3. the show: one `FootstepSequence` (one plan per period, a zero-step plan for an ``arms``
   period), the upper body's joint trajectory (smoothstep transitions of ``transition_time``
   between periods, longer where a joint would pass 0.8 of its velocity limit) and the scaled
   human's tags on the same clock.

Derivations and findings: docs/dance.md
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from hoap_drake.errors import ConfigError, DataError, HoapDrakeError, SimulationError
from hoap_drake.learning.demos.kalman import kalman_smooth
from hoap_drake.mimic.clip import DATA_DIR, TAG_NAMES, read_clip, read_skeleton, tag_positions
from hoap_drake.mimic.primitives import Primitive, choreography, primitive
from hoap_drake.mimic.retarget import (
    Hoap3Tags, PseudoInverseRetargeter, QpRetargeter, flights, foot_contacts, scale_tags)
from hoap_drake.mimic.tracker import spline_smooth, track
from hoap_drake.walking.footsteps import Footstep, FootstepPlan, FootstepSequence, GaitConfig
from hoap_drake.walking.footsteps import validate_plan

__all__ = ["DanceMotion", "Period", "dance_motion", "periods_of", "clip_path"]

_I = {n: k for k, n in enumerate(TAG_NAMES)}
#: The percentile of the arms' joint rates (over their limits) that sets the time scale.
SPEED_PERCENTILE = 90.0


@dataclasses.dataclass
class Period:
    """One dance period as played.

    Attributes:
      name: the primitive's name (or the clip's file name); mode: "steps" or "arms".
      clip: the clip file; t0, t1: the window in the clip, s.
      start, duration: when the period starts on the robot's clock and how long its plan
        lasts, s; time_scale: robot time over human time.
      n_steps: footsteps taken; clipped_m: per step, how far the limits moved it, m.
      start_posture, end_posture: the upper body's joint angles (28, actuator order) at the
        window's first and last frame, rad.
    """

    name: str
    mode: str
    clip: str
    t0: float
    t1: float
    start: float
    duration: float
    time_scale: float
    n_steps: int
    clipped_m: list
    start_posture: np.ndarray
    end_posture: np.ndarray


@dataclasses.dataclass
class DanceMotion:
    """The prepared dance (module docstring).

    Attributes:
      plan: the footsteps (a FootstepSequence).
      t: (K,) the robot's clock, s; upper_body: (K, 28) joint angles in actuator order (legs
        unused), rad; targets: (K, 12, 3) the scaled human's tags, m.
      periods: the periods in order; names: the choreography.
      tracking: tag -> error statistics of the filtered tags against the clean FK (m), and
        the raw tracker's.
      retargeting: {"pinv" | "qp": {tag: {"mean", "max"}}, "pinv_ms_per_frame",
        "qp_ms_per_frame"}: both retargeters on the same scaled tracks, kinematically.
      refusal: None, or why HOAP-3 cannot follow the clip (a flight, a step out of reach).
      joint_names: the actuator order.
    """

    plan: FootstepSequence | None
    t: np.ndarray
    upper_body: np.ndarray
    targets: np.ndarray
    periods: list
    names: list
    tracking: dict
    retargeting: dict
    refusal: str | None
    joint_names: list


def clip_path(name: str) -> Path:
    """A clip file: a path as given, else a name in `data/dance/`."""
    p = Path(name).expanduser()
    if p.is_file() or p.is_absolute() or len(p.parts) > 1:
        return p
    return DATA_DIR / name


def periods_of(task, rng: np.random.Generator) -> list[Primitive]:
    """The windows to play: the whole `task.clip`, one `task.primitive`, or the seeded
    choreography of `task.n_primitives` primitives in `task.n_periods` periods."""
    if task.clip:
        clip = read_clip(clip_path(task.clip))
        mode = task.lower_body
        return [Primitive(Path(task.clip).name, str(clip_path(task.clip)), 0.0, clip.duration,
                          mode, "a whole clip")]
    if task.primitive:
        return [primitive(task.primitive)]
    return [primitive(n) for n in choreography(rng, task.n_periods, task.n_primitives)]


def _smoothstep(s):
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3 - 2 * s)


class _Tracks:
    """Each clip's clean tags and filtered tags (position, velocity), tracked once."""

    def __init__(self, task, rng):
        self.task, self.rng = task, rng
        self.skeleton = read_skeleton()
        self.by_clip = {}

    def get(self, clip_file: str):
        if clip_file in self.by_clip:
            return self.by_clip[clip_file]
        task = self.task
        clip = read_clip(clip_path(clip_file))
        P = tag_positions(clip, self.skeleton)
        origin = 0.5 * (P[0, _I["r_hip"], :2] + P[0, _I["l_hip"], :2])
        z, sigma = track(clip.t, P, task.tracker, self.rng, origin=origin)
        S = np.broadcast_to(sigma[..., None], z.shape)
        try:
            k = kalman_smooth(clip.t, z, q=task.kalman_q, measurement_std=S,
                              where=f"{clip.path}: kalman")
        except HoapDrakeError as e:
            raise DataError(f"{clip.path}: the tracker lost a tag for the whole clip ({e}); "
                            "lower tracker.dropout_rate") from e
        p, v = spline_smooth(clip.t, k.position, k.position_std)
        # The contacts over the whole clip (its floor level), from the filtered feet.
        feet = [_I["r_foot"], _I["l_foot"]]
        contacts = foot_contacts(clip.t, p[:, feet])
        out = dict(t=clip.t, clean=P, measured=z, kalman=k.position, filtered=p, velocity=v,
                   contacts=contacts)
        self.by_clip[clip_file] = out
        return out


def _errors(x, ref):
    d = np.linalg.norm(x - ref, axis=-1)
    ok = np.isfinite(d)
    return {"mean": float(np.mean(d[ok])), "max": float(np.max(d[ok])),
            "rms": float(np.sqrt(np.mean(d[ok] ** 2)))}


def _landings(t, contacts, feet_xy):
    """(time, side, xy) of each foot's touch-downs after the window's start, sides merged to
    alternate (a foot landing twice running keeps its later landing)."""
    out = []
    for f, side in enumerate("RL"):
        on = contacts[:, f]
        for k in range(1, t.size):
            if on[k] and not on[k - 1]:
                e = k
                while e + 1 < t.size and on[e + 1]:
                    e += 1
                out.append((float(t[k]), side, feet_xy[(k + e) // 2, f].copy()))
    out.sort(key=lambda r: r[0])
    merged = []
    for r in out:
        if merged and merged[-1][1] == r[1]:
            merged[-1] = r
        else:
            merged.append(r)
    return merged


def _place(landings, feet, feet_h, task, where):
    """The footsteps and how far the limits moved each, m; refuses a step beyond reach.

    Each step repeats the scaled dancer's step, the landing seen from the dancer's own stance
    foot (`feet_h`: side -> its scaled xy at the window's start, updated at each landing),
    clipped to the limits, from the robot's stance foot: the robot does not chase the
    dancer's absolute positions, which its clipped steps leave behind."""
    lim = task.step_limits
    g = task.gait
    steps, clipped = [], []
    current = dict(feet)
    human = {s: np.asarray(v, dtype=float) for s, v in feet_h.items()}
    for t_land, side, xy in landings:
        other = "L" if side == "R" else "R"
        stance = current[other]
        human_stance = Footstep(other, float(human[other][0]), float(human[other][1]),
                                stance.yaw)
        local = human_stance.to_local(xy)
        human[side] = np.asarray(xy, dtype=float)
        sign = 1.0 if side == "L" else -1.0
        nominal = np.array([0.0, sign * g.step_width])
        reach = float(np.linalg.norm(local - nominal))
        if reach > lim.refuse_beyond:
            raise SimulationError(
                f"{where}: the {side} step at t = {t_land:.2f} s lands {reach:.3f} m from its "
                f"nominal place, beyond the {lim.refuse_beyond:.3f} m a step may be clipped "
                "from; HOAP-3 cannot follow it (a clip plays its arms alone with "
                "task.lower_body=arms)")
        dx = float(np.clip(local[0], -lim.max_forward, lim.max_forward))
        out = float(np.clip(sign * local[1] - g.step_width, 0.0, lim.max_lateral))
        new_local = np.array([dx, sign * (g.step_width + out)])
        clipped.append(float(np.linalg.norm(new_local - local)))
        p = stance.to_world(new_local)
        f = Footstep(side, float(p[0]), float(p[1]), stance.yaw)
        steps.append(f)
        current[side] = f
    return steps, clipped


def _feet_at(x, y, yaw, width):
    c, s = math.cos(yaw), math.sin(yaw)
    left = np.array([-s, c]) * width / 2
    return {"R": Footstep("R", x - left[0], y - left[1], yaw),
            "L": Footstep("L", x + left[0], y + left[1], yaw)}


#: Transitions move the joints at most this fraction of their velocity limits.
TRANSITION_RATE = 0.8
#: The upper body's trajectory is resampled at this period before smoothing, s.
RESAMPLE_PERIOD = 0.01


def _smooth_upper_body(T, U, P, sigma: float):
    """The upper body and the targets on a uniform clock, the joint angles smoothed by a
    Gaussian of `sigma` seconds (no velocity jumps where periods and transitions meet: the
    controller differentiates its IK twice for the feed-forward torques)."""
    from scipy.ndimage import gaussian_filter1d

    Tu = np.arange(0.0, T[-1] + 1e-9, RESAMPLE_PERIOD)
    if Tu[-1] < T[-1] - 1e-9:
        Tu = np.r_[Tu, T[-1]]
    Uu = np.stack([np.interp(Tu, T, U[:, j]) for j in range(U.shape[1])], axis=1)
    Pf = P.reshape(len(T), -1)
    Pu = np.stack([np.interp(Tu, T, Pf[:, j]) for j in range(Pf.shape[1])], axis=1)
    if sigma > 0:
        Uu = gaussian_filter1d(Uu, sigma / RESAMPLE_PERIOD, axis=0, mode="nearest")
    return Tu, Uu, Pu.reshape(len(Tu), *P.shape[1:])


def dance_motion(task, seed: int, start=(0.0, 0.0, 0.0)) -> DanceMotion:
    """The prepared dance of the module docstring; `seed` is the ``dance_tracking`` seed,
    `start` the robot's (x, y, yaw) on the floor."""
    ss = np.random.SeedSequence(int(seed))
    rng_track, rng_choreo = (np.random.default_rng(s) for s in ss.spawn(2))
    windows = periods_of(task, rng_choreo)
    tracks = _Tracks(task, rng_track)
    tags = Hoap3Tags()
    pinv = PseudoInverseRetargeter(tags, gain=task.arm_gain, null_gain=task.null_gain,
                                   waist_range=task.waist_range)
    qp = QpRetargeter(tags)
    names = tags.joint_names
    upper_mask = np.array(["LEG" not in n for n in names])
    vel_limit = tags.velocity_limit
    feet = _feet_at(start[0], start[1], start[2], task.gait.step_width)
    yaw = start[2]
    plans, periods = [], []
    T_all, U_all, P_all = [], [], []
    err_pinv, err_qp, ms_pinv, ms_qp = [], [], [], []
    refusal = None
    clock = 0.0
    previous_posture = tags.q_standing[tags.q_index].copy()
    for w in windows:
        tr = tracks.get(w.clip)
        t = tr["t"]
        sel = (t >= w.t0 - 1e-9) & (t <= w.t1 + 1e-9)
        if sel.sum() < 4:
            raise ConfigError(f"dance period {w.name}: the window [{w.t0}, {w.t1}] s holds "
                              f"{int(sel.sum())} frames of {w.clip}; give at least 4")
        th = t[sel] - t[sel][0]
        mid = 0.5 * (feet["R"].xy + feet["L"].xy)
        targets = scale_tags(tr["filtered"][sel], tags, start_xy=mid, start_yaw=yaw)
        contacts = tr["contacts"][sel]
        where = f"dance period {w.name} ({Path(w.clip).name} {w.t0:.2f}-{w.t1:.2f} s)"
        air = flights(th, contacts)
        if w.mode == "steps" and air and refusal is None:
            a, b = air[0]
            refusal = (f"{where}: a flight (neither foot on the floor) at t = {w.t0 + a:.2f}-"
                       f"{w.t0 + b:.2f} s, a jump HOAP-3 cannot follow (a clip plays its arms "
                       "alone with task.lower_body=arms)")
        # First pass at human speed for the arms' joint rates: the time scale.
        first = pinv.run(th, targets, np.gradient(targets, th, axis=0), rate_limit=False)
        rates = np.abs(np.diff(first.joint_angles[:, upper_mask], axis=0)) / np.diff(th)[:, None]
        # The 90th percentile: the near-singular stretched arm's spikes do not set the pace
        # (the second pass clips them at the velocity limits).
        speed_scale = float(np.percentile(np.max(rates / vel_limit[upper_mask], axis=1),
                                          SPEED_PERCENTILE))
        landings = []
        if w.mode == "steps" and refusal is None:
            landings = _landings(th, contacts, targets[:, [_I["r_foot"], _I["l_foot"]], :2])
        steps_scale = (len(landings) * task.min_step_time / (th[-1] - th[0])) if landings else 0.0
        scale = (task.time_scale if task.time_scale > 0 else
                 min(task.max_time_scale, max(1.0, speed_scale, steps_scale)))
        tr_t = th * scale
        run = pinv.run(tr_t, targets, np.gradient(targets, tr_t, axis=0))
        err_pinv.append(np.linalg.norm(run.p_robot - targets, axis=-1))
        ms_pinv.append(run.solve_time)
        qp_contacts = contacts if w.mode == "steps" else np.ones_like(contacts)
        try:
            qrun = qp.run(tr_t, targets, qp_contacts)
            err_qp.append(np.linalg.norm(qrun.p_robot - targets, axis=-1))
            ms_qp.append(qrun.solve_time)
        except SimulationError as e:
            if refusal is None:
                refusal = f"{where}: {e}"
        D = float(tr_t[-1])
        try:
            feet_h = {"R": targets[0, _I["r_foot"], :2], "L": targets[0, _I["l_foot"], :2]}
            steps, clipped = _place(landings, feet, feet_h, task, where)
        except SimulationError as e:
            refusal = refusal or str(e)
            steps, clipped = [], []
        # The transition from the previous period's last posture: at least transition_time,
        # longer where a joint would exceed its rate (a smoothstep peaks at 1.5 x the mean).
        q_up = run.joint_angles.copy()
        jump = np.abs(q_up[0] - previous_posture)[upper_mask] / vel_limit[upper_mask]
        transition = max(task.transition_time, 1.5 * float(jump.max()) / TRANSITION_RATE)
        first_side = steps[0].side if steps else "R"
        other = "L" if first_side == "R" else "R"
        initial = [feet[first_side], feet[other]]
        g = dataclasses.asdict(task.gait)
        if steps:
            step_time = D / len(steps)
            g.update(step_time=step_time, initial_hold=transition,
                     final_hold=task.hold_time)
        else:
            g.update(initial_hold=transition, final_hold=D + task.hold_time)
        gait = GaitConfig(**g)
        try:
            plan = validate_plan(FootstepPlan(initial + steps, gait))
        except HoapDrakeError as e:
            raise SimulationError(f"{where}: its footsteps are not a valid plan ({e})") from e
        plans.append(plan)
        for f in steps:
            feet[f.side] = f
        # The period's clock: transition, the window (time-scaled), hold.
        T0 = clock + transition
        if transition > 0:
            n = max(2, int(math.ceil(transition / 0.02)))
            s = _smoothstep(np.linspace(0.0, 1.0, n, endpoint=False))[:, None]
            T_all.append(clock + np.linspace(0.0, transition, n, endpoint=False))
            U_all.append(previous_posture + s * (q_up[0] - previous_posture))
            P_all.append(np.repeat(targets[:1], n, axis=0))
        T_all.append(T0 + tr_t)
        U_all.append(q_up)
        P_all.append(targets)
        end = clock + plan.duration
        if end > T0 + D + 1e-6:
            T_all.append(np.array([end]))
            U_all.append(q_up[-1:])
            P_all.append(targets[-1:])
        periods.append(Period(w.name, w.mode, Path(w.clip).name, w.t0, w.t1, clock,
                              plan.duration, scale, len(steps), clipped, q_up[0].copy(),
                              q_up[-1].copy()))
        previous_posture = q_up[-1]
        clock = end
    T = np.concatenate(T_all)
    keep = np.r_[True, np.diff(T) > 1e-9]
    U = np.concatenate(U_all)[keep]
    P = np.concatenate(P_all)[keep]
    T = T[keep]
    T, U, P = _smooth_upper_body(T, U, P, task.smoothing_time)
    tracking = {}
    for clip_file, tr in tracks.by_clip.items():
        tracking[Path(clip_file).name] = {
            "tracker": _errors(tr["measured"], tr["clean"]),
            "kalman": _errors(tr["kalman"], tr["clean"]),
            "kalman_spline": _errors(tr["filtered"], tr["clean"]),
            "per_tag_kalman_spline_mean": {n: float(np.mean(np.linalg.norm(
                tr["filtered"][:, k] - tr["clean"][:, k], axis=-1)))
                for k, n in enumerate(TAG_NAMES)},
            "dropout_fraction": float(np.mean(np.isnan(tr["measured"][..., 0]))),
        }

    def per_tag(errs):
        if not errs:
            return None
        d = np.concatenate(errs)
        return {n: {"mean": float(d[:, k].mean()), "max": float(d[:, k].max())}
                for k, n in enumerate(TAG_NAMES)}

    retargeting = {
        "pinv": per_tag(err_pinv), "qp": per_tag(err_qp),
        "pinv_ms_per_frame": float(np.median(np.concatenate(ms_pinv)) * 1e3),
        "qp_ms_per_frame": float(np.median(np.concatenate(ms_qp)) * 1e3) if ms_qp else None,
    }
    plan = FootstepSequence(plans) if refusal is None else None
    return DanceMotion(plan, T, U, P, periods, [w.name for w in windows], tracking,
                       retargeting, refusal, list(names))
