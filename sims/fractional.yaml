# Thesis chapter 5: a MIMO PID and a MIMO PI^lambda D^mu, tuned by Differential Evolution per
# region of a 6 s stand-up on the triple pendulum (table 3.1), then run nominal and with 1 kg
# added to every link; a mass x length mismatch sweep; and the same controllers on HOAP-3.
description: "PID vs PI^lambda D^mu on the triple pendulum: DE tuning per region, +1 kg robustness, mismatch sweep, full robot"
random_seed: 0
# The stand-up's length, s (reference.duration); --duration rescales it and its regions.
simulation_duration: 6.0
task: !FractionalTask
  time_step: 0.001          # controller period and plant sampling, s (the thesis: 1 ms)
  reference:
    duration: 6.0           # s, three regions of 2 s (thesis fig. 5.3)
    n_regions: 3
  approximation:
    method: fit             # least-squares frequency fit (the thesis' invfreqs); or oustaloup, gl
    w_lo: 0.1               # band of interest, rad/s (4 decades)
    w_hi: 1000.0
    order: 8                # zero/pole pairs (the thesis: 8)
  tuning:
    maxiter: 50             # generations (the thesis: 50)
    popsize: 3              # population = 3 x 27 (PID) or 3 x 29 (fractional)
    kp_max: 3000.0
    ki_max: 30000.0
    kd_max: 150.0
    lam_range: [0.1, 0.99]
    mu_range: [0.1, 0.99]
    start_design: true
    design_bandwidth: 20.0
    require_stable: true
    stability_points: 3     # the loop must be stable at the start, middle and end of its region
  schedule:
    mode: time
  load:
    added_mass: [1.0, 1.0, 1.0]   # kg per link (thesis 5.1)
  stability:
    max_error: 0.1          # rad: a joint whose tracking error exceeds this is unstable
    abort_error: 1.0
    mass_margin_max: 3.0
    mass_margin_step: 0.05
  sweep:
    enabled: true
    added_mass: [0.0, 0.5, 1.0, 1.5, 2.0]
    length_scale: [0.7, 0.85, 1.0, 1.15, 1.3]
  parallel:
    map: process
    workers: 2
  full_robot:
    enabled: true
    scenario: standing
    payload: 1.0
    record: true
