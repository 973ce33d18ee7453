"""Whole-body mimicking (thesis 2.4) and the arm's differential IK (2.4, 4.3.4).

`clip` (captured human motion, the skeleton's forward kinematics), `tracker` (the camera model,
the spline smoothing), `retarget` (HOAP-3's tags, scaling, foot contacts, the pseudo-inverse and
QP retargeters), `primitives` (the dance's 12 primitives and the choreography),
`skeleton_geometry` (the scaled dancer in Meshcat), `arm` (eq. 2.76-2.79 for one arm).
"""
