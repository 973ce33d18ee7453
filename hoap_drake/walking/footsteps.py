"""Footstep plans: footsteps, the gait, a plan's phases and their timing, and plan validation.

Thesis 2.3 (walking experiment 2.3.4): each step is a double support (20 % of the step time,
the ZMP moves onto the new stance foot) then a single support (80 %, the other foot swings).
Frames: x forward, y left, z up; a footstep is the (x, y, yaw) in World of a sole frame.

- ``Footstep``, ``GaitConfig``, ``Phase``, ``FootstepPlan`` (``steps[0]`` the foot that swings
  first, ``steps[1]`` the other, ``steps[2:]`` the placed footsteps), ``FootstepSequence``,
  ``validate_plan``, ``leg_reach_step_length``, ``sample_times``.
- Builders: ``walking.footstep_plans``; sampled references: ``walking.support`` (ZMP, support
  polygons), ``walking.swing`` (foot trajectories).

Must not use ``from __future__ import annotations`` (``yaml_load_typed`` needs real types).
Derivations and findings: docs/chapter2.md#footsteps
"""

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from hoap_drake.errors import DataError, ModelError
from hoap_drake.robot import urdf
from hoap_drake.robot.contact import sole_corners_F

SIDES = ("R", "L")

#: Knee flexion of the nominal walking crouch (hip and ankle pitch 25 degrees each).
WALK_KNEE_FLEXION = math.radians(50.0)
#: Least knee flexion allowed at full reach (keeps the leg away from the straight-knee singularity).
MIN_KNEE_FLEXION = math.radians(20.0)


def leg_reach_step_length(walk_knee: float = WALK_KNEE_FLEXION,
                          min_knee: float = MIN_KNEE_FLEXION) -> float:
    """The longest step the legs reach, m (the default ``GaitConfig.max_step_length``).

    Hips at the nominal crouch height over the ankles, each leg reaching s / 2 with the knee bent
    at least ``min_knee``: s = 2 sqrt(l_max^2 - h^2), 0.163 m at 50 / 20 degrees
    (docs/chapter2.md#leg-reach).
    """
    leg = urdf.THIGH + urdf.SHANK
    h = leg * math.cos(walk_knee / 2)
    l_max = leg * math.cos(min_knee / 2)
    if l_max <= h:
        raise ModelError(f"leg_reach_step_length: min_knee {min_knee:.3f} rad must be less than "
                         f"walk_knee {walk_knee:.3f} rad; lower min_knee")
    return 2.0 * math.sqrt(l_max ** 2 - h ** 2)


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a, dtype=float) + math.pi) % (2 * math.pi) - math.pi


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def sole_centre_S(side: str) -> np.ndarray:
    """The geometric centre of a sole in its sole frame (x, y), m: 14 mm ahead, 5 mm outboard."""
    out = -1.0 if side == "R" else 1.0
    return np.array([(urdf.SOLE_TOE - urdf.SOLE_HEEL) / 2,
                     out * (urdf.SOLE_OUTBOARD - urdf.SOLE_INBOARD) / 2])


def _ccw(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    area2 = np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    return poly if area2 > 0 else poly[::-1]


# Corners of each sole in its sole frame, counter-clockwise (4 x 2).
_SOLE_CORNERS_S = {side: _ccw(sole_corners_F(side)[[0, 1, 3, 2], :2]) for side in SIDES}


@dataclass(frozen=True)
class Footstep:
    """A foot's sole frame on the floor: side "R" or "L", position (x, y) in m, yaw in rad."""

    side: str
    x: float
    y: float
    yaw: float

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    def to_world(self, p_S) -> np.ndarray:
        """Points (..., 2) in this sole frame -> World (x, y)."""
        return np.asarray(p_S, dtype=float) @ _rot(self.yaw).T + self.xy

    def to_local(self, p_W) -> np.ndarray:
        """Points (..., 2) in World (x, y) -> this sole frame."""
        return (np.asarray(p_W, dtype=float) - self.xy) @ _rot(self.yaw)

    def sole_centre(self) -> np.ndarray:
        """The sole's geometric centre in World (x, y)."""
        return self.to_world(sole_centre_S(self.side))

    def corners(self) -> np.ndarray:
        """The sole's four corners in World (4 x 2), counter-clockwise."""
        return self.to_world(_SOLE_CORNERS_S[self.side])


@dataclass
class GaitConfig:
    """Gait parameters (SI units). Loadable with ``pydrake.common.yaml.yaml_load_typed``.

    Fields:
      step_length: advance of each footstep over the previous one, m; negative walks backwards.
      step_width: nominal lateral distance between the ankles, m (the hips' 78 mm).
      step_time: one step, double plus single support, s.
      double_support_fraction: share of a step in double support (thesis: 0.2).
      swing_height: sole clearance at mid-swing, m.
      initial_hold: double-support ZMP hold before the first step, s.
      final_hold: hold at the end, after the final transfer, s.
      max_step_length: reach limit (see ``leg_reach_step_length``), m.
      max_step_yaw: largest yaw of a footstep relative to the stance foot, rad.

    The loader sets fields one by one, so call ``validate()`` after loading; the plan builders
    and ``validate_plan`` do.
    """

    step_length: float = 0.04
    step_width: float = 0.078
    step_time: float = 0.8
    double_support_fraction: float = 0.2
    swing_height: float = 0.02
    initial_hold: float = 1.0
    final_hold: float = 1.0
    max_step_length: float = leg_reach_step_length()
    max_step_yaw: float = 0.2

    def __post_init__(self):
        self.validate()

    @property
    def double_support_time(self) -> float:
        return self.double_support_fraction * self.step_time

    @property
    def single_support_time(self) -> float:
        return self.step_time - self.double_support_time

    def validate(self) -> "GaitConfig":
        """Raises ModelError naming the first invalid field; returns self."""
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ModelError(f"GaitConfig.{f.name} = {v!r}: must be a finite number; "
                                 f"set it to e.g. {f.default}")

        def bad(name, rule):
            raise ModelError(f"GaitConfig.{name} = {getattr(self, name)!r}: {rule}")

        if not 0.0 < self.max_step_length <= 2 * (urdf.THIGH + urdf.SHANK):
            bad("max_step_length", f"must be in (0, {2 * (urdf.THIGH + urdf.SHANK):.3f}] m "
                                   f"(twice the leg); the legs reach {leg_reach_step_length():.3f}")
        if self.step_length == 0.0 or abs(self.step_length) > self.max_step_length:
            bad("step_length", f"must be nonzero and within +-max_step_length "
                               f"{self.max_step_length:.3f} m; use e.g. 0.04 (negative: backwards)")
        if self.step_width <= 2 * urdf.SOLE_INBOARD:
            bad("step_width", f"the soles overlap below {2 * urdf.SOLE_INBOARD:.3f} m "
                              f"(inboard edges 31.5 mm from the ankles); use e.g. 0.078")
        if self.step_width > self.max_step_length + 2 * urdf.HIP_OFFSET[1]:
            bad("step_width", "is beyond the legs' lateral reach; use e.g. 0.078")
        if self.step_time <= 0.0:
            bad("step_time", "must be positive, s; use e.g. 0.8")
        if not 0.0 < self.double_support_fraction < 1.0:
            bad("double_support_fraction", "must be in (0, 1); the thesis uses 0.2")
        if not 0.0 < self.swing_height < urdf.THIGH + urdf.SHANK:
            bad("swing_height", "must be positive and below the leg length, m; use e.g. 0.02")
        if self.initial_hold < 0.0:
            bad("initial_hold", "must be >= 0 s; use e.g. 1.0 (start with a ZMP hold)")
        if self.final_hold < 0.0:
            bad("final_hold", "must be >= 0 s; use e.g. 1.0")
        if not 0.0 < self.max_step_yaw <= math.pi / 2:
            bad("max_step_yaw", "must be in (0, pi/2] rad; use e.g. 0.2")
        return self


@dataclass(frozen=True)
class Phase:
    """One phase of a plan on [t0, t1).

    kind "double" (both feet on the floor) or "single"; ``stance`` the sides in contact;
    ``swing`` the swinging side (None in double support) and its start / target footsteps;
    ``step`` the step index (None for the initial hold, final transfer and final hold);
    ``support`` the footsteps in contact; the ZMP reference goes from ``zmp_from`` to
    ``zmp_to`` over the phase (the two are equal in single support and in the holds).
    """

    t0: float
    t1: float
    kind: str
    stance: tuple
    swing: str | None = None
    swing_from: Footstep | None = None
    swing_to: Footstep | None = None
    step: int | None = None
    support: tuple = ()
    zmp_from: tuple = (0.0, 0.0)
    zmp_to: tuple = (0.0, 0.0)


@dataclass
class FootstepPlan:
    """The initial feet and the placed footsteps (see the module's conventions) and the gait."""

    steps: list[Footstep]
    gait: GaitConfig = field(default_factory=GaitConfig)

    @property
    def n_steps(self) -> int:
        """Number of steps taken (swings)."""
        return max(len(self.steps) - 2, 0)

    @property
    def duration(self) -> float:
        g = self.gait
        tail = g.double_support_time if self.n_steps > 0 else 0.0
        return g.initial_hold + self.n_steps * g.step_time + tail + g.final_hold

    def step_start_time(self, i: int) -> float:
        """Start of step i's double support, s."""
        return self.gait.initial_hold + i * self.gait.step_time

    def final_feet(self) -> tuple[Footstep, Footstep]:
        return self.steps[-2], self.steps[-1]

    def phases(self) -> list[Phase]:
        """The phases covering [0, duration], in order."""
        _check_structure(self)
        g = self.gait
        s = self.steps
        tds, tss = g.double_support_time, g.single_support_time

        def mid(a, b):
            return tuple((a.sole_centre() + b.sole_centre()) / 2)

        def centre(a):
            return tuple(a.sole_centre())

        def sides(*feet):
            return tuple(sorted((f.side for f in feet), key=SIDES.index))

        out = []
        t = 0.0
        z = mid(s[0], s[1])
        out.append(Phase(t, t + g.initial_hold, "double", sides(s[0], s[1]),
                         support=(s[0], s[1]), zmp_from=z, zmp_to=z))
        t += g.initial_hold
        for i in range(self.n_steps):
            frm, stance, to = s[i], s[i + 1], s[i + 2]
            z_next = centre(stance)
            out.append(Phase(t, t + tds, "double", sides(frm, stance), step=i,
                             support=(frm, stance), zmp_from=z, zmp_to=z_next))
            t += tds
            z = z_next
            out.append(Phase(t, t + tss, "single", (stance.side,), swing=frm.side,
                             swing_from=frm, swing_to=to, step=i, support=(stance,),
                             zmp_from=z, zmp_to=z))
            t += tss
        a, b = s[-2], s[-1]
        z_end = mid(a, b)
        if self.n_steps > 0:
            out.append(Phase(t, t + tds, "double", sides(a, b), support=(a, b),
                             zmp_from=z, zmp_to=z_end))
            t += tds
        out.append(Phase(t, t + g.final_hold, "double", sides(a, b), support=(a, b),
                         zmp_from=z_end, zmp_to=z_end))
        return out


@dataclass
class FootstepSequence:
    """Footstep plans walked one after another, e.g. walk up to a door, stand, walk back.

    Each plan starts where the previous one ends: its initial feet are the previous plan's
    final feet (same sides, poses within 1e-9 m / rad), so the holds at the junction (the
    previous ``final_hold`` and the next ``initial_hold``) are one standing pause with the ZMP at
    the midpoint of the feet. Plans may differ in their gait (e.g. a negative ``step_length``
    walks backwards) but not in ``swing_height``. It offers what the sampled references use
    (``phases``, ``duration``, ``gait``, the initial ``steps``), so `zmp_reference`,
    `support_halfplanes` and `foot_trajectories` take it like a single plan.
    """

    plans: list

    def __post_init__(self):
        if not self.plans:
            raise DataError("FootstepSequence: no plans; give at least one FootstepPlan")
        for i, p in enumerate(self.plans):
            if not isinstance(p, FootstepPlan):
                raise DataError(f"FootstepSequence.plans[{i}] is a {type(p).__name__}, "
                                "not a FootstepPlan")
        h = self.plans[0].gait.swing_height
        for i, (a, b) in enumerate(zip(self.plans[:-1], self.plans[1:]), start=1):
            if b.gait.swing_height != h:
                raise DataError(f"FootstepSequence.plans[{i}]: swing_height "
                                f"{b.gait.swing_height} differs from the first plan's {h}")
            end = {f.side: f for f in a.final_feet()}
            for f in b.steps[:2]:
                e = end[f.side]
                gap = max(abs(f.x - e.x), abs(f.y - e.y), abs(float(wrap_angle(f.yaw - e.yaw))))
                if gap > 1e-9:
                    raise DataError(
                        f"FootstepSequence.plans[{i}]: its initial {f.side} foot "
                        f"({f.x:.4f}, {f.y:.4f}, {f.yaw:.4f}) is not where plans[{i - 1}] leaves "
                        f"it ({e.x:.4f}, {e.y:.4f}, {e.yaw:.4f}); start each plan from the "
                        "previous plan's final feet")

    @property
    def gait(self) -> GaitConfig:
        """The first plan's gait (all share ``swing_height``, which the swing uses)."""
        return self.plans[0].gait

    @property
    def steps(self) -> list:
        """The initial feet of the first plan, then every plan's placed footsteps in order."""
        out = list(self.plans[0].steps)
        for p in self.plans[1:]:
            out.extend(p.steps[2:])
        return out

    @property
    def n_steps(self) -> int:
        return sum(p.n_steps for p in self.plans)

    @property
    def duration(self) -> float:
        return float(sum(p.duration for p in self.plans))

    def start_times(self) -> list[float]:
        """When each plan starts, s."""
        return [float(t) for t in np.r_[0.0, np.cumsum([p.duration for p in self.plans])[:-1]]]

    def final_feet(self) -> tuple[Footstep, Footstep]:
        return self.plans[-1].final_feet()

    def phases(self) -> list[Phase]:
        """The plans' phases in order, shifted to the sequence's clock; step indices count
        across the plans."""
        out, step0 = [], 0
        for t0, p in zip(self.start_times(), self.plans):
            for ph in p.phases():
                out.append(dataclasses.replace(
                    ph, t0=ph.t0 + t0, t1=ph.t1 + t0,
                    step=None if ph.step is None else ph.step + step0))
            step0 += p.n_steps
        return out

# ---------------------------------------------------------------------------------------------
# Validation

def _check_structure(plan: FootstepPlan) -> None:
    s = plan.steps
    if len(s) < 2:
        raise DataError(f"FootstepPlan: {len(s)} footsteps; it needs at least the two initial feet "
                        "(steps[0] the first to swing, steps[1] the other)")
    for k, f in enumerate(s):
        if not isinstance(f, Footstep):
            raise DataError(f"FootstepPlan.steps[{k}] is a {type(f).__name__}, not a Footstep")
        if f.side not in SIDES:
            raise DataError(f"FootstepPlan.steps[{k}].side = {f.side!r}: must be 'R' or 'L'")
        if not all(math.isfinite(v) for v in (f.x, f.y, f.yaw)):
            raise DataError(f"FootstepPlan.steps[{k}] = ({f.x}, {f.y}, {f.yaw}): not finite")
    if s[0].side == s[1].side:
        raise DataError(f"FootstepPlan: the initial feet steps[0], steps[1] are both "
                        f"{s[0].side!r}; give one right and one left foot")
    for k in range(2, len(s)):
        if s[k].side != s[k - 2].side:
            raise DataError(f"FootstepPlan.steps[{k}] (step {k - 2}) is {s[k].side!r} but sides "
                            f"must alternate: expected {s[k - 2].side!r}")


def _polygons_overlap(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> bool:
    """True if two convex polygons share more than a boundary (separating-axis test)."""
    for P in (A, B):
        e = np.roll(P, -1, axis=0) - P
        normals = np.c_[e[:, 1], -e[:, 0]]
        for n in normals:
            pa, pb = A @ n, B @ n
            if pa.max() <= pb.min() + tol * np.linalg.norm(n) or \
                    pb.max() <= pa.min() + tol * np.linalg.norm(n):
                return False
    return True


def _quintic(tau):
    tau = np.clip(tau, 0.0, 1.0)
    return tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)


def _check_pair(stance: Footstep, foot: Footstep, where: str) -> None:
    """The foot must be on its side of the stance foot, soles apart."""
    p = stance.to_local(foot.xy)
    if (foot.side == "L" and p[1] <= 0) or (foot.side == "R" and p[1] >= 0):
        raise DataError(f"{where}: the left foot is on the right of the right foot "
                        f"(lateral offset {p[1]:+.3f} m in the {stance.side} stance frame); "
                        "swap or move the footstep")
    if _polygons_overlap(stance.corners(), foot.corners()):
        raise DataError(f"{where}: the {foot.side} sole at ({foot.x:.3f}, {foot.y:.3f}) overlaps "
                        f"the {stance.side} stance sole at ({stance.x:.3f}, {stance.y:.3f}); "
                        "widen or move the footstep")


def validate_plan(plan: FootstepPlan) -> FootstepPlan:
    """Checks a plan; raises DataError naming the step (index, start time) and the limit.

    Checks: structure (sides alternate), the initial feet apart and in order, and for each step
    the target on its side of the stance foot, the soles not overlapping at touch-down nor along
    the swing, the reach (``max_step_length``) and the yaw relative to the stance foot
    (``max_step_yaw``). Returns the plan.
    """
    if not isinstance(plan.gait, GaitConfig):
        raise DataError(f"FootstepPlan.gait is a {type(plan.gait).__name__}, not a GaitConfig")
    g = plan.gait.validate()
    _check_structure(plan)
    s = plan.steps
    _check_pair(s[1], s[0], "initial feet")
    tau = np.linspace(0.0, 1.0, 9)[1:-1]
    for i in range(plan.n_steps):
        frm, stance, to = s[i], s[i + 1], s[i + 2]
        where = f"step {i} ({to.side} foot, t = {plan.step_start_time(i):.2f} s)"
        _check_pair(stance, to, where)
        # The swing path (the same interpolation as foot_trajectories) must clear the stance sole.
        dyaw = float(wrap_angle(to.yaw - frm.yaw))
        for sv in _quintic(tau):
            q = frm.xy + sv * (to.xy - frm.xy)
            mid = Footstep(frm.side, q[0], q[1], frm.yaw + sv * dyaw)
            if _polygons_overlap(stance.corners(), mid.corners()):
                raise DataError(f"{where}: the swinging sole passes over the {stance.side} stance "
                                f"sole near ({q[0]:.3f}, {q[1]:.3f}); add an intermediate step")
        nominal = np.array([0.0, g.step_width if to.side == "L" else -g.step_width])
        length = float(np.linalg.norm(stance.to_local(to.xy) - nominal))
        if length > g.max_step_length + 1e-9:
            raise DataError(f"{where}: length {length:.3f} m from the stance foot exceeds "
                            f"max_step_length {g.max_step_length:.3f} m; shorten the step")
        yaw = float(wrap_angle(to.yaw - stance.yaw))
        if abs(yaw) > g.max_step_yaw + 1e-9:
            raise DataError(f"{where}: yaw {yaw:+.3f} rad relative to the stance foot exceeds "
                            f"max_step_yaw {g.max_step_yaw:.3f} rad; turn over more steps")
    return plan


# ---------------------------------------------------------------------------------------------
# Sampling

def sample_times(plan: FootstepPlan, T: float) -> np.ndarray:
    """t_k = k T for k = 0 .. ceil(duration / T) (the last sample at or just past the end)."""
    if not (isinstance(T, (int, float)) and math.isfinite(T) and T > 0):
        raise DataError(f"sample period T = {T!r}: must be a positive number of seconds")
    K = math.ceil(plan.duration / T - 1e-9) + 1
    return np.arange(K) * T


def _phase_indices(phases: list[Phase], t: np.ndarray) -> np.ndarray:
    ends = np.array([p.t1 for p in phases])
    idx = np.searchsorted(ends, t + 1e-9, side="right")
    return np.minimum(idx, len(phases) - 1)

