"""``hoap-drake dynamics | model``: the robot model's commands.

- ``dynamics [--out DIR]``: inverse / forward dynamics of arm circles (thesis fig. 2.19, 2.20).
- ``model [--check]``: rewrite (atomically, file by file) or check ``models/hoap3*.urdf`` from
  the joint table.
"""

from __future__ import annotations

from hoap_drake.errors import HoapDrakeError
from hoap_drake.io import check_output_dir, write_text_atomic


def _cmd_dynamics(args) -> int:
    from hoap_drake.robot.dynamics_demo import run_dynamics_demo

    out = check_output_dir(args.out, "--out")
    summary = run_dynamics_demo(out)
    print(f"dynamics: CRBA vs ABA max |diff| {summary['crba_aba_max_abs_diff']:.2e} rad/s^2, "
          f"vs the trajectory {summary['crba_max_abs_error_vs_reference']:.2e}; outputs in {out}/")
    return 0


def _cmd_model(args) -> int:
    from hoap_drake.robot.hoap3 import MODELS_DIR
    from hoap_drake.robot.urdf import URDF_FILES, hoap3_urdf_text

    if args.check:
        stale = [f for c, f in URDF_FILES.items()
                 if (MODELS_DIR / f).read_text() != hoap3_urdf_text(c)]
        if stale:
            raise HoapDrakeError(f"models {', '.join(stale)} differ from hoap_drake.robot.urdf; "
                                 "run `hoap-drake model` to rewrite them")
        print("models are up to date")
        return 0
    # Each file atomically: an interrupted rewrite never leaves a half-written model.
    for contact, filename in URDF_FILES.items():
        path = write_text_atomic(MODELS_DIR / filename, hoap3_urdf_text(contact))
        print(f"wrote {path}")
    return 0


def add_subcommands(sub) -> None:
    dynamics = sub.add_parser("dynamics", help="inverse / forward dynamics of arm circles "
                              "(thesis fig. 2.19, 2.20)")
    dynamics.add_argument("--out", default="out/dynamics", help="output folder")
    dynamics.set_defaults(func=_cmd_dynamics)

    model = sub.add_parser("model", help="rewrite models/hoap3*.urdf from the joint table")
    model.add_argument("--check", action="store_true", help="only check they are up to date")
    model.set_defaults(func=_cmd_model)
