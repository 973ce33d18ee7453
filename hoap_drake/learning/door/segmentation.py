"""Door demonstrations: frame D, states xi, segmentation into the four behaviours (4.3.1).

``load_door_demonstrations(folder)`` / ``door_demos(trials)`` -> ``DoorDemo`` s: each trial
Kalman-smoothed (``kalman``), expressed in the door frame D (``door_frame``), reduced to
``xi = (x_com, y_com, theta_com, x_hand, y_hand, z_hand)`` (``trial_states``, the COM from
``com_weights``) and cut into approach, grasp, pull_back, release (``segment_states``,
``SegmentationConfig``); ``behaviour_trajectories`` per behaviour.

Derivations and findings: docs/chapter4.md#segmentation-into-behaviours
"""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.door.plan import BEHAVIOURS
from hoap_drake.learning.demos.kalman import kalman_smooth
from hoap_drake.learning.demos.skeleton import (
    JOINTS,
    TRIAL_NAME,
    DoorInCamera,
    SkeletonTrial,
    read_skeleton_trial,
)

__all__ = [
    "COM_SEGMENTS",
    "com_weights",
    "DoorFrame",
    "door_frame",
    "SegmentationConfig",
    "TrialStates",
    "trial_states",
    "segment_states",
    "DoorDemo",
    "door_demo",
    "load_door_demonstrations",
    "door_demos",
    "behaviour_trajectories",
]

_log = logging.getLogger(__name__)

#: (mass fraction, proximal joint, distal joint, COM fraction from proximal to distal), with
#: ``{S}`` for LEFT and RIGHT; the trunk is handled apart (hips' to shoulders' midpoint).
COM_SEGMENTS = (
    (0.081, "HEAD", "HEAD", 0.0),
    (0.028, "SHOULDER_{S}", "ELBOW_{S}", 0.436),
    (0.016, "ELBOW_{S}", "WRIST_{S}", 0.430),
    (0.006, "HAND_{S}", "HAND_{S}", 0.0),
    (0.100, "HIP_{S}", "KNEE_{S}", 0.433),
    (0.0465, "KNEE_{S}", "ANKLE_{S}", 0.433),
    (0.0145, "ANKLE_{S}", "FOOT_{S}", 0.5),
)
_TRUNK = 0.497


def com_weights() -> np.ndarray:
    """``(20,)`` weights (``JOINTS`` order, sum 1) with ``COM = sum_j w_j p_j`` (module doc)."""
    w = np.zeros(len(JOINTS))
    idx = JOINTS.index
    for side in ("LEFT", "RIGHT"):
        for j in ("HIP", "SHOULDER"):
            w[idx(f"{j}_{side}")] += _TRUNK / 4
    for frac, a, b, s in COM_SEGMENTS:
        sides = ("LEFT", "RIGHT") if "{S}" in a else ("",)
        for side in sides:
            ja, jb = a.replace("{S}", side), b.replace("{S}", side)
            w[idx(ja)] += frac * (1.0 - s)
            w[idx(jb)] += frac * s
    return w


@dataclasses.dataclass(frozen=True)
class DoorFrame:
    """Frame D of a recording: ``p_D = R_DC p_C + p_DC``; the door's size (m), the closed
    knob ``knob_D`` (3,), its radius about the hinge axis and angle ``phi`` from the panel."""

    R_DC: np.ndarray
    p_DC: np.ndarray
    width: float
    height: float
    knob_D: np.ndarray

    @property
    def knob_radius(self) -> float:
        return float(math.hypot(self.knob_D[0], self.knob_D[1]))

    @property
    def knob_phi(self) -> float:
        return float(math.atan2(self.knob_D[1], self.knob_D[0]))

    def to_door(self, p_C: np.ndarray) -> np.ndarray:
        """Points ``(..., 3)`` from the camera frame to D."""
        return np.asarray(p_C) @ self.R_DC.T + self.p_DC

    def to_camera(self, p_D: np.ndarray) -> np.ndarray:
        """Points ``(..., 3)`` from D to the camera frame."""
        return (np.asarray(p_D) - self.p_DC) @ self.R_DC


def door_frame(door: DoorInCamera, where: str = "door") -> DoorFrame:
    """Frame D from the sidecar's door (see the module docstring); ``DataError`` when the
    geometry is inconsistent (the knob's radius, the opening side, an upside-down axis)."""
    o = np.asarray(door.hinge_bottom, dtype=float)
    z = np.asarray(door.hinge_top, dtype=float) - o
    z /= np.linalg.norm(z)
    if z[1] < 0.5:
        raise DataError(f"{where}: the hinge axis (hinge_bottom -> hinge_top) is "
                        f"{math.degrees(math.acos(np.clip(z[1], -1, 1))):.0f} deg from the "
                        "camera's up (y) axis; check that hinge_top is above hinge_bottom")
    u = np.asarray(door.knob, dtype=float) - o
    knob_z = float(u @ z)
    u_h = u - knob_z * z
    rho = float(np.linalg.norm(u_h))
    a, b = door.width_m - door.knob_inset_m, door.knob_offset_m
    if abs(rho - math.hypot(a, b)) > 0.03:
        raise DataError(f"{where}: the knob is {rho:.3f} m from the hinge axis but width_m - "
                        f"knob_inset_m = {a:.3f} m and knob_offset_m = {b:.3f} m put it at "
                        f"{math.hypot(a, b):.3f} m; fix the door's positions or sizes")
    if not 0.0 < knob_z < door.height_m:
        raise DataError(f"{where}: the knob is {knob_z:.3f} m above hinge_bottom, outside the "
                        f"panel (height_m = {door.height_m}); hinge_bottom must be on the floor")
    v = u_h / rho
    phi = math.atan2(b, a)
    x = v * math.cos(phi) - np.cross(z, v) * math.sin(phi)
    y = np.cross(z, x)
    R_DC = np.vstack([x, y, z])
    p_DC = -R_DC @ o
    cam_y = float(p_DC[1])  # the camera origin's y in D
    if abs(cam_y) < 0.05:
        raise DataError(f"{where}: the camera lies in the door's plane (y_D = {cam_y:.3f} m); "
                        "the opening side cannot be checked")
    if (cam_y > 0) != bool(door.opens_towards_camera):
        raise DataError(
            f"{where}: with the hinge and the knob as given, frame D (x to the latch, z up, "
            f"right-handed) puts the camera at y_D = {cam_y:.2f} m, but opens_towards_camera = "
            f"{door.opens_towards_camera}: either that flag is wrong or the door is hinged on the "
            "right as seen from its opening side, which frame D does not support (mirror the "
            "recording: negate every x, swap LEFT and RIGHT joints and the hand)")
    return DoorFrame(R_DC=R_DC, p_DC=p_DC, width=float(door.width_m),
                     height=float(door.height_m), knob_D=np.array([a, b, knob_z]))


@dataclasses.dataclass(frozen=True)
class SegmentationConfig:
    """Smoothing and segmentation settings (m, s, m/s); see the module docstring."""

    accel_psd: float = 0.5
    noise_std_at_2m: float = 0.01
    inferred_noise_factor: float = 3.0
    max_gap_s: float = 0.25
    knob_tolerance: float = 0.06
    min_contact_s: float = 0.3
    contact_merge_s: float = 0.2
    com_onset_speed: float = 0.05
    hand_onset_speed: float = 0.10
    move_speed: float = 0.25
    min_approach: float = 0.3
    min_rise: float = 0.05
    min_pull_back: float = 0.2
    min_release_drop: float = 0.05

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                raise ConfigError(f"SegmentationConfig.{f.name} = {v!r}: expected a "
                                  "non-negative number")
        for name in ("accel_psd", "noise_std_at_2m", "knob_tolerance", "inferred_noise_factor"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"SegmentationConfig.{name} must be > 0")
        if self.com_onset_speed >= self.move_speed:
            raise ConfigError(f"SegmentationConfig: com_onset_speed ({self.com_onset_speed}) "
                              f"must be below move_speed ({self.move_speed})")


@dataclasses.dataclass
class TrialStates:
    """Smoothed states of one trial in D: ``t`` (N,), ``xi`` / ``xi_dot`` (N, 6) in
    ``STATE_NAMES`` order (m, rad; m/s, rad/s), and the frame."""

    t: np.ndarray
    xi: np.ndarray
    xi_dot: np.ndarray
    frame: DoorFrame


def trial_states(trial: SkeletonTrial, config: SegmentationConfig | None = None) -> TrialStates:
    """Kalman-smooth the joints and compute ``xi``, ``xi_dot`` in D (module docstring)."""
    cfg = config or SegmentationConfig()
    where = f"trial {trial.name}" + (f" ({trial.source})" if trial.source else "")
    frame = door_frame(trial.door, where)
    pos = np.array(trial.positions, dtype=float)
    if trial.filled is not None:
        pos[trial.filled] = np.nan
    pos[trial.state == 0] = np.nan
    depth = np.clip(np.nan_to_num(pos[..., 2], nan=2.0), 0.5, None)
    std = cfg.noise_std_at_2m * (depth / 2.0) ** 2
    std = np.where(trial.state == 1, std * cfg.inferred_noise_factor, std)
    std = np.repeat(std[..., None], 3, axis=2)
    res = kalman_smooth(trial.t, pos, q=cfg.accel_psd, measurement_std=std, where=where)
    p_D = frame.to_door(res.position)                  # (N, 20, 3)
    v_D = res.velocity @ frame.R_DC.T
    w = com_weights()
    com, com_v = w @ p_D, w @ v_D                      # (N, 3)
    idx = JOINTS.index
    lr = (p_D[:, idx("HIP_LEFT")] - p_D[:, idx("HIP_RIGHT")]
          + p_D[:, idx("SHOULDER_LEFT")] - p_D[:, idx("SHOULDER_RIGHT")])
    lr_v = (v_D[:, idx("HIP_LEFT")] - v_D[:, idx("HIP_RIGHT")]
            + v_D[:, idx("SHOULDER_LEFT")] - v_D[:, idx("SHOULDER_RIGHT")])
    hx, hy = lr[:, 0], lr[:, 1]
    theta = np.unwrap(np.arctan2(-hx, hy))
    theta_dot = (hx * lr_v[:, 1] - hy * lr_v[:, 0]) / np.maximum(hx * hx + hy * hy, 1e-12)
    hand = f"HAND_{trial.hand.upper()}"
    xi = np.column_stack([com[:, 0], com[:, 1], theta, p_D[:, idx(hand)]])
    xi_dot = np.column_stack([com_v[:, 0], com_v[:, 1], theta_dot, v_D[:, idx(hand)]])
    return TrialStates(t=np.asarray(trial.t, dtype=float), xi=xi, xi_dot=xi_dot, frame=frame)


def _runs(mask):
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(padded)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _back(rate: np.ndarray, k: int, threshold: float, lo: int) -> int:
    """Walk back from frame ``k`` while ``rate[k - 1] > threshold`` and ``k - 1 >= lo``."""
    while k - 1 >= lo and rate[k - 1] > threshold:
        k -= 1
    return k


def _onset(t: np.ndarray, rate: np.ndarray, k: int, threshold: float, lo: int,
           hi: int | None = None) -> int:
    """Onset of a motion from rest that is under way at frame ``k`` (module docstring): the
    crossing t1 of ``threshold`` walking back from ``k``, the crossing t2 of ``4 threshold``
    walking back from the rate's peak in ``[t1, hi]`` (default ``hi = k``), and
    the onset ``2 t1 - t2`` (speed growing as (t - t0)^2), as a frame index ``>= lo``."""
    k = min(k, rate.size - 1)
    k1 = _back(rate, k, threshold, lo)
    hi = k if hi is None else min(max(hi, k), rate.size - 1)
    peak = k1 + int(np.argmax(rate[k1:hi + 1]))
    if rate[peak] <= 4.0 * threshold:   # too slow a motion to extrapolate: keep the crossing
        return k1
    k2 = _back(rate, peak, 4.0 * threshold, k1)
    t0 = 2.0 * t[k1] - t[k2]
    return max(int(np.searchsorted(t, t0 - 1e-9)), lo)


def segment_states(t: np.ndarray, xi: np.ndarray, xi_dot: np.ndarray, frame: DoorFrame,
                   config: SegmentationConfig | None = None, where: str = "trial"
                   ) -> dict[str, slice]:
    """The four behaviours of one trial (module docstring, rules 1-5) as frame slices.

    Raises ``DataError`` naming ``where`` and the behaviour that never occurs.
    """
    cfg = config or SegmentationConfig()
    t = np.asarray(t, dtype=float)
    n = t.size
    h, hv = xi[:, 3:6], xi_dot[:, 3:6]
    com_v = xi_dot[:, 0:2]
    rk, zk, phi = frame.knob_radius, float(frame.knob_D[2]), frame.knob_phi
    # 1. contact with the knob's arc.
    rho = np.hypot(h[:, 0], h[:, 1])
    ang = np.arctan2(h[:, 1], h[:, 0]) - phi
    d_arc = np.hypot(rho - rk, h[:, 2] - zk)
    d_arc = np.where((ang > -0.25) & (ang < 2.0), d_arc, np.inf)
    on = d_arc < cfg.knob_tolerance
    runs = _runs(on)
    merged = []
    for a, b in runs:
        if merged and t[a] - t[merged[-1][1] - 1] <= cfg.contact_merge_s:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    merged = [(a, b) for a, b in merged if t[b - 1] - t[a] >= cfg.min_contact_s]
    if not merged:
        k = int(np.argmin(np.where(np.isfinite(d_arc), d_arc, 1e9)))
        dist = np.linalg.norm(h - frame.knob_D, axis=1)
        raise DataError(f"{where}: behaviour 'grasp' never occurs: the hand never stays within "
                        f"knob_tolerance = {cfg.knob_tolerance} m of the knob for "
                        f"{cfg.min_contact_s} s (closest {min(d_arc[k], dist.min()):.3f} m, at "
                        f"t = {t[k] - t[0]:.2f} s); check the door geometry in the sidecar")
    c0, c1 = max(merged, key=lambda r: t[r[1] - 1] - t[r[0]])
    # 2. grasp onset.
    rel = h - frame.knob_D
    approach_rate = -np.einsum("ij,ij->i", rel, hv) / np.maximum(np.linalg.norm(rel, axis=1), 1e-9)
    com_speed = np.linalg.norm(com_v, axis=1)
    moving = np.flatnonzero(com_speed[:c0] > cfg.move_speed)
    k_stop = int(moving[-1]) + 1 if moving.size else 0
    s2 = max(_onset(t, approach_rate, c0, cfg.hand_onset_speed, 0), k_stop)
    if s2 >= c0:
        s2 = max(c0 - 1, 0)
    y0 = xi[:s2 + 1, 1]
    if s2 == 0 or float(np.max(y0) - xi[s2, 1]) < cfg.min_approach:
        got = float(np.max(y0) - xi[s2, 1]) if s2 > 0 else 0.0
        raise DataError(f"{where}: behaviour 'approach' never occurs: before the hand rises "
                        f"(t = {t[s2] - t[0]:.2f} s) the COM comes only {got:.2f} m closer to the "
                        f"door, less than min_approach = {cfg.min_approach} m")
    rise = float(np.median(h[c0:c1, 2]) - h[s2, 2])
    if rise < cfg.min_rise:
        raise DataError(f"{where}: behaviour 'grasp' never occurs: the hand reaches the knob at "
                        f"t = {t[c0] - t[0]:.2f} s but holds it only {rise:.3f} m above "
                        "where it was at "
                        f"t = {t[s2] - t[0]:.2f} s (min_rise = {cfg.min_rise} m)")
    # 3. pull-back onset.
    retreat = xi_dot[:, 1]
    fast = np.flatnonzero(retreat[c0 + 1:c1] > cfg.move_speed)
    if not fast.size:
        raise DataError(f"{where}: behaviour 'pull_back' never occurs: while the hand is on the "
                        f"knob (t = {t[c0] - t[0]:.2f} to {t[c1 - 1] - t[0]:.2f} s) the COM never "
                        f"moves back faster than move_speed = {cfg.move_speed} m/s")
    s3 = _onset(t, retreat, c0 + 1 + int(fast[0]), cfg.com_onset_speed, c0 + 1, c1 - 1)
    # 4. release onset.
    if c1 >= n:
        raise DataError(f"{where}: behaviour 'release' never occurs: the hand is still on the "
                        "knob when the recording ends")
    rel_arc = np.column_stack([(rho - rk) * h[:, 0] / np.maximum(rho, 1e-9),
                               (rho - rk) * h[:, 1] / np.maximum(rho, 1e-9), h[:, 2] - zk])
    leave_rate = np.einsum("ij,ij->i", rel_arc, hv) / np.maximum(
        np.linalg.norm(rel_arc, axis=1), 1e-9)
    s4 = _onset(t, leave_rate, c1, cfg.hand_onset_speed, s3 + 1, n - 1)
    pulled = float(np.max(xi[s3:s4 + 1, 1]) - xi[s3, 1])
    if pulled < cfg.min_pull_back:
        raise DataError(f"{where}: behaviour 'pull_back' never occurs: the COM retreats only "
                        f"{pulled:.2f} m from the door (min_pull_back = {cfg.min_pull_back} m)")
    drop = float(h[s4, 2] - np.min(h[s4:, 2]))
    if drop < cfg.min_release_drop:
        raise DataError(f"{where}: behaviour 'release' never occurs: after leaving the knob at "
                        f"t = {t[s4] - t[0]:.2f} s the hand drops only {drop:.3f} m "
                        f"(min_release_drop = {cfg.min_release_drop} m)")
    bounds = (0, s2, s3, s4, n)
    return {name: slice(bounds[i], bounds[i + 1]) for i, name in enumerate(BEHAVIOURS)}


def _door_angle(xi: np.ndarray, segments: dict[str, slice], frame: DoorFrame) -> np.ndarray:
    pb = segments["pull_back"]
    alpha = np.zeros(xi.shape[0])
    a = np.arctan2(xi[pb, 4], xi[pb, 3]) - frame.knob_phi
    alpha[pb] = np.maximum(a, 0.0)
    alpha[pb.stop:] = alpha[pb.stop - 1]
    return alpha


@dataclasses.dataclass
class DoorDemo:
    """One segmented demonstration in frame D.

    ``t`` (N,) s from the recording's start (t[0] = 0); ``xi``, ``xi_dot`` (N, 6) in
    ``STATE_NAMES`` order; ``segments`` behaviour -> frame slice (BEHAVIOURS order, covering
    ``0..N``); the door: ``width``, ``height`` (m), ``knob_D`` (3,) closed knob; ``door_angle``
    (N,) rad (module docstring; ``door_demo`` always sets it, None only in a DoorDemo built by
    hand); the participant's ``height_m``, ``weight_kg``, grasping
    ``hand``; ``source`` the CSV path.
    """

    participant: int
    trial: int
    t: np.ndarray
    xi: np.ndarray
    xi_dot: np.ndarray
    segments: dict
    width: float
    knob_D: np.ndarray
    height: float
    height_m: float
    source: Path | None
    door_angle: np.ndarray | None = None
    weight_kg: float = float("nan")
    hand: str = "right"

    @property
    def name(self) -> str:
        return f"P{self.participant:02d}_T{self.trial:02d}"


def door_demo(trial: SkeletonTrial, config: SegmentationConfig | None = None) -> DoorDemo:
    """Smooth, express in D and segment one trial."""
    cfg = config or SegmentationConfig()
    st = trial_states(trial, cfg)
    where = f"trial {trial.name}" + (f" ({trial.source})" if trial.source else "")
    seg = segment_states(st.t, st.xi, st.xi_dot, st.frame, cfg, where)
    return DoorDemo(participant=trial.participant, trial=trial.trial, t=st.t - st.t[0],
                    xi=st.xi, xi_dot=st.xi_dot, segments=seg, width=st.frame.width,
                    knob_D=st.frame.knob_D.copy(), height=st.frame.height,
                    height_m=trial.height_m, source=trial.source,
                    door_angle=_door_angle(st.xi, seg, st.frame), weight_kg=trial.weight_kg,
                    hand=trial.hand)


def load_door_demonstrations(folder, *, config: SegmentationConfig | None = None
                             ) -> list[DoorDemo]:
    """Read, smooth and segment every ``PNN_TMM.csv`` trial of ``folder`` (sorted by
    participant, trial). ``DataError`` for a missing folder, a folder without trials, or any
    bad trial (the error names it)."""
    if config is not None and not isinstance(config, SegmentationConfig):
        raise ConfigError(f"config: expected a SegmentationConfig, got {type(config).__name__}")
    cfg = config or SegmentationConfig()
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder}: no such folder of door demonstrations")
    csvs = sorted(folder.glob("*.csv"))
    trials = [p for p in csvs if TRIAL_NAME.match(p.stem)]
    for p in csvs:
        if p not in trials:
            _log.warning("%s: ignored, not named PNN_TMM.csv", p)
    if not trials:
        raise DataError(f"{folder}: no trials (PNN_TMM.csv with PNN_TMM.json); generate a "
                        "synthetic set with hoap_drake.learning.demos.synthetic_door."
                        "generate_door_demonstrations(folder) or `hoap-drake door learn` "
                        "without a folder")
    demos = door_demos([read_skeleton_trial(p, max_gap_s=cfg.max_gap_s) for p in trials], cfg)
    _log.info("loaded %d door demonstrations from %s", len(demos), folder)
    return demos


def door_demos(trials, config: SegmentationConfig | None = None) -> list[DoorDemo]:
    """``door_demo`` of every trial (``SkeletonTrial`` as read, e.g. by ``as_read``), sorted
    by (participant, trial)."""
    demos = [door_demo(trial, config) for trial in trials]
    demos.sort(key=lambda d: (d.participant, d.trial))
    return demos


def behaviour_trajectories(demos, name: str) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per trial ``(t from 0, xi (n, 6), xi_dot (n, 6))`` of behaviour ``name``."""
    if name not in BEHAVIOURS:
        raise DataError(f"behaviour {name!r}: expected one of {BEHAVIOURS}")
    out = []
    for d in demos:
        sl = d.segments[name]
        t = d.t[sl]
        out.append((t - t[0], d.xi[sl].copy(), d.xi_dot[sl].copy()))
    return out

