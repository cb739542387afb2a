kind: bspline-surface
units: mm
degree: [3, 3]
knots_u: [0, 0, 0, 1, 0.5, 1, 1]
knots_v: [0, 0, 1, 1]
control_points:
  - [[0, 0, 0], [0, 1, 0]]
  - [[1, 0, 0], [1, 1, .inf]]
