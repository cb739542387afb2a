#include "hullform/geometry/surface_fit.hpp"

#include <algorithm>
#include <cmath>

#include "parameter_correction.hpp"
#include "parameterisation.hpp"

// The fit's parts live in the files named for them: the starting parameters
// (parameterisation.cpp), the smoothed least squares (smoothed_least_squares.cpp) and the
// parameter correction (parameter_correction.cpp). This file strings them together.

namespace hullform::geometry {
namespace {

using detail::base_surface_parameters;
using detail::best_fit_plane;
using detail::chordal_parameters;
using detail::correct;
using detail::Corrected;
using detail::Correction;
using detail::Direction;
using detail::fit_error;
using detail::fit_large_scan;
using detail::LeastSquares;
using detail::make_direction;
using detail::Parameters;
using detail::plane_parameters;
using detail::profiles_in_plane;
using detail::project_parameters;
using detail::Residual;
using detail::residual_of;
using detail::to_index;

// Scans up to twice this size (or twice kSubsetPerControlPoint points per control point) are
// corrected whole; larger ones on a subset of that size.
constexpr std::size_t kMinSubset = 20000;
constexpr std::size_t kSubsetPerControlPoint = 64;

// mm per unit of u and of v: the linear part of the map from parameters to points (least
// squares p ~ p0 + a u + b v gives |a|, |b|).
std::pair<double, double> parameter_scale(std::span<const Vec3> points,
                                          std::span<const Vec2> params) {
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d rhs = Eigen::Matrix3d::Zero();
  const Vec2 mean_uv = [&] {
    Vec2 m = Vec2::Zero();
    for (const Vec2& uv : params) m += uv;
    return Vec2(m / static_cast<double>(params.size()));
  }();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d basis(1.0, params[i].x() - mean_uv.x(), params[i].y() - mean_uv.y());
    normal.noalias() += basis * basis.transpose();
    rhs.noalias() += basis * points[i].transpose();
  }
  const Eigen::Matrix3d coefficients = normal.ldlt().solve(rhs);
  const double s_u = coefficients.row(1).norm();
  const double s_v = coefficients.row(2).norm();
  const double fallback = std::max({s_u, s_v, 1.0});
  return {std::isfinite(s_u) && s_u > 0 ? s_u : fallback,
          std::isfinite(s_v) && s_v > 0 ? s_v : fallback};
}

// The layout's problems as an error, or the two directions of the net.
Result<std::pair<Direction, Direction>> layout_of(const SurfaceFitOptions& o) {
  constexpr long long kMaxUnknowns = 250000;
  if (static_cast<long long>(o.ctrl_u) * o.ctrl_v > kMaxUnknowns) {
    return fit_error("control net ", o.ctrl_u, " x ", o.ctrl_v, " is larger than ", kMaxUnknowns,
                     " control points");
  }
  const bool sizes_ok = o.degree_u >= 1 && o.degree_u <= kMaxDegree && o.degree_v >= 1 &&
                        o.degree_v <= kMaxDegree && o.ctrl_u > o.degree_u && o.ctrl_v > o.degree_v;
  std::vector<double> ku = o.knots_u  ? *o.knots_u
                           : sizes_ok ? uniform_clamped_knots(o.degree_u, o.ctrl_u)
                                      : std::vector<double>{};
  std::vector<double> kv = o.knots_v  ? *o.knots_v
                           : sizes_ok ? uniform_clamped_knots(o.degree_v, o.ctrl_v)
                                      : std::vector<double>{};
  const std::size_t net =
      o.ctrl_u > 0 && o.ctrl_v > 0 ? to_index(o.ctrl_u) * to_index(o.ctrl_v) : 0;
  const auto problem = BSplineSurface::check_definition(
      o.degree_u, o.degree_v, ku, kv, o.ctrl_u, o.ctrl_v, std::vector<Vec3>(net, Vec3::Zero()), {});
  if (problem) return fit_error(*problem);
  return std::pair{make_direction(o.degree_u, o.ctrl_u, std::move(ku)),
                   make_direction(o.degree_v, o.ctrl_v, std::move(kv))};
}

}  // namespace

const char* to_string(Parameterization parameterization) {
  switch (parameterization) {
    case Parameterization::Automatic:
      return "automatic";
    case Parameterization::Chordal:
      return "chordal";
    case Parameterization::BaseSurface:
      return "base-surface";
  }
  return "automatic";
}

SurfaceFitOptions SurfaceFitOptions::like(const BSplineSurface& layout) {
  SurfaceFitOptions o;
  o.ctrl_u = layout.count_u();
  o.ctrl_v = layout.count_v();
  o.degree_u = layout.degree_u();
  o.degree_v = layout.degree_v();
  o.knots_u = layout.knots_u();
  o.knots_v = layout.knots_v();
  return o;
}

std::optional<std::vector<std::size_t>> find_profiles(std::span<const Vec3> points) {
  for (const Vec3& p : points) {
    if (!p.allFinite()) return std::nullopt;
  }
  if (points.size() < 12) return std::nullopt;
  const auto frame = best_fit_plane(points);
  if (!frame) return std::nullopt;
  return profiles_in_plane(points, *frame);
}

Result<SurfaceFitResult> fit_surface(std::span<const Vec3> points,
                                     const SurfaceFitOptions& options) {
  auto layout = layout_of(options);
  if (!layout) return tl::unexpected(layout.error());
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) return fit_error("point ", i, " is not finite");
  }
  const std::size_t unknowns = to_index(options.ctrl_u) * to_index(options.ctrl_v);
  if (points.size() < unknowns) {
    return fit_error(points.size(), " points cannot determine a ", options.ctrl_u, " x ",
                     options.ctrl_v, " control net (need at least ", unknowns, ")");
  }
  if (!(options.smoothing >= 0) || !std::isfinite(options.smoothing)) {
    return fit_error("smoothing ", options.smoothing, " is not a weight >= 0");
  }
  if (!(options.fairing >= 0) || !std::isfinite(options.fairing)) {
    return fit_error("fairing ", options.fairing, " is not a weight >= 0");
  }
  if (!(options.correction_tolerance >= 0)) {
    return fit_error("correction_tolerance ", options.correction_tolerance, " is not >= 0");
  }
  if (options.max_corrections < 1) {
    return fit_error("max_corrections ", options.max_corrections, " allows no fit");
  }
  const auto frame = best_fit_plane(points);
  if (!frame) return fit_error(frame.error().message);

  LeastSquares least_squares(std::move(layout->first), std::move(layout->second));
  const ParamDomain domain = least_squares.domain();

  Parameters params;
  std::optional<std::vector<std::size_t>> profiles;
  if (options.parameterization != Parameterization::BaseSurface) {
    profiles = profiles_in_plane(points, *frame);
  }
  if (options.parameterization == Parameterization::Chordal && !profiles) {
    return fit_error(
        "chordal parameterisation needs the points as profiles (rows of a scan in "
        "order); these are not (use automatic or base-surface)");
  }
  if (profiles) {
    params = chordal_parameters(points, *profiles, *frame, domain);
  } else if (options.base_surface != nullptr) {
    params = base_surface_parameters(points, *options.base_surface, domain, options.threads);
  } else {
    params = plane_parameters(points, *frame, domain, options.threads);
  }
  const auto [s_u, s_v] = parameter_scale(points, params.uv);
  least_squares.set_scale(s_u, s_v);

  Correction correction;
  correction.least_squares = &least_squares;
  correction.smoothing = options.smoothing;
  correction.fairing = options.fairing;
  correction.area_mm2 = s_u * s_v * (domain.u_max - domain.u_min) * (domain.v_max - domain.v_min);
  correction.tolerance = options.correction_tolerance;
  correction.max_fits = options.max_corrections;
  correction.newton_shortcut = options.newton_shortcut;
  correction.threads = options.threads;
  correction.mm_per_unit = Vec2(s_u, s_v);
  correction.plane_normal = frame->normal;
  correction.reparameterise = profiles || options.base_surface == nullptr;

  // Scans larger than twice the subset: see fit_large_scan.
  const std::size_t subset_size =
      std::max<std::size_t>(kMinSubset, kSubsetPerControlPoint * least_squares.unknowns());
  std::optional<Corrected> corrected;
  std::vector<double> distance_mm;
  if (points.size() <= 2 * subset_size) {
    auto whole = correct(correction, points, params);
    if (!whole) return tl::unexpected(whole.error());
    corrected = std::move(*whole);
    // The reported residual: exact footpoints on the final surface, every point free.
    params.pins.clear();
    distance_mm = project_parameters(corrected->surface, points, params, options.threads, 0.0);
  } else {
    auto large = fit_large_scan(correction, points, params, subset_size);
    if (!large) return tl::unexpected(large.error());
    corrected = std::move(large->first);
    distance_mm = std::move(large->second);
  }
  const Residual residual = residual_of(distance_mm);
  return SurfaceFitResult{corrected->surface,
                          residual.max_mm,
                          std::sqrt(residual.sum_sq_mm2 / static_cast<double>(points.size())),
                          corrected->fits,
                          profiles ? Parameterization::Chordal : Parameterization::BaseSurface,
                          profiles ? profiles->size() : 0,
                          std::move(params.uv)};
}

}  // namespace hullform::geometry