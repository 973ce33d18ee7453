# HOAP-3 stands on the floor in its knees-bent posture for 5 s under in-plant PD.
description: "HOAP-3 holds the knees-bent standing posture on the floor for 5 s (in-plant PD, hydroelastic soles)"
random_seed: 0
simulation_duration: 5.0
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
  initial_joint_noise: 0.002
task: !PostureTask {}
