# The camera frame C in World (m, degrees; +z optical axis, +x right, +y down).
X_WC:
  translation: [-1.45, 0, 2.2]
  rpy_deg: [-145, -0, -90]
