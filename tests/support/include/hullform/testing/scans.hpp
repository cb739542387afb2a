#pragma once
/// \file
/// Scans of known placements, shared by the registration tests and the benches: a plate anywhere
/// on the bed, sampled with noise and (optionally) gross outliers off its surface, strips cut
/// from a hull surface as `hullform extract` cuts them, bicubic test plates, and the error of a
/// pose at the design's corners. Seeded (std::mt19937_64); lengths in mm.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <optional>
#include <random>
#include <vector>

#include "hullform/core/units.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/geometry/sampling.hpp"

namespace hullform::testing {

using geometry::BSplineSurface;
using geometry::ParamDomain;
using geometry::Vec3;

inline double uniform(std::mt19937_64& rng, double a, double b) {
  return std::uniform_real_distribution<double>(a, b)(rng);
}

/// Anywhere on the 12 x 4 m bed: yaw 0-360 deg, tilt up to `max_tilt_deg` about any horizontal
/// axis, either side up, lifted up to 300 mm.
inline Eigen::Isometry3d random_placement(std::mt19937_64& rng, double max_tilt_deg) {
  const double yaw = deg_to_rad(uniform(rng, 0, 360));
  const double tilt = deg_to_rad(uniform(rng, 0, max_tilt_deg));
  const double tilt_axis = deg_to_rad(uniform(rng, 0, 360));
  const bool upside_down = uniform(rng, 0, 1) < 0.5;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = (Eigen::AngleAxisd(tilt, Vec3(std::cos(tilt_axis), std::sin(tilt_axis), 0)) *
                Eigen::AngleAxisd(yaw, Vec3::UnitZ()) *
                Eigen::AngleAxisd(upside_down ? std::numbers::pi : 0.0, Vec3::UnitX()))
                   .toRotationMatrix();
  t.translation() = Vec3(uniform(rng, 0, 12000), uniform(rng, 0, 4000), uniform(rng, 0, 300));
  return t;
}

/// `count` points of the plate at `scan_from_design`, noise `sigma_mm` along its normal.
inline std::vector<Vec3> scan_of(const BSplineSurface& s, const Eigen::Isometry3d& scan_from_design,
                                 std::size_t count, double sigma_mm, std::uint64_t seed) {
  geometry::SampleOptions o;
  o.count = count;
  o.noise_sigma_mm = sigma_mm;
  o.seed = seed;
  std::vector<Vec3> out;
  for (const auto& p : geometry::sample_surface(s, o, scan_from_design)) out.push_back(p.point);
  return out;
}

/// The same with about `outlier_share` of the points moved 20-200 mm off the plate along its
/// own normal there (a hull strip's normal may lie in any direction of the design frame),
/// either side: spatter, clamps, the bed.
inline std::vector<Vec3> scan_with_outliers(const BSplineSurface& s,
                                            const Eigen::Isometry3d& scan_from_design,
                                            std::size_t count, double sigma_mm,
                                            double outlier_share, std::uint64_t seed,
                                            std::mt19937_64& rng) {
  geometry::SampleOptions o;
  o.count = count;
  o.noise_sigma_mm = sigma_mm;
  o.seed = seed;
  std::vector<Vec3> out;
  for (const auto& p : geometry::sample_surface(s, o, scan_from_design)) {
    out.push_back(p.point);
    if (uniform(rng, 0, 1) >= outlier_share) continue;
    const Vec3 normal = scan_from_design.linear() * s.normal(p.u, p.v);
    out.back() += (uniform(rng, 0, 1) < 0.5 ? -1 : 1) * uniform(rng, 20, 200) * normal;
  }
  return out;
}

/// About `share` of the points, chosen at random, moved 20-200 mm along the placement's Z
/// (the design's up), either side; returns a flag per point.
inline std::vector<char> add_outliers(std::vector<Vec3>& scan, const Eigen::Isometry3d& placement,
                                      double share, std::mt19937_64& rng) {
  const Vec3 up = placement.linear() * Vec3::UnitZ();
  std::vector<char> outlier(scan.size(), 0);
  for (std::size_t i = 0; i < scan.size(); ++i) {
    if (uniform(rng, 0, 1) >= share) continue;
    scan[i] += (uniform(rng, 0, 1) < 0.5 ? -1 : 1) * uniform(rng, 20, 200) * up;
    outlier[i] = 1;
  }
  return outlier;
}

/// Largest displacement of the design's corners by the error design_from_scan * scan_from_design.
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

/// Largest |Gaussian curvature| (1/mm^2) over an (n+1) x (n+1) grid of the domain.
inline double max_abs_gaussian(const BSplineSurface& s, int n = 12) {
  const ParamDomain d = s.domain();
  double worst = 0;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) {
      const double u = d.u_min + (d.u_max - d.u_min) * i / n;
      const double v = d.v_min + (d.v_max - d.v_min) * j / n;
      worst = std::max(worst, std::abs(s.curvatures(u, v).gaussian_per_mm2));
    }
  return worst;
}

/// A strip of a hull surface as an exact sub-patch centred at the parameters (uc, vc), about
/// `along_u_mm` x `along_v_mm`: the window sized from the surface's speed there, as `hullform
/// extract` cuts one. Empty when the window does not fit in the domain.
inline std::optional<BSplineSurface> strip_of(const BSplineSurface& hull, double uc, double vc,
                                              double along_u_mm, double along_v_mm) {
  const ParamDomain d = hull.domain();
  const auto at = hull.derivatives(uc, vc);
  const double half_u = 0.5 * along_u_mm / at.du.norm(), half_v = 0.5 * along_v_mm / at.dv.norm();
  if (uc - half_u < d.u_min || uc + half_u > d.u_max || vc - half_v < d.v_min ||
      vc + half_v > d.v_max) {
    return std::nullopt;
  }
  return hull.sub_patch(uc - half_u, uc + half_u, vc - half_v, vc + half_v);
}

/// A 949 x 799 mm bicubic plate (6 x 6 control points) with heights z(X, Y) at the Greville
/// points (X, Y in [-1, 1]).
template <typename Height>
BSplineSurface plate_with(Height z) {
  const std::vector<double> k{0, 0, 0, 0, 1.0 / 3, 2.0 / 3, 1, 1, 1, 1};
  const double g[6] = {0, 1.0 / 9, 1.0 / 3, 2.0 / 3, 8.0 / 9, 1};
  std::vector<Vec3> pts;
  for (double gu : g)
    for (double gv : g) pts.emplace_back(949 * gu, 799 * gv, z(2 * gu - 1, 2 * gv - 1));
  return BSplineSurface(3, 3, k, k, 6, 6, pts);
}

}  // namespace hullform::testing
