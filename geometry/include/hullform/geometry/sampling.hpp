#pragma once
/// \file
/// Synthetic scans of a surface for tests and users: random or gridded (profile) samples,
/// Gaussian noise along the normal, a rigid placement. Deterministic for a given seed.

#include <cstdint>
#include <vector>

#include "hullform/geometry/bspline_surface.hpp"

namespace hullform::geometry {

struct SampleOptions {
  std::size_t count = 1433;     ///< number of points (grid: rounded to rows x cols)
  bool grid = false;            ///< profiles: rows of points at even parameter steps
  double noise_sigma_mm = 0.0;  ///< Gaussian noise along the surface normal
  std::uint64_t seed = 1;
};

/// One sampled point with where it came from.
struct SurfaceSample {
  Vec3 point = Vec3::Zero();  ///< in the sampled frame (after placement)
  double u = 0;
  double v = 0;
  double noise_mm = 0;  ///< signed offset applied along the normal
};

/// Samples the surface: random points uniform in area, or a grid of profiles (rows along v at
/// even u steps). `placement` maps design coordinates to the output (scan) frame.
[[nodiscard]] std::vector<SurfaceSample> sample_surface(
    const BSplineSurface& surface, const SampleOptions& options,
    const Eigen::Isometry3d& scan_from_design = Eigen::Isometry3d::Identity());

}  // namespace hullform::geometry
