#include "hullform/geometry/dual_alignment.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "hullform/geometry/registration.hpp"

namespace hullform::geometry {
namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;

// The dual alignment's objective: the scan's footpoints on both surfaces at a pose, each
// evaluation warm-started from the last one's, and the midpoints between them (Horn's next
// targets).
class DualObjective {
 public:
  DualObjective(const FootpointSolver& design, const FootpointSolver& developed,
                std::span<const Vec3> scan, int threads)
      : design_(design),
        developed_(developed),
        scan_(scan),
        threads_(threads),
        moved_(scan.size()),
        midpoints_(scan.size()),
        hints_a_(scan.size(), Vec2(NAN, NAN)),
        hints_b_(scan.size(), Vec2(NAN, NAN)) {}

  // (sum |r_A - c'|^2 + |r_B - c'|^2) / n with the scan at `pose`; the midpoints are then its.
  double mean_squares(const Eigen::Isometry3d& pose) {
    for (std::size_t i = 0; i < scan_.size(); ++i) moved_[i] = pose * scan_[i];
    const std::vector<Footpoint> on_a = design_.project_all(moved_, hints_a_, threads_);
    const std::vector<Footpoint> on_b = developed_.project_all(moved_, hints_b_, threads_);
    double sum = 0;
    for (std::size_t i = 0; i < scan_.size(); ++i) {
      hints_a_[i] = Vec2(on_a[i].u, on_a[i].v);
      hints_b_[i] = Vec2(on_b[i].u, on_b[i].v);
      midpoints_[i] = 0.5 * (on_a[i].point + on_b[i].point);
      sum += on_a[i].distance_mm * on_a[i].distance_mm + on_b[i].distance_mm * on_b[i].distance_mm;
    }
    return sum / static_cast<double>(scan_.size());
  }

  [[nodiscard]] const std::vector<Vec3>& midpoints() const { return midpoints_; }

 private:
  const FootpointSolver& design_;
  const FootpointSolver& developed_;
  std::span<const Vec3> scan_;
  int threads_ = 0;
  std::vector<Vec3> moved_;
  std::vector<Vec3> midpoints_;
  std::vector<Vec2> hints_a_;
  std::vector<Vec2> hints_b_;
};

// Rigid increments of the scan as (rotation vector x radius, translation of the centroid), in
// mm: comparable between iterations.
class ScanIncrements {
 public:
  explicit ScanIncrements(std::span<const Vec3> scan) {
    for (const Vec3& p : scan) centroid_ += p;
    centroid_ /= static_cast<double>(scan.size());
    for (const Vec3& p : scan) radius_mm_ = std::max(radius_mm_, (p - centroid_).norm());
  }

  // The increment from pose `from` to pose `to`.
  [[nodiscard]] Vec6 between(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to) const {
    const Eigen::Isometry3d delta = to * from.inverse();
    const Eigen::AngleAxisd rotation(delta.linear());
    Vec6 v;
    v.head<3>() = rotation.angle() * rotation.axis() * radius_mm_;
    v.tail<3>() = delta * (from * centroid_) - from * centroid_;
    return v;
  }

  // Pose `from` moved on by the increment v.
  [[nodiscard]] Eigen::Isometry3d apply(const Eigen::Isometry3d& from, const Vec6& v) const {
    const Vec3 c = from * centroid_;
    Eigen::Isometry3d delta = Eigen::Isometry3d::Identity();
    const double angle = v.head<3>().norm() / radius_mm_;
    if (angle > 0) {
      delta.linear() = Eigen::AngleAxisd(angle, v.head<3>().normalized()).toRotationMatrix();
    }
    delta.translation() = c + v.tail<3>() - delta.linear() * c;
    return delta * from;
  }

 private:
  Vec3 centroid_ = Vec3::Zero();
  double radius_mm_ = 1.0;  // turns a rotation (rad) into the displacement it causes (mm)
};

// A pose and the dual objective there.
struct ScoredPose {
  Eigen::Isometry3d pose;
  double mean_squares_mm2 = 0;
};

// Two successive ICP steps that agree in direction: the iteration is creeping.
bool steps_agree(const Vec6& step, const Vec6& last_step) {
  const double cosine = last_step.norm() > 0 && step.norm() > 0
                            ? step.dot(last_step) / (step.norm() * last_step.norm())
                            : 0.0;
  return cosine > 0.99;
}

// Besl & McKay's acceleration along `step` from t, when the steps agree: a parabola fitted to
// the objective through the current pose (`previous`), the plain step and a long step, and
// its minimum. Returns the best of those poses and `plain`.
ScoredPose accelerated(DualObjective& objective, const ScanIncrements& increments,
                       const Eigen::Isometry3d& t, const Vec6& step, const Vec6& last_step,
                       double previous, const ScoredPose& plain) {
  ScoredPose best = plain;
  const double ratio = std::min(step.norm() / last_step.norm(), 0.99);
  const double long_step = std::min(1.0 / (1.0 - ratio), 100.0);
  const Eigen::Isometry3d far = increments.apply(t, step * long_step);
  const double far_squares = objective.mean_squares(far);
  if (far_squares < best.mean_squares_mm2) best = {far, far_squares};
  // Parabola through (0, previous), (1, plain), (long_step, far).
  const double f0 = previous, f1 = plain.mean_squares_mm2, fm = far_squares, m = long_step;
  const double curvature = ((fm - f0) / m - (f1 - f0)) / (m - 1.0);
  if (curvature > 0) {
    const double slope = (f1 - f0) - curvature;
    const double at = std::clamp(-slope / (2.0 * curvature), 1.0, m);
    const Eigen::Isometry3d vertex = increments.apply(t, step * at);
    const double vertex_squares = objective.mean_squares(vertex);
    if (vertex_squares < best.mean_squares_mm2) best = {vertex, vertex_squares};
  }
  return best;
}

}  // namespace

Result<DualAlignmentResult> align_dual(const FootpointSolver& design,
                                       const FootpointSolver& developed, std::span<const Vec3> scan,
                                       const Eigen::Isometry3d& start,
                                       const DualAlignmentOptions& options) {
  if (scan.size() < 3) {
    return make_error(ErrorCode::InvalidInput, "dual alignment needs at least 3 scan points, got " +
                                                   std::to_string(scan.size()));
  }
  DualObjective objective(design, developed, scan, options.threads);
  const ScanIncrements increments(scan);
  DualAlignmentResult result;
  Eigen::Isometry3d t = start;
  double current = objective.mean_squares(t);
  Vec6 last_step = Vec6::Zero();
  for (result.iterations = 0; result.iterations < options.max_iterations;) {
    const Eigen::Isometry3d next = horn_rigid_transform(scan, objective.midpoints());
    const Vec6 step = increments.between(t, next);
    ++result.iterations;
    const double previous = current;
    // Besl & McKay's accelerated ICP: point-to-point ICP creeps along a steady direction (on a
    // curved plate by a ratio near 1 per iteration); when two successive steps agree in
    // direction, try further along it.
    const ScoredPose plain{next, objective.mean_squares(next)};
    const bool accelerate = steps_agree(step, last_step);
    const ScoredPose best =
        accelerate ? accelerated(objective, increments, t, step, last_step, previous, plain)
                   : plain;
    // Re-evaluate at the pose kept, so the midpoints are its own.
    if (best.mean_squares_mm2 < plain.mean_squares_mm2) {
      t = best.pose;
      current = objective.mean_squares(t);
      last_step = Vec6::Zero();
    } else {
      t = plain.pose;
      current = plain.mean_squares_mm2;
      if (accelerate) objective.mean_squares(t);
      last_step = step;
    }
    if (previous - current < std::max(options.tau_mm2, options.relative_tau * current)) {
      result.converged = true;
      break;
    }
  }
  result.reference_from_scan = t;
  result.mean_squares_mm2 = current;
  return result;
}

}  // namespace hullform::geometry
