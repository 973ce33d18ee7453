"""Synthetic door-opening demonstrations as Kinect-like skeleton recordings (``skeleton``).

**Synthetic**: the thesis' Kinect recordings (4.3.1, 9 participants x 10 trials at 30 Hz)
are not public; a kinematic model of a person opening a door, deterministic for a seed.
``synthetic_door_recordings(seed=...)`` gives the ``SkeletonTrial`` s in memory,
``generate_door_demonstrations(out_dir, seed=...)`` writes them (same bytes for a seed);
``synthetic_people``, ``synthetic_door_trial`` (with its ground truth).

Derivations and findings: docs/chapter4.md#synthetic-door-demonstrations
"""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np

from hoap_drake.errors import ConfigError
from hoap_drake.learning.demos.skeleton import (
    JOINTS,
    NOT_TRACKED,
    INFERRED,
    TRACKED,
    DoorInCamera,
    SkeletonTrial,
    write_skeleton_trial,
)

__all__ = [
    "HUMAN_DOOR",
    "RATE_HZ",
    "Person",
    "SyntheticDoorTrial",
    "synthetic_people",
    "synthetic_door_trial",
    "synthetic_door_recordings",
    "generate_door_demonstrations",
]

_log = logging.getLogger(__name__)

#: The human door: width, height, knob height, knob inset from the latch edge, knob offset.
HUMAN_DOOR = {"width_m": 0.90, "height_m": 2.00, "knob_z_m": 0.98, "knob_inset_m": 0.06,
              "knob_offset_m": 0.06}
RATE_HZ = 30.0
_J = {name: i for i, name in enumerate(JOINTS)}
_LONG_DROPOUT_S = 0.6
#: The protocol's behaviours in the order performed (4.3.1), the keys of the ground truth's
#: ``segments_s`` (the same names as ``hoap_drake.learning.door.plan.BEHAVIOURS``).
BEHAVIOURS = ("approach", "grasp", "pull_back", "release")


@dataclasses.dataclass(frozen=True)
class Person:
    """A synthetic participant: number, height (m), weight (kg), segment scale factors and
    their style (preferred speeds and durations)."""

    number: int
    height: float
    weight: float
    scale: np.ndarray   # (4,) trunk, arm, leg, width factors
    walk_speed: float
    reach_s: float
    release_s: float
    stop_y: float


@dataclasses.dataclass
class SyntheticDoorTrial:
    """A generated trial: the recording (``skeleton``) and the truth in D: noise-free joints
    ``joints_D`` (N, 20, 3), the knob centre ``knob_D`` (N, 3) and door angle (N,) per frame,
    the true segment times (s, the recording's clock)."""

    recording: SkeletonTrial
    joints_D: np.ndarray
    knob_D: np.ndarray
    door_angle: np.ndarray
    segments_s: dict


def synthetic_people(n: int, rng: np.random.Generator) -> list[Person]:
    """``n`` participants (module docstring), heights spread over 1.55-1.90 m."""
    if int(n) < 1:
        raise ConfigError(f"n_participants = {n}: expected at least 1")
    heights = np.linspace(1.55, 1.90, n) if n > 1 else np.array([1.75])
    heights = heights[rng.permutation(n)]
    people = []
    for k, h in enumerate(heights):
        bmi = rng.uniform(22.0, 26.0)
        people.append(Person(
            number=k + 1, height=float(h), weight=float(round(bmi * h * h, 1)),
            scale=1.0 + 0.02 * rng.standard_normal(4),
            walk_speed=float(rng.uniform(0.65, 1.05)), reach_s=float(rng.uniform(0.9, 1.4)),
            release_s=float(rng.uniform(0.7, 1.1)), stop_y=float(rng.uniform(0.48, 0.62))))
    return people


def _mj(u):
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def _mj_int(u):
    """Integral of the min-jerk step from 0 to u (u may exceed 1)."""
    uc = np.clip(u, 0.0, 1.0)
    return 2.5 * uc**4 - 3.0 * uc**5 + uc**6 + np.maximum(u - 1.0, 0.0)


def _arm(shoulder, hand, upper, lower, pole):
    """Elbow and wrist for a two-link arm reaching ``hand`` (clipped to reach), (N, 3) each."""
    d = hand - shoulder
    dist = np.linalg.norm(d, axis=1, keepdims=True)
    u = d / np.maximum(dist, 1e-9)
    dc = np.clip(dist, abs(upper - lower) + 1e-3, upper + lower - 1e-4)
    a = (upper**2 - lower**2 + dc**2) / (2 * dc)
    hgt = np.sqrt(np.maximum(upper**2 - a**2, 0.0))
    p = pole - np.sum(pole * u, axis=1, keepdims=True) * u
    p /= np.maximum(np.linalg.norm(p, axis=1, keepdims=True), 1e-9)
    elbow = shoulder + a * u + hgt * p
    fore = hand - elbow
    wrist = elbow + fore / np.maximum(np.linalg.norm(fore, axis=1, keepdims=True), 1e-9) * \
        (0.146 / 0.196) * lower
    return elbow, wrist


def _camera(rng):
    """Camera pose in D: R_DK (columns = camera axes in D), p_DK."""
    d = rng.uniform(2.5, 3.5)
    beta = math.radians(rng.uniform(30.0, 55.0))
    pos = np.array([0.45 - d * math.sin(beta), d * math.cos(beta), rng.uniform(0.9, 1.1)])
    target = np.array([0.9 + rng.uniform(-0.1, 0.1), 1.1 + rng.uniform(-0.1, 0.1), 0.9])
    zc = target - pos
    zc /= np.linalg.norm(zc)
    xc = np.cross([0.0, 0.0, 1.0], zc)
    xc /= np.linalg.norm(xc)
    yc = np.cross(zc, xc)
    roll = math.radians(rng.uniform(-2.0, 2.0))
    xr = math.cos(roll) * xc + math.sin(roll) * yc
    yr = -math.sin(roll) * xc + math.cos(roll) * yc
    return np.column_stack([xr, yr, zc]), pos


def synthetic_door_trial(person: Person, trial: int, rng: np.random.Generator, *,
                         long_dropout: bool = False) -> SyntheticDoorTrial:
    """Generate one trial of ``person`` (module docstring)."""
    H = person.height
    s_trunk, s_arm, s_leg, s_w = person.scale
    dr = math.radians
    w, kz = HUMAN_DOOR["width_m"], HUMAN_DOOR["knob_z_m"]
    kx, ky = w - HUMAN_DOOR["knob_inset_m"], HUMAN_DOOR["knob_offset_m"]
    r_knob, phi_knob = math.hypot(kx, ky), math.atan2(ky, kx)
    shoulder_half = 0.105 * H * s_w

    # --- timeline and parameters ------------------------------------------------------
    t_stand = rng.uniform(0.3, 0.6)
    v = float(np.clip(person.walk_speed + 0.05 * rng.standard_normal(), 0.6, 1.1))
    y_stop = float(np.clip(person.stop_y + 0.02 * rng.standard_normal(), 0.45, 0.65))
    x_stop = kx + shoulder_half + rng.uniform(-0.04, 0.04)
    start = np.array([x_stop + rng.uniform(-0.25, 0.25), rng.uniform(2.0, 2.8)])
    stop = np.array([x_stop, y_stop])
    L = float(np.linalg.norm(stop - start))
    dir_w = (stop - start) / L
    Ta, Td = rng.uniform(0.5, 0.8), rng.uniform(0.6, 0.9)
    Tc = L / v - (Td - Ta) / 2.0
    t_walk_end = t_stand + Tc + Td
    t_g0 = t_walk_end + rng.uniform(0.15, 0.4)
    T_g = float(np.clip(person.reach_s + 0.1 * rng.standard_normal(), 0.8, 1.5))
    t_p0 = t_g0 + T_g + rng.uniform(0.2, 0.5)
    alpha_f = dr(rng.uniform(60.0, 85.0))
    knob_f = r_knob * np.array([math.cos(phi_knob + alpha_f), math.sin(phi_knob + alpha_f)])
    gamma = dr(rng.uniform(25.0, 45.0))
    end = knob_f + rng.uniform(0.45, 0.55) * np.array([math.cos(gamma), math.sin(gamma)])
    back = end - stop
    step_back = float(np.clip(np.linalg.norm(back), 0.5, 0.9))
    back = back / np.linalg.norm(back) * step_back
    T_p = step_back / rng.uniform(0.35, 0.55)
    t_r0 = t_p0 + T_p + rng.uniform(0.1, 0.35)
    T_r = float(np.clip(person.release_s + 0.08 * rng.standard_normal(), 0.6, 1.2))
    t_end = t_r0 + T_r + rng.uniform(0.5, 0.9)
    theta0 = -math.pi / 2 + dr(rng.uniform(-4.0, 4.0))
    theta1 = theta0 - dr(rng.uniform(10.0, 25.0))
    psi_w = math.atan2(dir_w[1], dir_w[0])
    f_step = 1.5 + 0.4 * (v - 0.6) / 0.5
    a_lat, a_bob = rng.uniform(0.015, 0.03), rng.uniform(0.01, 0.02)
    step_len = v / f_step
    grip = rng.uniform(-1.0, 1.0, 3)
    grip *= rng.uniform(0.003, 0.015) / np.linalg.norm(grip)   # in the panel's (x, y, z)
    bow = rng.uniform(0.02, 0.05)
    dev = rng.standard_normal(3) * 0.006

    # --- sample times ------------------------------------------------------------------
    k = np.arange(int(math.ceil(t_end * RATE_HZ)) + 1)
    tt = k / RATE_HZ + np.clip(0.001 * rng.standard_normal(k.size), -0.003, 0.003)
    keep = rng.random(k.size) > 0.01
    keep[0] = keep[-1] = True
    tt = tt[keep]
    tt[0] = max(tt[0], 0.0)
    N = tt.size

    # --- body root, yaw, gait envelope -------------------------------------------------
    tw = tt - t_stand
    s_w = v * (Ta * _mj_int(tw / Ta) - Td * _mj_int((tw - Tc) / Td))
    s_w = np.clip(s_w, 0.0, L)
    speed_w = v * (_mj(tw / Ta) - _mj((tw - Tc) / Td)) * (tw > 0)
    up = (tt - t_p0) / T_p
    m_p = _mj(up)
    env_p = np.where((up > 0) & (up < 1), 30 * np.clip(up, 0, 1)**2 * (1 - np.clip(up, 0, 1))**2
                     / 1.875, 0.0)
    env = np.clip(speed_w / v, 0.0, 1.0) + 0.5 * env_p
    root = start + s_w[:, None] * dir_w + m_p[:, None] * back
    yaw = psi_w + (theta0 - psi_w) * _mj((s_w / L - 0.55) / 0.45) + (theta1 - theta0) * m_p
    phase = math.pi * f_step * tt
    f = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros(N)])
    l = np.column_stack([-np.sin(yaw), np.cos(yaw), np.zeros(N)])
    zup = np.array([0.0, 0.0, 1.0])
    base = np.column_stack([root, np.zeros(N)])
    sway = ((a_lat * np.sin(phase) * env)[:, None] * l
            + (a_bob * np.cos(2 * phase) * env)[:, None] * zup)

    def at(fw, lat, height):
        return base + fw[:, None] * f + lat[:, None] * l + height[:, None] * zup

    ones = np.ones(N)
    J = np.zeros((N, len(JOINTS), 3))
    hip_z, sh_z = 0.52 * H * s_leg, 0.81 * H * s_trunk
    J[:, _J["HIP_CENTER"]] = at(0 * ones, 0 * ones, 0.55 * H * s_leg * ones) + sway
    J[:, _J["SPINE"]] = at(-0.01 * H * ones, 0 * ones, 0.64 * H * s_trunk * ones) + sway
    J[:, _J["SHOULDER_CENTER"]] = at(0 * ones, 0 * ones, 0.82 * H * s_trunk * ones) + sway
    J[:, _J["HEAD"]] = at(0.01 * H * ones, 0 * ones, 0.925 * H * s_trunk * ones) + sway
    fwd_foot = 0.5 * step_len * np.sin(phase) * env
    for side, sg in (("LEFT", 1.0), ("RIGHT", -1.0)):
        J[:, _J[f"HIP_{side}"]] = at(0 * ones, sg * 0.07 * H * s_w * ones, hip_z * ones) + sway
        J[:, _J[f"SHOULDER_{side}"]] = at(0 * ones, sg * shoulder_half * ones, sh_z * ones) + sway
        ff = sg * fwd_foot
        lift = 0.04 * np.maximum(0.0, sg * np.cos(phase)) * env
        ankle = at(ff, sg * 0.06 * H * s_w * ones, 0.039 * H * ones + lift)
        J[:, _J[f"ANKLE_{side}"]] = ankle
        J[:, _J[f"FOOT_{side}"]] = ankle + 0.07 * H * f - 0.02 * H * zup
        J[:, _J[f"KNEE_{side}"]] = 0.5 * (J[:, _J[f"HIP_{side}"]] + ankle) + 0.02 * H * f
    upper, lower = 0.186 * H * s_arm, (0.146 + 0.05) * H * s_arm
    reach = upper + lower

    def rest_hand(side, sg):
        swing = -sg * 0.35 * fwd_foot
        sh = J[:, _J[f"SHOULDER_{side}"]]
        return sh + (0.03 * H + swing)[:, None] * f + sg * 0.03 * H * l - 0.97 * reach * zup

    hand_L = rest_hand("LEFT", 1.0)
    hand_R = rest_hand("RIGHT", -1.0)
    # The right hand's task: reach, hold the knob, release.
    alpha = alpha_f * m_p
    knob = np.column_stack([r_knob * np.cos(phi_knob + alpha), r_knob * np.sin(phi_knob + alpha),
                            kz * ones])
    c, s = np.cos(alpha), np.sin(alpha)
    grip_D = np.column_stack([c * grip[0] - s * grip[1], s * grip[0] + c * grip[1],
                              grip[2] * ones])
    on_knob = knob + grip_D
    i_g0 = int(np.searchsorted(tt, t_g0))
    ug = (tt - t_g0) / T_g
    rest0 = hand_R[min(i_g0, N - 1)]
    target0 = on_knob[min(i_g0, N - 1)]
    reach_path = (rest0 + (target0 - rest0) * _mj(ug)[:, None]
                  + (16.0 * np.clip(ug, 0, 1)**2 * (1.0 - np.clip(ug, 0, 1))**2)[:, None]
                  * (bow * (zup + f[min(i_g0, N - 1)]) / math.sqrt(2) + dev))
    ur = (tt - t_r0) / T_r
    i_r0 = int(np.searchsorted(tt, t_r0))
    release_from = on_knob[min(i_r0, N - 1)]
    release_path = release_from + (hand_R - release_from) * _mj(ur)[:, None]
    hand = np.where((tt < t_g0)[:, None], hand_R,
                    np.where((tt < t_g0 + T_g)[:, None], reach_path,
                             np.where((tt < t_r0)[:, None], on_knob, release_path)))
    for side, sg, hd in (("LEFT", 1.0, hand_L), ("RIGHT", -1.0, hand)):
        sh = J[:, _J[f"SHOULDER_{side}"]]
        pole = -0.3 * f + sg * 0.5 * l - 1.0 * zup
        elbow, wrist = _arm(sh, hd, upper, lower, pole)
        J[:, _J[f"ELBOW_{side}"]], J[:, _J[f"WRIST_{side}"]] = elbow, wrist
        J[:, _J[f"HAND_{side}"]] = hd

    # --- the camera and the Kinect's errors --------------------------------------------
    R_DK, p_DK = _camera(rng)
    P = (J - p_DK) @ R_DK            # camera coordinates
    depth = P[..., 2]
    if np.min(depth) < 0.8:
        raise ConfigError(f"synthetic trial P{person.number:02d}_T{trial:02d}: a joint came "
                          f"within {np.min(depth):.2f} m of the camera (below the Kinect's "
                          "range); this is a generator bug, report it")
    sigma = 0.01 * (depth / 2.0) ** 2
    state = np.full((N, len(JOINTS)), TRACKED, dtype=np.int8)
    noise = rng.standard_normal(P.shape) * sigma[..., None]
    far_side = [_J[n] for n in ("HAND_LEFT", "WRIST_LEFT", "ELBOW_LEFT", "FOOT_LEFT",
                                "ANKLE_LEFT", "KNEE_LEFT")]
    for _ in range(int(rng.integers(0, 5))):
        j = int(rng.choice(far_side)) if rng.random() < 0.7 else int(rng.integers(len(JOINTS)))
        n = int(rng.integers(5, 21))
        a = int(rng.integers(0, max(N - n, 1)))
        state[a:a + n, j] = INFERRED
        noise[a:a + n, j] = noise[a:a + n, j] * 3.0 + 0.02 * rng.standard_normal(3) / math.sqrt(3)
    if rng.random() < 0.35:
        for _ in range(int(rng.integers(1, 3))):
            j = int(rng.integers(len(JOINTS)))
            n = int(rng.integers(1, 6))
            a = int(rng.integers(1, max(N - n - 1, 2)))
            state[a:a + n, j] = NOT_TRACKED
    if long_dropout:
        a = int(np.searchsorted(tt, t_g0 + 0.2 * T_g))
        n = int(math.ceil(_LONG_DROPOUT_S * RATE_HZ))
        state[a:a + n, _J["HAND_RIGHT"]] = NOT_TRACKED
    meas = P + noise
    meas[state == NOT_TRACKED] = np.nan

    # --- the door in the camera frame, the clock, the ground truth ------------------------
    to_cam = lambda p: (np.asarray(p, dtype=float) - p_DK) @ R_DK  # noqa: E731
    door = DoorInCamera(
        hinge_bottom=to_cam([0.0, 0.0, 0.0]), hinge_top=to_cam([0.0, 0.0, HUMAN_DOOR["height_m"]]),
        knob=to_cam([kx, ky, kz]), width_m=w, height_m=HUMAN_DOOR["height_m"],
        knob_inset_m=HUMAN_DOOR["knob_inset_m"], knob_offset_m=HUMAN_DOOR["knob_offset_m"],
        opens_towards_camera=bool(p_DK[1] > 0))
    t0 = round(float(rng.uniform(5.0, 50.0)), 3)
    t_rec = tt + t0
    bounds = [t_rec[0], t_g0 + t0, t_p0 + t0, t_r0 + t0, t_rec[-1]]
    segments_s = {b: [round(float(bounds[i]), 6), round(float(bounds[i + 1]), 6)]
                  for i, b in enumerate(BEHAVIOURS)}
    gt = {
        "note": "synthetic (hoap_drake.learning.demos.synthetic_door); times on the CSV's clock",
        "segments_s": segments_s,
        "door_angle_rad": [round(float(a), 5) for a in alpha],
        "door_angle_max_rad": round(float(alpha_f), 6),
        "approach_speed_mps": round(v, 6),
        "step_back_m": round(step_back, 6),
        "grip_offset_m": round(float(np.linalg.norm(grip)), 6),
    }
    rec = SkeletonTrial(participant=person.number, trial=trial, t=t_rec, positions=meas,
                        state=state, height_m=round(person.height, 4), weight_kg=person.weight,
                        hand="right", door=door, ground_truth=gt)
    return SyntheticDoorTrial(recording=rec, joints_D=J, knob_D=knob, door_angle=alpha,
                              segments_s=segments_s)


def synthetic_door_recordings(*, seed: int = 0, n_participants: int = 9, n_trials: int = 10,
                              long_dropouts=()) -> list[SkeletonTrial]:
    """The ``n_participants x n_trials`` synthetic recordings in memory, in (participant,
    trial) order, as ``write_skeleton_trial`` takes them (module docstring). ``long_dropouts``:
    (participant, trial) pairs that get a 0.6 s loss of the right hand (the reader rejects
    them)."""
    if not (1 <= int(n_participants) <= 99 and 1 <= int(n_trials) <= 99):
        raise ConfigError(f"n_participants = {n_participants}, n_trials = {n_trials}: each must "
                          "be in 1..99 (two digits in the file names)")
    long = {(int(p), int(t)) for p, t in long_dropouts}
    unknown = sorted(pt for pt in long if not (1 <= pt[0] <= n_participants
                                               and 1 <= pt[1] <= n_trials))
    if unknown:
        raise ConfigError(f"long_dropouts: {unknown} are not among the generated trials")
    people = synthetic_people(int(n_participants), np.random.default_rng([int(seed), 0]))
    recordings = []
    for person in people:
        for trial in range(1, int(n_trials) + 1):
            rng = np.random.default_rng([int(seed), person.number, trial])
            syn = synthetic_door_trial(person, trial, rng,
                                       long_dropout=(person.number, trial) in long)
            recordings.append(syn.recording)
    return recordings


def generate_door_demonstrations(out_dir, *, seed: int = 0, n_participants: int = 9,
                                 n_trials: int = 10, long_dropouts=()) -> list[Path]:
    """Write ``synthetic_door_recordings(...)`` to ``out_dir``; returns the CSV paths in
    (participant, trial) order."""
    recordings = synthetic_door_recordings(seed=seed, n_participants=n_participants,
                                           n_trials=n_trials, long_dropouts=long_dropouts)
    out_dir = Path(out_dir)
    paths = [write_skeleton_trial(out_dir, rec)[0] for rec in recordings]
    _log.info("wrote %d synthetic door trials to %s", len(paths), out_dir)
    return paths
