#pragma once
/// \file
/// Registration of a scan C onto the design surface RA (Park, Shin & Ko 2007 §4, §5.1): find
/// the rigid `design_from_scan` from any placement on the bed (turned by any angle, either
/// side up), refine it to the scanner's accuracy, and report the deviation and the pose's own
/// uncertainty. Lengths in mm, angles in radians inside, degrees in the result's *_deg fields.

#include <Eigen/Geometry>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/deviation.hpp"
#include "hullform/geometry/footpoint.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::geometry {

/// How each iteration estimates the pose.
enum class RegistrationMethod {
  PointToPlane,  ///< Gauss-Newton on footpoint tangent planes of the exact surface (default)
  Paper,         ///< Besl & McKay point-to-point ICP with Horn's quaternion (paper Eqs. 6-11)
  /// Minimise the largest deviation (the acceptance criterion itself), from the least-squares
  /// fit, never ending above its largest deviation. Over every point, or under a robust loss
  /// every point but the scanner's stray returns (local_outliers): the trim's or the gate's
  /// rejects on a plate off its design are its farthest points, the ones acceptance is about.
  Minimax,
};

/// Weighting of scanner outliers.
enum class RobustLoss {
  None,  ///< plain least squares
  /// Keep the best `trim_fraction` of the points (trimmed ICP, least trimmed squares), then
  /// reweight: keep every point within `reweight_sigmas` of the noise and refine by plain least
  /// squares on those (RegistrationOptions::reweight_sigmas)
  Trim,
  Huber,  ///< Huber weights, scale from the residuals' MAD unless given
  Tukey,  ///< Tukey biweight, scale from the residuals' MAD unless given
};

/// "point-to-plane", "paper", "minimax"; "none", "trim", "huber", "tukey".
const char* to_string(RegistrationMethod method);
const char* to_string(RobustLoss loss);
std::optional<RegistrationMethod> parse_registration_method(std::string_view text);
std::optional<RobustLoss> parse_robust_loss(std::string_view text);

struct RegistrationOptions {
  RegistrationMethod method = RegistrationMethod::PointToPlane;
  RobustLoss robust = RobustLoss::Trim;
  double trim_fraction = 0.95;  ///< share of points kept by RobustLoss::Trim, in [0.1, 1]
  /// RobustLoss::Trim's reweighting step (Rousseeuw & Leroy's reweighted least trimmed squares):
  /// once the trimmed fit has settled, the noise is estimated from its kept residuals and every
  /// point whose height off the design is within this many of those sigmas is kept, the rest
  /// rejected; the fit then ends by plain least squares on that set, and the weights, the
  /// inlier fraction and the pose uncertainty are that set's. A clean scan so keeps 99.7 % of
  /// its points (at 3) and loses almost nothing to the trim's 5 %; gross outliers stay out.
  /// 0 = no reweighting: the trimmed fit is the answer.
  double reweight_sigmas = 3.0;
  double robust_scale_mm = 0.0;  ///< Huber/Tukey scale; 0 = 1.4826 MAD of the residuals
  /// Weight of points whose footpoint lies within `edge_band_mm` of the plate's boundary
  /// (paper §7.3: the edges are what templates and the next assembly step see). 1 = none.
  double edge_weight = 1.0;
  double edge_band_mm = 50.0;
  int max_iterations = 60;
  /// Paper method: stop when d_k - d_{k+1} < tau (mean squared distance, mm^2).
  double paper_tau_mm2 = 1e-12;
  /// The operator's placement, when known: skips the pose search.
  std::optional<Eigen::Isometry3d> design_from_scan_hint;
  /// Which side is up, when known (the cell turned the plate itself): the pose search then
  /// tries only the corner correspondences with that side up (RegistrationResult::flipped's
  /// meaning; the scan's Z must be up).
  std::optional<bool> flipped;
  /// The pose search calls a compare ambiguous when the chosen basin's margin over the best
  /// other one (RegistrationResult::basin_margin) is below `ambiguous_margin` (a twin within
  /// about 0.4 sigma RMS of the chosen placement: closer than a plate's own departures from its
  /// design may reach), or below `ambiguous_standard_errors` of its standard error over the
  /// points it was measured on (RegistrationResult::basin_margin_standard_errors): noise alone
  /// puts a twin that fits as well 4 standard errors ahead about once in 30,000 compares. A
  /// twin that fits clearly worse over many points is then told apart even when it fits only
  /// about 0.5 mm worse (a margin near 0.1, 5 to 9 standard errors over 400 points).
  double ambiguous_margin = 0.02;
  double ambiguous_standard_errors = 4.0;
  /// Scanner noise for the pose uncertainty; 0 = estimate from the residuals.
  double noise_sigma_mm = 0.0;
  int threads = 0;  ///< 0 = all cores; results do not depend on it
};

struct RegistrationResult {
  Eigen::Isometry3d design_from_scan = Eigen::Isometry3d::Identity();
  RegistrationMethod method = RegistrationMethod::PointToPlane;
  /// Of the final refinement; for a point-to-plane compare of more than 30,000 points, its
  /// passes over all of them (each re-linearises the fit; normally one).
  int iterations = 0;
  bool converged = false;
  /// Footpoints of the aligned scan points on the design, in scan order.
  std::vector<Footpoint> footpoints;
  /// Weight each point had in the final fit (0 = rejected as outlier).
  std::vector<double> weights;
  double inlier_fraction = 1.0;  ///< share of points with weight > 0
  DeviationStats stats;          ///< over all points, after alignment
  /// 1-sigma uncertainty of design_from_scan from the normal equations and the noise: the
  /// largest translation (mm, rotation taken about the scan centroid) and rotation (deg).
  double pose_sigma_mm = 0.0;
  double pose_sigma_deg = 0.0;
  double noise_sigma_mm = 0.0;  ///< the noise used for the uncertainty (given or estimated)
  /// Covariance of the small-motion error (rotation vector in rad, then translation in mm) of
  /// design_from_scan, rotation about `covariance_centre` (design frame, the inliers' centroid).
  Eigen::Matrix<double, 6, 6> pose_covariance = Eigen::Matrix<double, 6, 6>::Zero();
  Vec3 covariance_centre = Vec3::Zero();
  /// Which of the 8 corner correspondences the pose search took (-1: hint given).
  int pose_candidate = -1;
  /// How much better the chosen basin fits than the best other basin the pose search found,
  /// as the mean over the points of min(1, (d / 3 sigma)^2) — each point's distance d to the
  /// design in units of three noise sigmas, squared and capped at 1 — at the other basin's pose
  /// less at the chosen one (sigma: the chosen basin's 1.4826 MAD). 0..1: 0 = another placement
  /// fits as well, about 0.6 for the sample plate; when the search found no other basin, the
  /// margin over a placement that fits no point. Empty when no search was made (hint given).
  std::optional<double> basin_margin;
  /// How sure the pose search is of that margin: the least sure of the margins it measured
  /// (over the basins it dropped and the runner-up), each in its standard error over the points
  /// it was measured on (from the points' paired differences of the two placements' terms).
  /// Infinite when no other placement was measured; 0 with no search.
  double basin_margin_standard_errors = 0;
  /// A second basin fits about as well (basin_margin below RegistrationOptions::
  /// ambiguous_margin): a nearly symmetric plate, or a scan that cannot tell two placements
  /// apart. The pose may be the wrong one, turned or flipped: do not heat on it, ask the
  /// operator (or give the placement as a hint).
  bool ambiguous = false;
  /// Turned over: the design's normal at its middle points down (-Z) in the scan's frame
  /// (scans from the cell have Z up).
  bool flipped = false;
};

/// Corner-based initial poses (paper §5.1.4): the scan's outline corners matched to the
/// design's four corners under all 8 correspondences (4 cyclic orders x both sides up).
/// Returns the 8 candidate design_from_scan transforms; fewer than 8 points → empty.
[[nodiscard]] std::vector<Eigen::Isometry3d> corner_pose_candidates(const BSplineSurface& design,
                                                                    std::span<const Vec3> scan);

/// The full compare: pose search (unless a hint is given), refinement by the chosen method,
/// deviation statistics and pose uncertainty. Errors (InvalidInput): an option outside its range
/// (named: trim_fraction outside [0.1, 1], a negative or non-finite reweight_sigmas,
/// robust_scale_mm, edge_band_mm, paper_tau_mm2 or noise_sigma_mm, an edge_weight not > 0,
/// negative threads, a non-finite hint), a point that is not finite (its index named), fewer
/// than 6 points, or a scan that is not a plate (its points lie along a line, or its size is
/// nothing like the design's).
[[nodiscard]] Result<RegistrationResult> register_scan(const FootpointSolver& design,
                                                       std::span<const Vec3> scan,
                                                       const RegistrationOptions& options = {});

/// Horn's closed-form absolute orientation (quaternion method; paper Eqs. 8-11): the rigid
/// transform minimising sum w_i |to_i - T from_i|^2. Weights empty = all 1.
[[nodiscard]] Eigen::Isometry3d horn_rigid_transform(std::span<const Vec3> from,
                                                     std::span<const Vec3> to,
                                                     std::span<const double> weights = {});

}  // namespace hullform::geometry
