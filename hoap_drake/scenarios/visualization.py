"""What a run's recording shows beyond Drake's `VisualizationConfig`: the camera, contact forces at
a scale that fits a 9 kg robot, and the scene objects a task draws (footsteps, paths, boxes).

A scenario's ``view:`` section (`ViewConfig`) sets the camera's offset from its target and the
target; with ``follow`` the target moves with the robot's pelvis during the recording
(`CameraFollower`, a LeafSystem recording the transform of Meshcat's camera rig
``/Cameras/default`` at every publish: a recording's static HTML replays it). The contact
forces are Drake's `ContactVisualizer` with the view's scale and threshold (in place of the one
`ApplyVisualizationConfig` adds at Drake's default 10 N per m, which draws a standing HOAP-3's
44 N per foot as 4.4 m arrows). `AddViewToStation` wires both; `BuildStation` calls it for every
recorded scenario. The drawing helpers are `hoap_drake.meshcat_draw`'s; `draw_footstep_plan`
draws a walking plan's soles with them, and `draw_task_scene` (called by `BuildStation`) a
walking task's footsteps.
"""

import dataclasses

import numpy as np
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.geometry import Meshcat, Rgba
from pydrake.math import RigidTransform
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from hoap_drake.errors import ConfigError, require_number
from hoap_drake.meshcat_draw import LEFT_FOOT_RGBA, RIGHT_FOOT_RGBA, draw_outlines, draw_polyline

#: Meshcat's camera rig: translating it moves the camera and its orbit target together.
CAMERA_RIG = "/Cameras/default"


@dataclasses.dataclass
class ViewConfig:
    """How a recording is framed and how contact forces are drawn (a scenario's ``view:``).

    Attributes:
      camera_offset: the camera's position relative to its target, m (World axes); 0.9 m
        away frames the 0.6 m robot at about 47 % of the picture's height, 1.1 m at 36 %
        (Meshcat's 75 deg vertical field of view; docs/meshes.md).
      target: the point the camera looks at, m (World); with `follow`, its x and y are an
        offset from the pelvis' x and y.
      follow: the target follows the robot's pelvis (x, y; the height stays `target[2]`) during
        the recording, so a walking robot stays framed.
      contact_force_scale: arrow length per contact force, m per N (Drake's
        ``1 / newtons_per_meter``): 0.004 m/N draws the robot's 88 N weight as 0.35 m.
      contact_force_threshold: forces below this are not drawn, N.
    """

    camera_offset: list[float] = dataclasses.field(default_factory=lambda: [0.65, -0.65, 0.3])
    target: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.25])
    follow: bool = True
    contact_force_scale: float = 0.004
    contact_force_threshold: float = 0.5


def validate_view(view: ViewConfig, where: str) -> None:
    """ConfigError naming the field when a `ViewConfig` number is out of range."""
    for name in ("camera_offset", "target"):
        values = getattr(view, name)
        if len(values) != 3:
            raise ConfigError(f"{where}.{name} must have 3 entries (x, y, z in m), got "
                              f"{len(values)}")
        for k, v in enumerate(values):
            require_number(v, f"{where}.{name}[{k}]", -20.0, 20.0, unit="m")
    if float(np.linalg.norm(view.camera_offset)) < 0.05:
        raise ConfigError(f"{where}.camera_offset {view.camera_offset} puts the camera on its "
                          "target; give an offset of at least 0.05 m")
    require_number(view.contact_force_scale, f"{where}.contact_force_scale", 0.0, 1.0,
                   lo_open=True, unit="m/N")
    require_number(view.contact_force_threshold, f"{where}.contact_force_threshold", 0.0, 1e3,
                   unit="N")


def set_camera_rig(meshcat: Meshcat, p_WR_xy, time_in_recording: float | None = None) -> None:
    """Moves Meshcat's camera rig (the camera and its orbit target together) to (x, y) =
    `p_WR_xy`, m, recorded at `time_in_recording` when Meshcat is recording."""
    x, y = float(p_WR_xy[0]), float(p_WR_xy[1])
    meshcat.SetTransform(CAMERA_RIG, RigidTransform([x, y, 0.0]), time_in_recording)


def initial_camera(meshcat: Meshcat, view: ViewConfig) -> None:
    """The camera looking at the view's target from its offset, the rig at the origin (a
    `CameraFollower` then moves the rig to the pelvis)."""
    target = np.asarray(view.target, dtype=float)
    meshcat.SetCameraPose(target + np.asarray(view.camera_offset, dtype=float), target)
    set_camera_rig(meshcat, (0.0, 0.0))


class CameraFollower(LeafSystem):
    """Keeps a recording's camera on a body: at initialization and every publish (period
    `publish_period`, s) the camera rig moves to the (x, y) of the body `body_index`, recorded
    at the context's time.

    Input ports:
      body_poses: the plant's body poses (``std::vector<RigidTransform>``, World).
    Output ports: none.
    """

    def __init__(self, meshcat: Meshcat, body_index, publish_period: float):
        super().__init__()
        self._meshcat, self._index = meshcat, int(body_index)
        self.DeclareAbstractInputPort("body_poses", Value[List[RigidTransform]]([]))
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._publish)

    def _publish(self, context):
        X_WB = self.get_input_port(0).Eval(context)[self._index]
        set_camera_rig(self._meshcat, X_WB.translation()[:2], context.get_time())


def AddViewToStation(builder: DiagramBuilder, view: ViewConfig, visualization,
                     plant: MultibodyPlant, model, base_body: str, meshcat: Meshcat) -> None:
    """The view's camera (following the `base_body` of `model` when ``view.follow``) and, when
    ``visualization.publish_contacts``, the contact forces at the view's scale. Call it with a
    `visualization` whose ``publish_contacts`` was turned off for `ApplyVisualizationConfig`."""
    if visualization.publish_contacts:
        params = ContactVisualizerParams()
        params.publish_period = visualization.publish_period
        params.newtons_per_meter = 1.0 / view.contact_force_scale
        params.force_threshold = view.contact_force_threshold
        params.radius = 0.003
        ContactVisualizer.AddToBuilder(builder, plant, meshcat, params)
    base = plant.GetBodyByName(base_body, model)
    initial_camera(meshcat, view)
    if view.follow:
        follower = builder.AddSystem(CameraFollower(meshcat, base.index(),
                                                    visualization.publish_period))
        follower.set_name("camera_follower")
        builder.Connect(plant.get_body_poses_output_port(), follower.get_input_port(0))


def draw_footstep_plan(meshcat: Meshcat, path: str, plan, *, z: float = 0.002,
                       line_width: float = 2.0) -> None:
    """A walking `FootstepPlan`'s soles as outlines (right red, left blue, under ``path/R``
    and ``path/L``) and the path of their centres as a grey line (``path/centres``)."""
    for side, rgba in (("R", RIGHT_FOOT_RGBA), ("L", LEFT_FOOT_RGBA)):
        steps = [s for s in plan.steps if s.side == side]
        if steps:
            draw_outlines(meshcat, f"{path}/{side}", [s.corners() for s in steps], z=z,
                          line_width=line_width, rgba=rgba)
    centres = np.array([s.sole_centre() for s in plan.steps])
    if len(centres) > 1:
        draw_polyline(meshcat, f"{path}/centres", centres, z=z, line_width=line_width,
                      rgba=Rgba(0.4, 0.4, 0.4, 1.0))


def draw_task_scene(meshcat: Meshcat, task_handles) -> None:
    """The task's planned objects into the recording, drawn once before it starts (the static
    HTML keeps them): a walking task's footsteps and the path of their centres (its handles'
    ``stack``, a `WalkingStack`, under ``plan/footsteps``), then whatever the handles'
    ``draw_scene(meshcat)`` draws, when they have one (the whole task: its perceived boxes and
    COM path). The perception scenario, which has no station, draws its boxes and path itself
    (`hoap_drake.perception.plots.draw_in_meshcat`)."""
    plan = getattr(getattr(task_handles, "stack", None), "plan", None)
    if plan is not None:
        draw_footstep_plan(meshcat, "plan/footsteps", plan)
    # A task that perceived or planned more (the whole task: its perceived boxes and COM path)
    # draws it through its handles' ``draw_scene(meshcat)``.
    draw = getattr(task_handles, "draw_scene", None)
    if draw is not None:
        draw(meshcat)
