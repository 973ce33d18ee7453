"""Writes models/standup_identified.yaml: the simulated HOAP-3's 3-link model, identified by
replaying the real stand-up recording on the stand-up chair (`identify_simulated_hoap3`, thesis
3.4.1), so that scenarios learning on it (``learning_model: robust`` with ``identified_model``)
run without the recording, which may not be redistributed.

    .venv/bin/python scripts/identify_simulated_hoap3.py [--scenario stand_up_innovation]

Needs the recording (`HOAP_DRAKE_STANDUP_DIR` or ../shared/data/hoap3-standup).
"""

import argparse
import copy
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed

from hoap_drake.io import write_text_atomic
from hoap_drake.robot.hoap3 import MODELS_DIR
from hoap_drake.robot.recording import shared_standup_dir
from hoap_drake.scenarios.config import load_scenario, resolve_scenario
from hoap_drake.scenarios.prepare import hash_files
from hoap_drake.scenarios.runner import RunOptions, prepare_context
from hoap_drake.scenarios.stand_up import IdentifiedModel, identify_simulated_hoap3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="stand_up_innovation")
    parser.add_argument("--out", default=str(MODELS_DIR / "standup_identified.yaml"))
    args = parser.parse_args()
    scenario = load_scenario(resolve_scenario(args.scenario)[1])
    scenario = copy.deepcopy(scenario)
    scenario.task.identified_model = ""
    result = identify_simulated_hoap3(scenario, prepare_context(RunOptions(cache_dir=None)))
    folder = scenario.task.recording_dir or shared_standup_dir()
    model = IdentifiedModel(
        lengths=[float(v) for v in result.params.lengths],
        masses=[float(v) for v in result.params.masses],
        zmp_mae_m=float(result.zmp_mae_m), table_3_1_zmp_mae_m=float(result.thesis_zmp_mae_m),
        source=(f"scripts/identify_simulated_hoap3.py --scenario {args.scenario} (seed root "
                f"{scenario.random_seed}); the recording's files sha256 {hash_files(folder)}"),
        problems=list(result.problems))
    header = ("# The simulated HOAP-3's identified 3-link model (derived from the real stand-up\n"
              "# recording, which is not shipped). Written by scripts/identify_simulated_hoap3.py.\n")
    write_text_atomic(Path(args.out), header + yaml_dump_typed(model))
    print(f"wrote {args.out}: lengths {model.lengths} m, masses {model.masses} kg, ZMP MAE "
          f"{model.zmp_mae_m * 1e3:.2f} mm (table 3.1: {model.table_3_1_zmp_mae_m * 1e3:.2f} mm)"
          + "".join(f"; flagged: {p}" for p in model.problems))


if __name__ == "__main__":
    main()
