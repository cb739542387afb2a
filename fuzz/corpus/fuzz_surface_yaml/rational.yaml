kind: bspline-surface
units: in
degree: [1, 2]
knots_u: [0, 0, 1, 1]
knots_v: [0, 0, 0, 1, 1, 1]
control_points:
  - [[1, 0, 0], [1, 1, 0], [0, 1, 0]]
  - [[1, 0, 2], [1, 1, 2], [0, 1, 2]]
weights:
  - [1, 0.7071067811865476, 1]
  - [1, 0.7071067811865476, 1]
