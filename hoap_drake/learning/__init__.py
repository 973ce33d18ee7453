"""Learning from demonstration: standing up from a chair by reward imitation and innovation.

Thesis chapter 3. Plain numerical modules (numpy / scipy) apart from the thin Drake parts:

- ``markers``, ``c3d``: the 21-marker set and C3D files (ezc3d), gap filling;
- ``humans``: the human 3-link chain (appendix B masses, lengths and the per-frame fit);
- ``demonstrations``: a folder of participants (sidecar metadata, trials), time normalisation;
- ``synthetic``: the synthetic demonstration set written as C3D (the thesis' data is not public);
- ``chain``: 3-link ZMP (eq. 2.55) and torques (eq. 2.34) batched over parameters/trajectories;
- ``rewards``: eq. 3.23-3.29 (and the reading of eq. 3.24); ``rtpm``: algorithm 1, eq. 3.10-3.13,
  3.30-3.31; ``template``: the human reward template;
- ``simulation``: the stand-up spline and the vectorised PD simulation (checked against Drake);
- ``problems``: imitation, KL, innovation and combined rho as ``MathematicalProgram``s;
- ``identification``: HOAP-3's 3-link model from the real recording;
- ``standup``: the whole chapter and ``standup_trajectories`` for the contact simulation;
- ``systems``: the ``RewardEvaluator`` LeafSystem; ``figures``; ``commands``; ``bench``.
"""
