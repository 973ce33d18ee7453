"""Figures and the Meshcat scene of the perception scenario (fig. 6.5 and 6.7 of the thesis)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon, Rectangle  # noqa: E402

from hoap_drake.io import save_figure_atomic  # noqa: E402
from hoap_drake.perception.pipeline import FLOOR, OBSTACLE  # noqa: E402


def _footprint(o) -> np.ndarray:
    return o.footprint()


def perception_plots(plots_dir: Path, result, truth, plan, s, clean, noisy, results,
                     space=None) -> list:
    """The four figures; `space` (a `FreeSpace` on the room of `result.environment`, its disc
    radius the planner's robot radius + margin) draws the free-space border in the top view."""
    plots_dir = Path(plots_dir)
    out = [_segmentation(plots_dir / "segmentation.png", result, noisy),
           _top_view(plots_dir / "top_view.png", result, truth, plan, s, space),
           _noise(plots_dir / "depth_noise.png", clean, noisy, s),
           _frame_times(plots_dir / "frame_times.png", results)]
    return out


def segmentation_plot(path, result, noisy=None, title: str = ""):
    """Fig. 6.7: the labelled voxel cloud, beside the depth image when one is given (a cloud
    read from a file has none)."""
    return _segmentation(path, result, noisy, title)


def _segmentation(path, result, noisy, title=""):
    panels = 1 if noisy is None else 2
    fig = plt.figure(figsize=(6.5 * panels - 1, 4.8))
    if noisy is not None:
        ax = fig.add_subplot(1, 2, 1)
        shown = np.where(np.isfinite(noisy) & (noisy > 0), noisy, np.nan)
        im = ax.imshow(shown, cmap="viridis")
        fig.colorbar(im, ax=ax, label="depth (m), noisy")
        ax.set_title(f"depth image ({noisy.shape[1]} x {noisy.shape[0]}, noise on)")
        ax.axis("off")
    ax3 = fig.add_subplot(1, panels, panels, projection="3d")
    V, L = result.points, result.labels
    floor = V[L == FLOOR][::3]
    ax3.scatter(floor[:, 0], floor[:, 1], floor[:, 2], s=0.5, c="tab:green", label="floor")
    rest = V[(L != FLOOR) & (L != OBSTACLE)]
    ax3.scatter(rest[:, 0], rest[:, 1], rest[:, 2], s=0.5, c="0.6", label="rejected")
    cmap = plt.get_cmap("tab10")
    for k in range(len(result.environment.obstacles)):
        P = V[result.cluster == k]
        ax3.scatter(P[:, 0], P[:, 1], P[:, 2], s=2, color=cmap(k % 10),
                    label=f"obstacle_{k}" if k < 6 else None)
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.set_box_aspect((np.ptp(V[:, 0]), np.ptp(V[:, 1]), max(np.ptp(V[:, 2]), 0.3)))
    ax3.view_init(elev=35, azim=-120)
    ax3.legend(loc="upper left", fontsize=7, markerscale=4)
    ax3.set_title(f"voxel cloud: {np.count_nonzero(L == FLOOR)} floor, "
                  f"{np.count_nonzero(L == OBSTACLE)} obstacle points")
    fig.suptitle(title or "Segmentation: floor plane and obstacle clusters (thesis fig. 6.7)")
    path = save_figure_atomic(fig, path)
    plt.close(fig)
    return path


def top_view_plot(path, env, truth, plan, s, space=None):
    """Fig. 6.5: the room from above: true and perceived boxes, the RRT-Connect trees and the
    COM path; `s` is the perception task (its planner's start and goal)."""
    return _top_view_env(path, env, truth, plan, s, space)


def _top_view(path, result, truth, plan, s, space):
    return _top_view_env(path, result.environment, truth, plan, s, space)


def _top_view_env(path, env, truth, plan, s, space):
    fig, ax = plt.subplots(figsize=(8, 6.6))
    x0, x1, y0, y1 = env.bounds
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=2, color="k"))
    for t in truth:
        ax.add_patch(Polygon(_footprint(t), closed=True, fill=False, ls="--", lw=1.2,
                             color="tab:blue"))
    for o in env.obstacles:
        ax.add_patch(Polygon(_footprint(o), closed=True, color="0.35", alpha=0.8))
        ax.text(*o.center[:2], o.id.replace("obstacle_", "o"), color="w", ha="center",
                va="center", fontsize=7)
    if space is not None:
        xs = x0 + (np.arange(space.nx) + 0.5) * space.res
        ys = y0 + (np.arange(space.ny) + 0.5) * space.res
        ax.contour(xs, ys, space.grid.T, levels=[space.radius], colors="0.6", linewidths=0.8,
                   linestyles=":")
    if plan is not None:
        for tree, colour in zip(plan.trees, ("tab:orange", "tab:purple")):
            nodes, parent = tree.nodes[:tree.n], tree.parent[:tree.n]
            for i in range(1, tree.n):
                a, b = nodes[parent[i]], nodes[i]
                ax.plot([a[0], b[0]], [a[1], b[1]], color=colour, lw=0.4, alpha=0.6)
        ax.plot(*plan.rrt_path.T, ":", color="k", lw=1, label="RRT-Connect path")
        ax.plot(*plan.path.T, "-", color="tab:red", lw=2, label="COM path (shortcut, rounded)")
    ax.plot(*s.planner.start_xy, "o", color="tab:green", ms=8, label="start (beside the chair)")
    ax.plot(*s.planner.goal_xy, "*", color="tab:red", ms=12, label="goal (at the door)")
    ax.plot([], [], "--", color="tab:blue", label="true obstacles")
    ax.add_patch(Rectangle((0, 0), 0, 0, color="0.35", label="perceived boxes"))
    if space is not None:
        ax.plot([], [], ":", color="0.6", label="free-space border (radius + margin)")
    ax.set_aspect("equal")
    ax.set_xlim(x0 - 0.05, x1 + 0.05)
    ax.set_ylim(y0 - 0.05, y1 + 0.05)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    title = "top view"
    if plan is not None:
        title += f": path {plan.length:.2f} m, clearance {plan.clearance_min:.3f} m"
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=7)
    path = save_figure_atomic(fig, path)
    plt.close(fig)
    return path


def _noise(path, clean, noisy, s):
    ok = np.isfinite(clean) & (clean > 0) & np.isfinite(noisy) & (noisy > 0)
    z, e = clean[ok], (noisy - clean)[ok]
    fig, ax = plt.subplots(figsize=(6, 4))
    if len(z):
        edges = np.linspace(z.min(), z.max(), 16)
        idx = np.digitize(z, edges)
        centres, stds = [], []
        for k in range(1, len(edges)):
            m = idx == k
            if np.count_nonzero(m) > 50:
                centres.append(z[m].mean())
                stds.append(e[m].std())
        ax.plot(centres, np.array(stds) * 1e3, "o", label="measured (this frame)")
    zz = np.linspace(s.noise.range_near, s.noise.range_far, 100)
    ax.plot(zz, s.noise.sigma(zz) * 1e3, "-", label="model sigma(z) = a + b z^2")
    ax.set_xlabel("depth z (m)")
    ax.set_ylabel("depth error std (mm)")
    ax.set_title("depth noise (thesis 6.2.1)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    path = save_figure_atomic(fig, path)
    plt.close(fig)
    return path


def _frame_times(path, results):
    stages = list(results[0].timings_ms)
    data = np.array([[r.timings_ms[k] for k in stages] for r in results])
    fig, ax = plt.subplots(figsize=(7, 3.6))
    bottom = np.zeros(len(results))
    for k, name in enumerate(stages):
        ax.bar(np.arange(len(results)), data[:, k], bottom=bottom, label=name)
        bottom += data[:, k]
    ax.axhline(1000 / 30, color="k", ls="--", lw=1, label="33 ms (30 Hz)")
    ax.set_xlabel("frame")
    ax.set_ylabel("front end wall time (ms)")
    ax.set_title("front end wall time per frame, by stage (the first frame warms up)")
    ax.legend(fontsize=7, ncol=4)
    path = save_figure_atomic(fig, path)
    plt.close(fig)
    return path


def draw_in_meshcat(meshcat, result, plan, s, handles) -> None:
    """The labelled cloud, the perceived boxes, the free-space start / goal and the COM path."""
    from pydrake.geometry import Rgba

    from hoap_drake.meshcat_draw import draw_box, draw_marker, draw_polyline
    from hoap_drake.perception.environment import obstacle_pose
    from hoap_drake.perception.frontend import labelled_cloud

    meshcat.SetObject("perception/cloud", labelled_cloud(result), point_size=0.012)
    for o in result.environment.obstacles:
        draw_box(meshcat, f"perception/boxes/{o.id}", o.size, obstacle_pose(o))
    draw_marker(meshcat, "perception/start", [*s.planner.start_xy, 0.01],
                rgba=Rgba(0.1, 0.7, 0.2, 1))
    draw_marker(meshcat, "perception/goal", [*s.planner.goal_xy, 0.01],
                rgba=Rgba(0.85, 0.1, 0.1, 1))
    if plan is not None:
        draw_polyline(meshcat, "perception/com_path", plan.path, z=0.01)
    sensor_pose = s.camera.X_PB.GetDeterministicValue()
    draw_box(meshcat, "perception/camera", (0.18, 0.05, 0.04), sensor_pose,
             Rgba(0.1, 0.1, 0.1, 1))
