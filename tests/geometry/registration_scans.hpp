#pragma once
// Scans for the registration tests: a plate anywhere on the bed, sampled with noise, and the
// error of a pose at the design's corners.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include "hullform/core/units.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/geometry/sampling.hpp"
#include "shapes.hpp"

namespace hullform::geometry::test {

// Anywhere on the bed: yaw 0-360 deg, tilt up to 15 deg, either side up.
inline Eigen::Isometry3d random_placement(Rng& rng) {
  const double yaw = deg_to_rad(rng.uniform(0, 360));
  const double tilt = deg_to_rad(rng.uniform(0, 15));
  const double tilt_axis = deg_to_rad(rng.uniform(0, 360));
  const bool upside_down = rng.uniform(0, 1) < 0.5;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = (Eigen::AngleAxisd(tilt, Vec3(std::cos(tilt_axis), std::sin(tilt_axis), 0)) *
                Eigen::AngleAxisd(yaw, Vec3::UnitZ()) *
                Eigen::AngleAxisd(upside_down ? std::numbers::pi : 0.0, Vec3::UnitX()))
                   .toRotationMatrix();
  t.translation() = Vec3(rng.uniform(0, 12000), rng.uniform(0, 4000), rng.uniform(0, 300));
  return t;
}

inline std::vector<Vec3> scan_of(const BSplineSurface& s, const Eigen::Isometry3d& scan_from_design,
                                 std::size_t count, double sigma, std::uint64_t seed) {
  SampleOptions o;
  o.count = count;
  o.noise_sigma_mm = sigma;
  o.seed = seed;
  std::vector<Vec3> out;
  for (const auto& p : sample_surface(s, o, scan_from_design)) out.push_back(p.point);
  return out;
}

// About `share` of the points, chosen at random, moved 20-200 mm off the plate, either side
// (spatter, clamps, the bed); returns a flag per point.
inline std::vector<char> add_outliers(std::vector<Vec3>& scan, const Eigen::Isometry3d& placement,
                                      double share, Rng& rng) {
  const Vec3 up = placement.linear() * Vec3::UnitZ();
  std::vector<char> outlier(scan.size(), 0);
  for (std::size_t i = 0; i < scan.size(); ++i) {
    if (rng.uniform(0, 1) >= share) continue;
    scan[i] += (rng.uniform(0, 1) < 0.5 ? -1 : 1) * rng.uniform(20, 200) * up;
    outlier[i] = 1;
  }
  return outlier;
}

// Largest displacement of the design's corners by the error est * truth^-1.
inline double corner_error_mm(const BSplineSurface& s, const Eigen::Isometry3d& design_from_scan,
                              const Eigen::Isometry3d& scan_from_design) {
  const ParamDomain d = s.domain();
  double worst = 0;
  for (double u : {d.u_min, d.u_max})
    for (double v : {d.v_min, d.v_max}) {
      const Vec3 c = s.point(u, v);
      worst = std::max(worst, (design_from_scan * (scan_from_design * c) - c).norm());
    }
  return worst;
}

}  // namespace hullform::geometry::test
