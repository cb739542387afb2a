#include "hullform/geometry/bspline_curve.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "bspline_basis.hpp"
#include "hullform/core/expects.hpp"

namespace hullform::geometry {

BSplineCurve::BSplineCurve(int degree, std::vector<double> knots, std::vector<Vec3> points,
                           std::vector<double> weights)
    : degree_(degree),
      knots_(std::move(knots)),
      points_(std::move(points)),
      weights_(std::move(weights)) {
  HF_EXPECTS(degree_ >= 1 && degree_ <= kMaxDegree);
  HF_EXPECTS(points_.size() >= static_cast<std::size_t>(degree_ + 1));
  HF_EXPECTS(knots_.size() == points_.size() + static_cast<std::size_t>(degree_) + 1);
  HF_EXPECTS(weights_.empty() || weights_.size() == points_.size());
  std::vector<std::string> problems;
  detail::check_knots("knots", degree_, static_cast<int>(points_.size()), knots_, problems);
  for (double w : weights_) {
    if (!(w > 0.0) || !std::isfinite(w)) problems.push_back("weights must be positive and finite");
  }
  for (const Vec3& p : points_) {
    if (!p.allFinite()) problems.push_back("control points must be finite");
  }
  if (!problems.empty()) throw std::logic_error("invalid B-spline curve: " + problems.front());
}

Vec3 BSplineCurve::point(double t) const {
  Vec3 d[3];
  derivatives(t, d);
  return d[0];
}

void BSplineCurve::derivatives(double t, Vec3 d[3]) const {
  t = detail::clamp_param(t, t_min(), t_max());
  const int n = static_cast<int>(points_.size());
  const int span = detail::find_span(knots_, degree_, n, t);
  detail::BasisDerivatives basis;
  detail::basis_derivatives(knots_, degree_, span, t, 2, basis);
  Vec3 a[3] = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  double w[3] = {0, 0, 0};
  for (int r = 0; r <= degree_; ++r) {
    const std::size_t index = static_cast<std::size_t>(span - degree_ + r);
    const double weight = weights_.empty() ? 1.0 : weights_[index];
    for (int k = 0; k < 3; ++k) {
      const double b = basis.ders[static_cast<std::size_t>(k)][static_cast<std::size_t>(r)];
      a[k] += b * weight * points_[index];
      w[k] += b * weight;
    }
  }
  d[0] = a[0] / w[0];
  d[1] = (a[1] - w[1] * d[0]) / w[0];
  d[2] = (a[2] - 2.0 * w[1] * d[1] - w[2] * d[0]) / w[0];
}

std::vector<double> uniform_clamped_knots(int degree, int count, double lo, double hi) {
  std::vector<double> knots(static_cast<std::size_t>(degree + 1), lo);
  const int spans = count - degree;
  for (int s = 1; s < spans; ++s) knots.push_back(lo + (hi - lo) * s / spans);
  knots.insert(knots.end(), static_cast<std::size_t>(degree + 1), hi);
  return knots;
}

}  // namespace hullform::geometry
