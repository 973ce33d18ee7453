"""Chapter 2 (whole-body mimicking, 2.4) benchmarks for ``hoap-drake bench``, medians of rounds.

- ``retarget``: the time per frame of each retargeter on the same tracks (a shipped clip's
  tags by forward kinematics, scaled to HOAP-3, 60 Hz): the pseudo-inverse of eq. 2.76-2.79
  (`PseudoInverseRetargeter`: both arms and the waist; goal under 1 ms a frame, so a 60 Hz
  stream could be retargeted live) and the QP (`QpRetargeter`: one MathematicalProgram over
  the whole body per frame, OSQP); the ratio QP / pseudo-inverse.
- ``dance``: the realtime factor of a short dance (the `dance` scenario with one primitive, no
  recording) against the bare plant replaying its logged desired states and feed-forward
  torques (`hoap_drake.bench.walking.walk_rtfs`, the same replay as the walk's), same round.
"""

from __future__ import annotations

import statistics

import numpy as np

from hoap_drake.bench.walking import walk_rtfs
from hoap_drake.mimic.clip import DATA_DIR, read_clip, read_skeleton, tag_positions
from hoap_drake.mimic.retarget import (
    Hoap3Tags, PseudoInverseRetargeter, QpRetargeter, scale_tags)
from hoap_drake.scenarios.config import (
    apply_overrides, load_scenario, shipped_scenarios, validate_scenario)

__all__ = ["run_benchmarks", "table_rows", "retarget_costs", "dance_scenario"]

#: The clip and window of the retargeting benchmark, and the short dance's settings.
CLIP = "humanoid3d_dance_b.txt"
DANCE_OVERRIDES = ["task.primitive=b_opening", "simulation_duration=2.0", "record=false"]


def retarget_costs(clip: str = CLIP, frames: int | None = None) -> dict:
    """Median wall time per frame (s) of each retargeter on the clip's scaled tags."""
    c = read_clip(DATA_DIR / clip)
    P = tag_positions(c, read_skeleton())
    t = c.t
    if frames is not None:
        t, P = t[:frames], P[:frames]
    tags = Hoap3Tags()
    targets = scale_tags(P, tags)
    pinv = PseudoInverseRetargeter(tags).run(t, targets, np.gradient(targets, t, axis=0))
    qp = QpRetargeter(tags).run(t, targets, np.ones((t.size, 2), dtype=bool))
    # The first frame settles on its targets (many steps): not a per-frame cost.
    return {"pinv_s": float(np.median(pinv.solve_time[1:])),
            "qp_s": float(np.median(qp.solve_time[1:])), "frames": int(t.size)}


def dance_scenario(overrides=DANCE_OVERRIDES):
    s = load_scenario(shipped_scenarios()["dance"])
    s = apply_overrides(s, list(overrides), where="bench")
    validate_scenario(s, "bench")
    return s


def run_benchmarks(repeats: int = 3) -> dict:
    """Interleaved rounds of both benchmarks; medians and ratios."""
    scenario = dance_scenario()
    rounds = []
    for _ in range(repeats):
        r = retarget_costs()
        r["dance_rtf"], r["dance_bare_plant_rtf"] = walk_rtfs(scenario)
        rounds.append(r)
    keys = ("pinv_s", "qp_s", "dance_rtf", "dance_bare_plant_rtf")
    med = {k: statistics.median(r[k] for r in rounds) for k in keys}
    return {
        "median": med,
        "ratios": {
            "qp_over_pinv": statistics.median(r["qp_s"] / r["pinv_s"] for r in rounds),
            "dance_over_bare": statistics.median(r["dance_rtf"] / r["dance_bare_plant_rtf"]
                                                 for r in rounds),
        },
        "frames": rounds[0]["frames"],
        "dance_overrides": list(DANCE_OVERRIDES),
        "rounds": rounds,
    }


def table_rows(results: dict) -> list[tuple[str, str, str]]:
    """(name, median with unit, ratio or "") rows for the README table."""
    med, ratios = results["median"], results["ratios"]
    return [
        ("dance retargeting, pseudo-inverse eq. 2.76-2.79, per frame (goal < 1 ms)",
         f"{med['pinv_s'] * 1e3:.2f} ms", "1.00"),
        ("dance retargeting, whole-body QP, per frame", f"{med['qp_s'] * 1e3:.2f} ms",
         f"{ratios['qp_over_pinv']:.1f}"),
        ("dance, bare plant replaying its references", f"{med['dance_bare_plant_rtf']:.2f}x",
         "1.00"),
        ("dance scenario (one primitive, 2 s), no recording", f"{med['dance_rtf']:.2f}x",
         f"{ratios['dance_over_bare']:.2f}"),
    ]
