#include "hullform/geometry/sampling.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace hullform::geometry {
namespace {

// Length of the iso-curve through the middle of the domain, along u (along_u) or v.
double mid_length_mm(const BSplineSurface& s, bool along_u) {
  const ParamDomain d = s.domain();
  constexpr int kSteps = 64;
  double length = 0;
  Vec3 previous = along_u ? s.point(d.u_min, 0.5 * (d.v_min + d.v_max))
                          : s.point(0.5 * (d.u_min + d.u_max), d.v_min);
  for (int k = 1; k <= kSteps; ++k) {
    const double t = static_cast<double>(k) / kSteps;
    const Vec3 p = along_u ? s.point(d.u_min + t * (d.u_max - d.u_min), 0.5 * (d.v_min + d.v_max))
                           : s.point(0.5 * (d.u_min + d.u_max), d.v_min + t * (d.v_max - d.v_min));
    length += (p - previous).norm();
    previous = p;
  }
  return length;
}

}  // namespace

std::vector<SurfaceSample> sample_surface(const BSplineSurface& surface,
                                          const SampleOptions& options,
                                          const Eigen::Isometry3d& scan_from_design) {
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const ParamDomain d = surface.domain();
  std::vector<Vec2> params;
  if (options.grid) {
    // Profiles: rows at even u steps, points at even v steps, aspect from the plate's size.
    const double aspect =
        mid_length_mm(surface, true) / std::max(1e-9, mid_length_mm(surface, false));
    const auto n = static_cast<double>(std::max<std::size_t>(options.count, 4));
    const int rows = std::max(2, static_cast<int>(std::lround(std::sqrt(n * aspect))));
    const int cols = std::max(2, static_cast<int>(std::lround(n / rows)));
    for (int i = 0; i < rows; ++i) {
      const double u = d.u_min + (d.u_max - d.u_min) * i / (rows - 1);
      for (int j = 0; j < cols; ++j) {
        params.emplace_back(u, d.v_min + (d.v_max - d.v_min) * j / (cols - 1));
      }
    }
  } else {
    // Uniform in area: rejection on the area element |S_u x S_v|.
    double max_element = 0;
    constexpr int kProbe = 48;
    for (int i = 0; i <= kProbe; ++i) {
      for (int j = 0; j <= kProbe; ++j) {
        const SurfaceDerivatives sd = surface.derivatives(
            d.u_min + (d.u_max - d.u_min) * i / kProbe, d.v_min + (d.v_max - d.v_min) * j / kProbe);
        max_element = std::max(max_element, sd.du.cross(sd.dv).norm());
      }
    }
    max_element *= 1.25;
    while (params.size() < options.count) {
      const double u = d.u_min + (d.u_max - d.u_min) * unit(rng);
      const double v = d.v_min + (d.v_max - d.v_min) * unit(rng);
      const SurfaceDerivatives sd = surface.derivatives(u, v);
      if (unit(rng) * max_element <= sd.du.cross(sd.dv).norm()) params.emplace_back(u, v);
    }
  }
  std::vector<SurfaceSample> out;
  out.reserve(params.size());
  for (const Vec2& uv : params) {
    SurfaceSample s;
    s.u = uv.x();
    s.v = uv.y();
    s.noise_mm = options.noise_sigma_mm > 0 ? options.noise_sigma_mm * noise(rng) : 0.0;
    const Vec3 design_point = surface.point(s.u, s.v) + s.noise_mm * surface.normal(s.u, s.v);
    s.point = scan_from_design * design_point;
    out.push_back(s);
  }
  return out;
}

}  // namespace hullform::geometry
