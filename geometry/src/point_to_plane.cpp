// Point-to-plane registration (Chen & Medioni's metric, Levenberg-Marquardt on the footpoints'
// tangent planes): the default refinement of a compare.

#include <cmath>

#include "aligner.hpp"

namespace hullform::geometry::detail {

double Aligner::weighted_squares(const std::vector<double>& w) const {
  double sum = 0;
  for (std::size_t i = 0; i < footpoints_.size(); ++i) {
    if (w[i] > 0) sum += w[i] * footpoints_[i].distance_mm * footpoints_[i].distance_mm;
  }
  return sum;
}

Aligner::StepReport Aligner::lm_step(const Eigen::Isometry3d& t, const std::vector<double>& w,
                                     double& lambda) {
  const NormalEquations ne = normal_equations(w);
  StepReport report;
  report.pose = t;
  report.sigma_mm = pose_sigma_scale_mm(ne, w);
  const double small_mm =
      std::min(std::max(1e-7, converged_fraction_ * report.sigma_mm), converged_cap_mm_);
  const double before = weighted_squares(w);
  double growth = 2.0;
  for (int attempt = 0; attempt < max_attempts_; ++attempt) {
    Step step = damped_step(ne, lambda);
    if (attempt == 0 && step.moved_mm < small_mm) {
      report.converged = true;
      return report;
    }
    // Across the plate's outline the distance is not quadratic in the slide (points come
    // in over the edge as it moves), and Gauss-Newton then undershoots by a steady ratio
    // along one direction; take the whole geometric series in one go when it does.
    const double ratio = attempt == 0 ? steady_ratio(step) : 0.0;
    if (ratio > 0) {
      const Step longer = damped_step(ne, lambda, 1.0 / (1.0 - ratio));
      project(longer.update * t);
      if (weighted_squares(w) < before) {
        remember_step(longer);
        report.moved_mm = longer.moved_mm;
        report.pose = longer.update * t;
        return report;
      }
    }
    const Eigen::Isometry3d trial = step.update * t;
    project(trial);
    const double after = weighted_squares(w);
    if (after <= before * (1 + 1e-12) + 1e-18) {
      const double gain =
          step.predicted_decrease > 0 ? (before - after) / step.predicted_decrease : 1.0;
      lambda = std::max(lambda * std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * gain - 1.0, 3)), 1e-9);
      remember_step(step);
      report.moved_mm = step.moved_mm;
      report.pose = trial;
      return report;
    }
    lambda = std::max(lambda * growth, 1e-4);
    growth *= 2.0;
  }
  project(t);
  return report;
}

double Aligner::steady_ratio(const Step& step) const {
  if (previous_moved_mm_ <= 0 || step.moved_mm <= 0) return 0.0;
  const double cosine = step.direction.dot(previous_direction_);
  const double ratio = step.moved_mm / previous_moved_mm_;
  return cosine > 0.95 && ratio > 0.25 && ratio < 0.8 ? ratio : 0.0;
}

void Aligner::remember_step(const Step& step) {
  previous_moved_mm_ = step.moved_mm;
  previous_direction_ = step.direction;
}

Refinement Aligner::refine_plane(Eigen::Isometry3d t, int max_iterations) {
  Refinement fit;
  double lambda = 1e-9;
  previous_moved_mm_ = 0;
  if (!projected_at(t)) project(t);
  while (fit.iterations < max_iterations) {
    const StepReport report = lm_step(t, weights(), lambda);
    t = report.pose;
    if (report.converged) {
      fit.converged = true;
      break;
    }
    ++fit.iterations;
    if (report.moved_mm == 0) break;  // no step helped: stuck, not converged
  }
  fit.pose = t;
  return fit;
}

Refinement Aligner::refine_point_to_plane(const Eigen::Isometry3d& t, int max_iterations,
                                          double gate_sigmas) {
  if (scan_.size() > kCoarseToFineAbove) {
    if (auto banded = refine_banded(t, max_iterations, gate_sigmas)) return *banded;
  }
  if (gate_sigmas <= 0 || gated()) return refine_plane(t, max_iterations);
  // The trimmed optimum is only a waypoint: within the pose's 1-sigma of it, the gate's edge
  // moves by a small share of the noise (as in the banded refinement), and the gated fit that
  // follows converges fully from there.
  converged_fraction_ = 1.0;
  const Refinement fit = refine_plane(t, max_iterations);
  converged_fraction_ = kConvergedSigmaFraction;
  gate_from_trimmed(gate_sigmas);
  const Refinement gated_fit = refine_plane(fit.pose, max_iterations);
  return {gated_fit.pose, fit.iterations + gated_fit.iterations, gated_fit.converged};
}

}  // namespace hullform::geometry::detail
