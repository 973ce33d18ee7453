"""Centre of pressure and support polygon from a MultibodyPlant's contact results.

- `contact_wrench_on_model`: the total contact wrench the ground applies to a model.
- `CenterOfPressure` (Drake system; ports ``contact_results``, ``body_poses`` -> ``cop_W``,
  ``normal_force``, ``foot_normal_forces``, ``support_margin``, ``other_normal_force``).

The CoP sums point-pair and hydroelastic contact forces and equals the ZMP of thesis eq.
2.55-2.56 on a flat floor with friction holding; the support polygon is the convex hull of the
loaded soles' corners.

Derivations and findings: docs/chapter2.md#centre-of-pressure
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import LeafSystem, ValueProducer
from scipy.spatial import ConvexHull

from hoap_drake.robot import urdf

#: The foot bodies that carry the soles, by side.
FOOT_BODIES = {"R": "RLEG_LINK6", "L": "LLEG_LINK6"}


def sole_corners_F(side: str) -> np.ndarray:
    """The four sole corners in the foot body's frame F (origin on the ankle axes), 4 x 3, m.

    Manual fig. 6.6-2: heel 40 mm behind, toe 68 mm ahead of the ankle; outboard edge 41.5 mm,
    inboard 31.5 mm from it; the sole 40 mm below the ankle axis.
    """
    sign = -1.0 if side == "R" else 1.0
    z = -urdf.ANKLE_TO_SOLE
    ys = (sign * urdf.SOLE_OUTBOARD, -sign * urdf.SOLE_INBOARD)
    return np.array([[x, y, z] for x in (urdf.SOLE_TOE, -urdf.SOLE_HEEL) for y in ys])


def contact_wrench_on_model(plant: MultibodyPlant, contact_results: ContactResults,
                            model: ModelInstanceIndex, inspector,
                            ground_model: ModelInstanceIndex | None = None):
    """Sums the contact forces that the ground (or the rest of the world) applies to `model`.

    Args:
      ground_model: only contacts with this model's bodies (e.g. the floor) enter the wrench;
        None: every other model's.

    Returns:
      (f_W, M_W, per_body, other_fz): the total force (3,) and its moment about the world origin
      (3,), a dict body index -> normal (z) force on that body, and the vertical force of the
      contacts left out (e.g. a chair's seat), N.
    """
    f = np.zeros(3)
    M = np.zeros(3)
    per_body: dict = {}
    other_fz = 0.0

    def add(body_index, other_index, force, point, torque=None):
        nonlocal f, M, other_fz
        if ground_model is not None and plant.get_body(other_index).model_instance() != ground_model:
            other_fz += force[2]
            return
        f = f + force
        # point x force, written out: np.cross costs ~20 us per call on 3-vectors.
        M = M + np.array([point[1] * force[2] - point[2] * force[1],
                          point[2] * force[0] - point[0] * force[2],
                          point[0] * force[1] - point[1] * force[0]])
        if torque is not None:
            M = M + torque
        per_body[body_index] = per_body.get(body_index, 0.0) + force[2]

    def in_model(body_index):
        return plant.get_body(body_index).model_instance() == model

    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        a, b = info.bodyA_index(), info.bodyB_index()
        force = np.asarray(info.contact_force())  # on B, at the contact point
        point = np.asarray(info.contact_point())
        if in_model(b) and not in_model(a):
            add(b, a, force, point)
        elif in_model(a) and not in_model(b):
            add(a, b, -force, point)
    for i in range(contact_results.num_hydroelastic_contacts()):
        info = contact_results.hydroelastic_contact_info(i)
        surface = info.contact_surface()
        body_m = plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_M())).index()
        body_n = plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_N())).index()
        F = info.F_Ac_W()  # on the body of id_M, at the centroid
        force = np.asarray(F.translational())
        torque = np.asarray(F.rotational())
        point = np.asarray(surface.centroid())
        if in_model(body_m) and not in_model(body_n):
            add(body_m, body_n, force, point, torque)
        elif in_model(body_n) and not in_model(body_m):
            add(body_n, body_m, -force, point, -torque)
    return f, M, per_body, other_fz


def center_of_pressure(f_W: np.ndarray, M_W: np.ndarray, floor_height: float = 0.0) -> np.ndarray:
    """The CoP (x, y) on the plane z = floor_height of the wrench (f_W, M_W about the origin).

    Returns NaNs when the normal force is not positive (nothing presses on the floor).
    """
    if f_W[2] <= 0.0:
        return np.full(2, np.nan)
    # Move the moment to O = (0, 0, h): M_O = M - O x f.
    O = np.array([0.0, 0.0, floor_height])
    M_O = M_W - np.cross(O, f_W)
    return np.array([-M_O[1] / f_W[2], M_O[0] / f_W[2]])


def support_polygon(X_WF_by_side: dict[str, RigidTransform]) -> np.ndarray:
    """The convex hull (counter-clockwise vertices, K x 2) of the soles of the given feet."""
    corners = np.vstack([
        (X.GetAsMatrix4() @ np.c_[sole_corners_F(side), np.ones(4)].T).T[:, :2]
        for side, X in X_WF_by_side.items()
    ])
    hull = ConvexHull(corners)
    return corners[hull.vertices]  # counter-clockwise for 2-D hulls


def polygon_margin(point_xy: np.ndarray, polygon: np.ndarray) -> float:
    """Signed distance from `point_xy` to the edges of a convex CCW polygon; positive inside.

    Inside, this is the exact distance to the boundary; outside, the value is negative (its
    magnitude is the largest violated edge distance, a lower bound of the true distance).
    """
    p = np.asarray(point_xy, dtype=float)
    if not np.all(np.isfinite(p)):
        return float("nan")
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    edge = b - a
    # Inward normal of a CCW edge is the edge rotated +90 degrees.
    n = np.c_[-edge[:, 1], edge[:, 0]] / np.linalg.norm(edge, axis=1)[:, None]
    return float(np.min(np.sum((p - a) * n, axis=1)))


class CenterOfPressure(LeafSystem):
    """Centre of pressure, normal forces and support margin of a robot on a flat floor.

    .. pydrake_system::

        name: CenterOfPressure
        input_ports:
        - contact_results
        - body_poses
        output_ports:
        - cop_W
        - normal_force
        - foot_normal_forces
        - support_margin
        - other_normal_force

    Input ports:
      contact_results: the plant's ContactResults (abstract).
      body_poses: the plant's body poses, vector<RigidTransform> (abstract).

    Output ports:
      cop_W (2, m): the CoP on the floor plane in World (NaN with no load).
      normal_force (1, N): the total vertical force of the floor on the robot.
      foot_normal_forces (2, N): that force on the right and on the left foot.
      support_margin (1, m): signed distance of the CoP to the edges of the support polygon
        (convex hull of the soles carrying more than `load_threshold` N), positive inside;
        NaN when no foot is loaded.
      other_normal_force (1, N): the vertical force of the contacts that are not with the
        ground model (e.g. a chair's seat under the pelvis); 0 without a ground model.

    Args:
      ground_model: the model instance whose contacts count as the floor (CoP, foot forces);
        None: every contact of the robot with anything else.
    """

    def __init__(self, plant: MultibodyPlant, model: ModelInstanceIndex, scene_graph,
                 *, floor_height: float = 0.0, load_threshold: float = 1.0,
                 ground_model: ModelInstanceIndex | None = None):
        super().__init__()
        self._plant = plant
        self._model = model
        self._inspector = scene_graph.model_inspector()
        self._floor_height = floor_height
        self._load_threshold = load_threshold
        self._ground_model = ground_model
        self._feet = {side: plant.GetBodyByName(name, model).index()
                      for side, name in FOOT_BODIES.items()}
        self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        # One evaluation of the contact sums serves all four outputs.
        model_value = AbstractValue.Make((np.zeros(2), 0.0, np.zeros(2), 0.0, 0.0))
        self._wrench = self.DeclareCacheEntry(
            description="cop_and_forces",
            value_producer=ValueProducer(
                allocate=model_value.Clone,
                calc=lambda context, value: value.set_value(self._calc(context))),
            prerequisites_of_calc={self.all_input_ports_ticket()})
        ticket = {self._wrench.ticket()}
        self.DeclareVectorOutputPort(
            "cop_W", 2, lambda c, o: o.SetFromVector(self._wrench.Eval(c)[0]),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "normal_force", 1, lambda c, o: o.SetFromVector([self._wrench.Eval(c)[1]]),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "foot_normal_forces", 2, lambda c, o: o.SetFromVector(self._wrench.Eval(c)[2]),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "support_margin", 1, lambda c, o: o.SetFromVector([self._wrench.Eval(c)[3]]),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "other_normal_force", 1, lambda c, o: o.SetFromVector([self._wrench.Eval(c)[4]]),
            prerequisites_of_calc=ticket)

    def _calc(self, context):
        results = self.get_input_port(0).Eval(context)
        poses = self.get_input_port(1).Eval(context)
        f, M, per_body, other_fz = contact_wrench_on_model(
            self._plant, results, self._model, self._inspector, self._ground_model)
        cop = center_of_pressure(f, M, self._floor_height)
        feet_fz = np.array([per_body.get(self._feet["R"], 0.0), per_body.get(self._feet["L"], 0.0)])
        loaded = {side: poses[int(self._feet[side])]
                  for side, fz in zip(("R", "L"), feet_fz) if fz > self._load_threshold}
        margin = polygon_margin(cop, support_polygon(loaded)) if loaded else float("nan")
        return cop, float(f[2]), feet_fz, margin, float(other_fz)


def AddCenterOfPressure(builder, plant: MultibodyPlant, model: ModelInstanceIndex, scene_graph,
                        *, name: str = "hoap3.center_of_pressure", **kwargs) -> CenterOfPressure:
    """Adds a CenterOfPressure system wired to the plant's contact results and body poses."""
    system = builder.AddSystem(CenterOfPressure(plant, model, scene_graph, **kwargs))
    system.set_name(name)
    builder.Connect(plant.get_contact_results_output_port(), system.get_input_port(0))
    builder.Connect(plant.get_body_poses_output_port(), system.get_input_port(1))
    return system
