#include "hullform/geometry/footpoint.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <thread>

#include "bezier_patches.hpp"
#include "hullform/core/expects.hpp"
#include "parallel.hpp"
#include "point_index.hpp"

namespace hullform::geometry {
namespace {

// Parameters of seed samples along one direction: every span split into `per_span` steps.
std::vector<double> seed_parameters(const std::vector<double>& breakpoints, int per_span,
                                    int min_total) {
  const int spans = static_cast<int>(breakpoints.size()) - 1;
  per_span = std::max(per_span, (min_total + spans - 1) / spans);
  std::vector<double> out;
  for (int s = 0; s < spans; ++s) {
    const double a = breakpoints[static_cast<std::size_t>(s)];
    const double b = breakpoints[static_cast<std::size_t>(s + 1)];
    for (int k = 0; k < per_span; ++k) out.push_back(a + (b - a) * k / per_span);
  }
  out.push_back(breakpoints.back());
  return out;
}

double max_gap(const std::vector<double>& values) {
  double gap = 0;
  for (std::size_t i = 1; i < values.size(); ++i) gap = std::max(gap, values[i] - values[i - 1]);
  return gap;
}

// The Newton step for f = |S - p|^2 / 2 in the parameters that are free (not held at a bound),
// with r = S - p and gradient (gu, gv). Where the Hessian is not positive (p beyond a centre
// of curvature) it is the Gauss-Newton step instead, which always descends.
Vec2 newton_step(const SurfaceDerivatives& d, const Vec3& r, double gu, double gv, bool hold_u,
                 bool hold_v) {
  const double e = d.du.squaredNorm();
  const double fm = d.du.dot(d.dv);
  const double g = d.dv.squaredNorm();
  double huu = e + r.dot(d.duu);
  double huv = fm + r.dot(d.duv);
  double hvv = g + r.dot(d.dvv);
  Vec2 step = Vec2::Zero();
  if (!hold_u && !hold_v) {
    double det = huu * hvv - huv * huv;
    if (!(huu > 0 && det > 0)) {  // indefinite: Gauss-Newton, slightly damped
      const double damping = 1e-12 * (e + g) + 1e-300;
      huu = e + damping;
      huv = fm;
      hvv = g + damping;
      det = huu * hvv - huv * huv;
    }
    if (det > 0) step = Vec2((-gu * hvv + gv * huv) / det, (gu * huv - gv * huu) / det);
  } else if (!hold_u) {
    const double h = huu > 0 ? huu : e;
    if (h > 0) step.x() = -gu / h;
  } else if (!hold_v) {
    const double h = hvv > 0 ? hvv : g;
    if (h > 0) step.y() = -gv / h;
  }
  return step;
}

}  // namespace

const char* to_string(FootpointRegion region) {
  switch (region) {
    case FootpointRegion::Interior:
      return "interior";
    case FootpointRegion::Edge:
      return "edge";
    case FootpointRegion::Corner:
      return "corner";
  }
  return "interior";
}

struct FootpointSolver::Impl {
  Impl(BSplineSurface s, FootpointOptions o)
      : surface(std::move(s)), options(o), patches(surface), domain(surface.domain()) {
    seed_u = seed_parameters(surface.breakpoints_u(), options.samples_per_span,
                             options.min_samples_per_direction);
    seed_v = seed_parameters(surface.breakpoints_v(), options.samples_per_span,
                             options.min_samples_per_direction);
    const Box3 box = build_seeds();
    seed_reach_mm = measure_seed_reach();
    seed_step_u = max_gap(seed_u);
    seed_step_v = max_gap(seed_v);
    // Steps below this many mm are rounding noise for a surface of this size.
    const double diagonal_mm = std::max(1.0, box.size().norm());
    step_tolerance_mm = 1e-13 * diagonal_mm;
    find_collapsed_edges(1e-12 * diagonal_mm);
    tree = std::make_unique<PointTree>(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  }

  // Seed samples on the parameter grid seed_u x seed_v, with their derivatives; returns
  // their bounding box.
  Box3 build_seeds() {
    Box3 box;
    for (double u : seed_u) {
      for (double v : seed_v) {
        seeds.push_back(patches.derivatives(u, v));
        cloud.points.push_back(seeds.back().point);
        seeds_uv.emplace_back(u, v);
        box.extend(cloud.points.back());
      }
    }
    return box;
  }

  // The farthest a surface point can be from its nearest seed: half a grid cell's diagonal,
  // with a margin for the bulge of the surface between samples.
  [[nodiscard]] double measure_seed_reach() const {
    const std::size_t nv = seed_v.size();
    double longest_diagonal_mm = 0;
    for (std::size_t i = 0; i + 1 < seed_u.size(); ++i) {
      for (std::size_t j = 0; j + 1 < nv; ++j) {
        const auto& at = cloud.points;
        longest_diagonal_mm =
            std::max({longest_diagonal_mm, (at[i * nv + j] - at[(i + 1) * nv + j + 1]).norm(),
                      (at[i * nv + j + 1] - at[(i + 1) * nv + j]).norm()});
      }
    }
    return 0.75 * longest_diagonal_mm;
  }

  // Marks boundary rows (columns) of the net whose control points are all one point.
  void find_collapsed_edges(double tolerance_mm) {
    const auto row_collapsed = [&](bool u_row, int index) {
      const int count = u_row ? surface.count_v() : surface.count_u();
      const auto at = [&](int k) {
        return u_row ? surface.control_point(index, k) : surface.control_point(k, index);
      };
      for (int k = 1; k < count; ++k) {
        if ((at(k) - at(0)).norm() > tolerance_mm) return false;
      }
      return true;
    };
    collapsed = {row_collapsed(true, 0), row_collapsed(true, surface.count_u() - 1),
                 row_collapsed(false, 0), row_collapsed(false, surface.count_v() - 1)};
    collapsed_any = collapsed[0] || collapsed[1] || collapsed[2] || collapsed[3];
  }

  // The cold answer: Newton from the nearest seed sample, and from any of the next-nearest
  // seeds that lie in another part of the domain (another valley of the distance function,
  // as on a strongly curved hull); the nearest of those footpoints wins.
  [[nodiscard]] Footpoint cold(const Vec3& p) const {
    constexpr std::size_t kSeeds = 4;
    std::array<std::uint32_t, kSeeds> index{};
    std::array<double, kSeeds> distance2{};
    nanoflann::KNNResultSet<double, std::uint32_t> result(kSeeds);
    result.init(index.data(), distance2.data());
    tree->findNeighbors(result, p.data(), nanoflann::SearchParams(32, 0.0F, true));
    const std::size_t found = result.size();
    Footpoint best = solve(p, seeds_uv[index[0]], seeds[index[0]]);
    for (std::size_t k = 1; k < found; ++k) {
      const Vec2& uv = seeds_uv[index[k]];
      const bool elsewhere = std::abs(uv.x() - best.u) > 1.5 * seed_step_u ||
                             std::abs(uv.y() - best.v) > 1.5 * seed_step_v;
      // A better footpoint near that seed is at least |seed - p| - reach away from p.
      const bool could_be_nearer = std::sqrt(distance2[k]) - seed_reach_mm < best.distance_mm;
      if (!elsewhere || !could_be_nearer) continue;
      const Footpoint other = solve(p, uv, seeds[index[k]]);
      if (other.distance_mm < best.distance_mm) best = other;
    }
    return best;
  }

  [[nodiscard]] Footpoint solve(const Vec3& p, Vec2 uv, double tolerance_mm = 0.0) const {
    uv.x() = std::clamp(uv.x(), domain.u_min, domain.u_max);
    uv.y() = std::clamp(uv.y(), domain.v_min, domain.v_max);
    return solve(p, uv, patches.derivatives(uv.x(), uv.y()), tolerance_mm);
  }
  [[nodiscard]] Footpoint solve(const Vec3& p, Vec2 uv, SurfaceDerivatives d,
                                double tolerance_mm = 0.0) const {
    const Footpoint fp = descend(p, uv, d, tolerance_mm);
    return collapsed_any ? escape_collapsed_edge(p, fp) : fp;
  }
  [[nodiscard]] Footpoint descend(const Vec3& p, Vec2 uv, SurfaceDerivatives d,
                                  double tolerance_mm = 0.0) const;
  // The footpoint record at (uv) with derivatives d and residual r = S - p.
  [[nodiscard]] Footpoint make_footpoint(const Vec2& uv, const SurfaceDerivatives& d,
                                         const Vec3& r) const;

  // On a collapsed edge (a row of the net that is one point, like a sphere's pole) the whole
  // edge is one 3D point, so holding the parameter there because the gradient points out at
  // *this* v says nothing: the edge fans out in every direction of v. Try stepping into the
  // domain along each seed direction; keep the nearest answer.
  [[nodiscard]] Footpoint escape_collapsed_edge(const Vec3& p, const Footpoint& fp) const {
    Footpoint best = fp;
    for (int edge = 0; edge < 4; ++edge) {
      if (!collapsed[edge]) continue;
      const bool along_v = edge < 2;  // edges u = const run along v
      const double at = edge == 0   ? domain.u_min
                        : edge == 1 ? domain.u_max
                        : edge == 2 ? domain.v_min
                                    : domain.v_max;
      if ((along_v ? fp.u : fp.v) != at) continue;
      const double inward = (edge % 2 == 0 ? 1.0 : -1.0) * 1e-3 *
                            (along_v ? domain.u_max - domain.u_min : domain.v_max - domain.v_min);
      for (double t : along_v ? seed_v : seed_u) {
        const Vec2 start = along_v ? Vec2(at + inward, t) : Vec2(t, at + inward);
        const SurfaceDerivatives e = patches.derivatives(start.x(), start.y());
        const Footpoint other = descend(p, start, e);
        if (other.distance_mm < best.distance_mm) best = other;
      }
    }
    return best;
  }

  // The answer to a query that is not a point: the domain centre, distance NaN.
  [[nodiscard]] Footpoint not_finite() const {
    Footpoint fp;
    fp.u = 0.5 * (domain.u_min + domain.u_max);
    fp.v = 0.5 * (domain.v_min + domain.v_max);
    fp.point = surface.point(fp.u, fp.v);
    fp.distance_mm = std::numeric_limits<double>::quiet_NaN();
    fp.signed_distance_mm = fp.distance_mm;
    return fp;
  }

  BSplineSurface surface;
  FootpointOptions options;
  detail::BezierPatches patches;  // fast evaluation of `surface`
  ParamDomain domain;
  PointCloud cloud;
  std::vector<Vec2> seeds_uv;
  std::vector<SurfaceDerivatives> seeds;  // derivatives at each seed: the first step is free
  std::unique_ptr<PointTree> tree;
  double step_tolerance_mm = 1e-10;
  std::vector<double> seed_u;  // seed parameters along u and v
  std::vector<double> seed_v;
  std::array<bool, 4> collapsed{};  // edges u_min, u_max, v_min, v_max that are one point
  bool collapsed_any = false;
  double seed_reach_mm = 0;  // bound on the distance from a surface point to its nearest seed
  double seed_step_u = 0;    // largest parameter gap between neighbouring seeds
  double seed_step_v = 0;
};

// Minimises f(u, v) = |S(u, v) - p|^2 / 2 over the closed domain by projected Newton with an
// active set: a parameter at its bound whose gradient points outward is held there, so the
// search ends on an interior critical point, an edge minimum or a corner — the three cases of
// Park et al. §5.1.2 — without trying them one by one. Where the Hessian is not positive
// (p beyond a centre of curvature) it takes the Gauss-Newton step, and every step is accepted
// only if it does not increase f, so the answer is never worse than the seed.
Footpoint FootpointSolver::Impl::make_footpoint(const Vec2& uv, const SurfaceDerivatives& d,
                                                const Vec3& r) const {
  Footpoint fp;
  fp.u = uv.x();
  fp.v = uv.y();
  fp.point = d.point;
  fp.distance_mm = r.norm();
  const bool on_u = uv.x() <= domain.u_min || uv.x() >= domain.u_max;
  const bool on_v = uv.y() <= domain.v_min || uv.y() >= domain.v_max;
  fp.region = on_u && on_v   ? FootpointRegion::Corner
              : on_u || on_v ? FootpointRegion::Edge
                             : FootpointRegion::Interior;
  fp.normal = surface.normal(d, uv.x(), uv.y());
  const double along_normal = -r.dot(fp.normal);  // (p - S) . n
  fp.signed_distance_mm = along_normal < 0 ? -fp.distance_mm : fp.distance_mm;
  return fp;
}

Footpoint FootpointSolver::Impl::descend(const Vec3& p, Vec2 uv, SurfaceDerivatives d,
                                         double tolerance_mm) const {
  const ParamDomain& dom = domain;
  const double stop_mm = std::max(step_tolerance_mm, tolerance_mm);
  auto clamp_uv = [&](Vec2 x) {
    x.x() = std::clamp(x.x(), dom.u_min, dom.u_max);
    x.y() = std::clamp(x.y(), dom.v_min, dom.v_max);
    return x;
  };
  Vec3 r = d.point - p;
  double f = r.squaredNorm();
  const double p_scale = p.cwiseAbs().maxCoeff() + 1.0;
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    const double gu = r.dot(d.du);
    const double gv = r.dot(d.dv);
    const bool hold_u = (uv.x() <= dom.u_min && gu > 0) || (uv.x() >= dom.u_max && gu < 0);
    const bool hold_v = (uv.y() <= dom.v_min && gv > 0) || (uv.y() >= dom.v_max && gv < 0);
    if (hold_u && hold_v) break;  // corner with both gradients pointing out

    Vec2 step = newton_step(d, r, gu, gv, hold_u, hold_v);

    // Newton converges quadratically: once the step itself is rounding-sized, the current
    // point is the answer and evaluating the step would only cost time.
    {
      const Vec2 projected = clamp_uv(uv + step) - uv;
      if ((d.du * projected.x() + d.dv * projected.y()).norm() <= stop_mm) break;
    }
    // Backtracking: halve until f does not grow. Near the answer f (a squared distance) cannot
    // resolve a step any more, while the gradient still can: a step that leaves f equal to
    // rounding but shrinks the gradient is taken too, so the search reaches machine precision.
    // f's own rounding: r = S - p carries the rounding of coordinates of size |p|.
    const double f_rounding =
        32.0 * std::numeric_limits<double>::epsilon() * std::sqrt(f) * (std::sqrt(f) + p_scale);
    const double gradient2 = (hold_u ? 0.0 : gu * gu) + (hold_v ? 0.0 : gv * gv);
    bool accepted = false;
    Vec2 trial_uv = uv;
    SurfaceDerivatives trial;
    for (int halving = 0; halving < 40; ++halving) {
      trial_uv = clamp_uv(uv + step);
      if (trial_uv == uv) break;
      trial = patches.derivatives(trial_uv.x(), trial_uv.y());
      const Vec3 trial_r = trial.point - p;
      const double trial_f = trial_r.squaredNorm();
      bool better = trial_f < f;
      if (!better && trial_f <= f + f_rounding) {
        const double tgu = trial_r.dot(trial.du);
        const double tgv = trial_r.dot(trial.dv);
        better = (hold_u ? 0.0 : tgu * tgu) + (hold_v ? 0.0 : tgv * tgv) < gradient2;
      }
      if (better) {
        accepted = true;
        f = trial_f;
        break;
      }
      step *= 0.5;
    }
    if (!accepted) break;
    const Vec2 moved = trial_uv - uv;
    const double moved_mm = (d.du * moved.x() + d.dv * moved.y()).norm();
    uv = trial_uv;
    d = trial;
    r = d.point - p;
    if (moved_mm <= stop_mm) break;
  }

  return make_footpoint(uv, d, r);
}

FootpointSolver::FootpointSolver(BSplineSurface surface, FootpointOptions options)
    : impl_(std::make_unique<Impl>(std::move(surface), options)) {}
FootpointSolver::~FootpointSolver() = default;
FootpointSolver::FootpointSolver(FootpointSolver&&) noexcept = default;
FootpointSolver& FootpointSolver::operator=(FootpointSolver&&) noexcept = default;

const BSplineSurface& FootpointSolver::surface() const { return impl_->surface; }

Footpoint FootpointSolver::project(const Vec3& p) const {
  if (!p.allFinite()) return impl_->not_finite();
  return impl_->cold(p);
}

Footpoint FootpointSolver::project(const Vec3& p, const Vec2& uv_hint,
                                   double step_tolerance_mm) const {
  if (!uv_hint.allFinite()) return project(p);
  if (!p.allFinite()) return project(p);
  return impl_->solve(p, uv_hint, step_tolerance_mm);
}

SurfaceDerivatives FootpointSolver::derivatives(double u, double v) const {
  return impl_->patches.derivatives(u, v);
}

std::vector<Footpoint> FootpointSolver::project_all(std::span<const Vec3> points,
                                                    int threads) const {
  std::vector<Footpoint> out(points.size());
  detail::parallel_for_chunks(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) out[i] = project(points[i]);
  });
  return out;
}

std::vector<Footpoint> FootpointSolver::project_all(std::span<const Vec3> points,
                                                    std::span<const Vec2> uv_hints, int threads,
                                                    double step_tolerance_mm) const {
  HF_EXPECTS(points.size() == uv_hints.size());
  std::vector<Footpoint> out(points.size());
  detail::parallel_for_chunks(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      out[i] = project(points[i], uv_hints[i], step_tolerance_mm);
    }
  });
  return out;
}

void FootpointSolver::project_all_into(std::span<const Vec3> points, std::span<const Vec2> uv_hints,
                                       std::span<Footpoint> out, int threads,
                                       double step_tolerance_mm) const {
  HF_EXPECTS(points.size() == uv_hints.size() && points.size() == out.size());
  detail::parallel_for_chunks(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      out[i] = project(points[i], uv_hints[i], step_tolerance_mm);
    }
  });
}

Footpoint closest_point(const BSplineSurface& surface, const Vec3& p) {
  return FootpointSolver(surface).project(p);
}

}  // namespace hullform::geometry
