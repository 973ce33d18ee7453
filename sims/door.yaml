# HOAP-3 opens a door (thesis 4.3, fig. 4.10): the plan is learned in the prepare step from the
# synthetic door demonstrations (GMM/GMR per behaviour, behaviour selector, sequential imitation
# and innovation by Differential Evolution), then walked (approach), reached (grasp), walked
# backwards with the arm passive while holding the knob (pull back) and let go (release) in the
# contact simulation, with the behaviour selector running online.
description: "HOAP-3 walks to a door, grasps the knob, walks backwards pulling it open and releases it"
# The one seed root (hoap_drake/seeds.py derives the learning's seed from it). With root 0 the
# learned pull-back asks the right ankle for 24.04 deg of roll at 13.66 s (limit 24.0) and the run
# stops there; roots 1-4 open the door (final 54.5, 54.8, 55.7, 69.4 deg): docs/chapter4.md.
random_seed: 1
simulation_duration: 34.0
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
# The door's frame is the task frame D: hinge axis at the origin, closed panel along +x.
- add_model:
    name: door
    file: package://hoap_drake/door.sdf
- add_weld:
    parent: world
    child: door::frame
visualization:
  publish_period: 0.03125
  publish_contacts: true
# The recording's camera (hoap_drake/scenarios/visualization.py ViewConfig): from the robot's
# left and behind (+x, +y: the side the door opens to, never behind the panel), looking at a
# point 0.2 m ahead of the pelvis towards the door, following the pelvis; contact forces at
# 4 mm per N.
view:
  camera_offset: [0.85, 0.6, 0.3]
  target: [-0.05, -0.2, 0.35]
  follow: true
  contact_force_scale: 0.004
  contact_force_threshold: 0.5
log_period: 0.01
robot:
  model_instance: hoap3
  initial_posture: standing
task: !DoorTask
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
  # The thesis' passive arm (motors off) while walking backwards; "compensated" carries the
  # arm's weight by feed-forward torques instead of hanging it on the knob.
  pull_arm: passive
  pass_margin: 0.02
  # The learning's seed is derived from random_seed (hoap_drake/seeds.py).
  learning:
    # The plan keeps 4 cm more clearance than the simulation's criterion (pass_margin above):
    # executed with a passive arm and feet that drift by up to 2 cm, the door opens a few
    # degrees less than planned (49.1 planned, 45.7 reached with the learning's 2 cm).
    pass_margin: 0.06
