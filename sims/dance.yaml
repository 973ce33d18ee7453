# HOAP-3 dances (thesis 2.4): a seeded choreography of 9 of the 12 motion primitives in 17
# periods, cut from real captured human motion (data/dance/). The dancer's tags go through a
# camera model (noise, occlusions), the Kalman filter and a cubic smoothing spline, are scaled
# to HOAP-3, and drive the arms and waist (Jacobian pseudo-inverse, eq. 2.76-2.79) while the
# walking stack (ZMP preview control, whole-body IK) carries the lower body over the footsteps
# found in the dancer's foot contacts. Meshcat shows the scaled dancer beside the robot.
# One clip: hoap-drake run dance --set task.clip=humanoid3d_walk.txt (a bare name is looked up
# in data/dance/); one primitive: --set task.primitive=b_travel.
description: "HOAP-3 dances 9 primitives in 17 periods mimicked from captured human motion"
random_seed: 0
simulation_duration: 49.0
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
  publish_contacts: false
log_period: 0.01
robot:
  model_instance: hoap3
  initial_posture: standing
  initial_joint_noise: 0.0
task: !DanceTask
  clip: ""
  primitive: ""
  lower_body: steps
  n_periods: 17
  n_primitives: 9
  tracker:
    camera_position: [2.5, 0.0, 1.2]
    noise_std_1m: 0.002
    min_noise_std: 0.002
    dropout_rate: 0.3
    dropout_duration: [0.1, 0.5]
  kalman_q: 10.0
  arm_gain: 30.0
  null_gain: 2.0
  waist_range: [0.0, 0.35]
  time_scale: 0.0
  max_time_scale: 3.0
  min_step_time: 0.6
  transition_time: 0.8
  hold_time: 0.3
  smoothing_time: 0.05
  step_limits:
    max_forward: 0.03
    max_lateral: 0.02
    refuse_beyond: 0.3
  gait:
    step_width: 0.078
    double_support_fraction: 0.2
    swing_height: 0.02
  planner:
    method: preview
    zc: 0.0
    T: 0.005
    preview_samples: 300
    Qe: 1.0
    R: 1.0e-5
  feedforward: true
  skeleton_offset: [0.0, 0.4, 0.0]
