#include "hullform/geometry/registration.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <numeric>
#include <sstream>
#include <tuple>

#include <Eigen/Eigenvalues>

#include "hullform/core/expects.hpp"

namespace hullform::geometry {
namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

// === Scan outline and corners

// Principal frame of a point set: centroid and axes (columns, largest spread first).
struct PrincipalFrame {
  Vec3 centroid = Vec3::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Vec3 spread_mm = Vec3::Zero();  // standard deviation along each axis
};

PrincipalFrame principal_frame(std::span<const Vec3> points) {
  PrincipalFrame frame;
  for (const Vec3& p : points) frame.centroid += p;
  frame.centroid /= static_cast<double>(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Vec3& p : points) {
    const Vec3 d = p - frame.centroid;
    covariance += d * d.transpose();
  }
  covariance /= static_cast<double>(points.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  // Eigen sorts ascending; reverse so the plate's length comes first and its normal last.
  for (int k = 0; k < 3; ++k) {
    frame.axes.col(k) = solver.eigenvectors().col(2 - k);
    frame.spread_mm(k) = std::sqrt(std::max(0.0, solver.eigenvalues()(2 - k)));
  }
  if (frame.axes.determinant() < 0) frame.axes.col(2) = -frame.axes.col(2);
  return frame;
}

double cross2(const Vec2& o, const Vec2& a, const Vec2& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

// Indices of the convex hull of 2D points, counter-clockwise (Andrew's monotone chain).
std::vector<std::size_t> convex_hull(const std::vector<Vec2>& pts) {
  std::vector<std::size_t> order(pts.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return pts[a].x() < pts[b].x() || (pts[a].x() == pts[b].x() && pts[a].y() < pts[b].y());
  });
  std::vector<std::size_t> hull(2 * order.size());
  std::size_t k = 0;
  for (std::size_t i : order) {
    while (k >= 2 && cross2(pts[hull[k - 2]], pts[hull[k - 1]], pts[i]) <= 0) --k;
    hull[k++] = i;
  }
  for (std::size_t n = order.size(), t = k + 1; n-- > 1;) {
    const std::size_t i = order[n - 1];
    while (k >= t && cross2(pts[hull[k - 2]], pts[hull[k - 1]], pts[i]) <= 0) --k;
    hull[k++] = i;
  }
  hull.resize(k > 1 ? k - 1 : k);
  return hull;
}

// The four hull vertices spanning the largest quadrilateral, in counter-clockwise order.
std::array<std::size_t, 4> largest_quadrilateral(const std::vector<Vec2>& pts,
                                                 std::vector<std::size_t> hull) {
  // Thin a long hull evenly: the corners of a plate survive, the cost stays O(h^3).
  constexpr std::size_t kMaxHull = 160;
  if (hull.size() > kMaxHull) {
    std::vector<std::size_t> thinned;
    for (std::size_t k = 0; k < kMaxHull; ++k) thinned.push_back(hull[k * hull.size() / kMaxHull]);
    hull = std::move(thinned);
  }
  const std::size_t h = hull.size();
  std::array<std::size_t, 4> best{0, 0, 0, 0};
  if (h < 4) {
    for (std::size_t k = 0; k < 4; ++k) best[k] = hull[std::min(k, h - 1)];
    return best;
  }
  double best_area = -1;
  // Fix the diagonal (i, k); the best third and fourth corners are the farthest hull
  // vertices on either side of it, found independently.
  for (std::size_t i = 0; i < h; ++i) {
    for (std::size_t k = i + 2; k < h; ++k) {
      const Vec2& a = pts[hull[i]];
      const Vec2& c = pts[hull[k]];
      double left = -1, right = -1;
      std::size_t jl = i + 1, jr = (k + 1) % h;
      for (std::size_t j = i + 1; j < k; ++j) {
        const double area = std::abs(cross2(a, c, pts[hull[j]]));
        if (area > left) left = area, jl = j;
      }
      for (std::size_t j = k + 1; j < h + i; ++j) {
        const double area = std::abs(cross2(a, c, pts[hull[j % h]]));
        if (area > right) right = area, jr = j % h;
      }
      if (left + right > best_area) {
        best_area = left + right;
        best = {hull[i], hull[jl], hull[k], hull[jr]};
      }
    }
  }
  // Rotate so the sequence runs counter-clockwise from the smallest hull position.
  return best;
}

// === Point-to-plane normal equations

// Jacobian row of the signed point-to-plane residual n . (x - q) for the update
// x' = x + omega x (x - c) + t (small rotation about c, then translation).
Vec6 plane_jacobian(const Vec3& x, const Vec3& c, const Vec3& n) {
  Vec6 j;
  j.head<3>() = (x - c).cross(n);
  j.tail<3>() = n;
  return j;
}

// The rigid motion of the update (omega, t) about c, as an isometry.
Eigen::Isometry3d update_transform(const Vec6& delta, const Vec3& c) {
  const Vec3 omega = delta.head<3>();
  const double angle = omega.norm();
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
  if (angle > 0) motion.linear() = Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
  motion.translation() = c - motion.linear() * c + delta.tail<3>();
  return motion;
}

// Weights for residuals e under a robust loss (0 = rejected).
std::vector<double> robust_weights(const std::vector<double>& e, const RegistrationOptions& o) {
  std::vector<double> w(e.size(), 1.0);
  if (o.robust == RobustLoss::None || e.empty()) return w;
  if (o.robust == RobustLoss::Trim) {
    const double keep = std::clamp(o.trim_fraction, 0.1, 1.0);
    const auto kept = static_cast<std::size_t>(std::ceil(keep * static_cast<double>(e.size())));
    if (kept >= e.size()) return w;
    std::vector<double> sorted(e.size());
    for (std::size_t i = 0; i < e.size(); ++i) sorted[i] = std::abs(e[i]);
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(kept - 1),
                     sorted.end());
    const double threshold = sorted[kept - 1];
    // Keep exactly `kept` points: ties at the threshold are kept in scan order.
    std::size_t taken = 0;
    for (std::size_t i = 0; i < e.size(); ++i) {
      const double magnitude = std::abs(e[i]);
      const bool keep_it = magnitude < threshold || (magnitude == threshold && taken < kept);
      w[i] = keep_it ? 1.0 : 0.0;
      taken += keep_it ? 1 : 0;
    }
    return w;
  }
  std::vector<double> magnitude(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) magnitude[i] = std::abs(e[i]);
  double scale = o.robust_scale_mm;
  if (!(scale > 0)) {
    std::vector<double> sorted = magnitude;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                     sorted.end());
    scale = 1.4826 * sorted[sorted.size() / 2];
    scale = std::max(scale, 1e-9);
  }
  for (std::size_t i = 0; i < e.size(); ++i) {
    if (o.robust == RobustLoss::Huber) {
      const double k = 1.345 * scale;
      w[i] = magnitude[i] <= k ? 1.0 : k / magnitude[i];
    } else {
      const double k = 4.685 * scale;
      const double x = magnitude[i] / k;
      w[i] = x < 1.0 ? (1 - x * x) * (1 - x * x) : 0.0;
    }
  }
  return w;
}

// Variance of a unit normal variable kept only where |x| <= z, with z the quantile that keeps
// `fraction` of it: trimming the largest residuals shrinks their spread by this factor, so the
// noise estimated from the kept ones is divided by it.
double trimmed_variance_factor(double fraction) {
  if (!(fraction < 1.0)) return 1.0;
  fraction = std::max(fraction, 0.05);
  double lo = 0, hi = 10;  // z with P(|x| <= z) = erf(z / sqrt 2) = fraction, by bisection
  for (int k = 0; k < 60; ++k) {
    const double z = 0.5 * (lo + hi);
    (std::erf(z / std::sqrt(2.0)) < fraction ? lo : hi) = z;
  }
  const double z = 0.5 * (lo + hi);
  const double density = std::exp(-0.5 * z * z) / std::sqrt(2 * std::numbers::pi);
  return 1.0 - 2.0 * z * density / fraction;
}

// Share of a normal distribution within `sigmas` of its mean: what a gate at that many sigmas
// keeps of a clean scan.
double normal_share_within(double sigmas) { return std::erf(sigmas / std::sqrt(2.0)); }

// The reweighting's gate is never tighter than this: a noise-free scan's residuals are rounding,
// and a gate at three times rounding would reject points that fit exactly.
constexpr double kGateFloor_mm = 1e-6;

// Weights of a gated fit: 1 within the gate, 0 beyond it.
std::vector<double> gated_weights(const std::vector<double>& heights, double gate_mm) {
  std::vector<double> w(heights.size());
  for (std::size_t i = 0; i < heights.size(); ++i) {
    w[i] = std::abs(heights[i]) <= gate_mm ? 1.0 : 0.0;
  }
  return w;
}

// Distance in mm from a footpoint to the nearest boundary of the domain, along the surface
// (parameter distance times the local speed).
double distance_to_boundary_mm(const BSplineSurface& s, const Footpoint& fp) {
  const ParamDomain d = s.domain();
  const SurfaceDerivatives sd = s.derivatives(fp.u, fp.v);
  const double du = std::min(fp.u - d.u_min, d.u_max - fp.u) * sd.du.norm();
  const double dv = std::min(fp.v - d.v_min, d.v_max - fp.v) * sd.dv.norm();
  return std::min(du, dv);
}

// A refinement has converged when its step moves the scan by less than this share of the
// pose's 1-sigma uncertainty: what is left changes the answer by far less than the noise does.
constexpr double kConvergedSigmaFraction = 0.05;

// Scans above this size are refined on nested subsets first (a tenth of the points, then a
// hundredth...), so the full scan is projected only for the last few steps: each projection
// of a million points costs as much as a whole compare of a thousand.
constexpr std::size_t kCoarseToFineAbove = 30000;
constexpr std::size_t kCoarsestSubset = 10000;
// Footpoint precision for refinements whose answer is only a starting point.
constexpr double kStartingPointTolerance_mm = 1e-5;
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
// The corner candidates need the outline, not every point of it.
constexpr std::size_t kOutlinePoints = 20000;

// First-order footpoint prediction: when a point moves by dx from its footpoint's point, the
// footpoint moves by about (J^T J)^-1 J^T dx in the parameters (J = [S_u S_v]; the normal part
// of dx does not move it). J is tabulated on a grid over the domain and interpolated, which is
// all the accuracy a hint needs: Newton from a hint off by 1e-3 mm stops after one evaluation
// at a loose tolerance and after two at an exact one (from 0.2 mm off: three).
class HintCorrector {
 public:
  explicit HintCorrector(const FootpointSolver& design) : domain_(design.surface().domain()) {
    const auto nodes = [](std::size_t spans) { return std::max<std::size_t>(64, 8 * spans); };
    nu_ = nodes(design.surface().breakpoints_u().size() - 1);
    nv_ = nodes(design.surface().breakpoints_v().size() - 1);
    table_.resize((nu_ + 1) * (nv_ + 1), Eigen::Matrix<double, 2, 3>::Zero());
    for (std::size_t i = 0; i <= nu_; ++i) {
      for (std::size_t j = 0; j <= nv_; ++j) {
        const double fu = static_cast<double>(i) / static_cast<double>(nu_);
        const double fv = static_cast<double>(j) / static_cast<double>(nv_);
        const SurfaceDerivatives d =
            design.derivatives(domain_.u_min + (domain_.u_max - domain_.u_min) * fu,
                               domain_.v_min + (domain_.v_max - domain_.v_min) * fv);
        Eigen::Matrix<double, 3, 2> jacobian;
        jacobian << d.du, d.dv;
        const Eigen::Matrix2d gram = jacobian.transpose() * jacobian;
        // A degenerate spot (a pole) gets no correction: Newton starts from the old footpoint.
        if (gram.determinant() > 1e-12 * (gram.trace() * gram.trace() + 1e-300)) {
          table_[i * (nv_ + 1) + j] = gram.inverse() * jacobian.transpose();
        }
      }
    }
  }

  // The hint uv moved for a displacement dx of its point (non-finite hints stay as they are).
  [[nodiscard]] Vec2 correct(const Vec2& uv, const Vec3& dx) const {
    if (!uv.allFinite() || !dx.allFinite()) return uv;
    const auto locate = [](double x, double lo, double hi, std::size_t n, std::size_t& k) {
      const double f = std::clamp((x - lo) / (hi - lo) * static_cast<double>(n), 0.0,
                                  static_cast<double>(n) - 1e-9);
      k = static_cast<std::size_t>(f);
      return f - static_cast<double>(k);
    };
    std::size_t i = 0, j = 0;
    const double a = locate(uv.x(), domain_.u_min, domain_.u_max, nu_, i);
    const double b = locate(uv.y(), domain_.v_min, domain_.v_max, nv_, j);
    const auto at = [&](std::size_t p, std::size_t q) -> const Eigen::Matrix<double, 2, 3>& {
      return table_[p * (nv_ + 1) + q];
    };
    const Eigen::Matrix<double, 2, 3> m = (1 - a) * ((1 - b) * at(i, j) + b * at(i, j + 1)) +
                                          a * ((1 - b) * at(i + 1, j) + b * at(i + 1, j + 1));
    const Vec2 moved = uv + m * dx;
    return {std::clamp(moved.x(), domain_.u_min, domain_.u_max),
            std::clamp(moved.y(), domain_.v_min, domain_.v_max)};
  }

 private:
  ParamDomain domain_;
  std::size_t nu_ = 0, nv_ = 0;
  std::vector<Eigen::Matrix<double, 2, 3>> table_;
};

constexpr std::size_t kParallelPointsFrom = 1 << 15;

// fn(begin, end) over the points [0, count): on the option's threads for a large scan, on
// this one below (the pose search projects hundreds of small sets; a thread each would cost
// more than the work).
void for_points(std::size_t count, int threads,
                const std::function<void(std::size_t, std::size_t)>& fn) {
  if (count < kParallelPointsFrom) {
    if (count > 0) fn(0, count);
    return;
  }
  parallel_for_chunks(count, threads, fn);
}

// === The iteration state shared by the methods

class Aligner {
 public:
  Aligner(const FootpointSolver& design, std::span<const Vec3> scan, const RegistrationOptions& o)
      : design_(design), scan_(scan), options_(o), hints_(scan.size(), Vec2(NAN, NAN)) {
    for (const Vec3& p : scan) scan_centroid_ += p;
    scan_centroid_ /= static_cast<double>(scan.size());
    for (const Vec3& p : scan) radius_mm_ = std::max(radius_mm_, (p - scan_centroid_).norm());
  }

  // Footpoints of the scan moved by T, warm-started from the previous ones.
  const std::vector<Footpoint>& project(const Eigen::Isometry3d& design_from_scan) {
    const bool predict = corrector_ != nullptr && footpoints_.size() == scan_.size();
    moved_.resize(scan_.size());
    for_points(scan_.size(), options_.threads, [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        moved_[i] = design_from_scan * scan_[i];
        if (predict) hints_[i] = corrector_->correct(hints_[i], moved_[i] - footpoints_[i].point);
      }
    });
    footpoints_.resize(scan_.size());
    design_.project_all_into(moved_, hints_, footpoints_, options_.threads,
                             footpoint_tolerance_mm_);
    normals_.resize(scan_.size());
    residuals_.resize(scan_.size());
    extra_a_.resize(scan_.size());
    extra_b_.resize(scan_.size());
    heights_.resize(scan_.size());
    for_points(scan_.size(), options_.threads, [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) describe(i);
    });
    return footpoints_;
  }

  // Reweighted least trimmed squares (Rousseeuw & Leroy), at a pose where the trimmed fit has
  // settled and where the points have these heights: the noise from the trimmed heights,
  // corrected for the trim, and a gate at `sigmas` of it. From then on the weights keep every
  // point within the gate (by its height, as the trim judges) and reject the rest, so what
  // follows is plain least squares on the inliers. The gate stays where it was set:
  // re-estimating the noise from the gated heights would let it creep.
  void gate_from_trimmed(double sigmas, const std::vector<double>& heights) {
    const std::vector<double> kept = robust_weights(heights, options_);
    double count = 0, sum_squares = 0;
    for (std::size_t i = 0; i < heights.size(); ++i) {
      if (kept[i] > 0) count += 1, sum_squares += heights[i] * heights[i];
    }
    const double variance =
        count > 6 ? sum_squares / (count - 6) / trimmed_variance_factor(options_.trim_fraction)
                  : 0.0;
    gate_sigmas_ = sigmas;
    gate_mm_ = std::max(sigmas * std::sqrt(variance), kGateFloor_mm);
  }
  // The same at the current footpoints.
  void gate_from_trimmed(double sigmas) { gate_from_trimmed(sigmas, heights_); }
  [[nodiscard]] bool gated() const { return gate_mm_ > 0; }

  // The residual, its gradient and the further Hessian directions of point i at its footpoint.
  void describe(std::size_t i) {
    hints_[i] = Vec2(footpoints_[i].u, footpoints_[i].v);
    {
      // The gradient of the distance: along the surface normal for an interior footpoint, and
      // towards the point for one on an edge or corner (where the tangent plane would let the
      // point slide off the plate for free).
      const Vec3 offset = moved_[i] - footpoints_[i].point;
      const Vec3& n = footpoints_[i].normal;
      const double d = footpoints_[i].distance_mm;
      normals_[i] = footpoints_[i].region == FootpointRegion::Interior || d <= 1e-12
                        ? n
                        : Vec3(offset / d);
      residuals_[i] = normals_[i].dot(offset);
      heights_[i] = n.dot(offset);
      curvature_terms(i);
    }
  }

  // Beyond an edge the squared distance is that to the edge curve, whose Hessian is I - t t^T
  // (t the edge tangent): besides the direction to the point it holds the plate's height there
  // too. Gauss-Newton alone keeps only the first, so the model jumps when a point crosses the
  // outline and the iteration zig-zags along the plate's weak slide. At a corner the distance
  // is to a point (Hessian I). These extra directions enter the normal matrix only.
  void curvature_terms(std::size_t i) {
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

  // Robust (or, once gated, the gate's) weights times the edge weight, for the current
  // residuals.
  std::vector<double> weights() const {
    return weights_for(heights_);
  }
  // The same for given heights (e.g. predicted at a pose near the current one), with the
  // edge band judged at the current footpoints.
  std::vector<double> weights_for(const std::vector<double>& heights) const {
    // Judged by the height above or below the plate, not by the distance: a point beyond the
    // outline is evidence of a slide, not a scanner outlier, and trimming it would free the
    // slide the outline is there to stop.
    std::vector<double> w =
        gated() ? gated_weights(heights, gate_mm_) : robust_weights(heights, options_);
    if (options_.edge_weight != 1.0) {
      for (std::size_t i = 0; i < w.size(); ++i) {
        if (w[i] > 0 && distance_to_boundary_mm(design_.surface(), footpoints_[i]) <
                            options_.edge_band_mm) {
          w[i] *= options_.edge_weight;
        }
      }
    }
    return w;
  }

  // The weighted normal equations of the point-to-plane residuals at the current pose,
  // with rotation about the weighted centroid c.
  struct NormalEquations {
    Mat6 h = Mat6::Zero();
    Vec6 g = Vec6::Zero();
    Vec3 c = Vec3::Zero();
    double squares = 0;  // sum w r^2
  };
  NormalEquations normal_equations(const std::vector<double>& w) const {
    Vec3 c = Vec3::Zero();
    double total = 0;
    for (std::size_t i = 0; i < moved_.size(); ++i) c += w[i] * moved_[i], total += w[i];
    c = total > 0 ? Vec3(c / total) : moved_.front();
    return normal_equations_about(w, c);
  }

  // Runs fn(i) for every point on the option's threads, in fixed blocks, and sums what each
  // block's calls added to a NormalEquations in block order: the same sums, to the last bit,
  // for any thread count.
  template <typename Fn>
  NormalEquations blocked_sum(const Vec3& c, Fn fn) const {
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

  // The damped step (H + lambda diag(H)) delta = -g: the update, the largest displacement it
  // causes on the scan (mm) and the decrease of sum w r^2 the linear model predicts.
  struct Step {
    Eigen::Isometry3d update;
    double moved_mm = 0;
    double predicted_decrease = 0;
    Vec6 direction = Vec6::Zero();  // unit (rotation x radius, translation), in mm
  };
  Step damped_step(const NormalEquations& ne, double lambda, double scale = 1.0) const {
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

  // The solution of (H + lambda diag(H)) delta = -g.
  static Vec6 damped_solve(const NormalEquations& ne, double lambda) {
    Mat6 h = ne.h;
    // A touch of damping always: a flat plate's weak directions (in-plane slide) stay finite.
    const double floor = 1e-12 * (h.diagonal().maxCoeff() + 1.0);
    for (int k = 0; k < 6; ++k) h(k, k) += lambda * h(k, k) + floor;
    return h.ldlt().solve(-ne.g);
  }

  // The largest displacement a small motion (rotation about some centre on the scan, then
  // translation) causes on the scan, in mm.
  double displacement_mm(const Vec6& delta) const {
    return delta.tail<3>().norm() + delta.head<3>().norm() * radius_mm_;
  }

  // How far the scan could move within the pose's 1-sigma uncertainty, from the normal
  // equations and the weighted residuals: a step well below it changes nothing that matters.
  double pose_sigma_scale_mm(const NormalEquations& ne, const std::vector<double>& w) const {
    double squares = 0, total = 0;
    for (std::size_t i = 0; i < w.size(); ++i) squares += w[i] * residuals_[i] * residuals_[i], total += w[i];
    if (total <= 6) return 0.0;
    const Mat6 inverse = ne.h.inverse();
    if (!inverse.allFinite()) return 0.0;
    const double variance = squares / (total - 6);
    const double rotation = inverse.topLeftCorner<3, 3>().diagonal().maxCoeff();
    const double translation = inverse.bottomRightCorner<3, 3>().diagonal().maxCoeff();
    return std::sqrt(std::max(0.0, variance * (translation + rotation * radius_mm_ * radius_mm_)));
  }

  static double sum(const std::vector<double>& w) {
    double total = 0;
    for (double x : w) total += x;
    return total;
  }

  // Sum of w_i |x_i - q_i|^2 over the current footpoints: what the fit minimises.
  double weighted_squares(const std::vector<double>& w) const {
    double sum = 0;
    for (std::size_t i = 0; i < footpoints_.size(); ++i) {
      if (w[i] > 0) sum += w[i] * footpoints_[i].distance_mm * footpoints_[i].distance_mm;
    }
    return sum;
  }

  // What one Levenberg-Marquardt step did.
  struct StepReport {
    double moved_mm = 0;   // largest displacement of the scan by the step taken (0: none)
    double sigma_mm = 0;   // pose_sigma_scale_mm at the step's start
    bool converged = false;  // the step asked for was below the convergence threshold
  };

  // One Levenberg-Marquardt step: Gauss-Newton on the tangent planes, accepted only if the
  // true squared distances (same weights) do not grow; otherwise damped harder. The damping
  // follows Nielsen's rule (grow fast after failures, shrink by how well the model predicted
  // the decrease), so a step that the model overshoots costs one or two trials, not five.
  // When the step asked for is already below the threshold the pose has converged and nothing
  // is projected. Leaves the footpoints at the returned pose.
  Eigen::Isometry3d lm_step(const Eigen::Isometry3d& t, const std::vector<double>& w,
                            double& lambda, StepReport& report) {
    const NormalEquations ne = normal_equations(w);
    report = StepReport{};
    report.sigma_mm = pose_sigma_scale_mm(ne, w);
    const double small_mm = std::max(1e-7, kConvergedSigmaFraction * report.sigma_mm);
    const double before = weighted_squares(w);
    double growth = 2.0;
    for (int attempt = 0; attempt < max_attempts_; ++attempt) {
      Step step = damped_step(ne, lambda);
      if (attempt == 0 && step.moved_mm < small_mm) {
        report.converged = true;
        return t;
      }
      // Across the plate's outline the distance is not quadratic in the slide (points come
      // in over the edge as it moves), and Gauss-Newton then undershoots by a steady ratio
      // along one direction; take the whole geometric series in one go when it does.
      const double ratio = attempt == 0 ? steady_ratio(step) : 0.0;
      if (ratio > 0) {
        const Step longer = damped_step(ne, lambda, 1.0 / (1.0 - ratio));
        project(longer.update * t);
        if (weighted_squares(w) < before) {
          remember_step(longer);
          report.moved_mm = longer.moved_mm;
          return longer.update * t;
        }
      }
      const Eigen::Isometry3d trial = step.update * t;
      project(trial);
      const double after = weighted_squares(w);
      if (after <= before * (1 + 1e-12) + 1e-18) {
        const double gain = step.predicted_decrease > 0
                                ? (before - after) / step.predicted_decrease : 1.0;
        lambda = std::max(lambda * std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * gain - 1.0, 3)), 1e-9);
        remember_step(step);
        report.moved_mm = step.moved_mm;
        return trial;
      }
      lambda = std::max(lambda * growth, 1e-4);
      growth *= 2.0;
    }
    project(t);
    return t;
  }

  // The share by which this step's displacement repeats the previous one's when both point
  // the same way and shrink steadily (0.25-0.8); 0 otherwise.
  double steady_ratio(const Step& step) const {
    if (previous_moved_mm_ <= 0 || step.moved_mm <= 0) return 0.0;
    const double cosine = step.direction.dot(previous_direction_);
    const double ratio = step.moved_mm / previous_moved_mm_;
    return cosine > 0.95 && ratio > 0.25 && ratio < 0.8 ? ratio : 0.0;
  }
  void remember_step(const Step& step) {
    previous_moved_mm_ = step.moved_mm;
    previous_direction_ = step.direction;
  }

  // Gauss-Newton on the point-to-plane residuals from T until the step it asks for is below
  // 1e-7 mm, or below a share of what the noise leaves uncertain anyway (along a flat plate's
  // weak directions the tangent-plane model is only approximate and would creep on for many
  // iterations). `weight_of` turns residuals into weights each iteration.
  template <typename WeightOf>
  Eigen::Isometry3d refine_plane(Eigen::Isometry3d t, int max_iterations, WeightOf weight_of,
                                 int& iterations, bool& converged) {
    converged = false;
    double lambda = 1e-9;
    previous_moved_mm_ = 0;
    project(t);
    for (iterations = 0; iterations < max_iterations;) {
      const std::vector<double> w = weight_of();
      StepReport report;
      t = lm_step(t, w, lambda, report);
      if (report.converged) {
        converged = true;
        break;
      }
      ++iterations;
      if (report.moved_mm == 0) break;  // no step helped: stuck, not converged
    }
    return t;
  }

  // sum w r^2 of the tangent-plane residuals: equal to weighted_squares at exact footpoints,
  // and accurate to second order at loose ones.
  double weighted_residual_squares(const std::vector<double>& w) const {
    double sum = 0;
    for (std::size_t i = 0; i < residuals_.size(); ++i) {
      if (w[i] > 0) sum += w[i] * residuals_[i] * residuals_[i];
    }
    return sum;
  }

  // The normal equations of the weighted residuals about a given centre c.
  NormalEquations normal_equations_about(const std::vector<double>& w, const Vec3& c) const {
    return blocked_sum(c, [&](std::size_t i, NormalEquations& ne) {
      if (w[i] > 0) accumulate(i, w[i], c, ne);
    });
  }
  void accumulate(std::size_t i, double w, const Vec3& c, NormalEquations& ne) const {
    const Vec6 j = plane_jacobian(moved_[i], c, normals_[i]);
    add_outer(ne.h, j, w);
    ne.g.noalias() += w * residuals_[i] * j;
    ne.squares += w * residuals_[i] * residuals_[i];
    for (const Vec3* extra : {&extra_a_[i], &extra_b_[i]}) {
      if (extra->squaredNorm() == 0) continue;
      add_outer(ne.h, plane_jacobian(moved_[i], c, *extra), w);
    }
  }
  // h += w j j^T on the upper triangle only (blocked_sum mirrors it): half the work.
  static void add_outer(Mat6& h, const Vec6& j, double w) {
    for (int a = 0; a < 6; ++a) {
      const double wa = w * j(a);
      for (int b = a; b < 6; ++b) h(a, b) += wa * j(b);
    }
  }

  // Point-to-plane refinement: banded for a large scan, plain for a small one or one whose band
  // would hold too many points. gate_sigmas > 0 (a trimmed fit): reweighted, the gate set where
  // the trimmed fit has settled (gate_from_trimmed), the fit finished on the gated set.
  Eigen::Isometry3d refine_point_to_plane(const Eigen::Isometry3d& t, int max_iterations,
                                          int& iterations, bool& converged,
                                          double gate_sigmas = 0) {
    if (scan_.size() > kCoarseToFineAbove) {
      const auto banded = refine_banded(t, max_iterations, iterations, converged, gate_sigmas);
      if (banded) return *banded;
    }
    Eigen::Isometry3d fit =
        refine_plane(t, max_iterations, [&] { return weights(); }, iterations, converged);
    if (gate_sigmas <= 0 || gated()) return fit;
    gate_from_trimmed(gate_sigmas);
    int gated_iterations = 0;
    fit = refine_plane(fit, max_iterations, [&] { return weights(); }, gated_iterations, converged);
    iterations += gated_iterations;
    return fit;
  }

  // Point-to-point ICP after Besl & McKay with Horn's quaternion (paper §5.1.3-5.1.4): each
  // iteration takes the closest points Y_k of C_k and the rigid motion C_0 -> Y_k; it stops
  // when the mean squared distance improves by less than tau.
  Eigen::Isometry3d refine_paper(Eigen::Isometry3d t, int& iterations, bool& converged) {
    converged = false;
    double previous = std::numeric_limits<double>::infinity();
    std::vector<Vec3> targets(scan_.size());
    for (iterations = 0; iterations < options_.max_iterations * 20;) {
      project(t);
      const std::vector<double> w = weights();
      for (std::size_t i = 0; i < scan_.size(); ++i) targets[i] = footpoints_[i].point;
      t = horn_rigid_transform(scan_, targets, w);
      ++iterations;
      double sum = 0, count = 0;
      for (std::size_t i = 0; i < scan_.size(); ++i) {
        sum += w[i] * (t * scan_[i] - targets[i]).squaredNorm();
        count += w[i];
      }
      const double d = count > 0 ? sum / count : 0.0;
      if (previous - d < options_.paper_tau_mm2) {
        converged = true;
        break;
      }
      previous = d;
    }
    project(t);
    return t;
  }

  // Minimax: from the least-squares pose, Newton on the L_p norm of the distances with p
  // doubling towards the Chebyshev (max) norm — the weights |d/d_max|^(p-2) and the 1/(p-1)
  // of L_p's Hessian, with a line search on the L_p norm itself. A stage is kept only if it
  // lowers the largest distance, so the result is never worse than where it started.
  Eigen::Isometry3d refine_minimax(Eigen::Isometry3d t, const std::vector<double>& inlier,
                                   int& iterations) {
    project(t);
    double best_max = max_distance(inlier);
    Eigen::Isometry3d best = t;
    for (double power = 4; power <= 128; power *= 2) {
      Eigen::Isometry3d stage = best;
      project(stage);
      for (int k = 0; k < 25; ++k) {
        const double scale_mm = max_distance(inlier);
        if (scale_mm <= 0) break;
        std::vector<double> w(residuals_.size(), 0.0);
        for (std::size_t i = 0; i < w.size(); ++i) {
          if (inlier[i] > 0) w[i] = std::pow(std::abs(residuals_[i]) / scale_mm, power - 2);
        }
        const double before = lp_norm(inlier, scale_mm, power);
        const NormalEquations ne = normal_equations(w);
        double fraction = 1.0;
        double moved_mm = 0;
        bool improved = false;
        for (int halving = 0; halving < 20 && !improved; ++halving, fraction *= 0.5) {
          const Step step = damped_step(ne, 1e-9, fraction / (power - 1));
          const double step_mm = step.moved_mm;
          const Eigen::Isometry3d trial = step.update * stage;
          project(trial);
          if (lp_norm(inlier, scale_mm, power) < before) {
            stage = trial;
            moved_mm = step_mm;
            improved = true;
          }
        }
        if (!improved) project(stage);
        ++iterations;
        if (!improved || moved_mm < 1e-7) break;
      }
      const double stage_max = max_distance(inlier);
      if (stage_max < best_max) {
        best_max = stage_max;
        best = stage;
      }
    }
    project(best);
    return best;
  }

  // sum (d_i / scale)^p over the inliers, at the current footpoints.
  double lp_norm(const std::vector<double>& inlier, double scale_mm, double power) const {
    double sum = 0;
    for (std::size_t i = 0; i < footpoints_.size(); ++i) {
      if (inlier[i] > 0) sum += std::pow(footpoints_[i].distance_mm / scale_mm, power);
    }
    return sum;
  }

  double max_distance(const std::vector<double>& inlier) const {
    double m = 0;
    for (std::size_t i = 0; i < footpoints_.size(); ++i) {
      if (inlier[i] > 0) m = std::max(m, footpoints_[i].distance_mm);
    }
    return m;
  }

  // Trimmed RMS of distances: the score of a pose candidate.
  double trimmed_rms(double keep) const {
    std::vector<double> d2;
    for (const Footpoint& fp : footpoints_) d2.push_back(fp.distance_mm * fp.distance_mm);
    const auto kept = std::max<std::size_t>(1, static_cast<std::size_t>(keep * static_cast<double>(d2.size())));
    std::nth_element(d2.begin(), d2.begin() + static_cast<std::ptrdiff_t>(kept - 1), d2.end());
    double sum = 0;
    for (std::size_t i = 0; i < kept; ++i) sum += d2[i];
    return std::sqrt(sum / static_cast<double>(kept));
  }

  // 1-sigma pose uncertainty from the point-to-plane normal equations over the inliers.
  void pose_uncertainty(const std::vector<double>& w, RegistrationResult& r) const {
    Vec3 c = Vec3::Zero();
    double count = 0, sum_squares = 0;
    for (std::size_t i = 0; i < moved_.size(); ++i) {
      if (w[i] > 0) c += moved_[i], count += 1, sum_squares += residuals_[i] * residuals_[i];
    }
    if (count < 7) return;
    c /= count;
    const Mat6 h = blocked_sum(c, [&](std::size_t i, NormalEquations& ne) {
      if (w[i] > 0) add_outer(ne.h, plane_jacobian(moved_[i], c, normals_[i]), 1.0);
    }).h;
    const double kept_variance = sum_squares / (count - 6);
    const double cut = gated() ? gate_variance_factor(kept_variance) : kept_variance_factor();
    const double variance = kept_variance / cut;
    const double sigma = options_.noise_sigma_mm > 0 ? options_.noise_sigma_mm : std::sqrt(variance);
    r.noise_sigma_mm = sigma;
    // A gated fit is a hard-rejection M-estimate: points near the gate pull it less than least
    // squares would, which costs it the share A / P of least squares' information (P the share
    // of normal noise the gate keeps, A = P less what the gate cuts off the variance: the cut
    // is A / P); H counts the P kept, so the covariance is sigma^2 H^-1 P / A (2.7 % above
    // sigma^2 H^-1 at 3 sigmas).
    const Mat6 covariance = gated() ? Mat6(sigma * sigma / cut * h.inverse())
                                    : Mat6(sigma * sigma * h.inverse());
    r.pose_covariance = covariance;
    r.covariance_centre = c;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> rot(covariance.topLeftCorner<3, 3>());
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> trans(covariance.bottomRightCorner<3, 3>());
    r.pose_sigma_deg = std::sqrt(std::max(0.0, rot.eigenvalues().maxCoeff())) * kDegPerRad;
    r.pose_sigma_mm = std::sqrt(std::max(0.0, trans.eigenvalues().maxCoeff()));
  }

  // The variance of a unit normal variable kept by the trim's selection (1 without one).
  double kept_variance_factor() const {
    if (options_.robust == RobustLoss::Trim) return trimmed_variance_factor(options_.trim_fraction);
    return 1.0;
  }

  // The same for the gate, whose half-width in sigmas is judged against the noise the kept
  // points themselves show (variance `kept_variance` before the correction), solved for that
  // noise by fixed-point iteration: the gate was set from the trimmed fit's estimate, which
  // runs high when outliers fill the trim's share (no normal tail was cut, yet the estimate is
  // corrected as if it had been), and the gate then cuts less than its nominal sigmas.
  double gate_variance_factor(double kept_variance) const {
    double cut = trimmed_variance_factor(normal_share_within(gate_sigmas_));
    if (!(kept_variance > 0)) return cut;
    for (int k = 0; k < 40; ++k) {
      cut = trimmed_variance_factor(normal_share_within(gate_mm_ / std::sqrt(kept_variance / cut)));
    }
    return cut;
  }

  // Damping trials per Levenberg-Marquardt step before giving up on the step.
  void set_max_attempts(int attempts) { max_attempts_ = attempts; }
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
  }

  [[nodiscard]] const std::vector<Footpoint>& footpoints() const { return footpoints_; }
  // The points' heights off the design along their footpoints' normals.
  [[nodiscard]] const std::vector<double>& heights() const { return heights_; }
  // The footpoints, moved out: the aligner keeps everything else (weights() still answers).
  [[nodiscard]] std::vector<Footpoint> take_footpoints() { return std::move(footpoints_); }
  [[nodiscard]] const std::vector<double>& residuals() const { return residuals_; }

 private:
  // === Banded refinement's parts (defined after the class, with Band)

  // The points near the outline, with an aligner of their own that projects them alone.
  struct Band;

  // Large scans: Levenberg-Marquardt with the interior frozen into its quadratic model and the
  // band near the outline projected exactly, then one exact projection of every point to
  // re-linearise and test convergence (normally the first such test passes). Returns nullopt
  // when the band would hold too many points for this to pay; the caller refines plainly.
  // gate_sigmas > 0: the first round's step is settled on the trimmed set, then (on the same
  // model) on the set gated from its heights there; the later rounds keep that gate.
  std::optional<Eigen::Isometry3d> refine_banded(Eigen::Isometry3d t, int max_iterations,
                                                 int& iterations, bool& converged,
                                                 double gate_sigmas);

  // Parameter widths (u, v) that hold every footpoint within `width_mm` of the outline: the
  // width over the smallest speed of the surface along each direction (infinite when a
  // direction has none, e.g. at a pole: then every point is in the band).
  Vec2 band_parameters(double width_mm) const {
    const BSplineSurface& surface = design_.surface();
    const ParamDomain d = surface.domain();
    double slowest_u = std::numeric_limits<double>::infinity(), slowest_v = slowest_u;
    constexpr int kProbe = 32;
    for (int i = 0; i <= kProbe; ++i) {
      for (int j = 0; j <= kProbe; ++j) {
        const SurfaceDerivatives sd = design_.derivatives(
            d.u_min + (d.u_max - d.u_min) * i / kProbe, d.v_min + (d.v_max - d.v_min) * j / kProbe);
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

  // The points whose footpoints lie within `band_width` (parameters, as band_parameters gives)
  // of the domain's edges.
  std::vector<std::size_t> points_in_band(const Vec2& band_width) const;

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
  std::vector<Vec3> extra_a_;  // curvature_terms(): further Hessian directions of an edge or
  std::vector<Vec3> extra_b_;  // corner point (zero when none)
  Vec3 scan_centroid_ = Vec3::Zero();
  double radius_mm_ = 0;
  int max_attempts_ = 12;
  double footpoint_tolerance_mm_ = 0.0;
  const HintCorrector* corrector_ = nullptr;
  double gate_mm_ = 0;      // > 0: gated (reweighted) fit, with this half-width
  double gate_sigmas_ = 0;  // the gate's half-width in noise sigmas
  double previous_moved_mm_ = 0;
  Vec6 previous_direction_ = Vec6::Zero();
};

// === Banded refinement (Aligner's members that need Band complete)

// The entries `index` picks from values, in its order.
template <typename Values>
auto gathered(const Values& values, const std::vector<std::size_t>& index) {
  std::vector<std::decay_t<decltype(values[0])>> out(index.size());
  for (std::size_t k = 0; k < index.size(); ++k) out[k] = values[index[k]];
  return out;
}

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

std::optional<Eigen::Isometry3d> Aligner::refine_banded(Eigen::Isometry3d t, int max_iterations,
                                                        int& iterations, bool& converged,
                                                        double gate_sigmas) {
  converged = false;
  iterations = 0;
  const Vec2 band_width = band_parameters(kBandWidth_mm);
  const double tolerance = footpoint_tolerance_mm_;
  footpoint_tolerance_mm_ = std::max(tolerance, kModelTolerance_mm);
  project(t);
  bool exact = false;
  for (int round = 0; round < kBandRounds && iterations < max_iterations; ++round) {
    const std::vector<double> w = weights();
    const NormalEquations full = normal_equations(w);
    const double small_mm = std::max(1e-7, kConvergedSigmaFraction * pose_sigma_scale_mm(full, w));
    // Reweighting: the trimmed optimum is only a waypoint; this round also seeks the gated one.
    const bool gating = gate_sigmas > 0 && !gated();
    if (!gating && damped_step(full, 1e-9).moved_mm < small_mm) {
      converged = true;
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
    ++iterations;
  }
  footpoint_tolerance_mm_ = tolerance;
  if (!exact) project(t);
  return t;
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

// Every k-th scan point, at most `count` of them: the pose search works on these.
std::vector<Vec3> subsample(std::span<const Vec3> scan, std::size_t count) {
  std::vector<Vec3> out;
  const std::size_t stride = std::max<std::size_t>(1, scan.size() / count);
  for (std::size_t i = 0; i < scan.size(); i += stride) out.push_back(scan[i]);
  return out;
}

// Refines `start` on `points` for up to `iterations` steps of at most `attempts` damping
// trials each; returns the pose and its trimmed RMS distance (the score of a pose candidate).
std::pair<Eigen::Isometry3d, double> score_candidate(const FootpointSolver& design,
                                                     std::span<const Vec3> points,
                                                     const RegistrationOptions& brief,
                                                     const Eigen::Isometry3d& start,
                                                     int iterations, int attempts) {
  Aligner aligner(design, points, brief);
  aligner.set_max_attempts(attempts);
  aligner.set_footpoint_tolerance(kStartingPointTolerance_mm);
  int done = 0;
  bool converged = false;
  const Eigen::Isometry3d t = aligner.refine_plane(
      start, iterations, [&] { return aligner.weights(); }, done, converged);
  return {t, aligner.trimmed_rms(brief.trim_fraction)};
}

// Turned over: the design's normal at its middle points down (-Z) in the scan's frame.
bool is_flipped(const BSplineSurface& design, const Eigen::Isometry3d& design_from_scan) {
  const ParamDomain d = design.domain();
  const Vec3 normal = design.normal(0.5 * (d.u_min + d.u_max), 0.5 * (d.v_min + d.v_max));
  return (design_from_scan.linear().transpose() * normal).z() < 0;
}

// The pose search: the 8 corner candidates, refined in rounds on more and more points, each
// round keeping those that score near the best. A wrong correspondence is off by the plate's
// size and drops out after a brief look at a hundred points; a nearly symmetric plate keeps
// several candidates to the end, where a thousand points tell them apart. The rounds only
// have to pick the basin: the final refinement on all points does the rest.
Eigen::Isometry3d search_pose(const FootpointSolver& design, std::span<const Vec3> scan,
                              const RegistrationOptions& options, int& chosen) {
  const std::vector<Eigen::Isometry3d> candidates =
      corner_pose_candidates(design.surface(), subsample(scan, kOutlinePoints));
  RegistrationOptions brief = options;
  brief.robust = RobustLoss::Trim;
  brief.trim_fraction = std::min(options.trim_fraction, 0.9);
  brief.edge_weight = 1.0;
  struct Round {
    std::size_t points;
    int iterations;
    int attempts;
    double keep_within;  // of the best score, for the next round
  };
  constexpr std::array<Round, 3> kRounds = {{{100, 4, 3, 3.0}, {400, 8, 6, 2.0}, {1000, 30, 12, 1.0}}};
  std::vector<std::size_t> alive;
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    if (!options.flipped || is_flipped(design.surface(), candidates[k]) == *options.flipped) {
      alive.push_back(k);
    }
  }
  std::vector<Eigen::Isometry3d> poses = candidates;
  std::vector<double> scores(candidates.size(), std::numeric_limits<double>::infinity());
  for (const Round& round : kRounds) {
    const std::vector<Vec3> points = subsample(scan, round.points);
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t k : alive) {
      std::tie(poses[k], scores[k]) =
          score_candidate(design, points, brief, poses[k], round.iterations, round.attempts);
      best = std::min(best, scores[k]);
    }
    std::vector<std::size_t> next;
    for (std::size_t k : alive) {
      if (scores[k] <= round.keep_within * best + 1e-9) next.push_back(k);
    }
    alive = std::move(next);
    if (alive.size() == 1) break;
  }
  chosen = static_cast<int>(*std::min_element(
      alive.begin(), alive.end(), [&](std::size_t a, std::size_t b) { return scores[a] < scores[b]; }));
  return poses[static_cast<std::size_t>(chosen)];
}

// Footpoint hints for every point of `points` from the footpoints of a subset of them (in
// the same scan frame): the subset point in the same cell of a grid over the subset's principal
// plane, when it lies at about the same height. Points without one (a plate folded over itself
// there, or a cell with no subset point) get no hint: a cold start.
std::vector<Vec2> hints_from_subset(std::span<const Vec3> points, std::span<const Vec3> subset,
                                    const std::vector<Footpoint>& footpoints,
                                    const Eigen::Isometry3d& design_from_scan,
                                    const HintCorrector& corrector, int threads) {
  std::vector<Vec2> hints(points.size(), Vec2(NAN, NAN));
  if (subset.size() < 16) return hints;
  const PrincipalFrame frame = principal_frame(subset);
  const Eigen::Matrix3d to_plane = frame.axes.transpose();
  Eigen::Vector2d lo(INFINITY, INFINITY), hi(-INFINITY, -INFINITY);
  std::vector<Vec3> local(subset.size());
  for (std::size_t k = 0; k < subset.size(); ++k) {
    local[k] = to_plane * (subset[k] - frame.centroid);
    lo = lo.cwiseMin(local[k].head<2>());
    hi = hi.cwiseMax(local[k].head<2>());
  }
  const Eigen::Vector2d size = (hi - lo).cwiseMax(1e-9);
  // About four subset points a cell (one in fifty cells is then empty: a cold start there).
  const double cell = std::sqrt(4.0 * size.x() * size.y() / static_cast<double>(subset.size()));
  if (!(cell > 0)) return hints;
  const auto nx = static_cast<std::size_t>(size.x() / cell) + 1;
  const auto ny = static_cast<std::size_t>(size.y() / cell) + 1;
  // What a hint needs of a cell's subset point, packed (the lookups are in random order).
  struct Cell {
    Vec2 uv = Vec2(NAN, NAN);
    Vec3 point = Vec3::Zero();  // its footpoint's point, design frame
    double height = 0;          // its height over the principal plane
  };
  std::vector<Cell> grid(nx * ny);
  const auto cell_of = [&](const Vec3& q, std::size_t& index) {
    const double fx = (q.x() - lo.x()) / cell, fy = (q.y() - lo.y()) / cell;
    if (!(fx >= 0 && fy >= 0 && fx < static_cast<double>(nx) && fy < static_cast<double>(ny))) {
      return false;
    }
    index = static_cast<std::size_t>(fy) * nx + static_cast<std::size_t>(fx);
    return true;
  };
  for (std::size_t k = 0; k < subset.size(); ++k) {
    std::size_t index = 0;
    if (cell_of(local[k], index)) {
      grid[index] = Cell{Vec2(footpoints[k].u, footpoints[k].v), footpoints[k].point, local[k].z()};
    }
  }
  for_points(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const Vec3 q = to_plane * (points[i] - frame.centroid);
      std::size_t index = 0;
      if (!cell_of(q, index)) continue;
      const Cell& c = grid[index];
      if (c.uv.allFinite() && std::abs(q.z() - c.height) < 2.0 * cell) {
        hints[i] = corrector.correct(c.uv, design_from_scan * points[i] - c.point);
      }
    }
  });
  return hints;
}

// Point-to-plane refinement on nested subsets of a large scan, coarse to fine, each level
// warm-started from the one before (pose and footpoints): the full scan then starts within its
// own noise of the answer and needs only a step or two. Returns the pose and footpoint hints
// for every scan point.
std::pair<Eigen::Isometry3d, std::vector<Vec2>> refine_on_subsets(
    const FootpointSolver& design, std::span<const Vec3> scan, const RegistrationOptions& options,
    Eigen::Isometry3d t, const HintCorrector& corrector) {
  std::vector<std::size_t> sizes;
  for (std::size_t m = kCoarsestSubset; m * 8 < scan.size(); m *= 10) sizes.push_back(m);
  std::vector<Vec3> previous;
  std::vector<Footpoint> previous_footpoints;
  for (std::size_t m : sizes) {
    const std::vector<Vec3> subset = subsample(scan, m);
    Aligner aligner(design, subset, options);
    aligner.set_footpoint_tolerance(kStartingPointTolerance_mm);
    aligner.set_hint_corrector(&corrector);
    if (!previous.empty()) {
      aligner.set_hints(hints_from_subset(subset, previous, previous_footpoints, t, corrector,
                                          options.threads));
    }
    int iterations = 0;
    bool converged = false;
    t = aligner.refine_point_to_plane(t, options.max_iterations, iterations, converged);
    previous = subset;
    previous_footpoints = aligner.footpoints();
  }
  return {t, hints_from_subset(scan, previous, previous_footpoints, t, corrector, options.threads)};
}

Result<void> check_is_plate(const BSplineSurface& design, std::span<const Vec3> scan) {
  if (scan.size() < 6) {
    return make_error(ErrorCode::InvalidInput,
                      "the scan has " + std::to_string(scan.size()) +
                          " points; a compare needs at least 6");
  }
  const PrincipalFrame frame = principal_frame(scan);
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
  const PrincipalFrame design_frame = principal_frame(samples);
  const double ratio = frame.spread_mm(0) / std::max(design_frame.spread_mm(0), 1e-9);
  if (ratio < 0.25 || ratio > 4.0) {
    std::ostringstream out;
    out.precision(4);
    out << "the scan is not this plate: it spans about " << 3.46 * frame.spread_mm(0)
        << " mm along its length, the design about " << 3.46 * design_frame.spread_mm(0)
        << " mm";
    return make_error(ErrorCode::InvalidInput, out.str());
  }
  return {};
}

// RobustLoss::Trim's reweighting step is on.
bool reweights(const RegistrationOptions& options) {
  return options.robust == RobustLoss::Trim && options.reweight_sigmas > 0;
}

// The chosen method's least-squares refinement of the aligner's scan from t (its iterations
// and convergence into the result). Under a reweighted trim: the trimmed fit, the gate set
// where it has settled, and the same refinement on the gated set from there (iterations counted
// together; a large scan's point-to-plane fit does both on one model of its interior).
Eigen::Isometry3d refine_least_squares(Aligner& aligner, Eigen::Isometry3d t,
                                       const RegistrationOptions& options,
                                       RegistrationResult& result) {
  const double gate_sigmas = reweights(options) ? options.reweight_sigmas : 0.0;
  const auto refine = [&](const Eigen::Isometry3d& from, int& iterations) {
    switch (options.method) {
      case RegistrationMethod::PointToPlane:
        return aligner.refine_point_to_plane(from, options.max_iterations, iterations,
                                             result.converged, gate_sigmas);
      case RegistrationMethod::Paper:
        return aligner.refine_paper(from, iterations, result.converged);
      case RegistrationMethod::Minimax:
        return aligner.refine_plane(from, options.max_iterations,
                                    [&] { return aligner.weights(); }, iterations,
                                    result.converged);
    }
    return from;
  };
  t = refine(t, result.iterations);
  if (gate_sigmas <= 0 || aligner.gated()) return t;
  aligner.gate_from_trimmed(gate_sigmas);
  int gated_iterations = 0;
  t = refine(t, gated_iterations);
  result.iterations += gated_iterations;
  return t;
}

// The points a minimax fit answers for, at the aligner's footpoints: under a robust loss every
// point but the scanner's stray returns (local_outliers), not the least-squares fit's inliers,
// since the points farthest off the design are what a minimax fit is about and a trim or a gate
// drops exactly those on a plate that is off its design.
std::vector<double> minimax_points(const Aligner& aligner, const RegistrationOptions& options) {
  const std::vector<Footpoint>& footpoints = aligner.footpoints();
  std::vector<double> counted(footpoints.size(), 1.0);
  if (options.robust == RobustLoss::None) return counted;
  LocalOutlierOptions judged;
  judged.threads = options.threads;
  const std::vector<char> stray = local_outliers(footpoints, aligner.heights(), judged);
  for (std::size_t i = 0; i < counted.size(); ++i) {
    if (stray[i]) counted[i] = 0.0;
  }
  return counted;
}

// A large scan's minimax fit works on the points that can reach its largest deviation: at
// first those within this share of it at the least-squares pose, checked on every point at the
// pose found and widened (the share halved) while a point outside the set ends above it.
constexpr double kMinimaxActiveShare = 0.5;
constexpr int kMinimaxWidenings = 4;

// The minimax fit of a large scan from the least-squares pose t, where the aligner's footpoints
// are: each round fits the points of `counted` within the share of the largest deviation on
// their own, from t, and returns once no counted point lies above the set's largest deviation
// there (the full scan's minimax then). Each round ends no higher than t on its set, which
// holds t's largest point, so the pose returned is never above t's largest deviation; if no
// round passes the check, t.
Eigen::Isometry3d refine_minimax_active(const FootpointSolver& design, std::span<const Vec3> scan,
                                        Aligner& aligner, const Eigen::Isometry3d& t,
                                        const std::vector<double>& counted,
                                        const RegistrationOptions& options, int& iterations) {
  const std::vector<Footpoint> at_t = aligner.footpoints();
  double top_mm = 0;
  for (std::size_t i = 0; i < at_t.size(); ++i) {
    if (counted[i] > 0) top_mm = std::max(top_mm, at_t[i].distance_mm);
  }
  double share = kMinimaxActiveShare;
  for (int round = 0; round <= kMinimaxWidenings; ++round, share *= 0.5) {
    std::vector<Vec3> active;
    std::vector<Vec2> hints;
    for (std::size_t i = 0; i < at_t.size(); ++i) {
      if (counted[i] > 0 && at_t[i].distance_mm >= share * top_mm) {
        active.push_back(scan[i]);
        hints.emplace_back(at_t[i].u, at_t[i].v);
      }
    }
    Aligner on_active(design, active, options);
    on_active.set_hints(std::move(hints));
    on_active.project(t);
    const Eigen::Isometry3d fit =
        on_active.refine_minimax(t, std::vector<double>(active.size(), 1.0), iterations);
    double active_max_mm = 0;
    for (const Footpoint& f : on_active.footpoints()) active_max_mm = std::max(active_max_mm, f.distance_mm);
    aligner.project(fit);
    double max_mm = 0;
    for (std::size_t i = 0; i < counted.size(); ++i) {
      if (counted[i] > 0) max_mm = std::max(max_mm, aligner.footpoints()[i].distance_mm);
    }
    if (max_mm <= active_max_mm) return fit;
  }
  aligner.project(t);
  return t;
}

// The chosen method's refinement of the aligner's scan from t, its iterations and convergence
// into the result; leaves the aligner's footpoints at the pose returned.
Eigen::Isometry3d refine_by_method(const FootpointSolver& design, std::span<const Vec3> scan,
                                   Aligner& aligner, Eigen::Isometry3d t,
                                   const RegistrationOptions& options, RegistrationResult& result) {
  t = refine_least_squares(aligner, t, options, result);
  if (options.method != RegistrationMethod::Minimax) return t;
  aligner.project(t);
  const std::vector<double> counted = minimax_points(aligner, options);
  if (scan.size() > kCoarseToFineAbove) {
    return refine_minimax_active(design, scan, aligner, t, counted, options, result.iterations);
  }
  return aligner.refine_minimax(t, counted, result.iterations);
}

// The result's account of the fit at the final pose t, where the aligner's footpoints are (they
// move into the result): side up, weights, deviation and the pose's own uncertainty.
void describe_fit(const BSplineSurface& design, Aligner& aligner, const Eigen::Isometry3d& t,
                  RegistrationResult& result) {
  result.design_from_scan = t;
  result.flipped = is_flipped(design, t);
  result.weights = aligner.weights();
  result.footpoints = aligner.take_footpoints();
  std::size_t kept = 0;
  for (double w : result.weights) kept += w > 0 ? 1 : 0;
  result.inlier_fraction = static_cast<double>(kept) / static_cast<double>(result.weights.size());
  result.stats = deviation_stats(std::span<const Footpoint>(result.footpoints));
  aligner.pose_uncertainty(result.weights, result);
}

// === Dual alignment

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

const char* to_string(RegistrationMethod method) {
  switch (method) {
    case RegistrationMethod::PointToPlane: return "point-to-plane";
    case RegistrationMethod::Paper: return "paper";
    case RegistrationMethod::Minimax: return "minimax";
  }
  return "point-to-plane";
}

const char* to_string(RobustLoss loss) {
  switch (loss) {
    case RobustLoss::None: return "none";
    case RobustLoss::Trim: return "trim";
    case RobustLoss::Huber: return "huber";
    case RobustLoss::Tukey: return "tukey";
  }
  return "none";
}

std::optional<RegistrationMethod> parse_registration_method(std::string_view text) {
  for (auto m : {RegistrationMethod::PointToPlane, RegistrationMethod::Paper,
                 RegistrationMethod::Minimax}) {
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

Result<DualAlignmentResult> align_dual(const FootpointSolver& design,
                                       const FootpointSolver& developed,
                                       std::span<const Vec3> scan, const Eigen::Isometry3d& start,
                                       const DualAlignmentOptions& options) {
  if (scan.size() < 3) {
    return make_error(ErrorCode::InvalidInput,
                      "dual alignment needs at least 3 scan points, got " +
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

Eigen::Isometry3d horn_rigid_transform(std::span<const Vec3> from, std::span<const Vec3> to,
                                       std::span<const double> weights) {
  HF_EXPECTS(from.size() == to.size() && !from.empty());
  HF_EXPECTS(weights.empty() || weights.size() == from.size());
  Vec3 cf = Vec3::Zero(), ct = Vec3::Zero();
  double total = 0;
  for (std::size_t i = 0; i < from.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    cf += w * from[i];
    ct += w * to[i];
    total += w;
  }
  HF_EXPECTS(total > 0);
  cf /= total;
  ct /= total;
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();  // cross-covariance, paper Eq. 8
  for (std::size_t i = 0; i < from.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    m += w * (from[i] - cf) * (to[i] - ct).transpose();
  }
  // Horn's symmetric 4x4 matrix (paper Eq. 10); its top eigenvector is the rotation quaternion.
  Eigen::Matrix4d n;
  const double sxx = m(0, 0), sxy = m(0, 1), sxz = m(0, 2);
  const double syx = m(1, 0), syy = m(1, 1), syz = m(1, 2);
  const double szx = m(2, 0), szy = m(2, 1), szz = m(2, 2);
  n << sxx + syy + szz, syz - szy, szx - sxz, sxy - syx,  //
      syz - szy, sxx - syy - szz, sxy + syx, szx + sxz,   //
      szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy,  //
      sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(n);
  const Eigen::Vector4d q = solver.eigenvectors().col(3);
  const Eigen::Quaterniond rotation(q(0), q(1), q(2), q(3));
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = rotation.normalized().toRotationMatrix();
  t.translation() = ct - t.linear() * cf;
  return t;
}

std::vector<Eigen::Isometry3d> corner_pose_candidates(const BSplineSurface& design,
                                                      std::span<const Vec3> scan) {
  if (scan.size() < 8) return {};
  const PrincipalFrame frame = principal_frame(scan);
  std::vector<Vec2> plan(scan.size());
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const Vec3 d = frame.axes.transpose() * (scan[i] - frame.centroid);
    plan[i] = Vec2(d.x(), d.y());
  }
  const std::array<std::size_t, 4> corner = largest_quadrilateral(plan, convex_hull(plan));
  const ParamDomain dom = design.domain();
  // The design's corners in cyclic order around its boundary.
  const std::array<Vec3, 4> design_corners = {
      design.point(dom.u_min, dom.v_min), design.point(dom.u_max, dom.v_min),
      design.point(dom.u_max, dom.v_max), design.point(dom.u_min, dom.v_max)};
  std::vector<Eigen::Isometry3d> candidates;
  for (int reversed = 0; reversed < 2; ++reversed) {
    for (int shift = 0; shift < 4; ++shift) {
      std::array<Vec3, 4> from{};
      for (int k = 0; k < 4; ++k) {
        const int index = reversed ? (shift - k + 8) % 4 : (shift + k) % 4;
        from[static_cast<std::size_t>(k)] = scan[corner[static_cast<std::size_t>(index)]];
      }
      candidates.push_back(horn_rigid_transform(from, design_corners));
    }
  }
  return candidates;
}

Result<RegistrationResult> register_scan(const FootpointSolver& design,
                                         std::span<const Vec3> scan,
                                         const RegistrationOptions& options) {
  if (auto plate = check_is_plate(design.surface(), scan); !plate) {
    return tl::unexpected(plate.error());
  }
  RegistrationResult result;
  result.method = options.method;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (options.design_from_scan_hint) {
    t = *options.design_from_scan_hint;
  } else {
    t = search_pose(design, scan, options, result.pose_candidate);
  }

  std::vector<Vec2> hints;
  std::optional<HintCorrector> corrector;
  if (options.method != RegistrationMethod::Paper && scan.size() > kCoarseToFineAbove) {
    corrector.emplace(design);
    std::tie(t, hints) = refine_on_subsets(design, scan, options, t, *corrector);
  }

  Aligner aligner(design, scan, options);
  if (!hints.empty()) aligner.set_hints(std::move(hints));
  if (corrector) aligner.set_hint_corrector(&*corrector);
  t = refine_by_method(design, scan, aligner, t, options, result);
  describe_fit(design.surface(), aligner, t, result);
  return result;
}

}  // namespace hullform::geometry
