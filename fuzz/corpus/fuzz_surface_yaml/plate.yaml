kind: bspline-surface      # hullform surface v1
units: mm
degree: [2, 2]             # [p (u), q (v)]
knots_u: [0, 0, 0, 0.5, 1, 1, 1]
knots_v: [0, 0, 0, 1, 1, 1]
control_points:            # n_u rows; row i holds the n_v points of u-index i
  - [[0, 0, 0], [0, 100, 5], [0, 200, 0]]
  - [[100, 0, 3], [100, 100, 12.5], [100, 200, 2]]
  - [[200, 0, 4], [200, 100, 14], [200, 200, 3]]
  - [[300, 0, 0], [300, 100, 5.5], [300, 200, 0]]
