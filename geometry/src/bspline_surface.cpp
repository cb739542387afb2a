#include "hullform/geometry/bspline_surface.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "bspline_basis.hpp"
#include "hullform/core/expects.hpp"

namespace hullform::geometry {
namespace {

using detail::BasisDerivatives;

// Gauss-Legendre nodes/weights on [-1, 1], 8 points.
constexpr double kGaussNodes[8] = {-0.9602898564975363, -0.7966664774136267, -0.5255324099163290,
                                   -0.1834346424956498, 0.1834346424956498,  0.5255324099163290,
                                   0.7966664774136267,  0.9602898564975363};
constexpr double kGaussWeights[8] = {0.1012285362903763, 0.2223810344533745, 0.3137066458778873,
                                     0.3626837833783620, 0.3626837833783620, 0.3137066458778873,
                                     0.2223810344533745, 0.1012285362903763};

std::vector<double> distinct_values(const std::vector<double>& knots) {
  std::vector<double> out;
  for (double k : knots) {
    if (out.empty() || k != out.back()) out.push_back(k);
  }
  return out;
}

// Inserts knot t once into the homogeneous control polygon `pw` (Boehm, NURBS Book A5.1 with r=1).
void insert_knot_once(int degree, std::vector<double>& knots, std::vector<Eigen::Vector4d>& pw,
                      double t) {
  const int n = static_cast<int>(pw.size());
  const int k = detail::find_span(knots, degree, n, t);
  int s = 0;
  for (double knot : knots) s += (knot == t) ? 1 : 0;
  std::vector<Eigen::Vector4d> q(pw.size() + 1);
  for (int i = 0; i <= k - degree; ++i)
    q[static_cast<std::size_t>(i)] = pw[static_cast<std::size_t>(i)];
  for (int i = k - s; i < n; ++i)
    q[static_cast<std::size_t>(i + 1)] = pw[static_cast<std::size_t>(i)];
  for (int i = k - degree + 1; i <= k - s; ++i) {
    const double alpha =
        (t - knots[static_cast<std::size_t>(i)]) /
        (knots[static_cast<std::size_t>(i + degree)] - knots[static_cast<std::size_t>(i)]);
    q[static_cast<std::size_t>(i)] = alpha * pw[static_cast<std::size_t>(i)] +
                                     (1.0 - alpha) * pw[static_cast<std::size_t>(i - 1)];
  }
  knots.insert(knots.begin() + k + 1, t);
  pw = std::move(q);
}

int multiplicity(const std::vector<double>& knots, double t) {
  return static_cast<int>(std::count(knots.begin(), knots.end(), t));
}

}  // namespace

std::optional<std::string> BSplineSurface::check_definition(int degree_u, int degree_v,
                                                            const std::vector<double>& knots_u,
                                                            const std::vector<double>& knots_v,
                                                            int n_u, int n_v,
                                                            const std::vector<Vec3>& points,
                                                            const std::vector<double>& weights) {
  std::vector<std::string> problems;
  if (degree_u < 1 || degree_u > kMaxDegree || degree_v < 1 || degree_v > kMaxDegree) {
    std::ostringstream out;
    out << "degree [" << degree_u << ", " << degree_v << "] is outside 1.." << kMaxDegree;
    problems.push_back(out.str());
  } else if (n_u < degree_u + 1 || n_v < degree_v + 1) {
    std::ostringstream out;
    out << "control net " << n_u << " x " << n_v << " is too small for degree [" << degree_u << ", "
        << degree_v << "] (needs at least " << degree_u + 1 << " x " << degree_v + 1 << ")";
    problems.push_back(out.str());
  } else {
    detail::check_knots("knots_u", degree_u, n_u, knots_u, problems);
    detail::check_knots("knots_v", degree_v, n_v, knots_v, problems);
  }
  const std::size_t count =
      n_u > 0 && n_v > 0 ? static_cast<std::size_t>(n_u) * static_cast<std::size_t>(n_v) : 0;
  if (points.size() != count) {
    std::ostringstream out;
    out << "control net has " << points.size() << " points, expected " << n_u << " x " << n_v;
    problems.push_back(out.str());
  } else {
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (!points[i].allFinite()) {
        std::ostringstream out;
        out << "control point [" << i / static_cast<std::size_t>(n_v) << "]["
            << i % static_cast<std::size_t>(n_v) << "] is not finite";
        problems.push_back(out.str());
        break;
      }
    }
  }
  if (!weights.empty()) {
    if (weights.size() != count) {
      std::ostringstream out;
      out << "weights has " << weights.size() << " values, expected " << n_u << " x " << n_v;
      problems.push_back(out.str());
    } else {
      for (std::size_t i = 0; i < weights.size(); ++i) {
        if (!(weights[i] > 0.0) || !std::isfinite(weights[i])) {
          std::ostringstream out;
          out << "weight [" << i / static_cast<std::size_t>(n_v) << "]["
              << i % static_cast<std::size_t>(n_v) << "] = " << weights[i]
              << " must be positive and finite";
          problems.push_back(out.str());
          break;
        }
      }
    }
  }
  if (problems.empty()) return std::nullopt;
  std::string message = problems.front();
  for (std::size_t i = 1; i < problems.size(); ++i) message += "; " + problems[i];
  return message;
}

BSplineSurface::BSplineSurface(int degree_u, int degree_v, std::vector<double> knots_u,
                               std::vector<double> knots_v, int n_u, int n_v,
                               std::vector<Vec3> points, std::vector<double> weights)
    : degree_u_(degree_u),
      degree_v_(degree_v),
      n_u_(n_u),
      n_v_(n_v),
      knots_u_(std::move(knots_u)),
      knots_v_(std::move(knots_v)),
      points_(std::move(points)),
      weights_(std::move(weights)) {
  const auto problem =
      check_definition(degree_u_, degree_v_, knots_u_, knots_v_, n_u_, n_v_, points_, weights_);
  if (problem) throw std::logic_error("invalid B-spline surface: " + *problem);
  // All-equal weights are a polynomial surface; drop them so evaluation takes the fast path.
  if (!weights_.empty() &&
      std::all_of(weights_.begin(), weights_.end(), [&](double w) { return w == weights_[0]; })) {
    weights_.clear();
  }
}

ParamDomain BSplineSurface::domain() const {
  return {knots_u_.front(), knots_u_.back(), knots_v_.front(), knots_v_.back()};
}

std::vector<double> BSplineSurface::breakpoints_u() const { return distinct_values(knots_u_); }
std::vector<double> BSplineSurface::breakpoints_v() const { return distinct_values(knots_v_); }

Vec3 BSplineSurface::point(double u, double v) const {
  u = detail::clamp_param(u, knots_u_.front(), knots_u_.back());
  v = detail::clamp_param(v, knots_v_.front(), knots_v_.back());
  BasisDerivatives bu;
  BasisDerivatives bv;
  detail::basis_values(knots_u_, degree_u_, detail::find_span(knots_u_, degree_u_, n_u_, u), u, bu);
  detail::basis_values(knots_v_, degree_v_, detail::find_span(knots_v_, degree_v_, n_v_, v), v, bv);
  Vec3 a = Vec3::Zero();
  double w = 0.0;
  for (int r = 0; r <= degree_u_; ++r) {
    const int i = bu.span - degree_u_ + r;
    Vec3 row = Vec3::Zero();
    double row_w = 0.0;
    for (int s = 0; s <= degree_v_; ++s) {
      const int j = bv.span - degree_v_ + s;
      const double b = bv.ders[0][static_cast<std::size_t>(s)] * weight(i, j);
      row += b * control_point(i, j);
      row_w += b;
    }
    a += bu.ders[0][static_cast<std::size_t>(r)] * row;
    w += bu.ders[0][static_cast<std::size_t>(r)] * row_w;
  }
  return a / w;
}

SurfaceDerivatives BSplineSurface::derivatives(double u, double v) const {
  u = detail::clamp_param(u, knots_u_.front(), knots_u_.back());
  v = detail::clamp_param(v, knots_v_.front(), knots_v_.back());
  BasisDerivatives bu;
  BasisDerivatives bv;
  detail::basis_derivatives(knots_u_, degree_u_, detail::find_span(knots_u_, degree_u_, n_u_, u), u,
                            2, bu);
  detail::basis_derivatives(knots_v_, degree_v_, detail::find_span(knots_v_, degree_v_, n_v_, v), v,
                            2, bv);
  // Sum over v first: t[k] = sum_s Nv^(k)_s P_rs for each row r, then over u.
  Vec3 a[3][3];  // a[ku][kv] homogeneous numerator derivatives
  double w[3][3] = {};
  for (auto& row : a)
    for (auto& x : row) x.setZero();
  const bool rational = is_rational();
  for (int r = 0; r <= degree_u_; ++r) {
    const int i = bu.span - degree_u_ + r;
    Vec3 t[3] = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
    double tw[3] = {0, 0, 0};
    for (int s = 0; s <= degree_v_; ++s) {
      const int j = bv.span - degree_v_ + s;
      const Vec3& p = control_point(i, j);
      const double wt = rational ? weights_[index(i, j)] : 1.0;
      for (std::size_t k = 0; k < 3; ++k) {
        const double b = bv.ders[k][static_cast<std::size_t>(s)] * wt;
        t[k] += b * p;
        tw[k] += b;
      }
    }
    for (std::size_t ku = 0; ku < 3; ++ku) {
      const double b = bu.ders[ku][static_cast<std::size_t>(r)];
      for (std::size_t kv = 0; ku + kv < 3; ++kv) {
        a[ku][kv] += b * t[kv];
        w[ku][kv] += b * tw[kv];
      }
    }
  }
  SurfaceDerivatives d;
  if (!rational) {
    d.point = a[0][0];
    d.du = a[1][0];
    d.dv = a[0][1];
    d.duu = a[2][0];
    d.duv = a[1][1];
    d.dvv = a[0][2];
    return d;
  }
  // Quotient rule for S = A / w (NURBS Book A4.4).
  const double inv_w = 1.0 / w[0][0];
  d.point = a[0][0] * inv_w;
  d.du = (a[1][0] - w[1][0] * d.point) * inv_w;
  d.dv = (a[0][1] - w[0][1] * d.point) * inv_w;
  d.duu = (a[2][0] - 2.0 * w[1][0] * d.du - w[2][0] * d.point) * inv_w;
  d.duv = (a[1][1] - w[1][0] * d.dv - w[0][1] * d.du - w[1][1] * d.point) * inv_w;
  d.dvv = (a[0][2] - 2.0 * w[0][1] * d.dv - w[0][2] * d.point) * inv_w;
  return d;
}

Vec3 BSplineSurface::normal(double u, double v) const {
  const ParamDomain dom = domain();
  u = detail::clamp_param(u, dom.u_min, dom.u_max);
  v = detail::clamp_param(v, dom.v_min, dom.v_max);
  return normal(derivatives(u, v), u, v);
}

Vec3 BSplineSurface::normal(const SurfaceDerivatives& d, double u, double v) const {
  const auto unit_if_defined = [](const Vec3& n, double scale2) -> std::optional<Vec3> {
    const double len2 = n.squaredNorm();
    if (len2 > 1e-20 * scale2 * scale2 && len2 > 0.0) return n / std::sqrt(len2);
    return std::nullopt;
  };
  const double scale2 = d.du.squaredNorm() + d.dv.squaredNorm();
  if (auto n = unit_if_defined(d.du.cross(d.dv), scale2)) return *n;
  // A collapsed row (S_v = 0 along u = const, as at a sphere's pole) or column: near it
  // S_v ~ (u - u_edge) S_uv, so the normal's limit is +-S_u x S_uv, signed by the side the
  // domain lies on (l'Hopital).
  const ParamDomain dom = domain();
  const double uc = 0.5 * (dom.u_min + dom.u_max);
  const double vc = 0.5 * (dom.v_min + dom.v_max);
  if (d.dv.squaredNorm() <= d.du.squaredNorm()) {
    const double side = u < uc ? 1.0 : -1.0;
    if (auto n = unit_if_defined(side * d.du.cross(d.duv), scale2 + d.duv.squaredNorm())) return *n;
  } else {
    const double side = v < vc ? 1.0 : -1.0;
    if (auto n = unit_if_defined(side * d.duv.cross(d.dv), scale2 + d.duv.squaredNorm())) return *n;
  }
  // Anything else degenerate: step towards the domain centre until the normal is defined.
  for (double step : {1e-7, 1e-5, 1e-3, 1e-2, 1e-1, 0.5}) {
    const SurfaceDerivatives e = derivatives(u + step * (uc - u), v + step * (vc - v));
    if (auto n = unit_if_defined(e.du.cross(e.dv), e.du.squaredNorm() + e.dv.squaredNorm())) {
      return *n;
    }
  }
  return Vec3::UnitZ();
}

FundamentalForms BSplineSurface::fundamental_forms(double u, double v) const {
  const SurfaceDerivatives d = derivatives(u, v);
  const Vec3 n = normal(u, v);
  FundamentalForms f;
  f.E = d.du.dot(d.du);
  f.F = d.du.dot(d.dv);
  f.G = d.dv.dot(d.dv);
  f.L = d.duu.dot(n);
  f.M = d.duv.dot(n);
  f.N = d.dvv.dot(n);
  return f;
}

Curvatures BSplineSurface::curvatures(double u, double v) const {
  const SurfaceDerivatives d = derivatives(u, v);
  const FundamentalForms f = fundamental_forms(u, v);
  Curvatures c;
  const double det_i = f.E * f.G - f.F * f.F;
  if (!(det_i > 0.0)) return c;  // degenerate metric: no curvature defined, report zeros
  c.gaussian_per_mm2 = (f.L * f.N - f.M * f.M) / det_i;
  c.mean_per_mm = (f.E * f.N - 2.0 * f.F * f.M + f.G * f.L) / (2.0 * det_i);
  const double disc = std::sqrt(std::max(0.0, c.mean_per_mm * c.mean_per_mm - c.gaussian_per_mm2));
  c.k1_per_mm = c.mean_per_mm + disc;
  c.k2_per_mm = c.mean_per_mm - disc;
  // Principal directions: eigenvectors of the shape operator I^-1 II in (u, v) coordinates.
  Eigen::Matrix2d first;
  first << f.E, f.F, f.F, f.G;
  Eigen::Matrix2d second;
  second << f.L, f.M, f.M, f.N;
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix2d> solver(second, first);
  if (solver.info() == Eigen::Success) {
    // Eigen sorts ascending: column 1 belongs to k1 (the larger).
    const Eigen::Vector2d e1 = solver.eigenvectors().col(1);
    const Eigen::Vector2d e2 = solver.eigenvectors().col(0);
    c.dir1 = (e1.x() * d.du + e1.y() * d.dv).normalized();
    c.dir2 = (e2.x() * d.du + e2.y() * d.dv).normalized();
    c.k1_per_mm = solver.eigenvalues()(1);
    c.k2_per_mm = solver.eigenvalues()(0);
    // Umbilic or round-off: make dir2 exactly orthogonal to dir1 in the tangent plane.
    const Vec3 n = d.du.cross(d.dv).normalized();
    c.dir2 = n.cross(c.dir1).normalized();
  }
  return c;
}

double BSplineSurface::area_mm2() const {
  const std::vector<double> bu = breakpoints_u();
  const std::vector<double> bv = breakpoints_v();
  constexpr int kSubdivisions = 4;
  double area = 0.0;
  for (std::size_t a = 0; a + 1 < bu.size(); ++a) {
    for (int sa = 0; sa < kSubdivisions; ++sa) {
      const double u0 = bu[a] + (bu[a + 1] - bu[a]) * sa / kSubdivisions;
      const double u1 = bu[a] + (bu[a + 1] - bu[a]) * (sa + 1) / kSubdivisions;
      for (std::size_t b = 0; b + 1 < bv.size(); ++b) {
        for (int sb = 0; sb < kSubdivisions; ++sb) {
          const double v0 = bv[b] + (bv[b + 1] - bv[b]) * sb / kSubdivisions;
          const double v1 = bv[b] + (bv[b + 1] - bv[b]) * (sb + 1) / kSubdivisions;
          double sum = 0.0;
          for (int i = 0; i < 8; ++i) {
            const double u = 0.5 * (u0 + u1) + 0.5 * (u1 - u0) * kGaussNodes[i];
            for (int j = 0; j < 8; ++j) {
              const double v = 0.5 * (v0 + v1) + 0.5 * (v1 - v0) * kGaussNodes[j];
              const SurfaceDerivatives d = derivatives(u, v);
              sum += kGaussWeights[i] * kGaussWeights[j] * d.du.cross(d.dv).norm();
            }
          }
          area += sum * 0.25 * (u1 - u0) * (v1 - v0);
        }
      }
    }
  }
  return area;
}

Box3 BSplineSurface::control_box() const {
  Box3 box;
  for (const Vec3& p : points_) box.extend(p);
  return box;
}

BSplineCurve BSplineSurface::boundary(SurfaceEdge edge) const {
  std::vector<Vec3> points;
  std::vector<double> weights;
  const bool along_v = edge == SurfaceEdge::UMin || edge == SurfaceEdge::UMax;
  if (along_v) {
    const int i = edge == SurfaceEdge::UMin ? 0 : n_u_ - 1;
    for (int j = 0; j < n_v_; ++j) {
      points.push_back(control_point(i, j));
      if (is_rational()) weights.push_back(weight(i, j));
    }
    return BSplineCurve(degree_v_, knots_v_, std::move(points), std::move(weights));
  }
  const int j = edge == SurfaceEdge::VMin ? 0 : n_v_ - 1;
  for (int i = 0; i < n_u_; ++i) {
    points.push_back(control_point(i, j));
    if (is_rational()) weights.push_back(weight(i, j));
  }
  return BSplineCurve(degree_u_, knots_u_, std::move(points), std::move(weights));
}

BSplineSurface BSplineSurface::with_knot_u(double u, int times) const {
  HF_EXPECTS(u >= knots_u_.front() && u <= knots_u_.back());
  const int room = degree_u_ - multiplicity(knots_u_, u);
  const int count = std::min(times, std::max(room, 0));
  if (count <= 0 || u == knots_u_.front() || u == knots_u_.back()) return *this;
  std::vector<double> new_knots;
  std::vector<std::vector<Eigen::Vector4d>> columns(static_cast<std::size_t>(n_v_));
  for (int j = 0; j < n_v_; ++j) {
    std::vector<Eigen::Vector4d> pw;
    for (int i = 0; i < n_u_; ++i) {
      const double w = weight(i, j);
      pw.emplace_back(control_point(i, j).x() * w, control_point(i, j).y() * w,
                      control_point(i, j).z() * w, w);
    }
    std::vector<double> knots = knots_u_;
    for (int k = 0; k < count; ++k) insert_knot_once(degree_u_, knots, pw, u);
    columns[static_cast<std::size_t>(j)] = std::move(pw);
    new_knots = std::move(knots);
  }
  const int new_n_u = n_u_ + count;
  std::vector<Vec3> points(static_cast<std::size_t>(new_n_u * n_v_));
  std::vector<double> weights(is_rational() ? points.size() : 0);
  for (int i = 0; i < new_n_u; ++i) {
    for (int j = 0; j < n_v_; ++j) {
      const Eigen::Vector4d& pw = columns[static_cast<std::size_t>(j)][static_cast<std::size_t>(i)];
      const std::size_t k = static_cast<std::size_t>(i * n_v_ + j);
      points[k] = pw.head<3>() / pw.w();
      if (is_rational()) weights[k] = pw.w();
    }
  }
  return BSplineSurface(degree_u_, degree_v_, std::move(new_knots), knots_v_, new_n_u, n_v_,
                        std::move(points), std::move(weights));
}

namespace {
// The surface with u and v exchanged (net transposed), so v-operations reuse the u code.
BSplineSurface swapped(const BSplineSurface& s) {
  std::vector<Vec3> points;
  std::vector<double> weights;
  for (int j = 0; j < s.count_v(); ++j) {
    for (int i = 0; i < s.count_u(); ++i) {
      points.push_back(s.control_point(i, j));
      if (s.is_rational()) weights.push_back(s.weight(i, j));
    }
  }
  return BSplineSurface(s.degree_v(), s.degree_u(), s.knots_v(), s.knots_u(), s.count_v(),
                        s.count_u(), std::move(points), std::move(weights));
}

// Keeps the u-range [u0, u1] of a surface whose knots already hold u0 and u1 with
// multiplicity >= degree (or at the ends).
BSplineSurface crop_u(const BSplineSurface& s, double u0, double u1) {
  const std::vector<double>& knots = s.knots_u();
  const int p = s.degree_u();
  // a: C(u0) = P_{a-1} where a is the first of the last p copies of u0.
  const int last_u0 =
      static_cast<int>(std::upper_bound(knots.begin(), knots.end(), u0) - knots.begin()) - 1;
  const int a = last_u0 - p + 1;
  const int b = static_cast<int>(std::lower_bound(knots.begin(), knots.end(), u1) - knots.begin());
  std::vector<double> new_knots(static_cast<std::size_t>(p + 1), u0);
  for (int k = last_u0 + 1; k < b; ++k) new_knots.push_back(knots[static_cast<std::size_t>(k)]);
  for (int k = 0; k <= p; ++k) new_knots.push_back(u1);
  std::vector<Vec3> points;
  std::vector<double> weights;
  for (int i = a - 1; i <= b - 1; ++i) {
    for (int j = 0; j < s.count_v(); ++j) {
      points.push_back(s.control_point(i, j));
      if (s.is_rational()) weights.push_back(s.weight(i, j));
    }
  }
  return BSplineSurface(p, s.degree_v(), std::move(new_knots), s.knots_v(), b - a + 1, s.count_v(),
                        std::move(points), std::move(weights));
}
}  // namespace

BSplineSurface BSplineSurface::with_knot_v(double v, int times) const {
  return swapped(swapped(*this).with_knot_u(v, times));
}

BSplineSurface BSplineSurface::sub_patch(double u0, double u1, double v0, double v1) const {
  const ParamDomain dom = domain();
  HF_EXPECTS(u0 >= dom.u_min && u1 <= dom.u_max && u0 < u1);
  HF_EXPECTS(v0 >= dom.v_min && v1 <= dom.v_max && v0 < v1);
  BSplineSurface s = with_knot_u(u0, degree_u_).with_knot_u(u1, degree_u_);
  s = crop_u(s, u0, u1);
  BSplineSurface t = swapped(s).with_knot_u(v0, degree_v_).with_knot_u(v1, degree_v_);
  t = crop_u(t, v0, v1);
  return swapped(t);
}

BSplineSurface BSplineSurface::transformed(const Eigen::Isometry3d& to_from_from) const {
  std::vector<Vec3> points = points_;
  for (Vec3& p : points) p = to_from_from * p;
  return BSplineSurface(degree_u_, degree_v_, knots_u_, knots_v_, n_u_, n_v_, std::move(points),
                        weights_);
}

BSplineSurface BSplineSurface::scaled(double factor) const {
  HF_EXPECTS(factor > 0.0 && std::isfinite(factor));
  std::vector<Vec3> points = points_;
  for (Vec3& p : points) p *= factor;
  return BSplineSurface(degree_u_, degree_v_, knots_u_, knots_v_, n_u_, n_v_, std::move(points),
                        weights_);
}

}  // namespace hullform::geometry
