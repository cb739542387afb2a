#pragma once
// The iteration state the registration methods share (private to geometry): a scan, its
// footpoints on the design at the current pose, their residuals and weights, and the normal
// equations of the point-to-plane fit. Each method's steps are defined in the file named for
// it (point_to_plane.cpp, banded_refinement.cpp, icp_paper.cpp, minimax_fit.cpp,
// pose_uncertainty.cpp, pose_search.cpp); aligner.cpp holds what they all use.

#include <algorithm>
#include <cstddef>
#include <functional>
#include <limits>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "hint_corrector.hpp"
#include "hullform/core/expects.hpp"
#include "hullform/geometry/registration.hpp"
#include "parallel.hpp"

namespace hullform::geometry::detail {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

// A refinement has converged when its step moves the scan by less than this share of the
// pose's 1-sigma uncertainty: what is left changes the answer by far less than the noise does.
constexpr double kConvergedSigmaFraction = 0.05;

// Scans above this size are refined on nested subsets first (a tenth of the points, then a
// hundredth...), so the full scan is projected only for the last few steps: each projection
// of a million points costs as much as a whole compare of a thousand.
constexpr std::size_t kCoarseToFineAbove = 30000;
// Footpoint precision for refinements whose answer is only a starting point.
constexpr double kStartingPointTolerance_mm = 1e-5;

// Scans from this size are worked on the option's threads; smaller ones on the caller's.
constexpr std::size_t kParallelPointsFrom = 1 << 15;

// Jacobian row of the signed point-to-plane residual n . (x - q) for the update
// x' = x + omega x (x - c) + t (small rotation about c, then translation).
inline Vec6 plane_jacobian(const Vec3& x, const Vec3& c, const Vec3& n) {
  Vec6 j;
  j.head<3>() = (x - c).cross(n);
  j.tail<3>() = n;
  return j;
}

// The rigid motion of the update (omega, t) about c, as an isometry.
inline Eigen::Isometry3d update_transform(const Vec6& delta, const Vec3& c) {
  const Vec3 omega = delta.head<3>();
  const double angle = omega.norm();
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
  if (angle > 0) motion.linear() = Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
  motion.translation() = c - motion.linear() * c + delta.tail<3>();
  return motion;
}

// fn(begin, end) over the points [0, count): on the option's threads for a large scan, on
// this one below (the pose search projects hundreds of small sets; a thread each would cost
// more than the work).
void for_points(std::size_t count, int threads,
                const std::function<void(std::size_t, std::size_t)>& fn);

// What a refinement found: the pose, the iterations it took, and whether it converged (its
// step fell below the threshold) rather than ran out of iterations or got stuck.
struct Refinement {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  int iterations = 0;
  bool converged = false;
};

// The pose's own 1-sigma uncertainty (RegistrationResult's fields of the same names).
struct PoseUncertainty {
  double sigma_mm = 0.0;
  double sigma_deg = 0.0;
  double noise_sigma_mm = 0.0;
  Mat6 covariance = Mat6::Zero();
  Vec3 centre = Vec3::Zero();
};

class Aligner {
 public:
  Aligner(const FootpointSolver& design, std::span<const Vec3> scan, const RegistrationOptions& o);

  // === Footpoints, residuals and weights (aligner.cpp)

  // Footpoints of the scan moved by T, warm-started from the previous ones.
  const std::vector<Footpoint>& project(const Eigen::Isometry3d& design_from_scan);

  // Reweighted least trimmed squares (Rousseeuw & Leroy), at a pose where the trimmed fit has
  // settled and where the points have these heights: the noise from the trimmed heights,
  // corrected for the trim, and a gate at `sigmas` of it. From then on the weights keep every
  // point within the gate (by its height, as the trim judges) and reject the rest, so what
  // follows is plain least squares on the inliers. The gate stays where it was set:
  // re-estimating the noise from the gated heights would let it creep.
  void gate_from_trimmed(double sigmas, const std::vector<double>& heights);
  // The same at the current footpoints.
  void gate_from_trimmed(double sigmas) { gate_from_trimmed(sigmas, heights_); }
  [[nodiscard]] bool gated() const { return gate_mm_ > 0; }

  // Robust (or, once gated, the gate's) weights times the edge weight, for the current
  // residuals.
  [[nodiscard]] std::vector<double> weights() const { return weights_for(heights_); }
  // The same for given heights (e.g. predicted at a pose near the current one), with the
  // edge band judged at the current footpoints.
  [[nodiscard]] std::vector<double> weights_for(const std::vector<double>& heights) const;

  // === Normal equations and steps (aligner.cpp)

  // The weighted normal equations of the point-to-plane residuals at the current pose,
  // with rotation about the weighted centroid c.
  struct NormalEquations {
    Mat6 h = Mat6::Zero();
    Vec6 g = Vec6::Zero();
    Vec3 c = Vec3::Zero();
    double squares = 0;  // sum w r^2
  };
  [[nodiscard]] NormalEquations normal_equations(const std::vector<double>& w) const;
  // The normal equations of the weighted residuals about a given centre c.
  [[nodiscard]] NormalEquations normal_equations_about(const std::vector<double>& w,
                                                       const Vec3& c) const;

  // The damped step (H + lambda diag(H)) delta = -g: the update, the largest displacement it
  // causes on the scan (mm) and the decrease of sum w r^2 the linear model predicts.
  struct Step {
    Eigen::Isometry3d update;
    double moved_mm = 0;
    double predicted_decrease = 0;
    Vec6 direction = Vec6::Zero();  // unit (rotation x radius, translation), in mm
  };
  [[nodiscard]] Step damped_step(const NormalEquations& ne, double lambda,
                                 double scale = 1.0) const;
  // The solution of (H + lambda diag(H)) delta = -g.
  [[nodiscard]] static Vec6 damped_solve(const NormalEquations& ne, double lambda);

  // The largest displacement a small motion (rotation about some centre on the scan, then
  // translation) causes on the scan, in mm.
  [[nodiscard]] double displacement_mm(const Vec6& delta) const;

  // How far the scan could move within the pose's 1-sigma uncertainty, from the normal
  // equations and the weighted residuals: a step well below it changes nothing that matters.
  [[nodiscard]] double pose_sigma_scale_mm(const NormalEquations& ne,
                                           const std::vector<double>& w) const;

  // sum w r^2 of the tangent-plane residuals: equal to weighted_squares at exact footpoints,
  // and accurate to second order at loose ones.
  [[nodiscard]] double weighted_residual_squares(const std::vector<double>& w) const;

  // === Point-to-plane (point_to_plane.cpp, banded_refinement.cpp)

  // Gauss-Newton on the point-to-plane residuals from T, weighted by weights() each
  // iteration, until the step it asks for is below 1e-7 mm, or below a share of what the
  // noise leaves uncertain anyway (along a flat plate's weak directions the tangent-plane
  // model is only approximate and would creep on for many iterations).
  [[nodiscard]] Refinement refine_plane(Eigen::Isometry3d t, int max_iterations);

  // Point-to-plane refinement: banded for a large scan, plain for a small one or one whose band
  // would hold too many points. gate_sigmas > 0 (a trimmed fit): reweighted, the gate set where
  // the trimmed fit has settled (gate_from_trimmed), the fit finished on the gated set
  // (iterations counted together).
  [[nodiscard]] Refinement refine_point_to_plane(const Eigen::Isometry3d& t, int max_iterations,
                                                 double gate_sigmas = 0);

  // === The paper's ICP (icp_paper.cpp)

  // Point-to-point ICP after Besl & McKay with Horn's quaternion (paper §5.1.3-5.1.4): each
  // iteration takes the closest points Y_k of C_k and the rigid motion C_0 -> Y_k; it stops
  // when the mean squared distance improves by less than tau.
  [[nodiscard]] Refinement refine_paper(Eigen::Isometry3d t);

  // === Minimax (minimax_fit.cpp)

  // Minimax: from the least-squares pose, Newton on the L_p norm of the distances with p
  // doubling towards the Chebyshev (max) norm — the weights |d/d_max|^(p-2) and the 1/(p-1)
  // of L_p's Hessian, with a line search on the L_p norm itself. A stage is kept only if it
  // lowers the largest distance, so the result is never worse than where it started. Its
  // iterations are the Newton steps taken (converged is not judged).
  [[nodiscard]] Refinement refine_minimax(Eigen::Isometry3d t, const std::vector<double>& inlier);

  // === Uncertainty (pose_uncertainty.cpp)

  // 1-sigma pose uncertainty from the point-to-plane normal equations over the inliers
  // (weights w > 0); none with fewer than 7 of them.
  [[nodiscard]] std::optional<PoseUncertainty> pose_uncertainty(const std::vector<double>& w) const;

  // === Settings and state

  // Damping trials per Levenberg-Marquardt step before giving up on the step.
  void set_max_attempts(int attempts) { max_attempts_ = attempts; }
  // A step longer than this is never taken for convergence. Far from the answer the residuals
  // are the misplacement, not the noise, and the uncertainty they imply (and with it the
  // threshold) is as large: the pose search, which starts there, caps it.
  void set_converged_cap(double step_mm) { converged_cap_mm_ = step_mm; }
  // Footpoints to this Newton step instead of machine precision: for the pose search and the
  // coarse levels, whose answers are only starting points (0.01 um changes no distance that
  // matters there, and saves a surface evaluation per point and iteration).
  void set_footpoint_tolerance(double tolerance_mm) { footpoint_tolerance_mm_ = tolerance_mm; }
  // Hints of the next projections moved to first order with the points (the corrector must
  // outlive the aligner).
  void set_hint_corrector(const HintCorrector* corrector) { corrector_ = corrector; }
  // Footpoint hints for the first projection (one a scan point; NaN = cold start).
  void set_hints(std::vector<Vec2> hints) {
    HF_EXPECTS(hints.size() == scan_.size());
    hints_ = std::move(hints);
    projected_at_.reset();
  }

  [[nodiscard]] const std::vector<Footpoint>& footpoints() const { return footpoints_; }
  // The points' heights off the design along their footpoints' normals.
  [[nodiscard]] const std::vector<double>& heights() const { return heights_; }
  // The footpoints, moved out: the aligner keeps everything else (weights() still answers).
  [[nodiscard]] std::vector<Footpoint> take_footpoints() {
    projected_at_.reset();
    return std::move(footpoints_);
  }
  // The footpoints are those of the scan moved by T, at the current footpoint tolerance.
  [[nodiscard]] bool projected_at(const Eigen::Isometry3d& design_from_scan) const {
    return projected_at_ && projected_at_->first == design_from_scan.matrix() &&
           projected_at_->second == footpoint_tolerance_mm_;
  }
  [[nodiscard]] const std::vector<double>& residuals() const { return residuals_; }

 private:
  // === Footpoints' residuals (aligner.cpp)

  // The residual, its gradient and the further Hessian directions of point i at its footpoint.
  void describe(std::size_t i);
  // Beyond an edge the squared distance is that to the edge curve, whose Hessian is I - t t^T
  // (t the edge tangent): besides the direction to the point it holds the plate's height there
  // too. Gauss-Newton alone keeps only the first, so the model jumps when a point crosses the
  // outline and the iteration zig-zags along the plate's weak slide. At a corner the distance
  // is to a point (Hessian I). These extra directions enter the normal matrix only.
  void curvature_terms(std::size_t i);

  // Runs fn(i) for every point on the option's threads, in fixed blocks, and sums what each
  // block's calls added to a NormalEquations in block order: the same sums, to the last bit,
  // for any thread count.
  template <typename Fn>
  NormalEquations blocked_sum(const Vec3& c, Fn fn) const;

  void accumulate(std::size_t i, double w, const Vec3& c, NormalEquations& ne) const;
  // h += w j j^T on the upper triangle only (blocked_sum mirrors it): half the work.
  static void add_outer(Mat6& h, const Vec6& j, double w);

  // === Levenberg-Marquardt (point_to_plane.cpp)

  // Sum of w_i |x_i - q_i|^2 over the current footpoints: what the fit minimises.
  [[nodiscard]] double weighted_squares(const std::vector<double>& w) const;

  // What one Levenberg-Marquardt step did.
  struct StepReport {
    Eigen::Isometry3d pose;  // where it left the scan (the footpoints are there)
    double moved_mm = 0;     // largest displacement of the scan by the step taken (0: none)
    double sigma_mm = 0;     // pose_sigma_scale_mm at the step's start
    bool converged = false;  // the step asked for was below the convergence threshold
  };

  // One Levenberg-Marquardt step: Gauss-Newton on the tangent planes, accepted only if the
  // true squared distances (same weights) do not grow; otherwise damped harder. The damping
  // follows Nielsen's rule (grow fast after failures, shrink by how well the model predicted
  // the decrease), so a step that the model overshoots costs one or two trials, not five;
  // `lambda` carries it from step to step. When the step asked for is already below the
  // threshold the pose has converged and nothing is projected.
  StepReport lm_step(const Eigen::Isometry3d& t, const std::vector<double>& w, double& lambda);

  // The share by which this step's displacement repeats the previous one's when both point
  // the same way and shrink steadily (0.25-0.8); 0 otherwise.
  [[nodiscard]] double steady_ratio(const Step& step) const;
  void remember_step(const Step& step);

  // === Minimax's norms (minimax_fit.cpp)

  // sum (d_i / scale)^p over the inliers, at the current footpoints.
  [[nodiscard]] double lp_norm(const std::vector<double>& inlier, double scale_mm,
                               double power) const;
  [[nodiscard]] double max_distance(const std::vector<double>& inlier) const;

  // === The noise the kept points show (pose_uncertainty.cpp)

  // The variance of a unit normal variable kept by the trim's selection (1 without one).
  [[nodiscard]] double kept_variance_factor() const;
  // The same for the gate, whose half-width in sigmas is judged against the noise the kept
  // points themselves show (variance `kept_variance` before the correction), solved for that
  // noise by fixed-point iteration: the gate was set from the trimmed fit's estimate, which
  // runs high when outliers fill the trim's share (no normal tail was cut, yet the estimate is
  // corrected as if it had been), and the gate then cuts less than its nominal sigmas.
  [[nodiscard]] double gate_variance_factor(double kept_variance) const;

  // === Banded refinement (banded_refinement.cpp)

  // The points near the outline, with an aligner of their own that projects them alone.
  struct Band;

  // Large scans: Levenberg-Marquardt with the interior frozen into its quadratic model and the
  // band near the outline projected exactly, then one exact projection of every point to
  // re-linearise and test convergence (normally the first such test passes). Returns nullopt
  // when the band would hold too many points for this to pay; the caller refines plainly.
  // gate_sigmas > 0: the first round's step is settled on the trimmed set, then (on the same
  // model) on the set gated from its heights there; the later rounds keep that gate.
  std::optional<Refinement> refine_banded(Eigen::Isometry3d t, int max_iterations,
                                          double gate_sigmas);

  // Parameter widths (u, v) that hold every footpoint within `width_mm` of the outline: the
  // width over the smallest speed of the surface along each direction (infinite when a
  // direction has none, e.g. at a pole: then every point is in the band).
  [[nodiscard]] Vec2 band_parameters(double width_mm) const;

  // The points whose footpoints lie within `band_width` (parameters, as band_parameters gives)
  // of the domain's edges.
  [[nodiscard]] std::vector<std::size_t> points_in_band(const Vec2& band_width) const;

  // The step from pose t with the interior on its linear model and the band projected exactly,
  // the robust weights settled along with it; `full` holds the normal equations at weights w.
  // Sought from `start`, at weights `start_w` (null: w) there.
  Vec6 settled_band_step(const Eigen::Isometry3d& t, Band& band, const NormalEquations& full,
                         const std::vector<double>& w, double small_mm,
                         const Vec6& start = Vec6::Zero(),
                         const std::vector<double>* start_w = nullptr);

  // The interior's model at weights w: all points' normal equations less the band's.
  NormalEquations interior_model(const NormalEquations& full, const Band& band,
                                 const std::vector<double>& w) const;

  // The interior's model moved from weights `from` to weights `to`.
  void reweight_interior(NormalEquations& interior, const Band& band,
                         const std::vector<double>& from, const std::vector<double>& to) const;

  // Every point's height at the step delta (rotation about c, then translation).
  std::vector<double> predicted_heights(const Band& band, const Vec3& c, const Vec6& delta) const;

  // Levenberg-Marquardt on the interior model + the exact band: the step delta from pose t.
  Vec6 solve_with_band(const Eigen::Isometry3d& t, Aligner& band, Vec6 delta,
                       const NormalEquations& interior, const std::vector<double>& band_w,
                       double stop_mm);

  // The normal equations of the step delta's neighbourhood: the band's at its footpoints (at
  // delta) plus the interior's quadratic model, expanded about delta.
  static NormalEquations band_and_interior(const Aligner& band, const std::vector<double>& band_w,
                                           const NormalEquations& interior, const Vec6& delta);

  // === State
  const FootpointSolver& design_;
  std::span<const Vec3> scan_;
  const RegistrationOptions& options_;
  std::vector<Vec2> hints_;
  std::vector<Vec3> moved_;
  std::vector<Footpoint> footpoints_;
  std::vector<Vec3> normals_;
  std::vector<double> residuals_;
  std::vector<double> heights_;  // offset along the surface normal: what outliers show in
  std::vector<Vec3> extra_a_;    // curvature_terms(): further Hessian directions of an edge or
  std::vector<Vec3> extra_b_;    // corner point (zero when none)
  Vec3 scan_centroid_ = Vec3::Zero();
  double radius_mm_ = 0;
  int max_attempts_ = 12;
  double converged_cap_mm_ = std::numeric_limits<double>::infinity();
  double converged_fraction_ = kConvergedSigmaFraction;  // of the pose sigma, for convergence
  // The pose and footpoint tolerance of the last projection (none: no footpoints yet).
  std::optional<std::pair<Eigen::Matrix4d, double>> projected_at_;
  double footpoint_tolerance_mm_ = 0.0;
  const HintCorrector* corrector_ = nullptr;
  double gate_mm_ = 0;      // > 0: gated (reweighted) fit, with this half-width
  double gate_sigmas_ = 0;  // the gate's half-width in noise sigmas
  double previous_moved_mm_ = 0;
  Vec6 previous_direction_ = Vec6::Zero();
};

template <typename Fn>
Aligner::NormalEquations Aligner::blocked_sum(const Vec3& c, Fn fn) const {
  constexpr std::size_t kBlock = 1 << 15;
  // parallel_for_chunks splits [0, count) by thread: blocks are mapped onto it 512 to one so
  // it sees enough items to use every thread.
  constexpr std::size_t kSpread = 512;
  const std::size_t blocks = (moved_.size() + kBlock - 1) / kBlock;
  std::vector<NormalEquations> partial(blocks);
  const auto sum_blocks = [&](std::size_t begin, std::size_t end) {
    for (std::size_t b = (begin + kSpread - 1) / kSpread; b * kSpread < end; ++b) {
      NormalEquations& ne = partial[b];
      ne.c = c;
      const std::size_t last = std::min(moved_.size(), (b + 1) * kBlock);
      for (std::size_t i = b * kBlock; i < last; ++i) fn(i, ne);
    }
  };
  if (moved_.size() < kParallelPointsFrom) {
    sum_blocks(0, blocks * kSpread);
  } else {
    parallel_for_chunks(blocks * kSpread, options_.threads, sum_blocks);
  }
  NormalEquations sum;
  sum.c = c;
  for (const NormalEquations& ne : partial) {
    sum.h += ne.h, sum.g += ne.g, sum.squares += ne.squares;
  }
  const Mat6 upper = sum.h;
  sum.h.triangularView<Eigen::StrictlyLower>() = upper.transpose();
  return sum;
}

}  // namespace hullform::geometry::detail
