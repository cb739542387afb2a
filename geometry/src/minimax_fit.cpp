// Minimax registration: the placement minimising the largest deviation (the acceptance
// criterion itself), from the least-squares fit by Newton on L_p norms with p doubling.

#include <cmath>

#include "aligner.hpp"
#include "registration_steps.hpp"

namespace hullform::geometry::detail {
namespace {

// A large scan's minimax fit works on the points that can reach its largest deviation: at
// first those within this share of it at the least-squares pose, checked on every point at the
// pose found and widened (the share halved) while a point outside the set ends above it.
constexpr double kMinimaxActiveShare = 0.5;
constexpr int kMinimaxWidenings = 4;

}  // namespace

Refinement Aligner::refine_minimax(Eigen::Isometry3d t, const std::vector<double>& inlier) {
  Refinement fit;
  project(t);
  double best_max = max_distance(inlier);
  Eigen::Isometry3d best = t;
  for (double power = 4; power <= 128; power *= 2) {
    Eigen::Isometry3d stage = best;
    project(stage);
    for (int k = 0; k < 25; ++k) {
      const double scale_mm = max_distance(inlier);
      if (scale_mm <= 0) break;
      std::vector<double> w(residuals_.size(), 0.0);
      for (std::size_t i = 0; i < w.size(); ++i) {
        if (inlier[i] > 0) w[i] = std::pow(std::abs(residuals_[i]) / scale_mm, power - 2);
      }
      const double before = lp_norm(inlier, scale_mm, power);
      const NormalEquations ne = normal_equations(w);
      double fraction = 1.0;
      double moved_mm = 0;
      bool improved = false;
      for (int halving = 0; halving < 20 && !improved; ++halving, fraction *= 0.5) {
        const Step step = damped_step(ne, 1e-9, fraction / (power - 1));
        const double step_mm = step.moved_mm;
        const Eigen::Isometry3d trial = step.update * stage;
        project(trial);
        if (lp_norm(inlier, scale_mm, power) < before) {
          stage = trial;
          moved_mm = step_mm;
          improved = true;
        }
      }
      if (!improved) project(stage);
      ++fit.iterations;
      if (!improved || moved_mm < 1e-7) break;
    }
    const double stage_max = max_distance(inlier);
    if (stage_max < best_max) {
      best_max = stage_max;
      best = stage;
    }
  }
  project(best);
  fit.pose = best;
  return fit;
}

double Aligner::lp_norm(const std::vector<double>& inlier, double scale_mm, double power) const {
  double sum = 0;
  for (std::size_t i = 0; i < footpoints_.size(); ++i) {
    if (inlier[i] > 0) sum += std::pow(footpoints_[i].distance_mm / scale_mm, power);
  }
  return sum;
}

double Aligner::max_distance(const std::vector<double>& inlier) const {
  double m = 0;
  for (std::size_t i = 0; i < footpoints_.size(); ++i) {
    if (inlier[i] > 0) m = std::max(m, footpoints_[i].distance_mm);
  }
  return m;
}

// The points a minimax fit answers for, at the aligner's footpoints: under a robust loss every
// point but the scanner's stray returns (local_outliers), not the least-squares fit's inliers,
// since the points farthest off the design are what a minimax fit is about and a trim or a gate
// drops exactly those on a plate that is off its design.
std::vector<double> minimax_points(const Aligner& aligner, const RegistrationOptions& options) {
  const std::vector<Footpoint>& footpoints = aligner.footpoints();
  std::vector<double> counted(footpoints.size(), 1.0);
  if (options.robust == RobustLoss::None) return counted;
  LocalOutlierOptions judged;
  judged.threads = options.threads;
  const std::vector<char> stray = local_outliers(footpoints, aligner.heights(), judged);
  for (std::size_t i = 0; i < counted.size(); ++i) {
    if (stray[i]) counted[i] = 0.0;
  }
  return counted;
}

// The minimax fit of a large scan from the least-squares pose t, where the aligner's footpoints
// are: each round fits the points of `counted` within the share of the largest deviation on
// their own, from t, and returns once no counted point lies above the set's largest deviation
// there (the full scan's minimax then). Each round ends no higher than t on its set, which
// holds t's largest point, so the pose returned is never above t's largest deviation; if no
// round passes the check, t.
Refinement refine_minimax_active(const FootpointSolver& design, std::span<const Vec3> scan,
                                 Aligner& aligner, const Eigen::Isometry3d& t,
                                 const std::vector<double>& counted,
                                 const RegistrationOptions& options) {
  Refinement result;
  const std::vector<Footpoint> at_t = aligner.footpoints();
  double top_mm = 0;
  for (std::size_t i = 0; i < at_t.size(); ++i) {
    if (counted[i] > 0) top_mm = std::max(top_mm, at_t[i].distance_mm);
  }
  double share = kMinimaxActiveShare;
  for (int round = 0; round <= kMinimaxWidenings; ++round, share *= 0.5) {
    std::vector<Vec3> active;
    std::vector<Vec2> hints;
    for (std::size_t i = 0; i < at_t.size(); ++i) {
      if (counted[i] > 0 && at_t[i].distance_mm >= share * top_mm) {
        active.push_back(scan[i]);
        hints.emplace_back(at_t[i].u, at_t[i].v);
      }
    }
    Aligner on_active(design, active, options);
    on_active.set_hints(std::move(hints));
    on_active.project(t);
    const Refinement fit = on_active.refine_minimax(t, std::vector<double>(active.size(), 1.0));
    result.iterations += fit.iterations;
    double active_max_mm = 0;
    for (const Footpoint& f : on_active.footpoints())
      active_max_mm = std::max(active_max_mm, f.distance_mm);
    aligner.project(fit.pose);
    double max_mm = 0;
    for (std::size_t i = 0; i < counted.size(); ++i) {
      if (counted[i] > 0) max_mm = std::max(max_mm, aligner.footpoints()[i].distance_mm);
    }
    if (max_mm <= active_max_mm) {
      result.pose = fit.pose;
      return result;
    }
  }
  aligner.project(t);
  result.pose = t;
  return result;
}

}  // namespace hullform::geometry::detail
