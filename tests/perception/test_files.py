"""Real cloud files (hoap_drake.perception.files, `hoap-drake perceive`): clouds written by Open3D
itself (ASCII and binary PLY, PCD, a 16-bit PNG depth image with its intrinsics) from the
rendered room, perceived and scored against the scene's ground truth; bad files get one line."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from hoap_drake.cli import main
from hoap_drake.errors import DataError
from hoap_drake.perception.camera import camera_info, depth_to_points, pixel_rays
from hoap_drake.perception.environment import load_environment
from hoap_drake.perception.files import (
    load_cloud_input,
    perceive_cloud,
    read_camera_pose,
    read_intrinsics,
    read_point_cloud,
    write_camera_pose,
)
from hoap_drake.perception.ground_truth import compare_boxes
from hoap_drake.perception.pipeline import crop_mask
from hoap_drake.scenarios.config import SIMS_DIR, load_scenario
from hoap_drake.scenarios.perception import simulate_frames

o3d = pytest.importorskip("open3d")

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def room():
    """One noisy frame of the shipped room: depth (m), X_WC, CameraInfo, the true obstacles, the
    task, and the room's points in World (cropped, 1 cm voxels: small files, fast tests)."""
    s = load_scenario(SIMS_DIR / "perception.yaml")
    s.simulation_duration = 0.0
    h, root, truth = simulate_frames(s)
    depth = np.asarray(h.noise.get_output_port().Eval(
        h.noise.GetMyContextFromRoot(root)).data)[:, :, 0].copy()
    X_WB = h.sensor.body_pose_in_world_output_port().Eval(h.sensor.GetMyContextFromRoot(root))
    X_WC = X_WB @ s.task.camera.X_BD.GetDeterministicValue()
    info = camera_info(s.task.camera)
    P = depth_to_points(depth, pixel_rays(info), X_WC)
    lo, hi = s.task.pipeline.crop_box()
    P = P[crop_mask(P, lo, hi)]
    P = np.asarray(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
                   .voxel_down_sample(0.01).points)
    return dict(depth=depth, X_WC=X_WC, info=info, truth=truth, task=s.task, points_W=P)


def _write(path, points, **kwargs):
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    assert o3d.io.write_point_cloud(str(path), cloud, **kwargs)
    return path


def _assert_matches_truth(env, room):
    t = room["task"].targets
    acc = compare_boxes(env.obstacles, room["truth"], t.match_gate_m)
    tall = {o.id for o in room["truth"] if o.size[2] > t.min_obstacle_height}
    assert {m[0] for m in acc.matches} >= tall, f"missed {acc.missed}"
    assert not acc.phantoms
    assert acc.center_error_max <= t.box_center_m
    assert acc.size_error_max <= t.box_size_m
    n = env.floor.normal
    assert math.degrees(math.acos(abs(n[2]))) < t.floor_normal_deg
    assert abs(env.floor.offset) < t.floor_offset_m


@pytest.mark.parametrize("name, kwargs", [
    ("ascii.ply", dict(write_ascii=True)),
    ("binary.ply", dict(write_ascii=False)),
    ("ascii.pcd", dict(write_ascii=True)),
    ("binary.pcd", dict(write_ascii=False)),
    ("compressed.pcd", dict(write_ascii=False, compressed=True)),
])
def test_open3d_clouds_in_world_give_the_true_room(tmp_path, room, name, kwargs):
    path = _write(tmp_path / name, room["points_W"], **kwargs)
    cloud = read_point_cloud(path)
    assert cloud.size() == len(room["points_W"])
    # Open3D's ASCII PLY keeps about 6 significant digits: the points come back to 10 um.
    np.testing.assert_allclose(np.sort(cloud.xyzs().T, axis=0), np.sort(room["points_W"], axis=0),
                               atol=1e-5)
    cin = load_cloud_input(path, viewpoint=room["X_WC"].translation())
    _assert_matches_truth(perceive_cloud(cin, room["task"].pipeline).environment, room)


def test_a_cloud_in_the_camera_frame_with_its_pose_equals_the_world_cloud(tmp_path, room):
    X_WC = room["X_WC"]
    p_C = (room["points_W"] - X_WC.translation()) @ X_WC.rotation().matrix()
    path = _write(tmp_path / "camera.ply", p_C)
    pose = write_camera_pose(tmp_path / "pose.yaml", X_WC)
    assert read_camera_pose(pose).IsNearlyEqualTo(X_WC, 1e-8)
    cin = load_cloud_input(path, pose=pose)
    # Drake's PointCloud holds float32: 0.2 um at the room's 3 m.
    np.testing.assert_allclose(cin.cloud.xyzs().T, room["points_W"], atol=1e-6)
    np.testing.assert_allclose(cin.viewpoint_W, X_WC.translation())
    _assert_matches_truth(perceive_cloud(cin, room["task"].pipeline).environment, room)


def test_a_pcd_viewpoint_is_the_camera_position(tmp_path, room):
    """PCL writes the sensor's origin as the PCD's VIEWPOINT: it orients the normals and grows
    the floor threshold with range, as the camera's position does."""
    path = _write(tmp_path / "world.pcd", room["points_W"], write_ascii=True)
    p = room["X_WC"].translation()
    text = path.read_text().replace("VIEWPOINT 0 0 0 1 0 0 0",
                                    f"VIEWPOINT {p[0]} {p[1]} {p[2]} 1 0 0 0")
    assert text != path.read_text()
    path.write_text(text)
    cin = load_cloud_input(path)
    np.testing.assert_allclose(cin.viewpoint_W, p)
    assert "VIEWPOINT" in cin.source
    _assert_matches_truth(perceive_cloud(cin, room["task"].pipeline).environment, room)
    # Given explicitly, the viewpoint wins.
    assert load_cloud_input(path, viewpoint=[0, 0, 3]).viewpoint_W.tolist() == [0, 0, 3]


def test_pose_as_a_json_matrix(tmp_path, room):
    X = RigidTransform(RollPitchYaw(0.3, -0.2, 1.1), [0.1, -2.0, 1.5])
    path = tmp_path / "pose.json"
    path.write_text(json.dumps({"X_WC": {"matrix": X.GetAsMatrix4().tolist()}}))
    assert read_camera_pose(path).IsNearlyEqualTo(X, 1e-12)


def test_depth_png_with_open3d_intrinsics_agrees_with_open3d_and_the_truth(tmp_path, room):
    info, depth, X_WC = room["info"], room["depth"], room["X_WC"]
    mm = np.where(np.isfinite(depth), np.round(depth * 1000.0), 0).astype(np.uint16)
    png = tmp_path / "depth.png"
    assert o3d.io.write_image(str(png), o3d.geometry.Image(mm))
    intrinsic = o3d.camera.PinholeCameraIntrinsic(info.width(), info.height(), info.focal_x(),
                                                  info.focal_y(), info.center_x(), info.center_y())
    K = tmp_path / "intrinsics.json"
    assert o3d.io.write_pinhole_camera_intrinsic(str(K), intrinsic)
    back = read_intrinsics(K)
    assert (back.width(), back.height()) == (info.width(), info.height())
    assert back.focal_x() == pytest.approx(info.focal_x())
    assert back.center_y() == pytest.approx(info.center_y())
    pose = write_camera_pose(tmp_path / "pose.yaml", X_WC)
    cin = load_cloud_input(png, intrinsics=K, pose=pose)
    # Open3D's own back-projection (its extrinsic is X_CW) is the reference.
    ref = o3d.geometry.PointCloud.create_from_depth_image(
        o3d.geometry.Image(mm), intrinsic, X_WC.inverse().GetAsMatrix4(), depth_scale=1000.0,
        depth_trunc=1e3)
    P, Q = cin.cloud.xyzs().T, np.asarray(ref.points)
    assert len(P) == len(Q) == np.count_nonzero(mm)
    np.testing.assert_allclose(P, Q, atol=2e-5)    # both in row-major pixel order
    _assert_matches_truth(perceive_cloud(cin, room["task"].pipeline).environment, room)


def test_the_shipped_example_cloud(tmp_path, room, capsys):
    ply, pose = REPO / "data/examples/room.ply", REPO / "data/examples/room_camera.yaml"
    assert main(["perceive", str(ply), "--pose", str(pose), "--out", str(tmp_path / "o")]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("perceive: 6 obstacles") and "\n" not in line
    out = tmp_path / "o"
    for name in ("environment.xml", "environment.json", "perceived_obstacles.sdf",
                 "plots/segmentation.png", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    env = load_environment(out / "environment.xml")
    assert load_environment(out / "environment.json").obstacles[0].id == env.obstacles[0].id
    _assert_matches_truth(env, room)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] and summary["metrics"]["obstacles"] == 6


def _one_line_error(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hoap-drake: error: ") and "\n" not in err, err
    for n in needles:
        assert n in err, err
    return err


def test_bad_files_get_one_line(tmp_path, capsys, room):
    out = str(tmp_path / "o")
    _one_line_error(capsys, ["perceive", str(tmp_path / "nope.ply"), "--out", out],
                    "nope.ply does not exist")
    (tmp_path / "empty.ply").write_bytes(b"")
    _one_line_error(capsys, ["perceive", str(tmp_path / "empty.ply"), "--out", out], "empty")
    (tmp_path / "text.ply").write_text("hello, not a cloud\n")
    _one_line_error(capsys, ["perceive", str(tmp_path / "text.ply"), "--out", out],
                    "not a PLY file")
    (tmp_path / "text.pcd").write_text("hello\n")
    _one_line_error(capsys, ["perceive", str(tmp_path / "text.pcd"), "--out", out],
                    "not a PCD file")
    (tmp_path / "mesh.ply").write_text("ply\nformat ascii 1.0\nelement face 0\n"
                                       "property list uchar int vertex_indices\nend_header\n")
    _one_line_error(capsys, ["perceive", str(tmp_path / "mesh.ply"), "--out", out],
                    "element vertex")
    (tmp_path / "nopoints.ply").write_text("ply\nformat ascii 1.0\nelement vertex 0\n"
                                           "property float x\nproperty float y\n"
                                           "property float z\nend_header\n")
    _one_line_error(capsys, ["perceive", str(tmp_path / "nopoints.ply"), "--out", out],
                    "no points")
    (tmp_path / "cloud.obj").write_text("v 0 0 0\n")
    _one_line_error(capsys, ["perceive", str(tmp_path / "cloud.obj"), "--out", out],
                    "unknown format")
    mm = np.full((4, 6), 1000, dtype=np.uint16)
    png = tmp_path / "d.png"
    o3d.io.write_image(str(png), o3d.geometry.Image(mm))
    pose = write_camera_pose(tmp_path / "pose.yaml", room["X_WC"])
    _one_line_error(capsys, ["perceive", str(png), "--pose", str(pose), "--out", out],
                    "needs the camera's intrinsics")
    (tmp_path / "k.json").write_text('{"width": 6}')
    _one_line_error(capsys, ["perceive", str(png), "--pose", str(pose), "--intrinsics",
                             str(tmp_path / "k.json"), "--out", out], "intrinsic_matrix")
    o3d.io.write_pinhole_camera_intrinsic(str(tmp_path / "k.json"),
                                          o3d.camera.PinholeCameraIntrinsic(8, 4, 5, 5, 4, 2))
    _one_line_error(capsys, ["perceive", str(png), "--pose", str(pose), "--intrinsics",
                             str(tmp_path / "k.json"), "--out", out], "6 x 4 pixels",
                    "8 x 4")
    (tmp_path / "fake.png").write_text("not a png")
    _one_line_error(capsys, ["perceive", str(tmp_path / "fake.png"), "--pose", str(pose),
                             "--intrinsics", str(tmp_path / "k.json"), "--out", out],
                    "not a PNG")
    (tmp_path / "pose.json").write_text('{"pose": 1}')
    _one_line_error(capsys, ["perceive", str(png), "--pose", str(tmp_path / "pose.json"),
                             "--out", out], "no X_WC key")
    assert not (tmp_path / "o").exists()


def test_an_8_bit_png_is_not_a_depth_image(tmp_path):
    png = tmp_path / "grey.png"
    o3d.io.write_image(str(png), o3d.geometry.Image(np.zeros((4, 6), dtype=np.uint8)))
    K = tmp_path / "k.json"
    o3d.io.write_pinhole_camera_intrinsic(str(K), o3d.camera.PinholeCameraIntrinsic(6, 4, 5, 5,
                                                                                    3, 2))
    (tmp_path / "pose.yaml").write_text("X_WC: {translation: [0, 0, 1]}\n")
    with pytest.raises(DataError, match="16-bit"):
        load_cloud_input(png, intrinsics=K, pose=tmp_path / "pose.yaml")


def test_open3d_prints_nothing_on_a_truncated_cloud(tmp_path):
    """A PLY whose header promises more points than it holds: one line from us, nothing from
    Open3D's console (its warnings are switched off while it reads)."""
    path = tmp_path / "short.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\n"
                    "property float y\nproperty float z\nend_header\n0 0 0\n")
    exe = Path(sys.executable).parent / "hoap-drake"
    r = subprocess.run([str(exe), "perceive", str(path), "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in (r.stdout + r.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("hoap-drake: error: "), lines
    assert "Open3D could not read it" in lines[0] and "end of file" in lines[0], lines


def test_a_scenario_takes_the_environment_file_instead_of_its_camera(tmp_path, room, capsys):
    """perceive -> environment.xml -> the perception scenario with task.environment_file: no
    frame rendered, the file's boxes scored against the directives' obstacles, a COM path."""
    ply, pose = REPO / "data/examples/room.ply", REPO / "data/examples/room_camera.yaml"
    assert main(["perceive", str(ply), "--pose", str(pose), "--out", str(tmp_path / "p")]) == 0
    env_file = tmp_path / "p" / "environment.xml"
    out = tmp_path / "run"
    assert main(["run", "perception", "--set", f"task.environment_file={env_file}", "--out",
                 str(out), "--no-record", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    m = summary["metrics"]
    assert summary["success"], summary["failure"]
    assert m["frames"] == 0 and m["environment_file"] == str(env_file)
    assert m["obstacles_found"] == m["obstacles_true"] == 6
    assert m["path_clearance_true_min_m"] >= room["task"].planner.robot_radius
    assert (out / "plots" / "top_view.png").exists()
    capsys.readouterr()
    _one_line_error(capsys, ["run", "perception", "--set",
                             f"task.environment_file={tmp_path / 'none.xml'}", "--out",
                             str(tmp_path / "run2")], "task.environment_file", "is not a file")
