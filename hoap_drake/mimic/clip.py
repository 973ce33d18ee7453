"""Captured human motion: the clip reader, the 15-body skeleton and its forward kinematics.

Thesis 2.4.1 tracked tags on a dancer; here the "dancer" is a motion-capture clip fitted to a
15-body skeleton (the format of `data/dance/README.md`: JSON ``{"Loop", "Frames"}``, 44 numbers
a frame; the skeleton a URDF with spherical and revolute joints, lengths in 4x metres).

- `read_skeleton(path)` -> `Skeleton` (joint origins in metres, parents, types); a joint the
  format names but the file lacks is a DataError naming the file and the joint.
- `read_clip(path)` -> `Clip` (times, root pose, every joint's rotation); bad frames (wrong count
  of values, NaN, a non-unit quaternion, a zero or negative duration) are DataErrors naming the
  file, the frame and the field.
- `tag_positions(clip, skeleton)` -> `p_WT` (N, 12, 3): the 12 tags (`TAG_NAMES`: shoulders,
  elbows, hands, hips, knees, feet) in World, by forward kinematics (R_child = R_parent R_joint,
  p_child = p_parent + R_parent p_origin), turned from the clip's y-up frame to World's z-up
  (x forward, y left, z up: ``R_WC = [[1,0,0],[0,0,-1],[0,1,0]]``, the clip's z being the
  dancer's right).

Derivations and findings: docs/dance.md#the-clips
"""

from __future__ import annotations

import dataclasses
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from hoap_drake.errors import DataError

__all__ = ["CLIP_FIELDS", "FRAME_SIZE", "SKELETON_JOINTS", "TAG_NAMES", "Skeleton", "Clip",
           "read_skeleton", "read_clip", "tag_positions", "quaternion_to_matrix", "R_WC",
           "DATA_DIR", "SKELETON_FILE"]

#: The shipped clips and skeleton (the repository's `data/dance/`).
DATA_DIR = Path(__file__).resolve().parents[2] / "data" / "dance"
SKELETON_FILE = DATA_DIR / "humanoid.urdf"

#: A frame's fields in order: (name, number of values); quaternions are (w, x, y, z).
CLIP_FIELDS = (
    ("duration", 1), ("root_position", 3), ("root", 4),
    ("chest", 4), ("neck", 4),
    ("right_hip", 4), ("right_knee", 1), ("right_ankle", 4),
    ("right_shoulder", 4), ("right_elbow", 1),
    ("left_hip", 4), ("left_knee", 1), ("left_ankle", 4),
    ("left_shoulder", 4), ("left_elbow", 1),
)
FRAME_SIZE = sum(n for _, n in CLIP_FIELDS)  # 44
_OFFSETS = {}
_k = 0
for _name, _n in CLIP_FIELDS:
    _OFFSETS[_name] = (_k, _n)
    _k += _n

#: The skeleton joints the format needs (the clip's joints and the two fixed wrists).
SKELETON_JOINTS = ("chest", "neck", "right_hip", "right_knee", "right_ankle", "right_shoulder",
                   "right_elbow", "right_wrist", "left_hip", "left_knee", "left_ankle",
                   "left_shoulder", "left_elbow", "left_wrist")
#: Revolute joints (one angle about their local z) and fixed ones; the rest are spherical.
_REVOLUTE = ("right_knee", "right_elbow", "left_knee", "left_elbow")
_FIXED = ("right_wrist", "left_wrist")

#: The tags, in this order: the joint whose origin each one sits on.
TAG_NAMES = ("r_shoulder", "l_shoulder", "r_elbow", "l_elbow", "r_hand", "l_hand",
             "r_hip", "l_hip", "r_knee", "l_knee", "r_foot", "l_foot")
_TAG_JOINTS = ("right_shoulder", "left_shoulder", "right_elbow", "left_elbow", "right_wrist",
               "left_wrist", "right_hip", "left_hip", "right_knee", "left_knee", "right_ankle",
               "left_ankle")

#: The clip's frame (y up, z the dancer's right) in World (z up).
R_WC = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

#: A quaternion's norm may differ from 1 by this much (the clips hold 1e-6 at worst).
QUATERNION_TOLERANCE = 1e-3


@dataclasses.dataclass(frozen=True)
class Skeleton:
    """The skeleton's joints (`SKELETON_JOINTS` at least).

    Attributes:
      path: the file it was read from.
      parent: joint -> its parent joint (None for a joint on the root body).
      origin: joint -> its origin in the parent body's frame, m (the file's lengths x scale).
      scale: the factor applied to the file's lengths (0.25 for the 4x-metre URDF).
    """

    path: Path
    parent: dict
    origin: dict
    scale: float


@dataclasses.dataclass(frozen=True)
class Clip:
    """A clip's frames.

    Attributes:
      path: the file; loop: its ``Loop`` entry.
      t: (N,) frame times from 0, s (the cumulative durations of the frames before).
      root_position: (N, 3) in the clip's y-up frame, m.
      rotations: joint -> (N, 3, 3) rotation matrices relative to the parent (the root's in
        the clip frame); revolute joints' from their angle about local z.
    """

    path: Path
    loop: str
    t: np.ndarray
    root_position: np.ndarray
    rotations: dict

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def n_frames(self) -> int:
        return int(self.t.size)


def quaternion_to_matrix(wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(wxyz, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _rot_z(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(angle), np.ones_like(angle)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                     np.stack([z, z, o], -1)], -2)


def read_skeleton(path=SKELETON_FILE, scale: float = 0.25) -> Skeleton:
    """The skeleton of a URDF (joints' parents and origins, lengths times `scale`)."""
    path = Path(path)
    if not (math.isfinite(scale) and scale > 0):
        raise DataError(f"{path}: skeleton scale = {scale!r}; give a positive factor (0.25)")
    try:
        root = ET.fromstring(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise DataError(f"{path}: cannot read the skeleton ({e.strerror})") from None
    except (ET.ParseError, UnicodeDecodeError) as e:
        raise DataError(f"{path}: not a URDF skeleton ({' '.join(str(e).split())})") from None
    child_joint, parent_link, origin = {}, {}, {}
    for j in root.iter("joint"):
        name = j.get("name")
        p, c = j.find("parent"), j.find("child")
        if name is None or p is None or c is None:
            raise DataError(f"{path}: a <joint> without a name, parent or child")
        o = j.find("origin")
        xyz = (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()
        try:
            v = np.array([float(s) for s in xyz])
        except ValueError:
            raise DataError(f"{path}: joint {name}: origin xyz {' '.join(xyz)!r} is not 3 "
                            "numbers") from None
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise DataError(f"{path}: joint {name}: origin xyz must be 3 finite numbers")
        child_joint[c.get("link")] = name
        parent_link[name] = p.get("link")
        origin[name] = v * scale
    missing = [n for n in SKELETON_JOINTS if n not in origin]
    if missing:
        raise DataError(f"{path}: the skeleton lacks joint(s) {', '.join(missing)} that the clip "
                        f"format names; use a skeleton with {', '.join(SKELETON_JOINTS)}")
    parent = {}
    for name in SKELETON_JOINTS:
        up = child_joint.get(parent_link[name])
        parent[name] = up if up in SKELETON_JOINTS else None
    return Skeleton(path, parent, {n: origin[n] for n in SKELETON_JOINTS}, float(scale))


def _field_of(index: int) -> str:
    for name, (k, n) in _OFFSETS.items():
        if k <= index < k + n:
            if n == 1:
                return name
            labels = "xyz" if n == 3 else "wxyz"
            return f"{name}.{labels[index - k]}"
    raise AssertionError(index)


def _finite(v) -> bool:
    """A finite float, an int within float's range."""
    try:
        return math.isfinite(v)
    except OverflowError:  # an int beyond 1.8e308
        return False


def read_clip(path) -> Clip:
    """The clip of a JSON motion file (see the module docstring); one-line DataErrors."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise DataError(f"{path}: cannot read the clip ({e.strerror})") from None
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a UTF-8 text file; a clip is JSON") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise DataError(f"{path}, line {e.lineno}: not JSON ({e.msg})") from None
    if not isinstance(data, dict) or not isinstance(data.get("Frames"), list):
        raise DataError(f"{path}: expected an object with a \"Frames\" list of frames")
    frames = data["Frames"]
    loop = data.get("Loop", "none")
    if loop not in ("wrap", "none"):
        raise DataError(f"{path}: Loop = {loop!r}; expected \"wrap\" or \"none\"")
    if len(frames) < 2:
        raise DataError(f"{path}: {len(frames)} frame(s); a clip needs at least 2")
    for k, f in enumerate(frames):
        if not isinstance(f, list) or len(f) != FRAME_SIZE:
            n = len(f) if isinstance(f, list) else type(f).__name__
            raise DataError(f"{path}: frame {k} has {n} values; the format has {FRAME_SIZE} "
                            "(duration, root position 3, root quaternion 4, 12 joints)")
        for i, v in enumerate(f):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
                shown = repr(v)
                shown = shown if len(shown) <= 40 else f"{shown[:20]}... ({len(shown)} digits)"
                raise DataError(f"{path}: frame {k}, field {_field_of(i)} = {shown}; expected a "
                                "finite number")
    F = np.array(frames, dtype=float)
    durations = F[:, 0]
    bad = np.flatnonzero(durations[:-1] <= 0)
    if bad.size:
        k = int(bad[0])
        raise DataError(f"{path}: frame {k}, field duration = {float(durations[k])!r} s; every "
                        "frame but the last must last a positive time")
    if durations[-1] < 0:
        raise DataError(f"{path}: frame {len(frames) - 1}, field duration = "
                        f"{float(durations[-1])!r} s; must be >= 0")
    for name, (i, n) in _OFFSETS.items():
        if n != 4:
            continue
        with np.errstate(over="ignore"):  # 1e200: an infinite norm, refused below
            norm = np.linalg.norm(F[:, i:i + 4], axis=1)
        off = np.flatnonzero(np.abs(norm - 1.0) > QUATERNION_TOLERANCE)
        if off.size:
            k = int(off[0])
            raise DataError(f"{path}: frame {k}, field {name}: quaternion norm {norm[k]:.6g}; "
                            f"expected a unit quaternion (w, x, y, z) within "
                            f"{QUATERNION_TOLERANCE:g}")
    t = np.r_[0.0, np.cumsum(durations[:-1])]
    stuck = np.flatnonzero(~np.isfinite(t[1:]) | (np.diff(t) <= 0))
    if stuck.size:
        k = int(stuck[0])
        raise DataError(f"{path}: frame {k}, field duration = {float(durations[k])!r} s; the "
                        f"frames' times stop increasing there (t = {t[k + 1]!r} s after "
                        f"{t[k]!r} s): give durations a float can add up")
    rotations = {}
    for name, (i, n) in _OFFSETS.items():
        if name in ("duration", "root_position"):
            continue
        rotations[name] = (quaternion_to_matrix(F[:, i:i + 4]) if n == 4 else _rot_z(F[:, i]))
    return Clip(path, loop, t, F[:, 1:4].copy(), rotations)


def tag_positions(clip: Clip, skeleton: Skeleton) -> np.ndarray:
    """The 12 tags (`TAG_NAMES`) of every frame in World (z up), (N, 12, 3), m."""
    N = clip.n_frames
    R = {None: clip.rotations["root"]}
    p = {None: clip.root_position}
    eye = np.broadcast_to(np.eye(3), (N, 3, 3))
    for name in SKELETON_JOINTS:  # parents come first in this order
        up = skeleton.parent[name]
        p[name] = p[up] + np.einsum("nij,j->ni", R[up], skeleton.origin[name])
        R[name] = R[up] @ (clip.rotations[name] if name not in _FIXED else eye)
    p_C = np.stack([p[j] for j in _TAG_JOINTS], axis=1)
    return p_C @ R_WC.T
