#include "parameter_correction.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include "hullform/geometry/footpoint.hpp"
#include "parallel.hpp"

namespace hullform::geometry::detail {
namespace {

// The smallest weight of the tangential residual (see correct()): Gauss-Newton but for a
// trace that keeps the system definite where the distances alone do not fix the net.
constexpr double kMinMu = 1e-9;
// mu after a fit that lowered the distances (times mu) and after one that did not.
constexpr double kMuDown = 0.25;
constexpr double kMuUp = 6;
// The fairing may raise the RMS residual above the noise the settled fit without it shows by
// this factor at most; above it the plate has shape the prior takes away, and the fairing is
// cut by kFairingCut, as often as the fits allow (none at last).
constexpr double kMaxFairedRise = 1.05;
constexpr double kFairingCut = 0.25;
// An RMS residual below this is exact data fitted to rounding (mm, on plates of metres).
constexpr double kExactMm = 1e-9;

// The footpoint of p on the boundary curve of `solver`'s surface where `pin` holds u or v (or
// the corner, when it holds both): Newton along the free parameter from `uv`.
Footpoint held_footpoint(const FootpointSolver& solver, const ParamDomain& d, const Vec3& p,
                         Vec2 uv, std::uint8_t pin) {
  if (pin & kUMin) uv.x() = d.u_min;
  if (pin & kUMax) uv.x() = d.u_max;
  if (pin & kVMin) uv.y() = d.v_min;
  if (pin & kVMax) uv.y() = d.v_max;
  const bool free_u = (pin & (kUMin | kUMax)) == 0;
  const bool free_v = (pin & (kVMin | kVMax)) == 0;
  const double lo = free_u ? d.u_min : d.v_min;
  const double hi = free_u ? d.u_max : d.v_max;
  double& t = free_u ? uv.x() : uv.y();
  SurfaceDerivatives s = solver.derivatives(uv.x(), uv.y());
  if (free_u || free_v) {
    for (int iteration = 0; iteration < 30; ++iteration) {
      const Vec3 r = s.point - p;
      const Vec3& tangent = free_u ? s.du : s.dv;
      const Vec3& curvature = free_u ? s.duu : s.dvv;
      const double gradient = r.dot(tangent);
      double hessian = tangent.squaredNorm() + r.dot(curvature);
      if (!(hessian > 0)) hessian = tangent.squaredNorm();
      if (!(hessian > 0)) break;
      double step = -gradient / hessian;
      const double f = r.squaredNorm();
      bool accepted = false;
      for (int halving = 0; halving < 30 && !accepted; ++halving, step *= 0.5) {
        const double trial = std::clamp(t + step, lo, hi);
        if (trial == t) break;
        const SurfaceDerivatives ts =
            solver.derivatives(free_u ? trial : uv.x(), free_u ? uv.y() : trial);
        if ((ts.point - p).squaredNorm() <= f) {
          accepted = true;
          const double moved_mm = std::abs(trial - t) * tangent.norm();
          t = trial;
          s = ts;
          if (moved_mm < 1e-9) iteration = 30;
        }
      }
      if (!accepted) break;
    }
  }
  Footpoint fp;
  fp.u = uv.x();
  fp.v = uv.y();
  fp.point = s.point;
  fp.distance_mm = (s.point - p).norm();
  return fp;
}

// Newton's step for the footpoint of p on the surface from (u, v), where S and its
// derivatives there are `d`, when it is a safe shortcut for the search: the step (a, b) lands
// within about 1.5 |Q| of the footpoint, Q = S_uu a^2 + 2 S_uv a b + S_vv b^2 the second-order
// term of S along it (Newton's error is quadratic in the step); on fits of noisy scans of the
// sample plate the error reached 8 |Q| (third derivatives), hence the margin. Nothing when
// that bound exceeds kStepToleranceMm, the Hessian is not positive or the step would leave
// the domain (the search holds parameters on the edges). It is the first step the search
// (FootpointSolver) takes from there too: where the search stops after it, the two agree to
// the last bit, and the shortcut saves the evaluation that tells the search to stop.
std::optional<Vec2> safe_newton_step(const SurfaceDerivatives& d, const Vec3& p, const Vec2& uv,
                                     const ParamDomain& domain) {
  constexpr double kErrorPerQ = 8.0;
  const Vec3 r = d.point - p;
  const double gu = r.dot(d.du);
  const double gv = r.dot(d.dv);
  const double huu = d.du.squaredNorm() + r.dot(d.duu);
  const double huv = d.du.dot(d.dv) + r.dot(d.duv);
  const double hvv = d.dv.squaredNorm() + r.dot(d.dvv);
  const double det = huu * hvv - huv * huv;
  if (!(huu > 0 && det > 0)) return std::nullopt;
  const double a = (-gu * hvv + gv * huv) / det;
  const double b = (gu * huv - gv * huu) / det;
  const Vec2 next(uv.x() + a, uv.y() + b);
  if (!(next.x() >= domain.u_min && next.x() <= domain.u_max && next.y() >= domain.v_min &&
        next.y() <= domain.v_max)) {
    return std::nullopt;
  }
  const Vec3 q = d.duu * (a * a) + d.duv * (2 * a * b) + d.dvv * (b * b);
  if (!(kErrorPerQ * q.norm() <= kStepToleranceMm)) return std::nullopt;
  return next;
}

// The correction step of the points that `done` does not mark (all free) onto `surface`:
// their parameters become their footpoints there, to kStepToleranceMm, as project_parameters()
// gives them, but where one Newton step from the current parameters is enough (safe_newton_step, if
// `newton_shortcut`) it costs one evaluation of the surface instead of the search's two.
void correct_rest(const BSplineSurface& surface, std::span<const Vec3> points, Parameters& params,
                  std::span<const std::uint8_t> done, bool newton_shortcut, int threads) {
  const FootpointSolver solver(surface);
  const ParamDomain domain = surface.domain();
  parallel_for_chunks(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      if (done[i] != 0) continue;
      Vec2& uv = params.uv[i];
      uv = Vec2(std::clamp(uv.x(), domain.u_min, domain.u_max),
                std::clamp(uv.y(), domain.v_min, domain.v_max));
      const auto step = newton_shortcut ? safe_newton_step(solver.derivatives(uv.x(), uv.y()),
                                                           points[i], uv, domain)
                                        : std::nullopt;
      if (step) {
        uv = *step;
      } else {
        const Footpoint fp = solver.project(points[i], uv, kStepToleranceMm);
        uv = Vec2(fp.u, fp.v);
      }
    }
  });
}

// About `count` of the n points, marked 1: those whose index hashes below the share count / n
// (Fibonacci hashing: a fixed, evenly spread subset that no row length of an organised scan
// can alias with), and every point that is held on the outline.
std::vector<std::uint8_t> spread_subset(const Parameters& params, std::size_t count) {
  const std::size_t n = params.uv.size();
  std::vector<std::uint8_t> chosen(n, 0);
  const double share = static_cast<double>(count) / static_cast<double>(n);
  const auto threshold = static_cast<std::uint64_t>(share * 18446744073709551615.0);
  for (std::size_t i = 0; i < n; ++i) {
    if (static_cast<std::uint64_t>(i) * 11400714819323198485ULL < threshold ||
        params.pin(i) != kFree) {
      chosen[i] = 1;
    }
  }
  return chosen;
}

// Each point's place when the points are grouped by the Bezier span their parameters fall in
// (spans in row-major order, points in input order within a span): a pass over the points in
// that order finds each span's data in cache and its span searches predicted, where a
// scattered scan would jump across the surface from one point to the next.
std::vector<std::size_t> span_positions(const LeastSquares& least_squares, std::span<const Vec2> uv,
                                        int threads) {
  std::vector<std::size_t> position(uv.size());
  parallel_for_chunks(uv.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) position[i] = least_squares.cell_at(uv[i]);
  });
  std::vector<std::size_t> next(least_squares.cells() + 1, 0);
  for (const std::size_t cell : position) ++next[cell + 1];
  for (std::size_t c = 1; c < next.size(); ++c) next[c] += next[c - 1];
  for (std::size_t& at : position) at = next[at]++;
  return position;
}

// Corrections of a large scan on the points `in_subset` marks (see spread_subset: as many as
// fix the net many times over, every held point among them), then one fit of all points. The
// subset's fit is within its noise of the full one, so the footpoints on it are as good
// parameters for the full fit as the full fit's own (a footpoint moves with the surface's
// slope change, second order in that noise). Leaves `params` at those footpoints (not on the
// returned surface).
Result<Corrected> correct_on_subset(const Correction& c, std::span<const Vec3> points,
                                    Parameters& params, std::span<const std::uint8_t> in_subset) {
  std::vector<std::size_t> subset;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (in_subset[i] != 0) subset.push_back(i);
  }
  std::vector<Vec3> subset_points;
  Parameters subset_params;
  subset_points.reserve(subset.size());
  subset_params.uv.reserve(subset.size());
  for (const std::size_t i : subset) {
    subset_points.push_back(points[i]);
    subset_params.uv.push_back(params.uv[i]);
    if (!params.pins.empty()) subset_params.pins.push_back(params.pins[i]);
  }
  auto coarse = correct(c, subset_points, subset_params);
  if (!coarse) return coarse;
  // The subset is at its footpoints on the coarse fit already, and holds every held point.
  for (std::size_t k = 0; k < subset.size(); ++k) params.uv[subset[k]] = subset_params.uv[k];
  correct_rest(coarse->surface, points, params, in_subset, c.newton_shortcut, c.threads);
  const double fairing_mm4 = c.fairing * coarse->noise_variance_mm2 * c.area_mm2;
  auto surface = c.least_squares->fit(points, params.uv, c.smoothing, fairing_mm4, c.threads);
  if (!surface) return tl::unexpected(surface.error());
  return Corrected{std::move(*surface), {}, coarse->noise_variance_mm2, coarse->fits + 1};
}

// The weight of each point's residual in a correction fit at `mu` (see correct()): along the
// normal at its footpoint on `surface` 1, along the surface mu. A point held on an edge is
// weighed mu along that edge only (its residual is across it), one held in a corner fully. A
// free point whose footpoint is on an edge lies beyond it by the part of its residual across
// the edge, in the tangent plane: that part asks the surface to reach further, and is weighed
// by its share of the residual squared (all of it for a point well beyond; none for one at
// the edge, which an edge moving outwards would leave inside).
std::vector<Eigen::Matrix3d> residual_weights(const BSplineSurface& surface,
                                              std::span<const Vec3> points,
                                              const Parameters& params, double mu, int threads) {
  const FootpointSolver solver(surface);
  const ParamDomain d = surface.domain();
  std::vector<Eigen::Matrix3d> weights(params.uv.size());
  const Eigen::Matrix3d identity = Eigen::Matrix3d::Identity();
  parallel_for_chunks(params.uv.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const Vec2& uv = params.uv[i];
      const std::uint8_t pin = params.pin(i);
      const bool held_u = (pin & (kUMin | kUMax)) != 0;
      const bool held_v = (pin & (kVMin | kVMax)) != 0;
      Eigen::Matrix3d& w = weights[i];
      w.setIdentity();
      if (held_u && held_v) continue;
      const SurfaceDerivatives sd = solver.derivatives(uv.x(), uv.y());
      const Vec3 normal = sd.du.cross(sd.dv);
      if (!(normal.norm() > 0)) continue;
      const Vec3 n = normal.normalized();
      if (held_u || held_v) {
        const Vec3 t = (held_u ? sd.dv : sd.du).normalized();
        w -= (1 - mu) * t * t.transpose();
        continue;
      }
      w = mu * identity + (1 - mu) * n * n.transpose();
      const Vec3 r = points[i] - sd.point;
      const double r2 = r.squaredNorm();
      const bool on_u = uv.x() <= d.u_min || uv.x() >= d.u_max;
      const bool on_v = uv.y() <= d.v_min || uv.y() >= d.v_max;
      if (!(r2 > 0) || (!on_u && !on_v)) continue;
      const Vec3 across = r - r.dot(n) * n;  // in the tangent plane, away from the edge
      w += (1 - mu) * across * across.transpose() / r2;
    }
  });
  return weights;
}

// The energies' weight at `mu`: full on the plate's height (along its plane's normal), mu in
// the plane, as the data are weighed (the energy would otherwise slide the net along the
// plate where the data hardly hold it).
Eigen::Matrix3d energy_weight(const Vec3& plane_normal, double mu) {
  const Vec3 n = plane_normal.normalized();
  return mu * Eigen::Matrix3d::Identity() + (1 - mu) * n * n.transpose();
}

// The largest distance a point's parameters moved from `from` to `to`, in mm along the plate.
double largest_move_mm(std::span<const Vec2> from, std::span<const Vec2> to,
                       const Vec2& mm_per_unit) {
  double largest = 0;
  for (std::size_t i = 0; i < from.size(); ++i) {
    largest = std::max(largest, (to[i] - from[i]).cwiseAbs().cwiseProduct(mm_per_unit).maxCoeff());
  }
  return largest;
}

}  // namespace

std::vector<double> project_parameters(const BSplineSurface& surface, std::span<const Vec3> points,
                                       Parameters& params, int threads, double step_tolerance_mm) {
  const FootpointSolver solver(surface);
  const ParamDomain domain = surface.domain();
  std::vector<double> distance_mm(points.size());
  parallel_for_chunks(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const std::uint8_t pin = params.pin(i);
      const Footpoint fp = pin == kFree
                               ? solver.project(points[i], params.uv[i], step_tolerance_mm)
                               : held_footpoint(solver, domain, points[i], params.uv[i], pin);
      params.uv[i] = Vec2(fp.u, fp.v);
      distance_mm[i] = fp.distance_mm;
    }
  });
  return distance_mm;
}

Residual residual_of(const std::vector<double>& distance_mm) {
  Residual r;
  for (const double d : distance_mm) {
    r.sum_sq_mm2 += d * d;
    r.max_mm = std::max(r.max_mm, d);
  }
  return r;
}

Result<Corrected> correct(const Correction& c, std::span<const Vec3> points, Parameters& params) {
  const double unknowns = static_cast<double>(c.least_squares->unknowns());
  const double dof = std::max(1.0, static_cast<double>(points.size()) - unknowns);
  const double n = static_cast<double>(points.size());
  const std::size_t net = c.least_squares->unknowns();
  const bool weighted = c.reparameterise && net <= kMaxWeightedUnknowns &&
                        points.size() >= kMinPointsPerUnknown * net;
  auto first = c.least_squares->fit(points, params.uv, c.smoothing, 0.0, c.threads);
  if (!first) return tl::unexpected(first.error());
  Residual residual =
      residual_of(project_parameters(*first, points, params, c.threads, kStepToleranceMm));
  Corrected last{std::move(*first), residual, residual.sum_sq_mm2 / dof, 1};
  double mu = 1;
  // Fits since the fairing came in (0: not yet; it waits for the corrections to settle, so
  // that sigma is the noise, not the parameters' error). Parameters that may not be reparameterised
  // are the base surface's own footpoints, within the noise of the truth's: the first fit's
  // residuals are the noise, and the fairing comes in at once, its sigma from the fit before (-1:
  // no waiting, no cut).
  int faired = c.fairing > 0 && c.reparameterise ? 0 : -1;
  double fairing_mm4 = 0;
  std::optional<Corrected> unfaired;  // the settled fit without it, and its parameters
  Parameters unfaired_params;
  // Whether a faired fit's mean squared residual exceeds the noise the unfaired fit shows
  // (sigma^2 over its degrees of freedom: on a sparse scan the unfaired fit takes some of the
  // noise with it, which the fairing rightly gives back) by more than kMaxFairedRise.
  const auto over_noise = [&](const Corrected& faired_fit) {
    return faired_fit.residual.sum_sq_mm2 / n >
           kMaxFairedRise * kMaxFairedRise * unfaired->noise_variance_mm2;
  };
  for (int fit = 2; fit <= c.max_fits; ++fit) {
    if (!(std::sqrt(last.residual.sum_sq_mm2 / n) > kExactMm)) break;
    if (!c.reparameterise) fairing_mm4 = c.fairing * last.noise_variance_mm2 * c.area_mm2;
    if (weighted) mu = std::min(1.0, std::max(kMinMu, kMuDown * mu));
    Parameters trial = params;
    auto surface =
        mu < 1 ? c.least_squares->fit_weighted(
                     points, trial.uv, residual_weights(last.surface, points, trial, mu, c.threads),
                     energy_weight(c.plane_normal, mu), c.smoothing, fairing_mm4)
               : c.least_squares->fit(points, trial.uv, c.smoothing, fairing_mm4, c.threads);
    if (!surface && mu == 1) return tl::unexpected(surface.error());
    if (surface) {
      // Footpoints to well below the residual: near exact data, 1e-5 mm would be all that is left.
      const double tolerance_mm =
          std::min(kStepToleranceMm, 1e-3 * std::sqrt(last.residual.sum_sq_mm2 / n));
      residual = residual_of(project_parameters(*surface, points, trial, c.threads, tolerance_mm));
    }
    const bool first_faired = faired == 1;
    if (!surface ||
        (mu < 1 && !first_faired && !(residual.sum_sq_mm2 < last.residual.sum_sq_mm2))) {
      mu *= kMuUp / kMuDown;  // undone; the next fit is at kMuUp mu
      last.fits = fit;
      continue;
    }
    const double moved_mm = largest_move_mm(params.uv, trial.uv, c.mm_per_unit);
    const double noise_variance = residual.sum_sq_mm2 / dof;
    const bool settled =
        !first_faired && ((fit > 2 && last.residual.sum_sq_mm2 - residual.sum_sq_mm2 <
                                          c.tolerance * noise_variance * unknowns) ||
                          (mu < 1e-3 && moved_mm < kStillMm));
    params = std::move(trial);
    last = Corrected{std::move(*surface), residual, noise_variance, fit};
    if (faired > 0) ++faired;
    if (!settled) continue;
    if (faired == 0) {
      // Settled without the fairing: now with it, at this sigma.
      unfaired.emplace(last);
      unfaired_params = params;
      fairing_mm4 = c.fairing * last.noise_variance_mm2 * c.area_mm2;
    } else if (faired < 0 || !over_noise(last)) {
      break;
    } else {
      // The prior costs the data more than noise would: it holds shape the plate has. Less of
      // it, from the unfaired fit again.
      fairing_mm4 *= kFairingCut;
      const int fits = last.fits;
      last = *unfaired;
      last.fits = fits;
      params = unfaired_params;
    }
    faired = 1;
    mu = 1;
  }
  if (faired > 0 && over_noise(last)) {
    const int fits = last.fits;
    last = *unfaired;
    last.fits = fits;
    params = std::move(unfaired_params);
  }
  return last;
}

Result<std::pair<Corrected, std::vector<double>>> fit_large_scan(const Correction& c,
                                                                 std::span<const Vec3> points,
                                                                 Parameters& params,
                                                                 std::size_t subset_size) {
  const std::vector<std::uint8_t> chosen = spread_subset(params, subset_size);
  const std::vector<std::size_t> position = span_positions(*c.least_squares, params.uv, c.threads);
  // Gathered by scattering: the reads go in order, the writes of each span advance in step.
  std::vector<Vec3> sorted_points(points.size());
  Parameters sorted;
  sorted.uv.resize(points.size());
  std::vector<std::uint8_t> sorted_chosen(points.size());
  if (!params.pins.empty()) sorted.pins.resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    sorted_points[position[i]] = points[i];
    sorted.uv[position[i]] = params.uv[i];
    sorted_chosen[position[i]] = chosen[i];
    if (!params.pins.empty()) sorted.pins[position[i]] = params.pins[i];
  }
  auto corrected = correct_on_subset(c, sorted_points, sorted, sorted_chosen);
  if (!corrected) return tl::unexpected(corrected.error());
  sorted.pins.clear();
  const std::vector<double> sorted_distance_mm =
      project_parameters(corrected->surface, sorted_points, sorted, c.threads, 0.0);
  std::vector<double> distance_mm(points.size());
  params.pins.clear();
  parallel_for_chunks(points.size(), c.threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      distance_mm[i] = sorted_distance_mm[position[i]];
      params.uv[i] = sorted.uv[position[i]];
    }
  });
  return std::pair{std::move(*corrected), std::move(distance_mm)};
}

}  // namespace hullform::geometry::detail
