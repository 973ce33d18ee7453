# The room camera sees HOAP-3's room; the front end finds the floor and the obstacles (thesis
# 6.2), and RRT-Connect plans the COM path from beside the chair to the door (6.3.1).
# Drake's YAML tags are written as `_tag:` keys (`{_tag: "!Rpy", deg: [...]}` is `!Rpy {deg: [...]}`)
# so that plain YAML readers can read the file too.
# Rearrange the room by editing the directives (each obstacle is a model welded to the world;
# list the obstacle models under `obstacles` so the run can score what it perceives).
description: "Room camera -> floor plane and obstacle boxes -> RRT-Connect COM path from the chair to the door"
random_seed: 0
# Frames at the camera's rate, t = 0 included: 0.2 s at 30 Hz = 7 frames.
simulation_duration: 0.2
plant_config:
  time_step: 0.001
directives:
- add_model: {name: floor, file: package://hoap_drake/floor.sdf}
- add_weld: {parent: world, child: floor::floor}
- add_model: {name: room, file: package://hoap_drake/room.sdf}
- add_weld: {parent: world, child: room::room}
# The door in the east wall's doorway (y from 0.20 to 0.65), opening into the room.
- add_model: {name: door, file: package://hoap_drake/door.sdf}
- add_weld:
    parent: world
    child: door::frame
    X_PC: {translation: [1.5, 0.205, 0.0], rotation: {_tag: "!Rpy", deg: [0.0, 0.0, 90.0]}}
# The chair HOAP-3 stands up from (the stand-up scenario's), facing +x.
- add_model: {name: chair, file: package://hoap_drake/standup_chair.sdf}
- add_weld:
    parent: world
    child: chair::chair
    X_PC: {translation: [-0.7, -0.75, 0.0]}
- add_model: {name: box_large, file: package://hoap_drake/box_large.sdf}
- add_weld:
    parent: world
    child: box_large::body
    X_PC: {translation: [-0.15, -0.05, 0.0], rotation: {_tag: "!Rpy", deg: [0.0, 0.0, 20.0]}}
- add_model: {name: box_medium, file: package://hoap_drake/box_medium.sdf}
- add_weld:
    parent: world
    child: box_medium::body
    X_PC: {translation: [0.55, 1.07, 0.0]}
- add_model: {name: box_small, file: package://hoap_drake/box_small.sdf}
- add_weld:
    parent: world
    child: box_small::body
    X_PC: {translation: [0.45, -0.65, 0.0], rotation: {_tag: "!Rpy", deg: [0.0, 0.0, -35.0]}}
- add_model: {name: box_flat, file: package://hoap_drake/box_flat.sdf}
- add_weld:
    parent: world
    child: box_flat::body
    X_PC: {translation: [0.8, -0.3, 0.0], rotation: {_tag: "!Rpy", deg: [0.0, 0.0, 10.0]}}
- add_model: {name: bucket, file: package://hoap_drake/bucket.sdf}
- add_weld:
    parent: world
    child: bucket::body
    X_PC: {translation: [0.65, 0.4, 0.0]}
visualization:
  publish_period: 0.05
  publish_contacts: false
# The recording's camera (hoap_drake/scenarios/visualization.py ViewConfig): the whole room
# from high above its south side (the walls hide little), fixed.
view:
  camera_offset: [0.5, -1.1, 3.0]
  target: [0.0, 0.0, 0.1]
  follow: false
record: true
task: !PerceptionTask
  obstacles: [chair, box_large, box_medium, box_small, box_flat, bucket]
  floor_height: 0.0
  # An Asus Xtion-class RGB-D camera (thesis 6.2.1): 640 x 480 at 30 Hz, 58 x 45 degree field of
  # view, mounted 2.2 m high on the west wall and pitched 55 degrees down (optical axis +z of the
  # camera frame, image x to the right: rpy [-145, 0, -90] deg looks along +x, tilted down). It
  # sees the floor from x = -0.96 m (nearer the west wall is below its field of view) to the east
  # wall, and over it.
  camera:
    name: room_camera
    width: 640
    height: 480
    fps: 30.0
    focal: {_tag: "!FovDegrees", y: 45.0}
    clipping_near: 0.1
    clipping_far: 10.0
    z_near: 0.3
    z_far: 6.0
    rgb: true
    depth: true
    renderer_name: vtk
    renderer_class: {_tag: "!RenderEngineVtkParams"}
    X_PB:
      translation: [-1.45, 0.0, 2.2]
      rotation: {_tag: "!Rpy", deg: [-145.0, 0.0, -90.0]}
  # Depth error sigma(z) = a + b z^2 from 3 mm at 0.5 m to 4 cm at 5 m (Khoshelham and Elberink).
  noise:
    sigma_near: 0.003
    range_near: 0.5
    sigma_far: 0.04
    range_far: 5.0
    min_range: 0.5
    max_range: 5.0
    dropout: 0.002
  # The front end (hoap_drake.perception.pipeline; SI units, radians): the known room is cropped
  # (2 cm inside the walls, up to 1 m high), 3 cm voxels (at least 4 points each), PCA normals of
  # the 3 x 3 x 3 voxel block, RANSAC floor (threshold 12 mm + 1.5 mm per m^2 of range, like the
  # noise), walls' remains dropped by their normals, Euclidean clustering at 6.5 cm (algorithm 4).
  pipeline:
    room_bounds: [-1.5, 1.5, -1.2, 1.2]
    wall_margin: 0.02
    wall_band: 0.09
    crop_z: [-0.2, 1.0]
    voxel_size: 0.03
    min_points_per_voxel: 4
    floor_threshold: 0.012
    floor_threshold_range2: 0.0015
    min_floor_fraction: 0.3
    cluster_tolerance: 0.065
    min_cluster_size: 12
    min_obstacle_height: 0.035
  # The COM path: RRT-Connect for HOAP-3's footprint disc (0.0965 m radius) plus a 5 cm margin,
  # from beside the chair to the door; `path:` (hoap_drake.planning.com_path.PathConfig) tunes
  # the step, shortcutting and corner rounding.
  planner:
    start_xy: [-0.77, -0.45]
    goal_xy: [1.2, 0.43]
    margin: 0.05
    max_iterations: 5000
