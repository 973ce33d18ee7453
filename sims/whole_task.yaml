# The whole task (thesis 6.5, fig. 6.1): told "stand up, walk to the door and open it", HOAP-3
# stands up from the chair (the learned innovation, chapter 3), perceives the room with the
# ceiling camera (chapter 6: floor and boxes from the noisy depth image), walks the RRT-Connect
# COM path around the boxes to the door (chapter 2's walking) and opens the door with the
# learned plan (chapter 4), in one diagram with real contact.
#
# The world frame is the door's frame D (as in the `door` scenario): origin on the floor at the
# hinge, +y into the room. The room of the `perception` scenario is placed around it (its
# doorway on the door: room::room at X_WR = (-0.205, 1.5, 0), yaw -90 deg), the camera with it;
# the chair and the boxes are placed here, in D.
description: "Told to stand up, walk to the door and open it: HOAP-3 does it in a perceived room"
random_seed: 1
simulation_duration: 90.0
plant_config:
  time_step: 0.001
  discrete_contact_approximation: sap
  contact_model: hydroelastic_with_fallback
directives:
- add_model: {name: hoap3, file: package://hoap_drake/hoap3.urdf}
- add_model: {name: floor, file: package://hoap_drake/floor.sdf}
- add_weld: {parent: world, child: floor::floor}
- add_model: {name: room, file: package://hoap_drake/room.sdf}
- add_weld:
    parent: world
    child: room::room
    X_PC: {translation: [-0.205, 1.5, 0.0], rotation: {_tag: "!Rpy", deg: [0.0, 0.0, -90.0]}}
- add_model: {name: door, file: package://hoap_drake/door.sdf}
- add_weld: {parent: world, child: door::frame}
# The seat's front edge 15 mm behind the seated robot's ankles (as in the stand_up scenario).
- add_model: {name: chair, file: package://hoap_drake/standup_chair.sdf}
- add_weld:
    parent: world
    child: chair::chair
    X_PC: {translation: [-0.35, 1.765, 0.0], rotation: {_tag: "!Rpy", deg: [0.0, 0.0, -90.0]}}
- add_model: {name: box_medium, file: package://hoap_drake/box_medium.sdf}
- add_weld:
    parent: world
    child: box_medium::body
    X_PC: {translation: [0.1, 1.05, 0.0], rotation: {_tag: "!Rpy", deg: [0.0, 0.0, 30.0]}}
- add_model: {name: bucket, file: package://hoap_drake/bucket.sdf}
- add_weld:
    parent: world
    child: bucket::body
    X_PC: {translation: [0.75, 1.5, 0.0]}
- add_model: {name: box_large, file: package://hoap_drake/box_large.sdf}
- add_weld:
    parent: world
    child: box_large::body
    X_PC: {translation: [-0.95, 0.8, 0.0], rotation: {_tag: "!Rpy", deg: [0.0, 0.0, 20.0]}}
- add_model: {name: box_small, file: package://hoap_drake/box_small.sdf}
- add_weld:
    parent: world
    child: box_small::body
    X_PC: {translation: [0.6, 2.0, 0.0], rotation: {_tag: "!Rpy", deg: [0.0, 0.0, -35.0]}}
- add_model: {name: box_flat, file: package://hoap_drake/box_flat.sdf}
- add_weld:
    parent: world
    child: box_flat::body
    X_PC: {translation: [-1.0, 1.9, 0.0], rotation: {_tag: "!Rpy", deg: [0.0, 0.0, 10.0]}}
visualization:
  publish_period: 0.03125
  publish_contacts: true
log_period: 0.01
robot:
  model_instance: hoap3
  initial_posture: seated
  initial_xy: [-0.35, 1.75]
  initial_yaw: -1.5707963267948966
task: !WholeTask
  order: "stand up, walk to the door and open it"
  start_posture: seated
  chair_model: chair
  obstacles: [chair, box_medium, bucket, box_large, box_small, box_flat]
  perception:
    # The perception scenario's camera on the room's west wall, 2.2 m high, pitched 55 deg
    # down, moved with the room (rpy [-145, 0, -90] deg in the room is [-145, 0, -180] in D).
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
        translation: [-0.205, 2.95, 2.2]
        rotation: {_tag: "!Rpy", deg: [-145.0, 0.0, -180.0]}
    noise:
      sigma_near: 0.003
      range_near: 0.5
      sigma_far: 0.04
      range_far: 5.0
      min_range: 0.5
      max_range: 5.0
      dropout: 0.002
    pipeline:
      room_bounds: [-1.405, 0.995, 0.0, 3.0]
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
    obstacles: [chair, box_medium, bucket, box_large, box_small, box_flat]
  path:
    margin: 0.05
    max_iterations: 5000
    leave_chair: 0.2
  walk_gait:
    step_length: 0.04
    step_width: 0.078
    step_time: 0.8
    double_support_fraction: 0.2
    swing_height: 0.02
    initial_hold: 1.0
    final_hold: 0.5
  blend_duration: 1.5
  settle: 0.5
  stand_up:
    trajectory: innovation
    learning_model: robust
    identified_model: package://hoap_drake/standup_identified.yaml
    zmp_margin: 0.0
    start_hold: 1.0
    end_hold: 1.0
    cutoff_hz: 5.0
  door:
    plan: ""
    plan_source: innovation
    gait:
      step_length: 0.04
      step_width: 0.078
      step_time: 0.8
      double_support_fraction: 0.2
      swing_height: 0.02
      initial_hold: 1.0
      final_hold: 1.0
    planner:
      method: preview
      zc: 0.0
      T: 0.005
      preview_samples: 300
      Qe: 1.0
      R: 1.0e-5
    reach_settle: 0.5
    pull_initial_hold: 0.5
    release_settle: 0.5
    final_hold: 1.0
    grasp_tolerance: 0.015
    reach_gain: 10.0
    pull_arm: passive
    pass_margin: 0.02
    learning:
      pass_margin: 0.06
