"""Converts HOAP-3's visual meshes (COLLADA, from the ROS package hoap3_description) into the
OBJ files `models/meshes/*.obj` that `hoap_drake.robot.urdf` uses as the robot's visual
geometry. Run once (the shipped OBJ files need neither trimesh nor pycollada):

    .venv/bin/pip install -e ".[meshes]"
    .venv/bin/python scripts/convert_hoap3_meshes.py [--source ../shared/data/hoap3-meshes]

Each mesh is moved into the frame of the link of our model that carries it: both models are
posed at all joint angles zero (both have the manual's zero posture: legs straight, arms forward,
and their joint origins coincide there, checked below to 1 mm), and the mesh's pose in our link
is X_LM = X_WL^-1 X_WS X_SM, with X_WS the source link's pose, X_SM the source URDF's
``<visual><origin>`` and X_WL our link's pose, each computed by a Drake MultibodyPlant from its
URDF. Several source meshes on one of our links (the forearm: elbow, wrist and hand) are merged.
The vertices are merged, the triangles decimated by quadric error (Open3D) to `--keep` of
their number (at least `--min-faces`), and written as OBJ (m, 0.1 mm resolution) with smooth
vertex normals (Drake's VTK renderer, which the room camera uses, refuses an OBJ without them).
docs/meshes.md says more.
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hoap_drake.robot.urdf import MESH_LINKS, hoap3_urdf_text  # noqa: E402

#: Our link -> the source links whose meshes it carries (the source URDF's link names).
SOURCE_LINKS = {
    "WAIST_LINK": ["WAIST"],
    "BODY_LINK": ["CHEST"],
    "HEAD_LINK1": ["H_PAN"],
    "HEAD_LINK3": ["H_ROLL"],
}
for _s in ("R", "L"):
    SOURCE_LINKS.update({
        f"{_s}ARM_LINK1": [f"{_s}_SFE"],
        f"{_s}ARM_LINK2": [f"{_s}_SAA"],
        f"{_s}ARM_LINK3": [f"{_s}_SHR"],
        f"{_s}ARM_LINK4": [f"{_s}_EB", f"{_s}_WR", f"{_s}_HAND"],
    })
    SOURCE_LINKS.update({f"{_s}LEG_LINK{k + 1}": [f"{_s}_{a}"]
                         for k, a in enumerate(("LR", "LAA", "LFE", "KN", "AFE", "AAA"))})

#: Joint origins that must coincide at the zero posture (source link, our link), m.
_SAME_ORIGIN = [("WAIST", "WAIST_LINK"), ("CHEST", "BODY_LINK"), ("H_ROLL", "HEAD_LINK3")] + [
    (f"{s}_{a}", f"{s}{b}") for s in "RL" for a, b in
    (("SFE", "ARM_LINK1"), ("EB", "ARM_LINK4"), ("LR", "LEG_LINK1"), ("KN", "LEG_LINK4"),
     ("AFE", "LEG_LINK5"), ("AAA", "LEG_LINK6"))]


def _plant_poses(text: str, weld: str | None):
    """Every body's pose in World at the zero posture, by name, of the URDF `text`."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import BodyIndex

    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(text, "urdf")
    if weld is not None:
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(weld))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    out = {}
    for i in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        out[body.name()] = plant.EvalBodyPoseInWorld(context, body)
    return out


def _source_visuals(text: str) -> dict:
    """Source link -> (mesh file name, X_SM) from its ``<visual>``."""
    from pydrake.math import RigidTransform, RollPitchYaw

    out = {}
    for name, body in re.findall(r'<link name="([^"]+)">(.*?)</link>', text, flags=re.S):
        m = re.search(r'<visual>\s*<origin rpy="([^"]+)" xyz="([^"]+)"/>.*?filename="[^"]*/'
                      r'([^"/]+\.dae)"', body, flags=re.S)
        if m:
            rpy = [float(v) for v in m.group(1).split()]
            xyz = [float(v) for v in m.group(2).split()]
            out[name] = (m.group(3), RigidTransform(RollPitchYaw(rpy), xyz))
    return out


def _load_dae(path: Path):
    """The COLLADA file's triangles (vertices in its root frame, m) as one trimesh."""
    import trimesh

    scene = trimesh.load(str(path), force="scene")
    if scene.units not in (None, "meters", "m"):
        raise SystemExit(f"{path}: unit {scene.units!r}, expected meters")
    return scene.to_geometry()


def _decimate(V: np.ndarray, F: np.ndarray, keep: float, min_faces: int):
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(F))
    mesh.remove_duplicated_vertices()
    mesh.remove_degenerate_triangles()
    target = max(min_faces, int(len(mesh.triangles) * keep))
    if target < len(mesh.triangles):
        mesh = mesh.simplify_quadric_decimation(target_number_of_triangles=target)
    mesh.remove_unreferenced_vertices()
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles)


def _write_obj(path: Path, V: np.ndarray, F: np.ndarray, sources: list[str]) -> None:
    lines = [f"# HOAP-3 {path.stem}: from hoap3_description (BSD, Severin Lemaignan; see "
             "README.md here),", f"# meshes {', '.join(sources)}, in this link's frame, m.",
             "# Written by scripts/convert_hoap3_meshes.py."]
    lines += [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in V]
    lines += [f"vn {x:.4f} {y:.4f} {z:.4f}" for x, y, z in _vertex_normals(V, F)]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in F]
    path.write_text("\n".join(lines) + "\n")


def _vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Smooth vertex normals: the area-weighted mean of the faces' normals around each vertex
    (Drake's VTK renderer needs an OBJ's normals; Meshcat would compute its own)."""
    n_face = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])  # |n| = 2 area
    N = np.zeros_like(V, dtype=float)
    for k in range(3):
        np.add.at(N, F[:, k], n_face)
    length = np.linalg.norm(N, axis=1, keepdims=True)
    return np.where(length > 1e-12, N / np.maximum(length, 1e-12), [0.0, 0.0, 1.0])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", type=Path, default=ROOT.parent / "shared/data/hoap3-meshes",
                        help="the folder of hoap3.urdf, manifest.xml and meshes/*.dae")
    parser.add_argument("--out", type=Path, default=ROOT / "models/meshes",
                        help="where the OBJ files go (default models/meshes)")
    parser.add_argument("--keep", type=float, default=0.25,
                        help="fraction of each mesh's triangles kept by the decimation")
    parser.add_argument("--min-faces", type=int, default=600,
                        help="no mesh decimated below this many triangles")
    args = parser.parse_args(argv)
    if set(SOURCE_LINKS) != set(MESH_LINKS):
        raise SystemExit(f"the mapping and robot.urdf.MESH_LINKS differ: "
                         f"{sorted(set(SOURCE_LINKS) ^ set(MESH_LINKS))}")
    text = (args.source / "hoap3.urdf").read_text()
    visuals = _source_visuals(text)
    # Drake reads the source URDF for its frames only: no visuals, no (misspelt) inertia.
    bare = re.sub(r"<(intertial|visual)>.*?</\1>", "", text, flags=re.S)
    X_WS = _plant_poses(bare, None)
    X_WL = _plant_poses(hoap3_urdf_text(), "WAIST_LINK")
    for s, o in _SAME_ORIGIN:
        d = np.linalg.norm(X_WS[s].translation() - X_WL[o].translation())
        if d > 1e-3:
            raise SystemExit(f"{s} and {o} are {d * 1e3:.1f} mm apart at the zero posture")
    args.out.mkdir(parents=True, exist_ok=True)
    total_in = total_out = 0
    for link, sources in SOURCE_LINKS.items():
        Vs, Fs, files, n = [], [], [], 0
        for s in sources:
            filename, X_SM = visuals[s]
            mesh = _load_dae(args.source / "meshes" / filename)
            X_LM = X_WL[link].inverse() @ X_WS[s] @ X_SM
            Vs.append(mesh.vertices @ X_LM.rotation().matrix().T + X_LM.translation())
            Fs.append(mesh.faces + n)
            n += len(mesh.vertices)
            files.append(filename)
            total_in += len(mesh.faces)
        V, F = _decimate(np.vstack(Vs), np.vstack(Fs), args.keep, args.min_faces)
        total_out += len(F)
        _write_obj(args.out / f"{link}.obj", V, F, files)
        print(f"{link}: {', '.join(files)} -> {len(F)} triangles")
    shutil.copyfile(args.source / "manifest.xml", args.out / "hoap3_description_manifest.xml")
    size = sum(p.stat().st_size for p in args.out.glob("*.obj"))
    print(f"{len(SOURCE_LINKS)} meshes, {total_in} -> {total_out} triangles, "
          f"{size / 1e6:.2f} MB of OBJ in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
