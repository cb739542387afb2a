#pragma once
/// \file
/// Clamped B-spline / NURBS curves: boundary curves of surfaces and frame-line sections.

#include <vector>

#include "hullform/geometry/types.hpp"

namespace hullform::geometry {

/// The clamped knot vector of `count` control points of `degree` (count >= degree + 1), its
/// spans uniform over [lo, hi]: degree + 1 copies of each end, count - degree - 1 inner knots.
[[nodiscard]] std::vector<double> uniform_clamped_knots(int degree, int count, double lo = 0.0,
                                                        double hi = 1.0);

/// A clamped B-spline curve of any degree, optionally rational.
class BSplineCurve {
 public:
  /// knots.size() == points.size() + degree + 1, clamped (end knots repeated degree+1 times);
  /// weights empty (polynomial) or one positive weight per point. Violations throw logic_error.
  BSplineCurve(int degree, std::vector<double> knots, std::vector<Vec3> points,
               std::vector<double> weights = {});

  [[nodiscard]] int degree() const { return degree_; }
  [[nodiscard]] const std::vector<double>& knots() const { return knots_; }
  [[nodiscard]] const std::vector<Vec3>& control_points() const { return points_; }
  [[nodiscard]] const std::vector<double>& weights() const { return weights_; }
  [[nodiscard]] bool is_rational() const { return !weights_.empty(); }
  [[nodiscard]] double t_min() const { return knots_.front(); }
  [[nodiscard]] double t_max() const { return knots_.back(); }

  /// Point at parameter t (clamped into [t_min, t_max]).
  [[nodiscard]] Vec3 point(double t) const;
  /// Point, first and second derivative at t: d[0], d[1], d[2].
  void derivatives(double t, Vec3 d[3]) const;

 private:
  int degree_;
  std::vector<double> knots_;
  std::vector<Vec3> points_;
  std::vector<double> weights_;
};

}  // namespace hullform::geometry
