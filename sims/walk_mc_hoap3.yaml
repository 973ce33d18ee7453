# HOAP-3 walks 12 steps with mc-hoap3's LIPM walking gait (jrl-umi3218/mc-hoap3,
# etc/LIPMWalking/hoap3.yaml: 5 cm steps, 0.7 s single and 0.1 s double support, 4 cm swing),
# the stabiliser on (docs/balance.md). The rest is sims/walk.yaml.
description: "HOAP-3 walks 12 steps with mc-hoap3's gait (5 cm, 0.7 s + 0.1 s, 4 cm swing), stabiliser on"
random_seed: 0
simulation_duration: 12.0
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
log_period: 0.01
robot:
  model_instance: hoap3
  initial_posture: standing
  initial_joint_noise: 0.0
task: !WalkTask
  n_steps: 12
  first_swing: R
  gait:
    step_length: 0.05
    step_width: 0.078
    step_time: 0.8
    double_support_fraction: 0.125
    swing_height: 0.04
    initial_hold: 1.0
    final_hold: 1.0
  planner:
    method: preview
    # 0.29 m, 9 mm below the model's standing COM: at 0.299 m the 5 cm steps nearly straighten
    # the trailing leg, and a first stabiliser's COM offset took it out of reach (a fall at
    # t = 4.1 s, docs/balance.md); the open-loop walk holds at either height.
    zc: 0.29
    T: 0.005
    preview_samples: 300
    Qe: 1.0
    R: 1.0e-5
  feedforward: true
  stabiliser:
    enabled: true
