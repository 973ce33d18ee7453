"""Extra `hoap-drake` subcommands of the perception and planning packages.

    hoap-drake plan-path ENVIRONMENT --start X Y --goal X Y [--radius R] [--margin M]
                         [--seed N] [--max-iterations K] [--out FILE] [--ompl]

plans a COM path through an environment file (the ``environment.xml`` / ``.json`` a perception
run writes) and writes it as JSON (``path``: K x 2, m, plus length, clearance and statistics).
"""

import argparse
from pathlib import Path

from hoap_drake.errors import ConfigError


def _positive(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not value >= 0:
            raise argparse.ArgumentTypeError(f"{name} must be >= 0, got {text!r}")
        return value
    return parse


def _cmd_plan_path(args) -> int:
    from hoap_drake.io import write_json_atomic
    from hoap_drake.perception.environment import load_environment
    from hoap_drake.planning.com_path import plan_com_path_detailed

    env = load_environment(Path(args.environment))
    if args.max_iterations < 1:
        raise ConfigError(f"--max-iterations must be >= 1, got {args.max_iterations}")
    result = plan_com_path_detailed(env, args.start, args.goal, robot_radius=args.radius,
                                    margin=args.margin, seed=args.seed,
                                    max_iterations=args.max_iterations)
    out = {"environment": str(args.environment), "start": list(args.start),
           "goal": list(args.goal), "robot_radius_m": args.radius, "margin_m": args.margin,
           "seed": args.seed, "length_m": result.length, "clearance_min_m": result.clearance_min,
           "curvature_max": result.curvature_max, "sharp_corners": result.sharp_corners,
           "stats": result.stats, "path": result.path.tolist()}
    line = (f"path {result.length:.3f} m, {len(result.path)} points, clearance "
            f"{result.clearance_min:.3f} m; RRT-Connect {result.stats['rrt_ms']:.1f} ms, "
            f"{result.stats['iterations']} iterations")
    if args.ompl:
        from hoap_drake.planning.ompl_check import ompl_available, ompl_plan_environment

        if not ompl_available():
            raise ConfigError("--ompl needs the optional ompl package (pip install "
                              "'hoap_drake[bench]')")
        o = ompl_plan_environment(env, args.start, args.goal, robot_radius=args.radius,
                                  margin=args.margin, seed=args.seed)
        out["ompl"] = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in o.items()}
        line += f"; OMPL RRTConnect {o['length_m']:.3f} m in {o['time_ms']:.1f} ms"
    if args.out:
        write_json_atomic(Path(args.out), out)
        line += f"; wrote {args.out}"
    print(line)
    return 0


def add_subcommands(subparsers) -> None:
    """Adds ``plan-path`` to the `hoap-drake` parser's subcommands."""
    from hoap_drake.planning.com_path import HOAP3_FOOTPRINT_RADIUS

    p = subparsers.add_parser("plan-path", help="plan a COM path (RRT-Connect) through an "
                              "environment file (.xml or .json)")
    p.add_argument("environment", help="an environment file written by a perception run")
    p.add_argument("--start", nargs=2, type=float, required=True, metavar=("X", "Y"))
    p.add_argument("--goal", nargs=2, type=float, required=True, metavar=("X", "Y"))
    p.add_argument("--radius", type=_positive("--radius"), default=HOAP3_FOOTPRINT_RADIUS,
                   help=f"the robot's footprint radius, m (default {HOAP3_FOOTPRINT_RADIUS:.4f})")
    p.add_argument("--margin", type=_positive("--margin"), default=0.05,
                   help="safety margin added to the radius, m (default 0.05)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-iterations", type=int, default=5000)
    p.add_argument("--out", help="write the path and its statistics as JSON here")
    p.add_argument("--ompl", action="store_true", help="also plan with OMPL's RRTConnect")
    p.set_defaults(func=_cmd_plan_path)
