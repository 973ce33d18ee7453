# The simulated HOAP-3's identified 3-link model (derived from the real stand-up
# recording, which is not shipped). Written by scripts/identify_simulated_hoap3.py.
lengths: [0.08606849828263594, 0.09280306783401038, 0.49997353743816364]
masses: [1.0698432427452749, 10.656619704774997, 1.972348982084249]
zmp_mae_m: 0.001020447351882472
table_3_1_zmp_mae_m: 0.02399417487515735
source: scripts/identify_simulated_hoap3.py --scenario stand_up_innovation (seed root
  0); the recording's files sha256 f0b1f805a65807ad815aee51bb85ca361c22c927899bd1f90ad3111a5c1e4a82
problems: ['length(s) l3 at the bound of [0.05, 0.5] m: the box, not the data, set
    them']
