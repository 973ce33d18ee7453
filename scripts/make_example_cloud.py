"""Writes the example cloud `data/examples/room.ply` and its camera pose `room_camera.yaml`.

One noisy depth frame of the shipped `perception` scenario's room camera (Drake's RgbdSensor,
VTK, headless; the scenario's seeded depth noise), as points in the camera frame C, cropped to
the front end's room box (the walls above 1 m dropped), thinned by Open3D's voxel down-sampling
(1.5 cm: the front end's 3 cm voxels still hold their 4 points) and written by Open3D as a
binary PLY of float32 (about 0.9 MB); the pose X_WC beside it. Deterministic (the scenario's seed). Run from the repository:

    .venv/bin/python scripts/make_example_cloud.py [--out data/examples]

and perceive it with

    hoap-drake perceive data/examples/room.ply --pose data/examples/room_camera.yaml --out out/perceive
"""

import argparse
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform

from hoap_drake.perception.camera import camera_info, depth_to_points, pixel_rays
from hoap_drake.perception.files import write_camera_pose
from hoap_drake.perception.pipeline import crop_mask
from hoap_drake.scenarios.config import SIMS_DIR, load_scenario
from hoap_drake.scenarios.perception import simulate_frames

#: Open3D's down-sampling leaf for the shipped cloud, m (the front end's voxels are 3 cm).
LEAF = 0.015


def render_room(scenario):
    """(depth H x W (m, noisy), X_WC, CameraInfo) of the scenario's camera at t = 0."""
    s = scenario
    s.simulation_duration = 0.0
    h, root, _ = simulate_frames(s)
    depth = np.asarray(h.noise.get_output_port().Eval(
        h.noise.GetMyContextFromRoot(root)).data)[:, :, 0].copy()
    X_WB = h.sensor.body_pose_in_world_output_port().Eval(h.sensor.GetMyContextFromRoot(root))
    X_WC = X_WB @ s.task.camera.X_BD.GetDeterministicValue()
    return depth, X_WC, camera_info(s.task.camera)


def main():
    import open3d as o3d

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="data/examples", help="folder to write into")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scenario = load_scenario(SIMS_DIR / "perception.yaml")
    depth, X_WC, info = render_room(scenario)
    p_W = depth_to_points(depth, pixel_rays(info), X_WC)
    lo, hi = scenario.task.pipeline.crop_box()
    p_W = p_W[crop_mask(p_W, lo, hi)]
    p_C = (p_W - X_WC.translation()) @ X_WC.rotation().matrix()      # R_CW p = R_WC^T p
    thin = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p_C)).voxel_down_sample(LEAF)
    # Sorted, so that the file is the same from run to run whatever Open3D's hash order.
    P = np.asarray(thin.points)
    P = P[np.lexsort((P[:, 2], P[:, 1], P[:, 0]))].astype(np.float32)
    ply = out / "room.ply"
    cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(P))
    if not o3d.t.io.write_point_cloud(str(ply), cloud, write_ascii=False):
        raise SystemExit(f"Open3D could not write {ply}")
    write_camera_pose(out / "room_camera.yaml", X_WC)
    print(f"wrote {ply} ({len(P)} points of {len(p_W)} in the room, {ply.stat().st_size / 1e6:.2f} MB) and "
          f"{out / 'room_camera.yaml'}")


if __name__ == "__main__":
    main()
