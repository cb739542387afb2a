#pragma once
// Scans for the registration tests: the shared ones (hullform/testing/scans.hpp) on the tests'
// seeded Rng, tilted up to 15 degrees.

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "hullform/testing/scans.hpp"
#include "shapes.hpp"

namespace hullform::geometry::test {

using hullform::testing::corner_error_mm;
using hullform::testing::scan_of;

// Anywhere on the bed: yaw 0-360 deg, tilt up to 15 deg, either side up.
inline Eigen::Isometry3d random_placement(Rng& rng) {
  return hullform::testing::random_placement(rng.gen, 15.0);
}

// About `share` of the points, chosen at random, moved 20-200 mm off the plate, either side
// (spatter, clamps, the bed); returns a flag per point.
inline std::vector<char> add_outliers(std::vector<Vec3>& scan, const Eigen::Isometry3d& placement,
                                      double share, Rng& rng) {
  return hullform::testing::add_outliers(scan, placement, share, rng.gen);
}

}  // namespace hullform::geometry::test
