// The mid-surface of a plate of some thickness: its face offset by half the thickness, fitted
// as a B-spline on the face's own parameterisation.

#include <cmath>
#include <vector>

#include "hullform/geometry/development.hpp"

namespace hullform::geometry {

Result<BSplineSurface> mid_surface(const BSplineSurface& face, const Vec3& up, double thickness_mm,
                                   SurfaceFitOptions layout) {
  if (!(thickness_mm > 0.0) || !std::isfinite(thickness_mm) || !up.allFinite() ||
      up.norm() < 1e-12) {
    return make_error(ErrorCode::InvalidInput,
                      "mid-surface: the thickness must be a positive number of millimetres and "
                      "the up direction a finite vector");
  }
  constexpr int kSamples = 80;
  const ParamDomain d = face.domain();
  std::vector<Vec3> points;
  points.reserve(kSamples * kSamples);
  for (int i = 0; i < kSamples; ++i)
    for (int j = 0; j < kSamples; ++j) {
      const double u = d.u_min + (d.u_max - d.u_min) * i / (kSamples - 1);
      const double v = d.v_min + (d.v_max - d.v_min) * j / (kSamples - 1);
      Vec3 n = face.normal(u, v);
      if (n.dot(up) < 0.0) n = -n;
      points.push_back(face.point(u, v) - 0.5 * thickness_mm * n);
    }
  layout.base_surface = &face;
  layout.fairing = 0.0;  // exact points: nothing to take out
  auto fitted = fit_surface(points, layout);
  if (!fitted) return tl::unexpected(fitted.error());
  return std::move(fitted->surface);
}

}  // namespace hullform::geometry