#pragma once
// A surface cut into its Bezier patches (every interior knot raised to full multiplicity), so
// one evaluation touches only (p+1)(q+1) contiguous control points and closed-form Bernstein
// polynomials. The footpoint search runs several evaluations per query; this makes each cheap.

#include <vector>

#include "hullform/geometry/bspline_surface.hpp"

namespace hullform::geometry::detail {

class BezierPatches {
 public:
  explicit BezierPatches(const BSplineSurface& surface);

  /// Same answer as BSplineSurface::derivatives (to rounding), (u, v) clamped to the domain.
  [[nodiscard]] SurfaceDerivatives derivatives(double u, double v) const;

 private:
  struct Homogeneous {
    double x, y, z, w;
  };
  using Evaluator = SurfaceDerivatives (*)(const BezierPatches&, double, double);

  template <int P, int Q, bool Rational>
  static SurfaceDerivatives evaluate(const BezierPatches& self, double u, double v);
  static SurfaceDerivatives evaluate_any(const BezierPatches& self, double u, double v);

  // Patch index and local parameter t in [0, 1] along one direction.
  static int locate(const std::vector<double>& breaks, double& t, double& inv_length);

  int degree_u_;
  int degree_v_;
  bool rational_;
  std::vector<double> breaks_u_;
  std::vector<double> breaks_v_;
  std::vector<Homogeneous> points_;  // patch (a, b): (p+1)(q+1) points, row-major in u
  Evaluator evaluator_;
  const BSplineSurface* fallback_ = nullptr;  // for degrees without a compiled kernel
};

}  // namespace hullform::geometry::detail
