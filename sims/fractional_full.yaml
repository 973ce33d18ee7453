# Issue 16 (thesis 7.3): PID and PI^lambda D^mu on the full HOAP-3's six sagittal leg joints,
# standing up from the chair in contact (sims/stand_up.yaml), tuned by DE with a worst-case
# fitness four ways ({PID, FOPID} x {on the 3-link model, on the full plant}); chapter 5's
# reduced-model tuning rerun with the robust fitness; the benchmark nominal, +1 kg per link and
# +1 kg on the trunk; the full-robot mismatch sweep. Budgets are small for a 2-core machine
# (the thesis ran 50 generations): see docs/fractional_full.md.
description: "PID vs PI^lambda D^mu on the full HOAP-3 standing up from the chair: tuned on the 3-link model vs on the full plant, robust fitness"
random_seed: 0
simulation_duration: 7.0
task: !FractionalFullTask
  stand_up: stand_up        # the chair scenario: world, robot, recorded motion
  time_step: 0.001          # controller period, s
  approximation:
    method: oustaloup
    w_lo: 0.01              # rad/s; 4 decades up to w_hi
    w_hi: 100.0             # rad/s: also the integer derivative's filter corner; 1000 amplified
                            # contact noise 13x past the torque peaks (docs/fractional_full.md)
    order: 8
  # DE's start: the in-plant PD's equivalent (200 N m/rad, 5 N m s/rad per joint and leg) with
  # an integral; per relative joint (ankle, knee, hip), pendulum units (each leg takes half).
  start_gains: [400.0, 400.0, 400.0, 800.0, 800.0, 800.0, 10.0, 10.0, 10.0]
  start_orders: [0.9, 0.9]
  reduced_tuning:           # on the 3-link model (linear region loops, cheap)
    population: 30
    generations: 30
    kp_max: 1500.0
    ki_max: 3000.0
    kd_max: 40.0
    lam_range: [0.3, 0.99]
    mu_range: [0.3, 0.99]
  full_tuning:              # on the full plant: every candidate is 2 chair stand-ups
    population: 8
    generations: 3
    kp_max: 1500.0
    ki_max: 3000.0
    kd_max: 40.0
    lam_range: [0.3, 0.99]
    mu_range: [0.3, 0.99]
  robust:                   # the 3-link fitness: worst over nominal, +1 kg/link and 2 draws
    n_random: 2
    added_mass: [0.0, 1.5]
    length_scale: [0.9, 1.1]
    overload: true
  full_cases: [0.0, 1.0]    # kg per link: the full-plant fitness' worst case
  tuning_start_hold: 0.3
  tuning_end_hold: 1.0
  divergence_torque_ratio: 20.0
  chapter5:
    enabled: true
    scenario: fractional
    population: null        # null: chapter 5's own budget (3 x 27|29 members, 50 generations),
    generations: null       # so the rerun differs from `hoap-drake run fractional` in the fitness only
    sweep: true
  sweep:
    added_mass: [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
    payload_height: [0.084, 0.2]
  executor: processes
  workers: 2
  record: true
