"""Fractional-order control of the reduced model (thesis chapter 5).

- `fractional`: Grünwald-Letnikov operator, Oustaloup and least-squares approximations of
  s^alpha, Tustin discretisation, Drake realisations;
- `controllers`: MIMO PID and PI^lambda D^mu as discrete state-space Drake systems
  (`FractionalPidController`);
- `scheduling`: linearisations of the triple pendulum (Drake `Linearize`) over regions of a
  stand-up, and the bumpless gain-scheduled controller;
- `reference`: the 6 s stand-up reference from the HOAP-3 recording;
- `closed_loop`: vectorised numpy simulations of the loops (what the tuner evaluates);
- `pendulum_loop`: the triple pendulum under the scheduled controller in Drake, and the
  stability criterion;
- `tuning`: Differential Evolution of the gains per region;
- `experiment`: the fractional experiment (robustness to model mismatch, sweep) behind the
  `FractionalTask`; `figures`: its plots;
- `full_robot`: the controller on HOAP-3's MultibodyPlant;
- `parallel`: the pluggable map (serial, process pool, or any distributed executor's map).

Its commands are in `hoap_drake.cli.control`, its benchmarks in `hoap_drake.bench.control`.
"""
