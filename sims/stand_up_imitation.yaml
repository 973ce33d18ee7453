# HOAP-3 stands up from a chair along the trajectory it learned from the human reward template
# (thesis ch. 3: here the imitation), mapped from its 3-link angles to both legs and the waist,
# tracked under in-plant PD with real contact with the seat and the floor.
description: "HOAP-3 stands up from a chair along its learned imitation trajectory (thesis ch. 3), under PD"
random_seed: 0
simulation_duration: 7.0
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
- add_model:
    name: chair
    file: package://hoap_drake/standup_chair.sdf
# The seat's front edge 15 mm behind the ankles (the soles' midpoint is the origin).
- add_weld:
    parent: world
    child: chair::chair
    X_PC:
      translation: [-0.015, 0.0, 0.0]
visualization:
  publish_period: 0.03125
  publish_contacts: true
# The recording's camera (hoap_drake/scenarios/visualization.py ViewConfig): the chair and the robot from the front right;
# contact forces at 4 mm per N (the 88 N weight as a 0.35 m arrow).
view:
  camera_offset: [0.55, -0.65, 0.2]
  target: [0.0, 0.0, 0.22]
  follow: false
  contact_force_scale: 0.004
  contact_force_threshold: 0.5
log_period: 0.01
robot:
  model_instance: hoap3
  initial_posture: seated
  initial_joint_noise: 0.0
ground_model: floor
task: !StandUpTask
  trajectory: imitation
  # Learned robustly (thesis algorithms 2 and 3): the reward of the 3-link model identified on
  # this simulated HOAP-3 (replaying the real stand-up), with the ZMP, torque and joint
  # constraints holding on it and on table 3.1's model (fitted to the real robot) at once. The
  # imitation and the innovation both stand HOAP-3 up; on either model alone one of them tips
  # it over (table_3_1: the innovation, backwards at 2.59 s; simulated: the imitation, at 2.29 s).
  learning_model: robust
  zmp_margin: 0.0
  start_hold: 1.0
  end_hold: 3.0
  cutoff_hz: 5.0
