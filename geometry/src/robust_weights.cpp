#include "robust_weights.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>

namespace hullform::geometry::detail {

std::vector<double> robust_weights(const std::vector<double>& e, const RegistrationOptions& o) {
  std::vector<double> w(e.size(), 1.0);
  if (o.robust == RobustLoss::None || e.empty()) return w;
  if (o.robust == RobustLoss::Trim) {
    const auto kept =
        static_cast<std::size_t>(std::ceil(o.trim_fraction * static_cast<double>(e.size())));
    if (kept >= e.size()) return w;
    std::vector<double> sorted(e.size());
    for (std::size_t i = 0; i < e.size(); ++i) sorted[i] = std::abs(e[i]);
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(kept - 1),
                     sorted.end());
    const double threshold = sorted[kept - 1];
    // Keep exactly `kept` points: ties at the threshold are kept in scan order.
    std::size_t taken = 0;
    for (std::size_t i = 0; i < e.size(); ++i) {
      const double magnitude = std::abs(e[i]);
      const bool keep_it = magnitude < threshold || (magnitude == threshold && taken < kept);
      w[i] = keep_it ? 1.0 : 0.0;
      taken += keep_it ? 1 : 0;
    }
    return w;
  }
  std::vector<double> magnitude(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) magnitude[i] = std::abs(e[i]);
  double scale = o.robust_scale_mm;
  if (!(scale > 0)) {
    std::vector<double> sorted = magnitude;
    std::nth_element(sorted.begin(),
                     sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    scale = 1.4826 * sorted[sorted.size() / 2];
    scale = std::max(scale, 1e-9);
  }
  for (std::size_t i = 0; i < e.size(); ++i) {
    if (o.robust == RobustLoss::Huber) {
      const double k = 1.345 * scale;
      w[i] = magnitude[i] <= k ? 1.0 : k / magnitude[i];
    } else {
      const double k = 4.685 * scale;
      const double x = magnitude[i] / k;
      w[i] = x < 1.0 ? (1 - x * x) * (1 - x * x) : 0.0;
    }
  }
  return w;
}

// Variance of a unit normal variable kept only where |x| <= z, with z the quantile that keeps
// `fraction` of it: trimming the largest residuals shrinks their spread by this factor, so the
// noise estimated from the kept ones is divided by it.
double trimmed_variance_factor(double fraction) {
  if (!(fraction < 1.0)) return 1.0;
  fraction = std::max(fraction, 0.05);
  double lo = 0, hi = 10;  // z with P(|x| <= z) = erf(z / sqrt 2) = fraction, by bisection
  for (int k = 0; k < 60; ++k) {
    const double z = 0.5 * (lo + hi);
    (std::erf(z / std::sqrt(2.0)) < fraction ? lo : hi) = z;
  }
  const double z = 0.5 * (lo + hi);
  const double density = std::exp(-0.5 * z * z) / std::sqrt(2 * std::numbers::pi);
  return 1.0 - 2.0 * z * density / fraction;
}

double normal_share_within(double sigmas) { return std::erf(sigmas / std::sqrt(2.0)); }

std::vector<double> gated_weights(const std::vector<double>& heights, double gate_mm) {
  std::vector<double> w(heights.size());
  for (std::size_t i = 0; i < heights.size(); ++i) {
    w[i] = std::abs(heights[i]) <= gate_mm ? 1.0 : 0.0;
  }
  return w;
}

}  // namespace hullform::geometry::detail
