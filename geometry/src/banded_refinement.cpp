// The banded point-to-plane refinement of a large scan: the interior frozen into one quadratic
// model, only the points near the outline projected while the step is sought.

#include <cmath>
#include <limits>

#include "aligner.hpp"

namespace hullform::geometry::detail {
namespace {

// Footpoint precision of a large scan's first full projection, whose residuals only build the
// interior's model: a footpoint off by e along the surface changes a tangent-plane residual by
// about curvature x e^2 / 2 (1e-7 mm here), and the final projection is exact anyway.
constexpr double kModelTolerance_mm = 0.02;
// Large scans are refined with the points near the outline apart (the band): inside it a
// point's residual is linear in the pose to ~1e-6 mm over the few tenths of a mm the last steps
// move, so the interior is one fixed quadratic model; only the band, where points cross the
// outline, is re-projected while the step is sought. The band must be wider than those moves.
constexpr double kBandWidth_mm = 1.5;
constexpr double kMaxBandShare = 0.2;  // a wider band (a small or odd surface): plain refinement
constexpr int kBandRounds = 6;
constexpr int kBandInnerIterations = 60;
constexpr int kWeightSettling = 8;

// The entries `index` picks from values, in its order.
template <typename Values>
auto gathered(const Values& values, const std::vector<std::size_t>& index) {
  std::vector<std::decay_t<decltype(values[0])>> out(index.size());
  for (std::size_t k = 0; k < index.size(); ++k) out[k] = values[index[k]];
  return out;
}

}  // namespace

// The band's points in the whole scan's order. Its aligner projects `scan`, a span into this
// object's own vector: a Band stays where it is built.
struct Aligner::Band {
  Band(const Aligner& whole, std::vector<std::size_t> indices)
      : index(std::move(indices)),
        scan(gathered(whole.scan_, index)),
        is_band(whole.scan_.size(), 0),
        aligner(whole.design_, scan, whole.options_) {
    for (std::size_t i : index) is_band[i] = 1;
    aligner.set_hint_corrector(whole.corrector_);
    aligner.set_hints(gathered(whole.hints_, index));
  }
  Band(const Band&) = delete;
  Band& operator=(const Band&) = delete;

  std::vector<std::size_t> index;  // the band's points, as indices into the whole scan
  std::vector<Vec3> scan;          // their scan points
  std::vector<char> is_band;       // one flag per point of the whole scan
  Aligner aligner;                 // projects the band's points alone, exactly
};

std::optional<Refinement> Aligner::refine_banded(Eigen::Isometry3d t, int max_iterations,
                                                 double gate_sigmas) {
  Refinement fit;
  const Vec2 band_width = band_parameters(kBandWidth_mm);
  const double tolerance = footpoint_tolerance_mm_;
  footpoint_tolerance_mm_ = std::max(tolerance, kModelTolerance_mm);
  project(t);
  bool exact = false;
  for (int round = 0; round < kBandRounds && fit.iterations < max_iterations; ++round) {
    const std::vector<double> w = weights();
    const NormalEquations full = normal_equations(w);
    const double small_mm = std::max(1e-7, kConvergedSigmaFraction * pose_sigma_scale_mm(full, w));
    // Reweighting: the trimmed optimum is only a waypoint; this round also seeks the gated one.
    const bool gating = gate_sigmas > 0 && !gated();
    if (!gating && damped_step(full, 1e-9).moved_mm < small_mm) {
      fit.converged = true;
      break;
    }
    // The band's points, projected exactly while the step is sought.
    std::vector<std::size_t> band_index = points_in_band(band_width);
    const auto count = static_cast<double>(scan_.size());
    if (static_cast<double>(band_index.size()) > kMaxBandShare * count) {
      footpoint_tolerance_mm_ = tolerance;
      return std::nullopt;
    }
    Band band(*this, std::move(band_index));
    // Reweighting: the trimmed step need only come within the pose's 1-sigma of its optimum,
    // which moves the gate's edge by a small share of the noise.
    const double trimmed_small_mm = gating ? small_mm / kConvergedSigmaFraction : small_mm;
    Vec6 delta = settled_band_step(t, band, full, w, trimmed_small_mm);
    if (gating) {
      // The trimmed fit of every point, settled on the model: the gate from its heights there,
      // and the step settled again on the gated set before anything is projected.
      const std::vector<double> heights = predicted_heights(band, full.c, delta);
      gate_from_trimmed(gate_sigmas, heights);
      const std::vector<double> gated_w = weights_for(heights);
      delta = settled_band_step(t, band, full, w, small_mm, delta, &gated_w);
    }
    t = update_transform(delta, full.c) * t;
    // Exact from here on: this projection re-linearises the model and tests convergence.
    footpoint_tolerance_mm_ = tolerance;
    project(t);
    exact = true;
    ++fit.iterations;
  }
  footpoint_tolerance_mm_ = tolerance;
  if (!exact) project(t);
  fit.pose = t;
  return fit;
}

Vec2 Aligner::band_parameters(double width_mm) const {
  const BSplineSurface& surface = design_.surface();
  const ParamDomain d = surface.domain();
  double slowest_u = std::numeric_limits<double>::infinity(), slowest_v = slowest_u;
  constexpr int kProbe = 32;
  for (int i = 0; i <= kProbe; ++i) {
    for (int j = 0; j <= kProbe; ++j) {
      const SurfaceDerivatives sd = design_.derivatives(d.u_min + (d.u_max - d.u_min) * i / kProbe,
                                                        d.v_min + (d.v_max - d.v_min) * j / kProbe);
      slowest_u = std::min(slowest_u, sd.du.norm());
      slowest_v = std::min(slowest_v, sd.dv.norm());
    }
  }
  // The probes miss the slowest spot between them by a little: a margin.
  const auto width = [&](double speed) {
    return speed > 1e-9 ? 1.25 * width_mm / speed : std::numeric_limits<double>::infinity();
  };
  return {width(slowest_u), width(slowest_v)};
}

std::vector<std::size_t> Aligner::points_in_band(const Vec2& band_width) const {
  const ParamDomain dom = design_.surface().domain();
  std::vector<std::size_t> index;
  for (std::size_t i = 0; i < scan_.size(); ++i) {
    const Footpoint& fp = footpoints_[i];
    if (std::min(fp.u - dom.u_min, dom.u_max - fp.u) < band_width.x() ||
        std::min(fp.v - dom.v_min, dom.v_max - fp.v) < band_width.y()) {
      index.push_back(i);
    }
  }
  return index;
}

// The robust weights follow the step (a trimmed fit's kept set moves with the pose): the
// interior's heights at a step are linear in it, so the weights are re-judged on the model and
// the step sought again until both settle.
Vec6 Aligner::settled_band_step(const Eigen::Isometry3d& t, Band& band, const NormalEquations& full,
                                const std::vector<double>& w, double small_mm, const Vec6& start,
                                const std::vector<double>* start_w) {
  Vec6 delta = start;
  std::vector<double> settled_w = w;
  NormalEquations interior = interior_model(full, band, w);
  if (start_w != nullptr) {
    reweight_interior(interior, band, w, *start_w);
    settled_w = *start_w;
  }
  std::vector<double> predicted;
  for (int settle = 0; settle < kWeightSettling; ++settle) {
    if (settle > 0) {
      std::vector<double> next_w = weights_for(predicted);
      reweight_interior(interior, band, settled_w, next_w);
      settled_w = std::move(next_w);
    }
    const Vec6 next = solve_with_band(t, band.aligner, delta, interior,
                                      gathered(settled_w, band.index), 0.05 * small_mm);
    const double change_mm = displacement_mm(next - delta);
    delta = next;
    // What is left after this is about a quarter of this change (the kept set settles by
    // a ratio near 0.2 a pass), well below what the final test accepts.
    if (change_mm < small_mm) break;
    predicted = predicted_heights(band, full.c, delta);
  }
  return delta;
}

// Built once a round, then only updated by the points whose weight changes (reweight_interior).
Aligner::NormalEquations Aligner::interior_model(const NormalEquations& full, const Band& band,
                                                 const std::vector<double>& w) const {
  const Vec3 c = full.c;
  NormalEquations interior = full;
  const NormalEquations band_part = blocked_sum(c, [&](std::size_t i, NormalEquations& ne) {
    if (band.is_band[i] && w[i] > 0) accumulate(i, w[i], c, ne);
  });
  interior.h -= band_part.h, interior.g -= band_part.g, interior.squares -= band_part.squares;
  return interior;
}

void Aligner::reweight_interior(NormalEquations& interior, const Band& band,
                                const std::vector<double>& from,
                                const std::vector<double>& to) const {
  const Vec3 c = interior.c;
  const NormalEquations change = blocked_sum(c, [&](std::size_t i, NormalEquations& ne) {
    if (!band.is_band[i] && to[i] != from[i]) accumulate(i, to[i] - from[i], c, ne);
  });
  interior.h += change.h, interior.g += change.g, interior.squares += change.squares;
}

// The interior's on its linear model; the band's as its aligner last projected them, which
// solve_with_band leaves at the step it returns.
std::vector<double> Aligner::predicted_heights(const Band& band, const Vec3& c,
                                               const Vec6& delta) const {
  std::vector<double> predicted(scan_.size());
  for_points(scan_.size(), options_.threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      if (band.is_band[i]) continue;
      predicted[i] = heights_[i] + plane_jacobian(moved_[i], c, normals_[i]).dot(delta);
    }
  });
  for (std::size_t k = 0; k < band.index.size(); ++k) {
    predicted[band.index[k]] = band.aligner.heights_[k];
  }
  return predicted;
}

// The step is rotation about the interior's centre, then translation; the band's footpoints
// are left at the step returned.
Vec6 Aligner::solve_with_band(const Eigen::Isometry3d& t, Aligner& band, Vec6 delta,
                              const NormalEquations& interior, const std::vector<double>& band_w,
                              double stop_mm) {
  const Vec3& c = interior.c;
  const auto objective = [&](const Vec6& d) {
    band.project(update_transform(d, c) * t);
    return interior.squares + 2.0 * interior.g.dot(d) + d.dot(interior.h * d) +
           band.weighted_residual_squares(band_w);
  };
  double current = objective(delta);
  double lambda = 1e-9;
  for (int k = 0; k < kBandInnerIterations; ++k) {
    const Vec6 step = damped_solve(band_and_interior(band, band_w, interior, delta), lambda);
    const double moved_mm = displacement_mm(step);
    if (!(moved_mm > 1e-3 * stop_mm)) break;
    const double trial = objective(delta + step);
    if (trial <= current) {
      delta += step;
      current = trial;
      lambda = std::max(lambda / 3.0, 1e-9);
      if (moved_mm < stop_mm) break;
    } else {
      lambda = std::max(lambda * 4.0, 1e-4);
      band.project(update_transform(delta, c) * t);  // back to the footpoints at delta
      if (lambda > 1e8) break;
    }
  }
  return delta;
}

Aligner::NormalEquations Aligner::band_and_interior(const Aligner& band,
                                                    const std::vector<double>& band_w,
                                                    const NormalEquations& interior,
                                                    const Vec6& delta) {
  NormalEquations ne = band.normal_equations_about(band_w, interior.c);
  ne.h += interior.h;
  ne.g += interior.g + interior.h * delta;
  return ne;
}

}  // namespace hullform::geometry::detail
