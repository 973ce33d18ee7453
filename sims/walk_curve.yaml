# HOAP-3 walks a curved COM path: a quarter circle of 0.4 m radius turning left, then 10 cm
# straight on (the whole task feeds the walk an RRT path and a door approach the same way).
description: "HOAP-3 walks a quarter circle (0.4 m radius, turning left) and 10 cm on: footsteps along a COM path"
random_seed: 0
simulation_duration: 20.0
plant_config:
  time_step: 0.001
  discrete_contact_approximation: sap
  contact_model: hydroelastic_with_fallback
directives:
- add_model:
    name: hoap3
    file: package://hoap_drake/hoap3.urdf
- add_model:
    name: floor
    file: package://hoap_drake/floor.sdf
- add_weld:
    parent: world
    child: floor::floor
visualization:
  publish_period: 0.03125
  publish_contacts: true
# The recording's camera (hoap_drake/scenarios/visualization.py ViewConfig): from the front right, following the pelvis around the curve;
# contact forces at 4 mm per N (the 88 N weight as a 0.35 m arrow).
view:
  camera_offset: [0.6, -0.7, 0.4]
  target: [0.0, 0.0, 0.25]
  follow: true
  contact_force_scale: 0.004
  contact_force_threshold: 0.5
log_period: 0.01
robot:
  model_instance: hoap3
  initial_posture: standing
  initial_joint_noise: 0.0
task: !WalkTask
  path:
  - [0.0000, 0.0000]
  - [0.0695, 0.0061]
  - [0.1368, 0.0241]
  - [0.2000, 0.0536]
  - [0.2571, 0.0936]
  - [0.3064, 0.1429]
  - [0.3464, 0.2000]
  - [0.3759, 0.2632]
  - [0.3939, 0.3305]
  - [0.4000, 0.4000]
  - [0.4000, 0.5000]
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
    # 0: the model's COM height in the walking (standing) posture, 0.299 m. The thesis used
    # 0.32 m, above this model's COM with straight legs (0.318 m).
    zc: 0.0
    T: 0.005
    preview_samples: 300
    Qe: 1.0
    R: 1.0e-5
  feedforward: true
