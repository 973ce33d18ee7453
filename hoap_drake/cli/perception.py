"""Extra `hoap-drake` subcommands of the perception and planning packages.

    hoap-drake perceive FILE --out DIR [--pose FILE] [--intrinsics FILE] [--depth-scale S]
                        [--viewpoint X Y Z] [--scenario NAME|PATH] [--set FIELD=VALUE]...

runs the perception front end (thesis 6.2) on a real cloud: a PLY or PCD file (in World, or in
the camera frame with ``--pose``), or a 16-bit PNG depth image with Open3D's
``PinholeCameraIntrinsic`` JSON (``--intrinsics``) and the camera pose X_WC (``--pose``, YAML or
JSON: `hoap_drake.perception.files`); the front end's settings are the ``task.pipeline`` of a
perception scenario (default: the shipped ``perception``; ``--set task.pipeline.FIELD=VALUE``).
Writes ``environment.xml``, ``environment.json``, ``perceived_obstacles.sdf``,
``plots/segmentation.png`` and ``summary.json`` into DIR (as a set, like a run).

    hoap-drake plan-path ENVIRONMENT --start X Y --goal X Y [--radius R] [--margin M]
                         [--seed N] [--max-iterations K] [--out FILE] [--ompl]

plans a COM path through an environment file (the ``environment.xml`` / ``.json`` a perception
run writes) and writes it as JSON (``path``: K x 2, m, plus length, clearance and statistics).
"""

import argparse
import time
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


def _cmd_perceive(args) -> int:
    from hoap_drake.cli.scenarios import load_with_overrides
    from hoap_drake.io import run_summary, staged_dir, write_json_atomic
    from hoap_drake.perception.environment import (
        write_environment_json,
        write_environment_sdf,
        write_environment_xml,
    )
    from hoap_drake.perception.files import load_cloud_input, perceive_cloud
    from hoap_drake.perception.plots import segmentation_plot
    from hoap_drake.scenarios.perception import PerceptionTask

    name, scenario = load_with_overrides(args.scenario, sets=args.set)
    if not isinstance(scenario.task, PerceptionTask):
        raise ConfigError(f"--scenario {args.scenario}: its task is {type(scenario.task).__name__}"
                          "; give a perception scenario (its task.pipeline sets the front end)")
    wall0 = time.perf_counter()
    cloud = load_cloud_input(args.file, intrinsics=args.intrinsics, pose=args.pose,
                             depth_scale=args.depth_scale, viewpoint=args.viewpoint)
    result = perceive_cloud(cloud, scenario.task.pipeline)
    env = result.environment
    with staged_dir(args.out) as tmp:
        write_environment_xml(tmp / "environment.xml", env)
        write_environment_json(tmp / "environment.json", env)
        write_environment_sdf(tmp / "perceived_obstacles.sdf", env)
        plot = segmentation_plot(tmp / "plots" / "segmentation.png", result,
                                 title=f"Segmentation of {Path(args.file).name} "
                                       f"({cloud.source})")
        metrics = {"input": str(args.file), "source": cloud.source,
                   "viewpoint_W": None if cloud.viewpoint_W is None
                   else cloud.viewpoint_W.tolist(),
                   "pipeline_from": name, "obstacles": len(env.obstacles),
                   "floor_coefficients": env.floor.coefficients.tolist(),
                   "floor_inliers": env.floor.inliers, **result.stats,
                   "timings_ms": result.timings_ms}
        summary = run_summary("perceive", scenario.random_seed,
                              wall_time_s=time.perf_counter() - wall0, failure=None,
                              metrics=metrics, plots=[plot],
                              out_dir=tmp)
        write_json_atomic(tmp / "summary.json", summary)
    a, b, c, d = env.floor.coefficients
    print(f"perceive: {len(env.obstacles)} obstacles, floor {a:.3f} x {b:+.3f} y {c:+.3f} z "
          f"{d:+.4f} = 0 ({env.floor.inliers} of {result.stats['voxels']} voxels) from "
          f"{cloud.source}; outputs in {args.out}/")
    return 0


def _finite_number(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if value != value or value in (float("inf"), float("-inf")):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {text!r}")
        return value
    return parse


def add_subcommands(subparsers) -> None:
    """Adds ``perceive`` and ``plan-path`` to the `hoap-drake` parser's subcommands."""
    p = subparsers.add_parser(
        "perceive", help="run the perception front end on a PLY / PCD cloud or a 16-bit PNG "
        "depth image; write the environment (XML, JSON, SDF) and the segmentation plot",
        description="The perception front end (voxel grid, normals, RANSAC floor, clustering, "
        "boxes) on a real cloud. Example: hoap-drake perceive data/examples/room.ply --pose "
        "data/examples/room_camera.yaml --out out/perceive")
    p.add_argument("file", help="a .ply or .pcd cloud (m), or a .png 16-bit depth image")
    p.add_argument("--out", required=True, help="output folder (replaced as a whole)")
    p.add_argument("--pose", help="the camera pose X_WC (YAML or JSON: X_WC: {translation: "
                   "[x, y, z], rpy_deg: [r, p, y]} or {matrix: 4 x 4}); with a cloud, its points "
                   "are in the camera frame; needed for a depth image")
    p.add_argument("--intrinsics", help="Open3D's PinholeCameraIntrinsic JSON (needed for a "
                   "depth image)")
    p.add_argument("--depth-scale", type=_finite_number("--depth-scale"), default=1000.0,
                   help="depth image units per metre (default 1000: millimetres)")
    p.add_argument("--viewpoint", nargs=3, type=_finite_number("--viewpoint"), metavar=("X", "Y", "Z"),
                   help="the camera's position in World, m (default: the pose's; without a pose "
                   "normals face up and the floor threshold does not grow with range)")
    p.add_argument("--scenario", default="perception",
                   help="the perception scenario whose task.pipeline sets the front end "
                   "(default: perception)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a field of that scenario, e.g. "
                   "task.pipeline.room_bounds=[-2,2,-2,2] (repeatable)")
    p.set_defaults(func=_cmd_perceive)

    from hoap_drake.planning.com_path import HOAP3_FOOTPRINT_RADIUS

    p = subparsers.add_parser("plan-path", help="plan a COM path (RRT-Connect) through an "
                              "environment file (.xml or .json)")
    p.add_argument("environment", help="an environment file written by a perception run")
    p.add_argument("--start", nargs=2, type=float, required=True, metavar=("X", "Y"),
                   help="where the COM starts, World x y, m")
    p.add_argument("--goal", nargs=2, type=float, required=True, metavar=("X", "Y"),
                   help="where the COM ends, World x y, m")
    p.add_argument("--radius", type=_positive("--radius"), default=HOAP3_FOOTPRINT_RADIUS,
                   help=f"the robot's footprint radius, m (default {HOAP3_FOOTPRINT_RADIUS:.4f})")
    p.add_argument("--margin", type=_positive("--margin"), default=0.05,
                   help="safety margin added to the radius, m (default 0.05)")
    p.add_argument("--seed", type=int, default=0, help="RRT-Connect's random seed (default 0)")
    p.add_argument("--max-iterations", type=int, default=5000,
                   help="RRT-Connect's iteration budget (default 5000)")
    p.add_argument("--out", help="write the path and its statistics as JSON here")
    p.add_argument("--ompl", action="store_true", help="also plan with OMPL's RRTConnect")
    p.set_defaults(func=_cmd_plan_path)
