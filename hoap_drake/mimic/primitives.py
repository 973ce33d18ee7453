"""The dance's 12 motion primitives and the seeded choreography (thesis 2.4.2).

The thesis cut its dancer's routine into 12 motion primitives and mixed 9 of them in 17 dance
periods. Here a primitive is a named window of one of the shipped clips (`data/dance/`) with
how HOAP-3 plays it: ``steps`` (arms, waist and the footsteps found in the window) or ``arms``
(arms and waist, the feet staying where they are: every window with a flight, which HOAP-3
cannot jump, is an ``arms`` primitive). `choreography(rng, n_periods, n_primitives)` draws which
primitives and in which order: `n_primitives` distinct ones, each at least once, over
`n_periods` periods, no primitive twice in a row.

Derivations and findings: docs/dance.md#primitives-and-the-show
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hoap_drake.errors import ConfigError

__all__ = ["Primitive", "PRIMITIVES", "primitive", "choreography"]


@dataclasses.dataclass(frozen=True)
class Primitive:
    """A window [t0, t1] (s) of the clip `clip` (a file name in `data/dance/`), played as
    `mode` ("steps" or "arms")."""

    name: str
    clip: str
    t0: float
    t1: float
    mode: str
    what: str


_A, _B, _W = "humanoid3d_dance_a.txt", "humanoid3d_dance_b.txt", "humanoid3d_walk.txt"

#: The 12 primitives (windows found from the clips' foot contacts and flights, docs/dance.md).
PRIMITIVES: tuple[Primitive, ...] = (
    Primitive("walk_right_step", _W, 0.0, 0.63, "steps", "a walking step, right foot forward"),
    Primitive("walk_left_step", _W, 0.63, 1.25, "steps", "a walking step, left foot forward"),
    Primitive("walk_arm_swing", _W, 0.0, 1.25, "arms", "the walk's arm swing, feet still"),
    Primitive("a_side_glide", _A, 0.0, 0.7, "steps", "dance A's opening: a glide sideways"),
    Primitive("a_turn_reach", _A, 0.7, 1.35, "steps", "dance A: a turn with the arms reaching"),
    Primitive("a_hop_arms", _A, 1.2, 1.6, "arms", "dance A's hop, arms only (no jumping)"),
    Primitive("a_whole_arms", _A, 0.0, 1.6, "arms", "dance A's arm phrase, feet still"),
    Primitive("b_opening", _B, 0.0, 0.35, "steps", "dance B's opening weight shift"),
    Primitive("b_leap_arms", _B, 0.35, 1.07, "arms", "dance B's leap, arms only (no jumping)"),
    Primitive("b_travel", _B, 1.07, 1.68, "steps", "dance B: travelling steps"),
    Primitive("b_kick_arms", _B, 1.68, 2.05, "arms", "dance B's kick, arms only (no jumping)"),
    Primitive("b_finish", _B, 2.05, 2.52, "steps", "dance B's closing steps"),
)
_BY_NAME = {p.name: p for p in PRIMITIVES}


def primitive(name: str) -> Primitive:
    """The primitive called `name` (ConfigError listing them otherwise)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ConfigError(f"unknown dance primitive {name!r}; the primitives are "
                          f"{', '.join(_BY_NAME)}") from None


def choreography(rng: np.random.Generator, n_periods: int = 17,
                 n_primitives: int = 9) -> list[str]:
    """`n_periods` primitive names: `n_primitives` distinct ones drawn from the 12, each used
    at least once, never the same twice in a row."""
    if not 1 <= n_primitives <= len(PRIMITIVES):
        raise ConfigError(f"n_primitives = {n_primitives}: must be in [1, {len(PRIMITIVES)}]")
    if n_periods < n_primitives or (n_primitives == 1 and n_periods > 1):
        raise ConfigError(f"n_periods = {n_periods}: must be >= n_primitives ({n_primitives}) "
                          "and, with one primitive, 1 (no primitive twice in a row)")
    chosen = [PRIMITIVES[i].name for i in rng.choice(len(PRIMITIVES), n_primitives,
                                                     replace=False)]
    periods = list(chosen) + [chosen[i] for i in rng.integers(0, n_primitives,
                                                                n_periods - n_primitives)]
    for _ in range(1000):
        rng.shuffle(periods)
        if all(a != b for a, b in zip(periods[:-1], periods[1:])):
            return periods
    raise ConfigError(f"choreography: no order of {n_periods} periods without a repeat; "
                      "use more primitives")
