#include "hullform/cycle/acceptance.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "hullform/geometry/deviation.hpp"

namespace hullform::cycle {
namespace {

using geometry::Vec3;

// The shape's deviation at the footpoints of points placed in the design frame.
ShapeFigures shape_figures(std::span<const geometry::Footpoint> footpoints,
                           std::span<const Vec3> in_design, std::span<const std::uint8_t> outlier) {
  ShapeFigures figures;
  double sum_squares = 0;
  for (std::size_t i = 0; i < in_design.size(); ++i) {
    if (outlier[i]) continue;
    const double deviation = geometry::shape_deviation_mm(footpoints[i], in_design[i]);
    figures.max_mm = std::max(figures.max_mm, deviation);
    sum_squares += deviation * deviation;
    ++figures.points;
  }
  if (figures.points > 0)
    figures.rms_mm = std::sqrt(sum_squares / static_cast<double>(figures.points));
  return figures;
}

std::vector<Vec3> placed(std::span<const Vec3> scan, const Eigen::Isometry3d& design_from_scan) {
  std::vector<Vec3> in_design;
  in_design.reserve(scan.size());
  for (const Vec3& p : scan) in_design.push_back(design_from_scan * p);
  return in_design;
}

// The placement `share` of the way from `from` to `to` (a rotation about one axis and a
// translation, each by that share).
Eigen::Isometry3d between(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to,
                          double share) {
  const Eigen::Isometry3d step = to * from.inverse();
  const Eigen::AngleAxisd rotation(step.linear());
  Eigen::Isometry3d partial = Eigen::Isometry3d::Identity();
  partial.linear() =
      Eigen::AngleAxisd(share * rotation.angle(), rotation.axis()).toRotationMatrix();
  partial.translation() = share * step.translation();
  return partial * from;
}

// The minimax placement and, if its RMS is over, placements between it and least squares.
Result<Acceptance> try_minimax(const geometry::FootpointSolver& design, std::span<const Vec3> scan,
                               const geometry::RegistrationResult& least_squares,
                               std::span<const std::uint8_t> outlier, const Tolerance& tolerance,
                               Acceptance out, int threads) {
  geometry::RegistrationOptions options;
  options.method = geometry::RegistrationMethod::Minimax;
  options.design_from_scan_hint = least_squares.design_from_scan;
  options.threads = threads;
  const auto minimax = geometry::register_scan(design, scan, options);
  if (!minimax) return tl::unexpected(minimax.error());
  out.minimax = figures_at(design, scan, minimax->design_from_scan, outlier, threads);
  if (within(*out.minimax, tolerance)) {
    out.accepted = out.minimax;
    out.at = AcceptedAt::Minimax;
    return out;
  }
  const ShapeFigures& a = out.least_squares;
  const ShapeFigures& b = *out.minimax;
  if (!(b.max_mm < a.max_mm && b.rms_mm > a.rms_mm)) return out;
  const double first = (a.max_mm - tolerance.max_mm) / (a.max_mm - b.max_mm);
  const double last = (tolerance.rms_mm - a.rms_mm) / (b.rms_mm - a.rms_mm);
  for (double share : {0.5 * (first + last), first, last}) {
    if (!(share > 0.0 && share < 1.0)) continue;
    const ShapeFigures there = figures_at(
        design, scan, between(least_squares.design_from_scan, minimax->design_from_scan, share),
        outlier, threads);
    if (within(there, tolerance)) {
      out.accepted = there;
      out.at = AcceptedAt::Between;
      return out;
    }
  }
  return out;
}

}  // namespace

const char* to_string(AcceptedAt at) {
  switch (at) {
    case AcceptedAt::None:
      return "";
    case AcceptedAt::LeastSquares:
      return "least squares";
    case AcceptedAt::Minimax:
      return "minimax";
    case AcceptedAt::Between:
      return "between";
  }
  return "";
}

ShapeFigures figures_at(const geometry::FootpointSolver& design, std::span<const Vec3> scan,
                        const Eigen::Isometry3d& design_from_scan,
                        std::span<const std::uint8_t> outlier, int threads) {
  const std::vector<Vec3> in_design = placed(scan, design_from_scan);
  return shape_figures(design.project_all(in_design, threads), in_design, outlier);
}

Result<Acceptance> accept_by_placement(const geometry::FootpointSolver& design,
                                       std::span<const Vec3> scan,
                                       const geometry::RegistrationResult& registration,
                                       std::span<const std::uint8_t> outlier,
                                       const Tolerance& tolerance, int threads) {
  if (outlier.size() != scan.size() || registration.footpoints.size() != scan.size()) {
    return make_error(ErrorCode::InvalidInput,
                      "acceptance: " + std::to_string(scan.size()) + " scan points, " +
                          std::to_string(outlier.size()) + " outlier flags and " +
                          std::to_string(registration.footpoints.size()) +
                          " footpoints: one of each per point");
  }
  Acceptance out;
  out.least_squares =
      shape_figures(registration.footpoints, placed(scan, registration.design_from_scan), outlier);
  if (within(out.least_squares, tolerance)) {
    out.accepted = out.least_squares;
    out.at = AcceptedAt::LeastSquares;
    return out;
  }
  // A plate that can be placed within tolerance is done, not heated again.
  if (out.least_squares.rms_mm <= tolerance.rms_mm &&
      out.least_squares.max_mm <= kMinimaxReach * tolerance.max_mm) {
    return try_minimax(design, scan, registration, outlier, tolerance, std::move(out), threads);
  }
  return out;
}

}  // namespace hullform::cycle
