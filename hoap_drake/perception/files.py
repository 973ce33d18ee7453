"""Real point-cloud files for the front end: PLY and PCD clouds, and 16-bit PNG depth images
with their intrinsics, read with Open3D (thesis 6.2.1: the cloud a real RGB-D sensor gives).

- `read_point_cloud(path)`: a PLY (ASCII or binary) or PCD cloud -> Drake `PointCloud` (xyzs,
  m, in the file's frame), non-finite points dropped; a PCD's ``VIEWPOINT`` (the sensor's
  origin, as PCL writes it) is the viewpoint unless one is given.
- `read_depth_image(path, depth_scale)`: a 16-bit PNG -> depth (H x W, m; 0 = no return).
- `read_intrinsics(path)`: Open3D's `PinholeCameraIntrinsic` JSON -> Drake `CameraInfo`.
- `read_camera_pose(path)`: the camera's pose X_WC (YAML or JSON, format below).
- `load_cloud_input(...)`: any of those -> a `CloudInput` (points in World and the viewpoint),
  and `perceive_cloud(cloud, config)`: the front end's pipeline on it (`run_pipeline`).

The camera pose file (YAML or JSON) holds one key ``X_WC``, the pose of the camera frame C in
World (Drake's camera convention, the same as Open3D's: +z along the optical axis, +x right, +y
down; note that Open3D's "extrinsic" is the inverse, X_CW), either as
``{translation: [x, y, z], rpy_deg: [roll, pitch, yaw]}`` (m, degrees, Drake's RollPitchYaw) or
as ``{matrix: [[...], [...], [...], [...]]}`` (4 x 4, row-major, last row 0 0 0 1).

Every bad file raises `DataError` naming the file and what is wrong, before Open3D (which
prints warnings and returns an empty cloud) sees it.
"""

import contextlib
import dataclasses
import json
import math
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Optional

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.sensors import CameraInfo

from hoap_drake.errors import DataError
from hoap_drake.perception.camera import depth_to_points, pixel_rays
from hoap_drake.perception.pipeline import PipelineConfig, PipelineResult, run_pipeline

#: File suffixes read as clouds and as depth images.
CLOUD_SUFFIXES = (".ply", ".pcd")
DEPTH_SUFFIXES = (".png",)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class _Open3dConsole:
    """What Open3D (and RPly under it) printed while reading: ``lines``."""

    lines: list


@contextlib.contextmanager
def _open3d_quiet():
    """Open3D with its console captured (at the file-descriptor level: RPly writes to stderr
    itself) and its verbosity at errors; yields (the module, an `_Open3dConsole` filled on
    exit). A reader that printed has met a bad file: the caller reports it."""
    import open3d as o3d

    console = _Open3dConsole()
    previous = o3d.utility.get_verbosity_level()
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile() as capture:
        try:
            os.dup2(capture.fileno(), 1)
            os.dup2(capture.fileno(), 2)
            yield o3d, console
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            o3d.utility.set_verbosity_level(previous)
            capture.seek(0)
            text = capture.read().decode("utf-8", "replace")
            text = re.sub(r"\x1b\[[0-9;]*m", "", text)
            console.lines = [" ".join(line.split()) for line in text.splitlines() if line.strip()]


def _readable(path, what: str) -> Path:
    path = Path(path)
    if not path.exists():
        raise DataError(f"{what} {path} does not exist")
    if not path.is_file():
        raise DataError(f"{what} {path} is not a file")
    if path.stat().st_size == 0:
        raise DataError(f"{what} {path} is empty (0 bytes)")
    return path


def _check_cloud_header(path: Path) -> Optional[np.ndarray]:
    """The PLY or PCD header, checked before Open3D reads the file; returns the PCD's
    ``VIEWPOINT`` translation (where the sensor was, in the cloud's frame) when it is not the
    origin, else None."""
    with path.open("rb") as f:
        head = f.read(4096)
    suffix = path.suffix.lower()
    if suffix == ".ply":
        if not head.startswith(b"ply"):
            raise DataError(f"point cloud {path} is not a PLY file (it does not start with "
                            "'ply'); give a PLY or PCD cloud")
        text = head.decode("latin-1")
        if "element vertex" not in text:
            raise DataError(f"point cloud {path}: the PLY header has no 'element vertex' (a mesh "
                            "without points, or a truncated header)")
        names = set(re.findall(r"^property\s+\S+\s+(\S+)\s*$", text, flags=re.M))
        if not {"x", "y", "z"} <= names:
            raise DataError(f"point cloud {path}: the PLY vertices have no x, y and z "
                            "properties")
    else:
        text = head.decode("latin-1")
        keys = {line.split(" ", 1)[0] for line in text.splitlines()
                if line and not line.startswith("#")}
        if not {"FIELDS", "POINTS", "DATA"} <= keys:
            raise DataError(f"point cloud {path} is not a PCD file (its header lacks FIELDS, "
                            "POINTS or DATA); give a PLY or PCD cloud")
        fields = next(line.split()[1:] for line in text.splitlines()
                      if line.startswith("FIELDS"))
        if not {"x", "y", "z"} <= set(fields):
            raise DataError(f"point cloud {path}: the PCD fields are {fields}, without x, y "
                            "and z")
        viewpoint = next((line.split()[1:] for line in text.splitlines()
                          if line.startswith("VIEWPOINT")), None)
        if viewpoint:
            try:
                t = np.array([float(v) for v in viewpoint[:3]])
            except ValueError:
                raise DataError(f"point cloud {path}: VIEWPOINT {' '.join(viewpoint)} is not "
                                "7 numbers (tx ty tz qw qx qy qz)") from None
            if len(t) == 3 and np.all(np.isfinite(t)) and np.any(t != 0):
                return t
    return None


def read_point_cloud(path) -> PointCloud:
    """A PLY or PCD cloud (as Open3D reads it) as a Drake PointCloud of its finite points (m, in
    the file's frame); DataError for a missing, empty or malformed file or one with no point."""
    return _read_point_cloud(path)[0]


def _read_point_cloud(path) -> tuple:
    """(the PointCloud, the PCD's VIEWPOINT translation or None)."""
    path = _readable(path, "point cloud")
    if path.suffix.lower() not in CLOUD_SUFFIXES:
        raise DataError(f"point cloud {path}: unknown format {path.suffix!r}; give a .ply or "
                        ".pcd file, or a .png depth image with --intrinsics")
    viewpoint = _check_cloud_header(path)
    with _open3d_quiet() as (o3d, console):
        cloud = o3d.io.read_point_cloud(str(path), format="auto")
    if console.lines:
        raise DataError(f"point cloud {path}: Open3D could not read it: "
                        f"{'; '.join(console.lines[:2])}")
    P = np.asarray(cloud.points, dtype=float)
    if len(P) == 0:
        raise DataError(f"point cloud {path} holds no points (Open3D read 0; the file may be "
                        "truncated or its header wrong)")
    P = P[np.all(np.isfinite(P), axis=1)]
    if len(P) == 0:
        raise DataError(f"point cloud {path}: every point is NaN or infinite")
    out = PointCloud(len(P), Fields(BaseField.kXYZs))
    out.mutable_xyzs()[:] = P.T
    return out, viewpoint


def read_depth_image(path, depth_scale: float = 1000.0) -> np.ndarray:
    """A 16-bit PNG depth image -> depth (H x W, float32, m): value / `depth_scale` (units per
    metre; 1000 for millimetres, Open3D's default); 0 (no return) becomes +inf, invalid."""
    path = _readable(path, "depth image")
    if not depth_scale > 0 or not math.isfinite(depth_scale):
        raise DataError(f"depth image {path}: --depth-scale must be > 0 (units per metre), got "
                        f"{depth_scale}")
    with path.open("rb") as f:
        if f.read(8) != PNG_MAGIC:
            raise DataError(f"depth image {path} is not a PNG file; give a 16-bit PNG depth "
                            "image (or a .ply / .pcd cloud)")
    with _open3d_quiet() as (o3d, console):
        image = o3d.io.read_image(str(path))
    d = np.asarray(image)
    if d.size == 0 or console.lines:
        raise DataError(f"depth image {path}: Open3D could not decode it"
                        + (f": {'; '.join(console.lines[:2])}" if console.lines else ""))
    if d.ndim != 2 or d.dtype != np.uint16:
        raise DataError(f"depth image {path} is {d.dtype} with shape {d.shape}; a depth image "
                        "is a single-channel 16-bit PNG")
    depth = d.astype(np.float32) / np.float32(depth_scale)
    depth[d == 0] = np.inf
    return depth


def read_intrinsics(path) -> CameraInfo:
    """Open3D's `PinholeCameraIntrinsic` JSON (``width``, ``height``, ``intrinsic_matrix``: the
    3 x 3 K in column-major order, as Open3D writes it) -> Drake CameraInfo."""
    path = _readable(path, "camera intrinsics")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DataError(f"camera intrinsics {path}: not a JSON file ({e}); give Open3D's "
                        "PinholeCameraIntrinsic JSON") from e
    missing = [k for k in ("width", "height", "intrinsic_matrix")
               if not isinstance(data, dict) or k not in data]
    if missing:
        raise DataError(f"camera intrinsics {path}: no {', '.join(missing)} field(s); give "
                        "Open3D's PinholeCameraIntrinsic JSON (width, height, intrinsic_matrix)")
    try:
        K = np.asarray(data["intrinsic_matrix"], dtype=float).reshape(3, 3).T   # column-major
        width, height = int(data["width"]), int(data["height"])
    except (TypeError, ValueError) as e:
        raise DataError(f"camera intrinsics {path}: intrinsic_matrix must be 9 numbers and "
                        f"width, height integers ({e})") from e
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if not (width > 0 and height > 0 and fx > 0 and fy > 0
            and np.all(np.isfinite(K))):
        raise DataError(f"camera intrinsics {path}: need width, height > 0 and focal lengths "
                        f"> 0, got {width} x {height}, fx {fx}, fy {fy}")
    return CameraInfo(width, height, fx, fy, cx, cy)


def read_camera_pose(path) -> RigidTransform:
    """X_WC from a YAML or JSON file (module docstring)."""
    import yaml

    path = _readable(path, "camera pose")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, yaml.YAMLError) as e:
        raise DataError(f"camera pose {path}: not a YAML or JSON file ({' '.join(str(e).split())})"
                        ) from e
    if not isinstance(data, dict) or "X_WC" not in data:
        raise DataError(f"camera pose {path}: no X_WC key; write X_WC: {{translation: [x, y, z], "
                        "rpy_deg: [r, p, y]}} or X_WC: {matrix: 4 x 4}")
    X = data["X_WC"]
    try:
        if isinstance(X, dict) and "matrix" in X:
            M = np.asarray(X["matrix"], dtype=float)
            if M.shape != (4, 4) or not np.all(np.isfinite(M)) \
                    or not np.allclose(M[3], [0, 0, 0, 1]):
                raise ValueError("matrix must be 4 x 4 finite numbers with last row 0 0 0 1")
            R = M[:3, :3]
            if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
                raise ValueError("the matrix's 3 x 3 block is not a rotation")
            return RigidTransform(RotationMatrix(R), M[:3, 3])
        if isinstance(X, dict) and "translation" in X:
            p = np.asarray(X["translation"], dtype=float)
            rpy = np.radians(np.asarray(X.get("rpy_deg", [0.0, 0.0, 0.0]), dtype=float))
            if p.shape != (3,) or rpy.shape != (3,) or not np.all(np.isfinite(np.r_[p, rpy])):
                raise ValueError("translation and rpy_deg must be 3 finite numbers each")
            return RigidTransform(RollPitchYaw(rpy), p)
    except (TypeError, ValueError) as e:
        raise DataError(f"camera pose {path}: X_WC: {e}") from e
    raise DataError(f"camera pose {path}: X_WC must hold translation (and rpy_deg) or matrix")


def write_camera_pose(path, X_WC: RigidTransform) -> Path:
    """Writes X_WC in the format `read_camera_pose` reads (translation, rpy_deg)."""
    from hoap_drake.io import write_text_atomic

    p = X_WC.translation()
    rpy = np.degrees(RollPitchYaw(X_WC.rotation()).vector())
    text = ("# The camera frame C in World (m, degrees; +z optical axis, +x right, +y down).\n"
            f"X_WC:\n  translation: [{', '.join(f'{v:.9g}' for v in p)}]\n"
            f"  rpy_deg: [{', '.join(f'{v:.9g}' for v in rpy)}]\n")
    return write_text_atomic(Path(path), text)


@dataclasses.dataclass
class CloudInput:
    """A cloud ready for the front end.

    Attributes:
      cloud: the points in World (Drake PointCloud, xyzs, m).
      viewpoint_W: where the camera was (normals face it; thresholds grow with the range from
        it), or None (far above the room: normals face up).
      source: what was read, for the summary (e.g. "PLY cloud, 48000 points").
    """

    cloud: PointCloud
    viewpoint_W: Optional[np.ndarray]
    source: str


def _transformed(cloud: PointCloud, X_WC: RigidTransform) -> PointCloud:
    P = X_WC.rotation().matrix() @ cloud.xyzs() + X_WC.translation()[:, None]
    out = PointCloud(P.shape[1], Fields(BaseField.kXYZs))
    out.mutable_xyzs()[:] = P
    return out


def load_cloud_input(path, *, intrinsics=None, pose=None, depth_scale: float = 1000.0,
                     viewpoint=None) -> CloudInput:
    """The cloud of `path` in World.

    A .ply / .pcd cloud is in World, or with `pose` (a camera pose file) in the camera frame and
    moved by X_WC. A .png depth image needs `intrinsics` (Open3D's JSON) and `pose`. The
    viewpoint is `viewpoint` (x, y, z in World) if given, else a PCD's ``VIEWPOINT`` (when not
    the origin; moved by X_WC with a pose), else the pose's position, else None.
    """
    path = Path(path)
    X_WC = read_camera_pose(pose) if pose is not None else None
    suffix = path.suffix.lower()
    file_viewpoint = None
    if suffix in DEPTH_SUFFIXES:
        _readable(path, "depth image")
        if intrinsics is None:
            raise DataError(f"depth image {path}: needs the camera's intrinsics: --intrinsics "
                            "FILE (Open3D's PinholeCameraIntrinsic JSON)")
        if X_WC is None:
            raise DataError(f"depth image {path}: needs the camera's pose: --pose FILE (X_WC, "
                            "YAML or JSON)")
        info = read_intrinsics(intrinsics)
        depth = read_depth_image(path, depth_scale)
        if depth.shape != (info.height(), info.width()):
            raise DataError(f"depth image {path} is {depth.shape[1]} x {depth.shape[0]} pixels but "
                            f"the intrinsics {intrinsics} say {info.width()} x {info.height()}")
        P = depth_to_points(depth, pixel_rays(info), X_WC)
        if len(P) == 0:
            raise DataError(f"depth image {path}: no pixel has a depth (all 0)")
        cloud = PointCloud(len(P), Fields(BaseField.kXYZs))
        cloud.mutable_xyzs()[:] = P.T
        source = f"depth image {info.width()} x {info.height()}, {len(P)} valid pixels"
    else:
        if intrinsics is not None:
            raise DataError(f"point cloud {path}: --intrinsics is for a .png depth image; a "
                            "cloud needs none")
        cloud, file_viewpoint = _read_point_cloud(path)
        if X_WC is not None:
            cloud = _transformed(cloud, X_WC)
            if file_viewpoint is not None:
                file_viewpoint = X_WC.multiply(file_viewpoint)
        source = (f"{suffix[1:].upper()} cloud, {cloud.size()} points"
                  + (", camera frame moved by X_WC" if X_WC is not None else ", in World"))
    if viewpoint is not None:
        vp = np.asarray(viewpoint, dtype=float)
        if vp.shape != (3,) or not np.all(np.isfinite(vp)):
            raise DataError(f"the viewpoint must be 3 finite numbers (x y z, m), got {viewpoint}")
    elif suffix in CLOUD_SUFFIXES and file_viewpoint is not None:
        vp = np.asarray(file_viewpoint, dtype=float)
        source += ", viewpoint from its VIEWPOINT"
    else:
        vp = None if X_WC is None else X_WC.translation().copy()
    return CloudInput(cloud, vp, source)


def perceive_cloud(cloud: CloudInput, config: PipelineConfig) -> PipelineResult:
    """The front end's pipeline (crop, voxels, normals, floor, clusters, boxes) on a cloud."""
    config.validate()
    return run_pipeline(cloud.cloud.xyzs().T.astype(float), config, cloud.viewpoint_W)
