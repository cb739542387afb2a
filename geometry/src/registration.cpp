#include "hullform/geometry/registration.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <string>
#include <tuple>

#include "aligner.hpp"
#include "planar_hull.hpp"
#include "registration_steps.hpp"
#include "robust_weights.hpp"

// The stages live in the files named for them: the aligner's state (aligner.cpp), the pose
// search (pose_search.cpp), the coarse-to-fine start (coarse_to_fine.cpp), point-to-plane
// (point_to_plane.cpp, banded_refinement.cpp), the paper's ICP and Horn (icp_paper.cpp),
// minimax (minimax_fit.cpp), robust weights (robust_weights.cpp) and the pose uncertainty
// (pose_uncertainty.cpp). This file strings them together.

namespace hullform::geometry {
namespace {

using detail::Aligner;
using detail::Refinement;

// The refinement's footpoints to this Newton step: a footpoint off by e along the surface
// changes its distance by about e^2 x curvature, and the pose step by less (1e-12 mm here), but
// the step of machine precision costs each point one more evaluation of the surface per pass.
constexpr double kRefineFootpointTolerance_mm = 1e-6;

// The options' problems as an InvalidInput error naming the option, or nothing. The trimmed
// fit keeps between a tenth and all of the points: fewer leaves too few to tell a pose by.
Result<void> check_options(const RegistrationOptions& o) {
  const auto refuse = [](const char* what, double value, const char* range) {
    std::ostringstream out;
    out << "registration option " << what << " is " << value << "; it must be " << range;
    return make_error(ErrorCode::InvalidInput, out.str());
  };
  if (!(o.trim_fraction >= detail::kMinTrimFraction && o.trim_fraction <= 1.0)) {
    return refuse("trim_fraction", o.trim_fraction, "within [0.1, 1]");
  }
  if (!(o.reweight_sigmas >= 0) || !std::isfinite(o.reweight_sigmas)) {
    return refuse("reweight_sigmas", o.reweight_sigmas, "a finite number >= 0");
  }
  if (!(o.robust_scale_mm >= 0) || !std::isfinite(o.robust_scale_mm)) {
    return refuse("robust_scale_mm", o.robust_scale_mm, "a finite number >= 0");
  }
  if (!(o.edge_weight > 0) || !std::isfinite(o.edge_weight)) {
    return refuse("edge_weight", o.edge_weight, "a finite number > 0");
  }
  if (!(o.edge_band_mm >= 0) || !std::isfinite(o.edge_band_mm)) {
    return refuse("edge_band_mm", o.edge_band_mm, "a finite number >= 0");
  }
  if (!(o.paper_tau_mm2 >= 0) || !std::isfinite(o.paper_tau_mm2)) {
    return refuse("paper_tau_mm2", o.paper_tau_mm2, "a finite number >= 0");
  }
  if (!(o.noise_sigma_mm >= 0) || !std::isfinite(o.noise_sigma_mm)) {
    return refuse("noise_sigma_mm", o.noise_sigma_mm, "a finite number >= 0");
  }
  // A NaN threshold would call no compare ambiguous.
  if (!(o.ambiguous_margin >= 0) || !std::isfinite(o.ambiguous_margin)) {
    return refuse("ambiguous_margin", o.ambiguous_margin, "a finite number >= 0");
  }
  if (!(o.ambiguous_standard_errors >= 0) || !std::isfinite(o.ambiguous_standard_errors)) {
    return refuse("ambiguous_standard_errors", o.ambiguous_standard_errors, "a finite number >= 0");
  }
  if (o.threads < 0) return refuse("threads", o.threads, ">= 0 (0 = all cores)");
  if (o.design_from_scan_hint && !o.design_from_scan_hint->matrix().allFinite()) {
    return make_error(ErrorCode::InvalidInput,
                      "registration option design_from_scan_hint is not a finite transform");
  }
  return {};
}

// A non-finite point as an InvalidInput error naming it, or nothing.
Result<void> check_points(std::span<const Vec3> scan) {
  for (std::size_t i = 0; i < scan.size(); ++i) {
    if (!scan[i].allFinite()) {
      return make_error(ErrorCode::InvalidInput,
                        "scan point " + std::to_string(i) + " is not finite");
    }
  }
  return {};
}

Result<void> check_is_plate(const BSplineSurface& design, std::span<const Vec3> scan) {
  if (scan.size() < 6) {
    return make_error(ErrorCode::InvalidInput, "the scan has " + std::to_string(scan.size()) +
                                                   " points; a compare needs at least 6");
  }
  const detail::PrincipalFrame frame = detail::principal_frame(scan);
  if (frame.spread_mm(1) < 1e-3 * std::max(frame.spread_mm(0), 1e-9)) {
    return make_error(ErrorCode::InvalidInput,
                      "the scan is not a plate: its points lie along a line");
  }
  // Compare the scan's size with the design's (both as standard deviations along the
  // principal axes): a scan of something else entirely is reported, not "aligned".
  std::vector<Vec3> samples;
  const ParamDomain d = design.domain();
  for (int i = 0; i <= 20; ++i) {
    for (int j = 0; j <= 20; ++j) {
      samples.push_back(design.point(d.u_min + (d.u_max - d.u_min) * i / 20,
                                     d.v_min + (d.v_max - d.v_min) * j / 20));
    }
  }
  const detail::PrincipalFrame design_frame = detail::principal_frame(samples);
  const double ratio = frame.spread_mm(0) / std::max(design_frame.spread_mm(0), 1e-9);
  if (ratio < 0.25 || ratio > 4.0) {
    std::ostringstream out;
    out.precision(4);
    out << "the scan is not this plate: it spans about " << 3.46 * frame.spread_mm(0)
        << " mm along its length, the design about " << 3.46 * design_frame.spread_mm(0) << " mm";
    return make_error(ErrorCode::InvalidInput, out.str());
  }
  return {};
}

// RobustLoss::Trim's reweighting step is on.
bool reweights(const RegistrationOptions& options) {
  return options.robust == RobustLoss::Trim && options.reweight_sigmas > 0;
}

// The chosen method's least-squares refinement of the aligner's scan from t. Under a reweighted
// trim: the trimmed fit, the gate set where it has settled, and the same refinement on the gated
// set from there (iterations counted together; a large scan's point-to-plane fit does both on
// one model of its interior).
Refinement refine_least_squares(Aligner& aligner, const Eigen::Isometry3d& t,
                                const RegistrationOptions& options) {
  const double gate_sigmas = reweights(options) ? options.reweight_sigmas : 0.0;
  const auto refine = [&](const Eigen::Isometry3d& from) {
    switch (options.method) {
      case RegistrationMethod::PointToPlane:
        return aligner.refine_point_to_plane(from, options.max_iterations, gate_sigmas);
      case RegistrationMethod::Paper:
        return aligner.refine_paper(from);
      case RegistrationMethod::Minimax:
        return aligner.refine_plane(from, options.max_iterations);
    }
    return Refinement{from, 0, false};
  };
  const Refinement fit = refine(t);
  if (gate_sigmas <= 0 || aligner.gated()) return fit;
  aligner.gate_from_trimmed(gate_sigmas);
  const Refinement gated_fit = refine(fit.pose);
  return {gated_fit.pose, fit.iterations + gated_fit.iterations, gated_fit.converged};
}

// The chosen method's refinement of the aligner's scan from t; leaves the aligner's footpoints
// at the pose returned. Minimax counts its Newton steps on top of the least-squares fit's
// iterations and keeps that fit's convergence.
Refinement refine_by_method(const FootpointSolver& design, std::span<const Vec3> scan,
                            Aligner& aligner, const Eigen::Isometry3d& t,
                            const RegistrationOptions& options) {
  Refinement fit = refine_least_squares(aligner, t, options);
  if (options.method != RegistrationMethod::Minimax) return fit;
  aligner.project(fit.pose);
  const std::vector<double> counted = detail::minimax_points(aligner, options);
  const Refinement minimax =
      scan.size() > detail::kCoarseToFineAbove
          ? detail::refine_minimax_active(design, scan, aligner, fit.pose, counted, options)
          : aligner.refine_minimax(fit.pose, counted);
  fit.pose = minimax.pose;
  fit.iterations += minimax.iterations;
  return fit;
}

// The result's account of the fit at the final pose t, where the aligner's footpoints are (they
// move into the result): side up, weights, deviation and the pose's own uncertainty.
void describe_fit(const BSplineSurface& design, Aligner& aligner, const Eigen::Isometry3d& t,
                  RegistrationResult& result) {
  result.design_from_scan = t;
  result.flipped = detail::is_flipped(design, t);
  result.weights = aligner.weights();
  result.footpoints = aligner.take_footpoints();
  std::size_t kept = 0;
  for (double w : result.weights) kept += w > 0 ? 1 : 0;
  result.inlier_fraction = static_cast<double>(kept) / static_cast<double>(result.weights.size());
  result.stats = deviation_stats(std::span<const Footpoint>(result.footpoints));
  if (const auto uncertainty = aligner.pose_uncertainty(result.weights)) {
    result.pose_sigma_mm = uncertainty->sigma_mm;
    result.pose_sigma_deg = uncertainty->sigma_deg;
    result.noise_sigma_mm = uncertainty->noise_sigma_mm;
    result.pose_covariance = uncertainty->covariance;
    result.covariance_centre = uncertainty->centre;
  }
}

}  // namespace

const char* to_string(RegistrationMethod method) {
  switch (method) {
    case RegistrationMethod::PointToPlane:
      return "point-to-plane";
    case RegistrationMethod::Paper:
      return "paper";
    case RegistrationMethod::Minimax:
      return "minimax";
  }
  return "point-to-plane";
}

const char* to_string(RobustLoss loss) {
  switch (loss) {
    case RobustLoss::None:
      return "none";
    case RobustLoss::Trim:
      return "trim";
    case RobustLoss::Huber:
      return "huber";
    case RobustLoss::Tukey:
      return "tukey";
  }
  return "none";
}

std::optional<RegistrationMethod> parse_registration_method(std::string_view text) {
  for (auto m :
       {RegistrationMethod::PointToPlane, RegistrationMethod::Paper, RegistrationMethod::Minimax}) {
    if (text == to_string(m)) return m;
  }
  return std::nullopt;
}

std::optional<RobustLoss> parse_robust_loss(std::string_view text) {
  for (auto l : {RobustLoss::None, RobustLoss::Trim, RobustLoss::Huber, RobustLoss::Tukey}) {
    if (text == to_string(l)) return l;
  }
  return std::nullopt;
}

Result<RegistrationResult> register_scan(const FootpointSolver& design, std::span<const Vec3> scan,
                                         const RegistrationOptions& options) {
  if (auto valid = check_options(options); !valid) return tl::unexpected(valid.error());
  if (auto finite = check_points(scan); !finite) return tl::unexpected(finite.error());
  if (auto plate = check_is_plate(design.surface(), scan); !plate) {
    return tl::unexpected(plate.error());
  }
  RegistrationResult result;
  result.method = options.method;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (options.design_from_scan_hint) {
    t = *options.design_from_scan_hint;
  } else {
    const detail::PoseSearch search = detail::search_pose(design, scan, options);
    t = search.design_from_scan;
    result.pose_candidate = search.candidate;
    if (search.margin) {
      result.basin_margin = search.margin->value;
      result.basin_margin_standard_errors = search.margin_standard_errors;
      result.ambiguous = search.margin->value < options.ambiguous_margin ||
                         search.margin_standard_errors < options.ambiguous_standard_errors;
    }
  }

  std::vector<Vec2> hints;
  std::optional<detail::HintCorrector> corrector;
  if (options.method != RegistrationMethod::Paper && scan.size() > detail::kCoarseToFineAbove) {
    corrector.emplace(design);
    std::tie(t, hints) = detail::refine_on_subsets(design, scan, options, t, *corrector);
  }

  Aligner aligner(design, scan, options);
  if (!hints.empty()) aligner.set_hints(std::move(hints));
  if (corrector) aligner.set_hint_corrector(&*corrector);
  // A small scan's refinement needs no last digit of its footpoints (see
  // kRefineFootpointTolerance_mm); the reported ones, at the final pose, are exact. (A large
  // scan's banded refinement projects its band exactly already.)
  const bool small = scan.size() <= detail::kCoarseToFineAbove;
  if (small) aligner.set_footpoint_tolerance(kRefineFootpointTolerance_mm);
  const Refinement fit = refine_by_method(design, scan, aligner, t, options);
  if (small) {
    aligner.set_footpoint_tolerance(0.0);
    if (!aligner.projected_at(fit.pose)) aligner.project(fit.pose);
  }
  result.iterations = fit.iterations;
  result.converged = fit.converged;
  describe_fit(design.surface(), aligner, fit.pose, result);
  return result;
}

}  // namespace hullform::geometry