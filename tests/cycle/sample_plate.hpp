#pragma once
/// \file
/// The built-in sample design plate (data/samples/plate.yaml) as the cycle tests build it,
/// without reading a file.

#include <vector>

#include "hullform/geometry/bspline_surface.hpp"

namespace hullform::cycle::test {

// data/samples/plate.yaml: 949 x 799 mm, bicubic 6 x 6, a bowl near u = 0 turning into a
// saddle near u = 1.
inline geometry::BSplineSurface sample_plate() {
  const std::vector<double> knots{0, 0, 0, 0, 1.0 / 3, 2.0 / 3, 1, 1, 1, 1};
  const double x[6] = {0, 105.4444444, 316.3333333, 632.6666667, 843.5555556, 949};
  const double y[6] = {0, 88.77777778, 266.3333333, 532.6666667, 710.2222222, 799};
  const double z[6][3] = {
      {25, 15.12345679, 2.777777778},          {22.03703704, 13.91632373, 3.765432099},
      {25, 20.3909465, 14.62962963},           {51.66666667, 52.32510288, 53.14814815},
      {84.25925926, 88.42935528, 93.64197531}, {105, 110.9259259, 118.3333333}};
  std::vector<geometry::Vec3> net;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) net.emplace_back(x[i], y[j], z[i][j < 3 ? j : 5 - j]);
  return geometry::BSplineSurface(3, 3, knots, knots, 6, 6, net);
}

}  // namespace hullform::cycle::test
