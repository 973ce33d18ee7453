"""One seed root: every random choice of a run is seeded from the scenario's ``random_seed``.

`derive_seeds(root)` spawns one child of ``numpy.random.SeedSequence(root)`` per named use (the
order of `SEED_NAMES` is fixed; new uses are appended, so existing ones keep their values) and
turns each into an integer below 2**30 (room for the offsets some searches add to their seed
before it reaches a 32-bit seed such as scikit-learn's). A run's ``summary.json`` lists them.
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: The uses of randomness, in spawn order (append only).
SEED_NAMES = (
    "initial_state",           # the joint-angle perturbation at the start
    "standup_learning",        # the synthetic stand-up demonstrations and the DE of ch. 3
    "standup_identification",  # the DE fitting the 3-link model
    "door_learning",           # the synthetic door demonstrations, the GMMs and the DE of ch. 4
    "sensor_noise",            # the depth camera's noise
    "rrt",                     # RRT-Connect's samples
    "drake",                   # Drake's RandomGenerator for the diagram's random sources
    "fractional_tuning",       # the DE tuning of ch. 5 (spawns one seed per region)
    "imu_noise",               # the walking sensors' bias and noise (robot/sensors.py)
    "dance_tracking",          # the dance tracker's noise and dropouts (mimic/tracker.py)
)


@dataclasses.dataclass(frozen=True)
class Seeds:
    """The root and the seed of each use in `SEED_NAMES` (integers in [0, 2**30))."""

    root: int
    initial_state: int
    standup_learning: int
    standup_identification: int
    door_learning: int
    sensor_noise: int
    rrt: int
    drake: int
    fractional_tuning: int
    imu_noise: int
    dance_tracking: int

    def as_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)


def derive_seeds(root: int) -> Seeds:
    """The seeds of a run whose scenario has ``random_seed: root`` (root >= 0)."""
    children = np.random.SeedSequence(int(root)).spawn(len(SEED_NAMES))
    values = {name: int(child.generate_state(1, dtype=np.uint32)[0] >> 2)
              for name, child in zip(SEED_NAMES, children)}
    return Seeds(root=int(root), **values)
