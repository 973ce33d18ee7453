"""Files of the door learning: where the demonstrations come from (a folder, or the synthetic
set handed over in memory and written only when asked) and the learned outputs
(``plan_imitation.json``, ``plan_innovation.json``, ``selector.json``;
``plan.load_door_plan`` reads a plan back).

Derivations and findings: docs/chapter4.md#synthetic-door-demonstrations
"""

from __future__ import annotations

import json
from pathlib import Path

from hoap_drake.io import write_text_atomic
from hoap_drake.learning.demos.skeleton import as_read, write_skeleton_trial
from hoap_drake.learning.demos.synthetic_door import synthetic_door_recordings
from hoap_drake.learning.door.segmentation import door_demos, load_door_demonstrations

__all__ = ["door_demonstrations", "write_learned"]


def door_demonstrations(demos_dir, config, *, out_dir=None) -> tuple[list, Path | None]:
    """The segmented demonstrations (``DoorDemo`` list) and their folder. From ``demos_dir``
    when given; else the synthetic set of ``config`` (seed, demo_participants, demo_trials)
    generated in memory and read as its files would be (``skeleton.as_read``: the same
    numbers), written to ``out_dir/demos`` as well when ``out_dir`` is given (else no folder:
    None)."""
    if demos_dir is not None:
        return load_door_demonstrations(Path(demos_dir)), Path(demos_dir)
    recordings = synthetic_door_recordings(seed=int(config.seed),
                                           n_participants=int(config.demo_participants),
                                           n_trials=int(config.demo_trials))
    folder = None
    if out_dir is not None:
        folder = Path(out_dir) / "demos"
        for rec in recordings:
            write_skeleton_trial(folder, rec)
    return door_demos([as_read(rec) for rec in recordings]), folder


def write_learned(result, out) -> list[Path]:
    """Write a ``DoorLearnResult``'s plans (``DoorPlan.save``) and robot-scaled selector to
    the folder ``out``; returns the paths."""
    out = Path(out)
    paths = [out / "plan_imitation.json", out / "plan_innovation.json", out / "selector.json"]
    result.imitation.save(paths[0])
    result.innovation.save(paths[1])
    write_text_atomic(paths[2], json.dumps(result.selector.to_dict(), indent=1))
    return paths
