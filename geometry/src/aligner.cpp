#include "aligner.hpp"

#include <cmath>
#include <limits>

#include "robust_weights.hpp"

namespace hullform::geometry::detail {
namespace {

// Distance in mm from a footpoint to the nearest boundary of the domain, along the surface
// (parameter distance times the local speed).
double distance_to_boundary_mm(const BSplineSurface& s, const Footpoint& fp) {
  const ParamDomain d = s.domain();
  const SurfaceDerivatives sd = s.derivatives(fp.u, fp.v);
  const double du = std::min(fp.u - d.u_min, d.u_max - fp.u) * sd.du.norm();
  const double dv = std::min(fp.v - d.v_min, d.v_max - fp.v) * sd.dv.norm();
  return std::min(du, dv);
}

}  // namespace

void for_points(std::size_t count, int threads,
                const std::function<void(std::size_t, std::size_t)>& fn) {
  if (count < kParallelPointsFrom) {
    if (count > 0) fn(0, count);
    return;
  }
  parallel_for_chunks(count, threads, fn);
}

Aligner::Aligner(const FootpointSolver& design, std::span<const Vec3> scan,
                 const RegistrationOptions& o)
    : design_(design), scan_(scan), options_(o), hints_(scan.size(), Vec2(NAN, NAN)) {
  for (const Vec3& p : scan) scan_centroid_ += p;
  scan_centroid_ /= static_cast<double>(scan.size());
  for (const Vec3& p : scan) radius_mm_ = std::max(radius_mm_, (p - scan_centroid_).norm());
}

const std::vector<Footpoint>& Aligner::project(const Eigen::Isometry3d& design_from_scan) {
  const bool predict = corrector_ != nullptr && footpoints_.size() == scan_.size();
  moved_.resize(scan_.size());
  for_points(scan_.size(), options_.threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      moved_[i] = design_from_scan * scan_[i];
      if (predict) hints_[i] = corrector_->correct(hints_[i], moved_[i] - footpoints_[i].point);
    }
  });
  footpoints_.resize(scan_.size());
  design_.project_all_into(moved_, hints_, footpoints_, options_.threads, footpoint_tolerance_mm_);
  normals_.resize(scan_.size());
  residuals_.resize(scan_.size());
  extra_a_.resize(scan_.size());
  extra_b_.resize(scan_.size());
  heights_.resize(scan_.size());
  for_points(scan_.size(), options_.threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) describe(i);
  });
  projected_at_.emplace(design_from_scan.matrix(), footpoint_tolerance_mm_);
  return footpoints_;
}

void Aligner::gate_from_trimmed(double sigmas, const std::vector<double>& heights) {
  const std::vector<double> kept = robust_weights(heights, options_);
  double count = 0, sum_squares = 0;
  for (std::size_t i = 0; i < heights.size(); ++i) {
    if (kept[i] > 0) count += 1, sum_squares += heights[i] * heights[i];
  }
  const double variance =
      count > 6 ? sum_squares / (count - 6) / trimmed_variance_factor(options_.trim_fraction) : 0.0;
  gate_sigmas_ = sigmas;
  gate_mm_ = std::max(sigmas * std::sqrt(variance), kGateFloor_mm);
}

void Aligner::describe(std::size_t i) {
  hints_[i] = Vec2(footpoints_[i].u, footpoints_[i].v);
  {
    // The gradient of the distance: along the surface normal for an interior footpoint, and
    // towards the point for one on an edge or corner (where the tangent plane would let the
    // point slide off the plate for free).
    const Vec3 offset = moved_[i] - footpoints_[i].point;
    const Vec3& n = footpoints_[i].normal;
    const double d = footpoints_[i].distance_mm;
    normals_[i] =
        footpoints_[i].region == FootpointRegion::Interior || d <= 1e-12 ? n : Vec3(offset / d);
    residuals_[i] = normals_[i].dot(offset);
    heights_[i] = n.dot(offset);
    curvature_terms(i);
  }
}

void Aligner::curvature_terms(std::size_t i) {
  extra_a_[i] = Vec3::Zero();
  extra_b_[i] = Vec3::Zero();
  const Footpoint& fp = footpoints_[i];
  if (fp.region == FootpointRegion::Interior || fp.distance_mm <= 1e-12) return;
  const Vec3& u = normals_[i];
  if (fp.region == FootpointRegion::Corner) {
    const Vec3 any = std::abs(u.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    extra_a_[i] = u.cross(any).normalized();
    extra_b_[i] = u.cross(extra_a_[i]);
    return;
  }
  const ParamDomain dom = design_.surface().domain();
  const bool u_on_bound = fp.u <= dom.u_min || fp.u >= dom.u_max;
  const SurfaceDerivatives sd = design_.derivatives(fp.u, fp.v);
  const Vec3 tangent = u_on_bound ? sd.dv : sd.du;
  const Vec3 w = u.cross(tangent);
  if (w.norm() > 1e-12 * (tangent.norm() + 1e-300)) extra_a_[i] = w.normalized();
}

std::vector<double> Aligner::weights_for(const std::vector<double>& heights) const {
  // Judged by the height above or below the plate, not by the distance: a point beyond the
  // outline is evidence of a slide, not a scanner outlier, and trimming it would free the
  // slide the outline is there to stop.
  std::vector<double> w =
      gated() ? gated_weights(heights, gate_mm_) : robust_weights(heights, options_);
  if (options_.edge_weight != 1.0) {
    for (std::size_t i = 0; i < w.size(); ++i) {
      if (w[i] > 0 &&
          distance_to_boundary_mm(design_.surface(), footpoints_[i]) < options_.edge_band_mm) {
        w[i] *= options_.edge_weight;
      }
    }
  }
  return w;
}

Aligner::NormalEquations Aligner::normal_equations(const std::vector<double>& w) const {
  Vec3 c = Vec3::Zero();
  double total = 0;
  for (std::size_t i = 0; i < moved_.size(); ++i) c += w[i] * moved_[i], total += w[i];
  c = total > 0 ? Vec3(c / total) : moved_.front();
  return normal_equations_about(w, c);
}

Aligner::NormalEquations Aligner::normal_equations_about(const std::vector<double>& w,
                                                         const Vec3& c) const {
  return blocked_sum(c, [&](std::size_t i, NormalEquations& ne) {
    if (w[i] > 0) accumulate(i, w[i], c, ne);
  });
}

void Aligner::accumulate(std::size_t i, double w, const Vec3& c, NormalEquations& ne) const {
  const Vec6 j = plane_jacobian(moved_[i], c, normals_[i]);
  add_outer(ne.h, j, w);
  ne.g.noalias() += w * residuals_[i] * j;
  ne.squares += w * residuals_[i] * residuals_[i];
  for (const Vec3* extra : {&extra_a_[i], &extra_b_[i]}) {
    if (extra->squaredNorm() == 0) continue;
    add_outer(ne.h, plane_jacobian(moved_[i], c, *extra), w);
  }
}

void Aligner::add_outer(Mat6& h, const Vec6& j, double w) {
  for (int a = 0; a < 6; ++a) {
    const double wa = w * j(a);
    for (int b = a; b < 6; ++b) h(a, b) += wa * j(b);
  }
}

Aligner::Step Aligner::damped_step(const NormalEquations& ne, double lambda, double scale) const {
  const Vec6 delta = scale * damped_solve(ne, lambda);
  Step step;
  step.update = update_transform(delta, ne.c);
  step.moved_mm = displacement_mm(delta);
  step.predicted_decrease = -(2.0 * ne.g.dot(delta) + delta.dot(ne.h * delta));
  Vec6 scaled;
  scaled << delta.head<3>() * radius_mm_, delta.tail<3>();
  if (scaled.norm() > 0) step.direction = scaled.normalized();
  return step;
}

Vec6 Aligner::damped_solve(const NormalEquations& ne, double lambda) {
  Mat6 h = ne.h;
  // A touch of damping always: a flat plate's weak directions (in-plane slide) stay finite.
  const double floor = 1e-12 * (h.diagonal().maxCoeff() + 1.0);
  for (int k = 0; k < 6; ++k) h(k, k) += lambda * h(k, k) + floor;
  return h.ldlt().solve(-ne.g);
}

double Aligner::displacement_mm(const Vec6& delta) const {
  return delta.tail<3>().norm() + delta.head<3>().norm() * radius_mm_;
}

double Aligner::pose_sigma_scale_mm(const NormalEquations& ne, const std::vector<double>& w) const {
  double squares = 0, total = 0;
  for (std::size_t i = 0; i < w.size(); ++i)
    squares += w[i] * residuals_[i] * residuals_[i], total += w[i];
  if (total <= 6) return 0.0;
  const Mat6 inverse = ne.h.inverse();
  if (!inverse.allFinite()) return 0.0;
  const double variance = squares / (total - 6);
  const double rotation = inverse.topLeftCorner<3, 3>().diagonal().maxCoeff();
  const double translation = inverse.bottomRightCorner<3, 3>().diagonal().maxCoeff();
  return std::sqrt(std::max(0.0, variance * (translation + rotation * radius_mm_ * radius_mm_)));
}

double Aligner::weighted_residual_squares(const std::vector<double>& w) const {
  double sum = 0;
  for (std::size_t i = 0; i < residuals_.size(); ++i) {
    if (w[i] > 0) sum += w[i] * residuals_[i] * residuals_[i];
  }
  return sum;
}

}  // namespace hullform::geometry::detail
