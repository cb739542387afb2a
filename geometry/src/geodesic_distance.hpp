#pragma once
// Geodesic distances on the design surface RA between nearby points (private to geometry): the
// rest lengths of the development's node mesh.

#include <algorithm>
#include <vector>

#include "bezier_patches.hpp"
#include "hullform/geometry/bspline_surface.hpp"

namespace hullform::geometry::detail {

// Geodesics between boundary nodes can bulge out of the domain (a boundary that curves
// within the surface); there RA continues as its second-order Taylor expansion at the
// nearest domain point, which is the analytic continuation to well below the excursion^3.
class ExtendedSurface {
 public:
  explicit ExtendedSurface(const BSplineSurface& surface)
      : patches_(surface),
        domain_(surface.domain()),
        breaks_u_(surface.breakpoints_u()),
        breaks_v_(surface.breakpoints_v()) {}

  [[nodiscard]] SurfaceDerivatives at(double u, double v) const {
    const double uc = std::clamp(u, domain_.u_min, domain_.u_max);
    const double vc = std::clamp(v, domain_.v_min, domain_.v_max);
    SurfaceDerivatives d = patches_.derivatives(uc, vc);
    if (uc == u && vc == v) return d;
    const double du = u - uc, dv = v - vc;
    d.point +=
        d.du * du + d.dv * dv + 0.5 * (d.duu * du * du + 2.0 * d.duv * du * dv + d.dvv * dv * dv);
    d.du += d.duu * du + d.duv * dv;
    d.dv += d.duv * du + d.dvv * dv;
    return d;
  }
  [[nodiscard]] const std::vector<double>& breaks_u() const { return breaks_u_; }
  [[nodiscard]] const std::vector<double>& breaks_v() const { return breaks_v_; }

 private:
  BezierPatches patches_;
  ParamDomain domain_;
  std::vector<double> breaks_u_;
  std::vector<double> breaks_v_;
};

// bubbles in parameter space, bent by Gauss-Newton on the path's energy (whose minimisers are
// the constant-speed geodesics), then measured. The bubbles absorb the geodesic's deviation
// from the straight parameter line up to fourth order, so for grid edges the length is exact
// to far below the strain resolution.
double geodesic_length(const ExtendedSurface& s, const Vec2& p, const Vec2& q);

}  // namespace hullform::geometry::detail
