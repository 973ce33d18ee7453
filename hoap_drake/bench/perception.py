"""Chapter 6 (perception, planning) benchmarks for `hoap-drake bench` (medians, SI units).

- ``perception_frame``: one noisy 640 x 480 frame of the shipped ``perception`` scenario through
  the whole front end (`PerceptionFrontEnd.process`: depth -> World points -> ... -> boxes),
  rendered once and processed ``3 * repeats`` times; the median total (goal <= 33 ms, the
  camera's 30 Hz) and each stage's median and share. Beside it, the same cloud through Open3D's
  nearest equivalents (voxel_down_sample, estimate_normals on 12 neighbours, segment_plane,
  cluster_dbscan with min_points 1, which is single linkage like algorithm 4), for scale.
- ``rrt``: the COM query of the shipped scenario (beside the chair -> the door) in the room
  that frame perceived, for seeds 0 .. 10 * repeats - 1: the median RRT-Connect search (goal
  <= 5 ms), the median whole `plan_com_path` (search, shortcuts, rounded corners; the free
  space built once per room, timed apart), path lengths.
- ``ompl``: the same queries with OMPL's RRTConnect (same step, our validity checker) when the
  optional ``ompl`` package is installed: median solve and simplify times and path lengths.
"""

import statistics
import time

import numpy as np

from hoap_drake.scenarios.config import SIMS_DIR, load_scenario

__all__ = ["run_benchmarks", "table_rows"]


def _scenario():
    return load_scenario(SIMS_DIR / "perception.yaml")


def _frame(repeats: int) -> tuple[dict, object]:
    from hoap_drake.scenarios.perception import simulate_frames

    s = _scenario()
    s.simulation_duration = 0.0
    s.record = False
    h, root, _ = simulate_frames(s)
    depth = np.asarray(h.noise.get_output_port().Eval(
        h.noise.GetMyContextFromRoot(root)).data)[:, :, 0].copy()
    X_WB = h.sensor.body_pose_in_world_output_port().Eval(h.sensor.GetMyContextFromRoot(root))
    results = [h.front_end.process(depth, X_WB) for _ in range(max(3, 3 * repeats))]
    stages = list(results[0].timings_ms)
    totals = [sum(r.timings_ms.values()) for r in results]
    median = statistics.median(totals)
    per_stage = {k: statistics.median(r.timings_ms[k] for r in results) for k in stages}
    out = {"median_ms": median, "min_ms": min(totals), "frames": len(results),
           "stages_ms": per_stage,
           "shares": {k: v / sum(per_stage.values()) for k, v in per_stage.items()},
           "voxels": results[-1].stats["voxels"], "points_cropped": results[-1].stats["points_cropped"],
           "obstacles": len(results[-1].environment.obstacles), "goal_ms": 1000.0 / 30}
    out["open3d_ms"] = _open3d_equivalent(h, depth, X_WB, s, repeats)
    return out, results[-1].environment


def _open3d_equivalent(h, depth, X_WB, s, repeats):
    try:
        import open3d as o3d
    except ImportError:
        return None
    from hoap_drake.perception.camera import depth_to_points, pixel_rays, camera_info
    from hoap_drake.perception.pipeline import crop_mask

    task = s.task
    X_WD = X_WB @ task.camera.X_BD.GetDeterministicValue()
    lo, hi = task.pipeline.crop_box()
    rays = pixel_rays(camera_info(task.camera))
    times = []
    for _ in range(max(2, repeats)):
        t = time.perf_counter()
        P = depth_to_points(depth, rays, X_WD)
        P = P[crop_mask(P, lo, hi)]
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
        down = cloud.voxel_down_sample(task.pipeline.voxel_size)
        down.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(12))
        down.orient_normals_towards_camera_location(X_WD.translation())
        _, inliers = down.segment_plane(0.02, 3, 64)
        rest = down.select_by_index(inliers, invert=True)
        rest.cluster_dbscan(eps=task.pipeline.cluster_tolerance, min_points=1)
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def _rrt(environment, repeats: int) -> dict:
    from hoap_drake.planning.com_path import free_space, plan_com_path_detailed
    from hoap_drake.planning.ompl_check import ompl_available, ompl_plan

    p = _scenario().task.planner
    t = time.perf_counter()
    space = free_space(environment, p.robot_radius, p.margin, p.path.grid_resolution)
    build_ms = (time.perf_counter() - t) * 1e3
    seeds = range(max(10, 10 * repeats))
    rrt_ms, total_ms, lengths, raw_lengths = [], [], [], []
    for seed in seeds:
        r = plan_com_path_detailed(environment, p.start_xy, p.goal_xy,
                                   robot_radius=p.robot_radius, margin=p.margin, seed=seed,
                                   max_iterations=p.max_iterations, config=p.path, space=space)
        rrt_ms.append(r.stats["rrt_ms"])
        total_ms.append(r.stats["rrt_ms"] + r.stats["shortcut_ms"] + r.stats["smooth_ms"])
        lengths.append(r.length)
        raw_lengths.append(float(np.linalg.norm(np.diff(r.rrt_path, axis=0), axis=1).sum()))
    out = {"rrt": {"median_ms": statistics.median(rrt_ms), "plan_median_ms":
                   statistics.median(total_ms), "free_space_build_ms": build_ms,
                   "queries": len(rrt_ms), "path_length_median_m": statistics.median(lengths),
                   "rrt_path_length_median_m": statistics.median(raw_lengths), "goal_ms": 5.0}}
    if not ompl_available():
        out["ompl"] = {"skipped": "the optional ompl package is not installed"}
        return out
    o_ms, o_simp, o_len, o_valid = [], [], [], 0
    for seed in seeds:
        o = ompl_plan(space, p.start_xy, p.goal_xy, seed=seed, step=p.path.step)
        o_ms.append(o["time_ms"])
        o_simp.append(o["simplify_ms"])
        o_len.append(o["length_m"])
        o_valid += int(o["exact_valid"])
    out["ompl"] = {"median_ms": statistics.median(o_ms),
                   "simplify_median_ms": statistics.median(o_simp),
                   "path_length_median_m": statistics.median(o_len),
                   "exactly_valid": f"{o_valid}/{len(o_ms)}", "queries": len(o_ms)}
    return out


def run_benchmarks(repeats: int = 3) -> dict:
    """The figures of the module docstring."""
    frame, environment = _frame(repeats)
    return {"perception_frame": frame, **_rrt(environment, repeats)}


def table_rows(results: dict) -> list:
    """(name, median with unit, ratio or "") rows for the README table."""
    rows = []
    f = results["perception_frame"]
    ratio = f"{f['median_ms'] / f['open3d_ms']:.2f}x Open3D" if f.get("open3d_ms") else ""
    rows.append(("perception front end, one 640 x 480 frame (goal <= 33 ms)",
                 f"{f['median_ms']:.1f} ms", ratio))
    for name, ms in f["stages_ms"].items():
        rows.append((f"  stage {name}", f"{ms:.1f} ms ({100 * f['shares'][name]:.0f} %)", ""))
    r = results["rrt"]
    o = results.get("ompl", {})
    ratio = f"{r['median_ms'] / o['median_ms']:.2f}x OMPL" if "median_ms" in o else ""
    rows.append(("RRT-Connect COM query, shipped room (goal <= 5 ms)", f"{r['median_ms']:.1f} ms",
                 ratio))
    rows.append(("  whole plan_com_path (search + shortcuts + corners)",
                 f"{r['plan_median_ms']:.1f} ms", ""))
    rows.append(("  free-space grid build (once per room)", f"{r['free_space_build_ms']:.1f} ms", ""))
    rows.append(("  COM path length (median)", f"{r['path_length_median_m']:.3f} m",
                 f"OMPL simplified {o['path_length_median_m']:.3f} m" if "median_ms" in o else ""))
    if "median_ms" in o:
        rows.append(("OMPL RRTConnect, same queries", f"{o['median_ms']:.1f} ms",
                     f"simplify {o['simplify_median_ms']:.1f} ms"))
    else:
        rows.append(("OMPL RRTConnect, same queries", "skipped", o.get("skipped", "")))
    return rows
