"""The scaled human skeleton as illustration geometry beside the robot (Meshcat shows it).

`AddHumanSkeleton(builder, scene_graph, p_WT_traj, offset)` registers a geometry source with the
scene graph: a sphere on each of the 12 tags and a cylinder on each limb segment, hips and
shoulder lines and the trunk, illustration only (no collision, no mass), and adds the
`HumanSkeletonPoses` system that places them from a trajectory of the scaled tags, shifted by
`offset` so the skeleton dances beside the robot. Drake's visualizer (the station's
`VisualizationConfig`) draws and records them with the robot.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (
    FramePoseVector, GeometryFrame, GeometryInstance, IllustrationProperties, Rgba, SceneGraph,
    Sphere, Cylinder)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem
from pydrake.trajectories import Trajectory

from hoap_drake.mimic.clip import TAG_NAMES

__all__ = ["HumanSkeletonPoses", "AddHumanSkeleton", "SKELETON_LINKS"]

_I = {n: k for k, n in enumerate(TAG_NAMES)}
#: Segments drawn as cylinders (tag, tag); the trunk is hips' midpoint to shoulders' midpoint.
SKELETON_LINKS = (("r_shoulder", "r_elbow"), ("r_elbow", "r_hand"), ("l_shoulder", "l_elbow"),
                  ("l_elbow", "l_hand"), ("r_hip", "r_knee"), ("r_knee", "r_foot"),
                  ("l_hip", "l_knee"), ("l_knee", "l_foot"), ("r_hip", "l_hip"),
                  ("r_shoulder", "l_shoulder"))
_RADIUS = 0.008


def _segment_pose(a: np.ndarray, b: np.ndarray) -> RigidTransform:
    d = b - a
    n = np.linalg.norm(d)
    z = d / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])
    return RigidTransform(RotationMatrix.MakeFromOneVector(z, 2), 0.5 * (a + b))


class HumanSkeletonPoses(LeafSystem):
    """Poses of the skeleton's geometry frames from a trajectory of the tags.

    .. pydrake_system::

        name: HumanSkeletonPoses
        output_ports:
        - geometry_pose

    Output ports:
      geometry_pose: a FramePoseVector of the 12 tag frames then the 11 segment frames (the
        10 `SKELETON_LINKS` and the trunk), for the scene graph's source pose input.

    Args:
      p_WT_traj: the scaled tags over time, a Drake trajectory of 36 rows (tag k at rows
        3k..3k+2), m.
      frame_ids: the scene graph's frame ids, 12 tags then 11 segments.
      offset: added to every point, m (3,).
    """

    def __init__(self, p_WT_traj: Trajectory, frame_ids, offset):
        super().__init__()
        self._traj = p_WT_traj
        self._ids = list(frame_ids)
        self._offset = np.asarray(offset, dtype=float)
        self.DeclareAbstractOutputPort("geometry_pose", lambda: self._zero(), self._calc)

    def _zero(self):
        from pydrake.common.value import AbstractValue

        return AbstractValue.Make(FramePoseVector())

    def _calc(self, context, output):
        t = float(np.clip(context.get_time(), self._traj.start_time(), self._traj.end_time()))
        p = self._traj.value(t).reshape(-1, 3) + self._offset
        poses = output.get_mutable_value()
        poses.clear()
        for k in range(len(TAG_NAMES)):
            poses.set_value(self._ids[k], RigidTransform(p[k]))
        j = len(TAG_NAMES)
        for a, b in SKELETON_LINKS:
            poses.set_value(self._ids[j], _segment_pose(p[_I[a]], p[_I[b]]))
            j += 1
        hips = 0.5 * (p[_I["r_hip"]] + p[_I["l_hip"]])
        shoulders = 0.5 * (p[_I["r_shoulder"]] + p[_I["l_shoulder"]])
        poses.set_value(self._ids[j], _segment_pose(hips, shoulders))


def AddHumanSkeleton(builder, scene_graph: SceneGraph, p_WT_traj: Trajectory, offset,
                     *, name: str = "dance.human_skeleton") -> HumanSkeletonPoses:
    """Registers the skeleton's geometry (module docstring) and adds its pose system."""
    source = scene_graph.RegisterSource(name)
    ids = []
    tag_colour, bone_colour = Rgba(0.95, 0.55, 0.10, 1.0), Rgba(0.35, 0.35, 0.40, 1.0)
    p0 = p_WT_traj.value(p_WT_traj.start_time()).reshape(-1, 3)
    lengths = [np.linalg.norm(p0[_I[a]] - p0[_I[b]]) for a, b in SKELETON_LINKS]
    lengths.append(np.linalg.norm(0.5 * (p0[_I["r_hip"]] + p0[_I["l_hip"]])
                                  - 0.5 * (p0[_I["r_shoulder"]] + p0[_I["l_shoulder"]])))
    shapes = ([(f"tag_{n}", Sphere(1.6 * _RADIUS), tag_colour) for n in TAG_NAMES]
              + [(f"bone_{a}_{b}", Cylinder(_RADIUS, max(float(L), 1e-3)), bone_colour)
                 for (a, b), L in zip(SKELETON_LINKS, lengths[:-1])]
              + [("bone_trunk", Cylinder(_RADIUS, max(float(lengths[-1]), 1e-3)), bone_colour)])
    for label, shape, colour in shapes:
        frame = scene_graph.RegisterFrame(source, GeometryFrame(label))
        geometry = scene_graph.RegisterGeometry(source, frame,
                                                GeometryInstance(RigidTransform(), shape, label))
        props = IllustrationProperties()
        props.AddProperty("phong", "diffuse", colour)
        scene_graph.AssignRole(source, geometry, props)
        ids.append(frame)
    system = builder.AddSystem(HumanSkeletonPoses(p_WT_traj, ids, offset))
    system.set_name(name)
    builder.Connect(system.GetOutputPort("geometry_pose"), scene_graph.get_source_pose_port(source))
    return system
