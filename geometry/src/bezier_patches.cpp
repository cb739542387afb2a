#include "bezier_patches.hpp"

#include <algorithm>

namespace hullform::geometry::detail {
namespace {

// Bernstein basis of degree P at t with first and second t-derivatives.
template <int P>
struct Bernstein {
  double b[3][P + 1];
  explicit Bernstein(double t) {
    const double s = 1.0 - t;
    double level[P + 1][P + 1];
    level[0][0] = 1.0;
    for (int k = 1; k <= P; ++k) {
      level[k][0] = s * level[k - 1][0];
      for (int i = 1; i < k; ++i) level[k][i] = s * level[k - 1][i] + t * level[k - 1][i - 1];
      level[k][k] = t * level[k - 1][k - 1];
    }
    for (int i = 0; i <= P; ++i) {
      b[0][i] = level[P][i];
      const double left1 = i >= 1 ? level[P - 1][i - 1] : 0.0;
      const double here1 = i <= P - 1 ? level[P - 1][i] : 0.0;
      b[1][i] = P * (left1 - here1);
      if constexpr (P >= 2) {
        const double l2 = i >= 2 ? level[P - 2][i - 2] : 0.0;
        const double m2 = (i >= 1 && i - 1 <= P - 2) ? level[P - 2][i - 1] : 0.0;
        const double r2 = i <= P - 2 ? level[P - 2][i] : 0.0;
        b[2][i] = P * (P - 1) * (l2 - 2.0 * m2 + r2);
      } else {
        b[2][i] = 0.0;
      }
    }
  }
};

}  // namespace

BezierPatches::BezierPatches(const BSplineSurface& surface)
    : degree_u_(surface.degree_u()),
      degree_v_(surface.degree_v()),
      rational_(surface.is_rational()),
      breaks_u_(surface.breakpoints_u()),
      breaks_v_(surface.breakpoints_v()),
      evaluator_(&BezierPatches::evaluate_any),
      fallback_(&surface) {
  const int p = degree_u_;
  const int q = degree_v_;
  auto select = [&]<int P, int Q>() {
    if (p == P && q == Q) {
      evaluator_ =
          rational_ ? &BezierPatches::evaluate<P, Q, true> : &BezierPatches::evaluate<P, Q, false>;
    }
  };
  [&]<int... I>(std::integer_sequence<int, I...>) {
    (([&]<int P>(std::integral_constant<int, P>) {
       [&]<int... J>(std::integer_sequence<int, J...>) {
         (select.template operator()<P, J + 1>(), ...);
       }
       (std::make_integer_sequence<int, 5>{});
     }(std::integral_constant<int, I + 1>{})),
     ...);
  }
  (std::make_integer_sequence<int, 5>{});
  if (evaluator_ == &BezierPatches::evaluate_any) return;  // degree > 5: evaluate the B-spline

  // Bezier extraction: raise every interior breakpoint to multiplicity p (resp. q).
  BSplineSurface full = surface;
  for (std::size_t a = 1; a + 1 < breaks_u_.size(); ++a) full = full.with_knot_u(breaks_u_[a], p);
  for (std::size_t b = 1; b + 1 < breaks_v_.size(); ++b) full = full.with_knot_v(breaks_v_[b], q);
  const int patches_u = static_cast<int>(breaks_u_.size()) - 1;
  const int patches_v = static_cast<int>(breaks_v_.size()) - 1;
  points_.reserve(static_cast<std::size_t>(patches_u * patches_v * (p + 1) * (q + 1)));
  for (int a = 0; a < patches_u; ++a) {
    for (int b = 0; b < patches_v; ++b) {
      for (int r = 0; r <= p; ++r) {
        for (int s = 0; s <= q; ++s) {
          const int i = a * p + r;
          const int j = b * q + s;
          const double w = full.weight(i, j);
          const Vec3& c = full.control_point(i, j);
          points_.push_back(rational_ ? Homogeneous{c.x() * w, c.y() * w, c.z() * w, w}
                                      : Homogeneous{c.x(), c.y(), c.z(), 1.0});
        }
      }
    }
  }
  fallback_ = nullptr;
}

SurfaceDerivatives BezierPatches::derivatives(double u, double v) const {
  return evaluator_(*this, u, v);
}

SurfaceDerivatives BezierPatches::evaluate_any(const BezierPatches& self, double u, double v) {
  return self.fallback_->derivatives(u, v);
}

int BezierPatches::locate(const std::vector<double>& breaks, double& t, double& inv_length) {
  const double lo = breaks.front();
  const double hi = breaks.back();
  if (!(t >= lo)) t = lo;  // also NaN
  if (t > hi) t = hi;
  const auto last = static_cast<int>(breaks.size()) - 2;
  int index =
      static_cast<int>(std::upper_bound(breaks.begin() + 1, breaks.end() - 1, t) - breaks.begin()) -
      1;
  index = std::clamp(index, 0, last);
  const double a = breaks[static_cast<std::size_t>(index)];
  const double b = breaks[static_cast<std::size_t>(index + 1)];
  inv_length = 1.0 / (b - a);
  t = (t - a) * inv_length;
  return index;
}

template <int P, int Q, bool Rational>
SurfaceDerivatives BezierPatches::evaluate(const BezierPatches& self, double u, double v) {
  double su = 0;
  double sv = 0;
  const int a = locate(self.breaks_u_, u, su);
  const int b = locate(self.breaks_v_, v, sv);
  const Bernstein<P> bu(u);
  const Bernstein<Q> bv(v);
  const auto patches_v = static_cast<int>(self.breaks_v_.size()) - 1;
  const Homogeneous* net =
      self.points_.data() + static_cast<std::ptrdiff_t>((a * patches_v + b) * (P + 1) * (Q + 1));
  constexpr int kDims = Rational ? 4 : 3;
  double acc[3][3][kDims] = {};  // acc[ku][kv][dim]
  for (int r = 0; r <= P; ++r) {
    double row[3][kDims] = {};
    for (int s = 0; s <= Q; ++s) {
      const Homogeneous& c = net[r * (Q + 1) + s];
      const double coords[4] = {c.x, c.y, c.z, c.w};
      for (int kv = 0; kv < 3; ++kv) {
        for (int dim = 0; dim < kDims; ++dim) row[kv][dim] += bv.b[kv][s] * coords[dim];
      }
    }
    for (int ku = 0; ku < 3; ++ku) {
      for (int kv = 0; ku + kv < 3; ++kv) {
        for (int dim = 0; dim < kDims; ++dim) acc[ku][kv][dim] += bu.b[ku][r] * row[kv][dim];
      }
    }
  }
  // Plain arithmetic here: GCC 12 flags Eigen temporaries in this template as uninitialised.
  const double scale[3][3] = {{1.0, sv, sv * sv}, {su, su * sv, 0.0}, {su * su, 0.0, 0.0}};
  double c[3][3][4] = {};  // derivatives of the numerator (and w), chain rule applied
  for (int ku = 0; ku < 3; ++ku) {
    for (int kv = 0; ku + kv < 3; ++kv) {
      for (int dim = 0; dim < kDims; ++dim) c[ku][kv][dim] = acc[ku][kv][dim] * scale[ku][kv];
    }
  }
  double out[6][3];  // S, Su, Sv, Suu, Suv, Svv
  for (int dim = 0; dim < 3; ++dim) {
    if constexpr (!Rational) {
      out[0][dim] = c[0][0][dim];
      out[1][dim] = c[1][0][dim];
      out[2][dim] = c[0][1][dim];
      out[3][dim] = c[2][0][dim];
      out[4][dim] = c[1][1][dim];
      out[5][dim] = c[0][2][dim];
    } else {
      // Quotient rule for S = A / w (NURBS Book A4.4).
      const double inv_w = 1.0 / c[0][0][3];
      const double wu = c[1][0][3], wv = c[0][1][3];
      const double s0 = c[0][0][dim] * inv_w;
      const double s_u = (c[1][0][dim] - wu * s0) * inv_w;
      const double s_v = (c[0][1][dim] - wv * s0) * inv_w;
      out[0][dim] = s0;
      out[1][dim] = s_u;
      out[2][dim] = s_v;
      out[3][dim] = (c[2][0][dim] - 2.0 * wu * s_u - c[2][0][3] * s0) * inv_w;
      out[4][dim] = (c[1][1][dim] - wu * s_v - wv * s_u - c[1][1][3] * s0) * inv_w;
      out[5][dim] = (c[0][2][dim] - 2.0 * wv * s_v - c[0][2][3] * s0) * inv_w;
    }
  }
  SurfaceDerivatives d;
  d.point = Vec3(out[0][0], out[0][1], out[0][2]);
  d.du = Vec3(out[1][0], out[1][1], out[1][2]);
  d.dv = Vec3(out[2][0], out[2][1], out[2][2]);
  d.duu = Vec3(out[3][0], out[3][1], out[3][2]);
  d.duv = Vec3(out[4][0], out[4][1], out[4][2]);
  d.dvv = Vec3(out[5][0], out[5][1], out[5][2]);
  return d;
}

}  // namespace hullform::geometry::detail
