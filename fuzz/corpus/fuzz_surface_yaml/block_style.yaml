kind: bspline-surface
units: m
degree:
  - 1
  - 1
knots_u:
  - 0
  - 0
  - 1
  - 1
knots_v: [0.0, 0.0, 2.5e0, 2.5e0]
control_points:
  -
    - [0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.125]
  -
    - [1.0, 0.0, -0.5]
    - [1.0, 1.0, 1e-3]
