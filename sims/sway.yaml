# HOAP-3 sways its hips sideways and back with the feet flat (hip and ankle roll together), slowly,
# so that the multibody ZMP and the measured centre of pressure can be compared.
description: "HOAP-3 sways its hips 2 cm left, 2 cm right and back over 6 s (ZMP against CoP)"
random_seed: 0
simulation_duration: 6.0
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
# The recording's camera (hoap_drake/scenarios/visualization.py ViewConfig): the robot from its front right;
# contact forces at 4 mm per N (the 88 N weight as a 0.35 m arrow).
view:
  camera_offset: [0.6, -0.6, 0.25]
  target: [0.0, 0.0, 0.25]
  follow: false
  contact_force_scale: 0.004
  contact_force_threshold: 0.5
log_period: 0.01
robot:
  model_instance: hoap3
  initial_posture: standing
  initial_joint_noise: 0.0
task: !PostureTask
  # Hip roll +a with ankle roll -a on both legs keeps the soles flat and the pelvis level while it
  # moves sideways by about 0.21 m * sin(a); a = 0.1 rad gives 21 mm.
  motion:
  - time: 0.5
    offsets: {}
  - time: 2.0
    offsets: {RLEG_JOINT2: 0.1, LLEG_JOINT2: 0.1, RLEG_JOINT6: -0.1, LLEG_JOINT6: -0.1}
  - time: 3.5
    offsets: {RLEG_JOINT2: -0.1, LLEG_JOINT2: -0.1, RLEG_JOINT6: 0.1, LLEG_JOINT6: 0.1}
  - time: 5.0
    offsets: {}
