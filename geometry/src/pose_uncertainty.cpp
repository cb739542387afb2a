// The pose's own uncertainty: the covariance of the point-to-plane fit's small-motion error
// from its normal equations and the noise the kept points show.

#include <Eigen/Eigenvalues>
#include <cmath>

#include "aligner.hpp"
#include "hullform/core/units.hpp"
#include "robust_weights.hpp"

namespace hullform::geometry::detail {
std::optional<PoseUncertainty> Aligner::pose_uncertainty(const std::vector<double>& w) const {
  Vec3 c = Vec3::Zero();
  double count = 0, sum_squares = 0;
  for (std::size_t i = 0; i < moved_.size(); ++i) {
    if (w[i] > 0) c += moved_[i], count += 1, sum_squares += residuals_[i] * residuals_[i];
  }
  if (count < 7) return std::nullopt;
  c /= count;
  const Mat6 h = blocked_sum(c, [&](std::size_t i, NormalEquations& ne) {
                   if (w[i] > 0) add_outer(ne.h, plane_jacobian(moved_[i], c, normals_[i]), 1.0);
                 }).h;
  const double kept_variance = sum_squares / (count - 6);
  const double cut = gated() ? gate_variance_factor(kept_variance) : kept_variance_factor();
  const double variance = kept_variance / cut;
  const double sigma = options_.noise_sigma_mm > 0 ? options_.noise_sigma_mm : std::sqrt(variance);
  PoseUncertainty r;
  r.noise_sigma_mm = sigma;
  // A gated fit is a hard-rejection M-estimate: points near the gate pull it less than least
  // squares would, which costs it the share A / P of least squares' information (P the share
  // of normal noise the gate keeps, A = P less what the gate cuts off the variance: the cut
  // is A / P); H counts the P kept, so the covariance is sigma^2 H^-1 P / A (2.7 % above
  // sigma^2 H^-1 at 3 sigmas).
  const Mat6 covariance =
      gated() ? Mat6(sigma * sigma / cut * h.inverse()) : Mat6(sigma * sigma * h.inverse());
  r.covariance = covariance;
  r.centre = c;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> rot(covariance.topLeftCorner<3, 3>());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> trans(covariance.bottomRightCorner<3, 3>());
  r.sigma_deg = rad_to_deg(std::sqrt(std::max(0.0, rot.eigenvalues().maxCoeff())));
  r.sigma_mm = std::sqrt(std::max(0.0, trans.eigenvalues().maxCoeff()));
  return r;
}

double Aligner::kept_variance_factor() const {
  if (options_.robust == RobustLoss::Trim) return trimmed_variance_factor(options_.trim_fraction);
  return 1.0;
}

double Aligner::gate_variance_factor(double kept_variance) const {
  double cut = trimmed_variance_factor(normal_share_within(gate_sigmas_));
  if (!(kept_variance > 0)) return cut;
  for (int k = 0; k < 40; ++k) {
    cut = trimmed_variance_factor(normal_share_within(gate_mm_ / std::sqrt(kept_variance / cut)));
  }
  return cut;
}

}  // namespace hullform::geometry::detail
