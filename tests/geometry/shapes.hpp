#pragma once
/// \file
/// The corpus of test surfaces shared by the geometry tests (geometry-central's MeshAssetSuite
/// idea): exact NURBS shapes with analytic answers written here independently of the kernel
/// (position for parameters, normal, curvature, area, footpoint over the closed domain), plus
/// free-form plates that only have property and brute-force oracles. A shape added to
/// corpus() is checked against every invariant that loops over it.
///
/// Lengths in mm. Nothing in this file calls the code under test except BSplineSurface's
/// constructor and (in BruteForceOracle) BSplineSurface::point.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <iomanip>
#include <limits>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/geometry/footpoint.hpp"

namespace hullform::geometry::test {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kHalfPi = std::numbers::pi / 2;
inline const double kS = std::sqrt(0.5);  // middle weight of a 90-degree rational arc

// === Formatting for failure messages (full precision so a failure can be replayed)

inline std::string str(const Vec3& p) {
  std::ostringstream s;
  s << std::setprecision(17) << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return s.str();
}
inline std::string str(double u, double v) {
  std::ostringstream s;
  s << std::setprecision(17) << "(u=" << u << ", v=" << v << ")";
  return s.str();
}

// === Seeded randomness (fixed seeds; every test prints its seed through SCOPED_TRACE)

struct Rng {
  explicit Rng(std::uint64_t s) : seed(s), gen(s) {}
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(gen); }
  double normal() { return std::normal_distribution<double>(0.0, 1.0)(gen); }
  int index(int n) { return std::uniform_int_distribution<int>(0, n - 1)(gen); }
  std::string trace() const { return "rng seed " + std::to_string(seed); }
  std::uint64_t seed;
  std::mt19937_64 gen;
};

/// A random rigid motion: uniform rotation, translation within +-1000 mm.
inline Eigen::Isometry3d random_rigid(Rng& rng) {
  Eigen::Quaterniond q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
  q.normalize();
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = q.toRotationMatrix();
  t.translation() =
      Vec3(rng.uniform(-1000, 1000), rng.uniform(-1000, 1000), rng.uniform(-1000, 1000));
  return t;
}

// === The rational quadratic quarter circle (weights 1, sqrt(1/2), 1), written out by hand

/// Angle in [0, pi/2] of the arc point at Bezier parameter t in [0, 1].
inline double quarter_angle(double t) {
  const double b0 = (1 - t) * (1 - t), b1 = 2 * t * (1 - t), b2 = t * t;
  return std::atan2(kS * b1 + b2, b0 + kS * b1);
}
/// Inverse of quarter_angle by bisection (the map is strictly increasing).
inline double quarter_param(double theta) {
  if (theta <= 0) return 0;
  if (theta >= kHalfPi) return 1;
  double lo = 0, hi = 1;
  for (int k = 0; k < 200; ++k) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    (quarter_angle(mid) < theta ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}
/// Wraps an angle into (-pi, pi].
inline double wrap_angle(double a) {
  while (a > kPi) a -= 2 * kPi;
  while (a <= -kPi) a += 2 * kPi;
  return a;
}
/// The angle in [0, pi/2] nearest (on the circle) to angle phi; `tie` is set when phi is
/// (nearly) opposite the arc so that both ends are equally near.
inline double clamp_to_quarter(double phi, bool* tie = nullptr) {
  if (phi >= 0 && phi <= kHalfPi) return phi;
  const double d0 = std::abs(wrap_angle(phi));
  const double d1 = std::abs(wrap_angle(phi - kHalfPi));
  if (tie) *tie = std::abs(d0 - d1) < 1e-6;
  return d0 <= d1 ? 0.0 : kHalfPi;
}

// === Analytic answers

/// The exact footpoint over the closed domain, computed analytically.
struct ExactFootpoint {
  double u = 0, v = 0;
  Vec3 point = Vec3::Zero();
  double distance_mm = 0;
  FootpointRegion region = FootpointRegion::Interior;
  bool unique = true;    ///< false: several points are (nearly) equally near; compare distance only
  bool at_pole = false;  ///< at / next to the sphere's collapsed row: v arbitrary, region undefined
  bool region_sharp = true;  ///< false: p lies (nearly) on the border between two regions
};

/// Analytic curvature; dir1/dir2 are given (up to sign) only where the point is not umbilic.
struct ExactCurvature {
  double gaussian = 0, mean = 0, k1 = 0, k2 = 0;
  std::optional<Vec3> dir1, dir2;
};

/// One corpus entry.
struct Shape {
  Shape(std::string n, BSplineSurface s) : name(std::move(n)), surface(std::move(s)) {}
  std::string name;
  BSplineSurface surface;
  double size_mm = 1000;    ///< characteristic size (for tolerances and query placement)
  bool degenerate = false;  ///< has a collapsed row (normal from the limit)
  std::function<Vec3(double, double)> exact_point;   ///< analytic S(u, v)
  std::function<Vec3(double, double)> exact_normal;  ///< analytic unit (Su x Sv)/|.|
  std::function<ExactCurvature(double, double)> exact_curvature;
  std::function<ExactFootpoint(const Vec3&)> exact_footpoint;
  std::optional<double> exact_area_mm2;
};

// === Builders

/// Greville abscissae of a clamped knot vector: with them as control coordinates a B-spline
/// reproduces the linear function exactly (linear precision).
inline std::vector<double> greville(int degree, const std::vector<double>& knots) {
  const int n = static_cast<int>(knots.size()) - degree - 1;
  std::vector<double> g(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    double s = 0;
    for (int k = 1; k <= degree; ++k) s += knots[static_cast<std::size_t>(i + k)];
    g[static_cast<std::size_t>(i)] = s / degree;
  }
  return g;
}

/// The plane S(u, v) = o + (u - u0) a + (v - v0) b over the knots' domain, of any degree.
inline Shape make_plane(std::string name, int pu, int pv, std::vector<double> ku,
                        std::vector<double> kv, Vec3 o, Vec3 a, Vec3 b) {
  const auto gu = greville(pu, ku), gv = greville(pv, kv);
  const int nu = static_cast<int>(gu.size()), nv = static_cast<int>(gv.size());
  const double u0 = ku.front(), u1 = ku.back(), v0 = kv.front(), v1 = kv.back();
  std::vector<Vec3> pts;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j)
      pts.push_back(o + (gu[static_cast<std::size_t>(i)] - u0) * a +
                    (gv[static_cast<std::size_t>(j)] - v0) * b);
  Shape s(std::move(name), BSplineSurface(pu, pv, ku, kv, nu, nv, pts));
  s.size_mm = std::max((u1 - u0) * a.norm(), (v1 - v0) * b.norm());
  s.exact_point = [=](double u, double v) { return Vec3(o + (u - u0) * a + (v - v0) * b); };
  const Vec3 n = a.cross(b).normalized();
  s.exact_normal = [=](double, double) { return n; };
  s.exact_curvature = [](double, double) { return ExactCurvature{}; };
  s.exact_area_mm2 = a.cross(b).norm() * (u1 - u0) * (v1 - v0);
  // Exact footpoint: a strictly convex quadratic over a box.
  s.exact_footpoint = [=](const Vec3& p) {
    const Eigen::Matrix2d g{{a.dot(a), a.dot(b)}, {a.dot(b), b.dot(b)}};
    const Vec3 d = p - o;
    const Eigen::Vector2d st = g.ldlt().solve(Eigen::Vector2d(a.dot(d), b.dot(d)));
    const double su = u1 - u0, sv = v1 - v0;
    const double rel = 1e-9;
    ExactFootpoint e;
    auto finish = [&](double s_, double t_, int clamped) {
      e.u = u0 + s_;
      e.v = v0 + t_;
      e.point = o + s_ * a + t_ * b;
      e.distance_mm = (p - e.point).norm();
      e.region = clamped == 0 ? FootpointRegion::Interior
                              : (clamped == 1 ? FootpointRegion::Edge : FootpointRegion::Corner);
    };
    if (st.x() >= 0 && st.x() <= su && st.y() >= 0 && st.y() <= sv) {
      finish(st.x(), st.y(), 0);
      e.region_sharp =
          std::min({st.x(), su - st.x()}) > rel * su && std::min({st.y(), sv - st.y()}) > rel * sv;
      return e;
    }
    double best = std::numeric_limits<double>::infinity();
    double bs = 0, bt = 0;
    bool sharp = true;
    auto consider = [&](double s_, double t_, double len, double raw) {
      const double dist = (o + s_ * a + t_ * b - p).norm();
      if (dist < best) {
        best = dist;
        bs = s_;
        bt = t_;
        sharp = std::abs(raw) > rel * len && std::abs(raw - len) > rel * len;
      }
    };
    for (double s_ : {0.0, su}) {  // edges u = u0, u1
      const double raw = b.dot(d - s_ * a) / b.dot(b);
      consider(s_, std::clamp(raw, 0.0, sv), sv, raw);
    }
    for (double t_ : {0.0, sv}) {  // edges v = v0, v1
      const double raw = a.dot(d - t_ * b) / a.dot(a);
      consider(std::clamp(raw, 0.0, su), t_, su, raw);
    }
    const int clamped = ((bs == 0 || bs == su) ? 1 : 0) + ((bt == 0 || bt == sv) ? 1 : 0);
    finish(bs, bt, clamped);
    e.region_sharp = sharp;
    return e;
  };
  return s;
}

/// Quarter cylinder of radius R about the y axis: (R cos t, y, R sin t), t in [0, pi/2]
/// (u, rational quadratic), y in [0, L] (v, linear). Its normal points to the axis.
inline Shape make_cylinder(double R, double L) {
  const std::array<Vec3, 3> arc{Vec3(R, 0, 0), Vec3(R, 0, R), Vec3(0, 0, R)};
  const std::array<double, 3> w{1.0, kS, 1.0};
  std::vector<Vec3> pts;
  std::vector<double> wts;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 2; ++j) {
      pts.push_back(arc[static_cast<std::size_t>(i)] + Vec3(0, j * L, 0));
      wts.push_back(w[static_cast<std::size_t>(i)]);
    }
  Shape s("quarter-cylinder",
          BSplineSurface(2, 1, {0, 0, 0, 1, 1, 1}, {0, 0, 1, 1}, 3, 2, pts, wts));
  s.size_mm = std::max(R, L);
  s.exact_point = [=](double u, double v) {
    const double t = quarter_angle(u);
    return Vec3(R * std::cos(t), v * L, R * std::sin(t));
  };
  s.exact_normal = [=](double u, double) {
    const double t = quarter_angle(u);
    return Vec3(-std::cos(t), 0, -std::sin(t));
  };
  s.exact_curvature = [=](double u, double) {
    const double t = quarter_angle(u);
    ExactCurvature c;
    c.k1 = 1 / R;
    c.k2 = 0;
    c.gaussian = 0;
    c.mean = 0.5 / R;
    c.dir1 = Vec3(-std::sin(t), 0, std::cos(t));
    c.dir2 = Vec3(0, 1, 0);
    return c;
  };
  s.exact_area_mm2 = R * kHalfPi * L;
  s.exact_footpoint = [=](const Vec3& p) {
    ExactFootpoint e;
    const double rho = std::hypot(p.x(), p.z());
    const double phi = std::atan2(p.z(), p.x());
    bool tie = false;
    const double t = clamp_to_quarter(phi, &tie);
    const double y = std::clamp(p.y(), 0.0, L);
    e.u = quarter_param(t);
    e.v = y / L;
    e.point = Vec3(R * std::cos(t), y, R * std::sin(t));
    e.distance_mm = (p - e.point).norm();
    const bool ct = !(phi >= 0 && phi <= kHalfPi), cy = (p.y() < 0 || p.y() > L);
    e.region = (ct && cy) ? FootpointRegion::Corner
                          : ((ct || cy) ? FootpointRegion::Edge : FootpointRegion::Interior);
    e.unique = !tie && rho > 1e-6 * R;
    const double ang_margin = std::min(std::abs(phi), std::abs(phi - kHalfPi));
    e.region_sharp =
        ang_margin > 1e-9 && std::abs(p.y()) > 1e-9 * L && std::abs(p.y() - L) > 1e-9 * L;
    return e;
  };
  return s;
}

/// Sphere octant of radius R about the origin, a surface of revolution: u = latitude 0..90
/// degrees (the quarter meridian, rational quadratic), v = longitude 0..90 degrees. The row
/// u = 1 collapses into the pole (0, 0, R). Its normal points to the centre.
inline Shape make_sphere_octant(double R) {
  const std::array<Vec2, 3> profile{Vec2(R, 0), Vec2(R, R), Vec2(0, R)};  // (r, z)
  const std::array<Vec2, 3> circle{Vec2(1, 0), Vec2(1, 1), Vec2(0, 1)};
  const std::array<double, 3> w{1.0, kS, 1.0};
  std::vector<Vec3> pts;
  std::vector<double> wts;
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t j = 0; j < 3; ++j) {
      pts.emplace_back(profile[i].x() * circle[j].x(), profile[i].x() * circle[j].y(),
                       profile[i].y());
      wts.push_back(w[i] * w[j]);
    }
  Shape s("sphere-octant",
          BSplineSurface(2, 2, {0, 0, 0, 1, 1, 1}, {0, 0, 0, 1, 1, 1}, 3, 3, pts, wts));
  s.size_mm = R;
  s.degenerate = true;
  auto dir = [](double u, double v) {
    const double la = quarter_angle(u), lo = quarter_angle(v);
    return Vec3(std::cos(la) * std::cos(lo), std::cos(la) * std::sin(lo), std::sin(la));
  };
  s.exact_point = [=](double u, double v) { return Vec3(R * dir(u, v)); };
  s.exact_normal = [=](double u, double v) { return Vec3(-dir(u, v)); };
  s.exact_curvature = [=](double, double) {
    ExactCurvature c;
    c.k1 = c.k2 = c.mean = 1 / R;
    c.gaussian = 1 / (R * R);
    return c;
  };
  s.exact_area_mm2 = kPi * R * R / 2;
  s.exact_footpoint = [=](const Vec3& p) {
    ExactFootpoint e;
    const double pn = p.norm();
    if (pn == 0) {  // the centre: every point is at distance R
      e.u = 0;
      e.v = 0;
      e.point = Vec3(R, 0, 0);
      e.distance_mm = R;
      e.unique = false;
      return e;
    }
    if (p.x() > 0 && p.y() > 0 && p.z() > 0) {
      e.point = R * p / pn;
      e.distance_mm = std::abs(pn - R);
      const double la = std::asin(std::clamp(p.z() / pn, -1.0, 1.0));
      const double lo = std::atan2(p.y(), p.x());
      e.u = quarter_param(la);
      e.v = quarter_param(lo);
      e.region = FootpointRegion::Interior;
      const double m = std::min({p.x(), p.y(), p.z()}) / pn;
      e.region_sharp = m > 1e-9;
      return e;
    }
    // Outside the octant's cone: the nearest point lies on one of the three boundary arcs.
    struct Cand {
      Vec3 q;  // unit direction
      double u, v;
      int clamps;  // 1 = edge, 2 = corner, 3 = pole
      bool tie;
    };
    std::vector<Cand> c;
    auto arc = [&](double ax, double ay, Vec3 e0, Vec3 e1, int which) {
      bool tie = false;
      const double phi = (std::abs(ax) + std::abs(ay) < 1e-300) ? 0.0 : std::atan2(ay, ax);
      if (std::abs(ax) + std::abs(ay) < 1e-12 * pn) tie = true;
      const double t = clamp_to_quarter(phi, &tie);
      const Vec3 q = std::cos(t) * e0 + std::sin(t) * e1;
      const double par = quarter_param(t);
      const bool end0 = t == 0.0, end1 = t == kHalfPi;
      Cand k{q, 0, 0, (end0 || end1) ? 2 : 1, tie};
      if (which == 0) {  // equator, u = 0, v = par
        k.u = 0;
        k.v = par;
      } else if (which == 1) {  // meridian y = 0: v = 0, u = par
        k.u = par;
        k.v = 0;
        if (end1) k.clamps = 3;
      } else {  // meridian x = 0: v = 1, u = par
        k.u = par;
        k.v = 1;
        if (end1) k.clamps = 3;
      }
      c.push_back(k);
    };
    arc(p.x(), p.y(), Vec3(1, 0, 0), Vec3(0, 1, 0), 0);
    arc(p.x(), p.z(), Vec3(1, 0, 0), Vec3(0, 0, 1), 1);
    arc(p.y(), p.z(), Vec3(0, 1, 0), Vec3(0, 0, 1), 2);
    std::sort(c.begin(), c.end(),
              [&](const Cand& a, const Cand& b) { return a.q.dot(p) > b.q.dot(p); });
    const Cand& best = c[0];
    e.point = R * best.q;
    e.distance_mm = (p - e.point).norm();
    e.u = best.u;
    e.v = best.v;
    // Within 1e-3 R of the pole the distance is so flat that points 1e-4 mm apart differ by
    // ~1e-11 mm in distance: treat as the pole (distance compared, point loosely).
    e.at_pole = best.clamps == 3 || (e.point - Vec3(0, 0, R)).norm() < 1e-3 * R;
    e.region = best.clamps == 1 ? FootpointRegion::Edge : FootpointRegion::Corner;
    e.unique = !best.tie;
    for (std::size_t k = 1; k < c.size(); ++k)
      if ((c[k].q - best.q).norm() > 1e-6 && best.q.dot(p) - c[k].q.dot(p) < 1e-6 * pn)
        e.unique = false;
    const double m = std::min({std::abs(p.x()), std::abs(p.y()), std::abs(p.z())}) / pn;
    e.region_sharp = m > 1e-9;
    return e;
  };
  return s;
}

/// Saddle z = (x^2 - y^2) / c over [-a, a] x [-b, b], exactly a biquadratic Bezier patch with
/// x = -a + 2a u, y = -b + 2b v (the control z are the blossoms of x^2 and y^2).
inline Shape make_saddle(double a, double b, double c) {
  const std::array<double, 3> X{-a, 0, a}, Y{-b, 0, b};
  const std::array<double, 3> XX{a * a, -a * a, a * a}, YY{b * b, -b * b, b * b};
  std::vector<Vec3> pts;
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t j = 0; j < 3; ++j) pts.emplace_back(X[i], Y[j], (XX[i] - YY[j]) / c);
  Shape s("saddle", BSplineSurface(2, 2, {0, 0, 0, 1, 1, 1}, {0, 0, 0, 1, 1, 1}, 3, 3, pts));
  s.size_mm = 2 * std::max(a, b);
  auto xy = [=](double u, double v) { return Vec2(-a + 2 * a * u, -b + 2 * b * v); };
  s.exact_point = [=](double u, double v) {
    const Vec2 q = xy(u, v);
    return Vec3(q.x(), q.y(), (q.x() * q.x() - q.y() * q.y()) / c);
  };
  s.exact_normal = [=](double u, double v) {  // Su x Sv ~ (-fx, -fy, 1): upwards
    const Vec2 q = xy(u, v);
    return Vec3(Vec3(-2 * q.x() / c, 2 * q.y() / c, 1).normalized());
  };
  s.exact_curvature = [=](double u, double v) {  // Monge patch formulas, upward normal
    const Vec2 q = xy(u, v);
    const double fx = 2 * q.x() / c, fy = -2 * q.y() / c, fxx = 2 / c, fyy = -2 / c, fxy = 0;
    const double w2 = 1 + fx * fx + fy * fy;
    ExactCurvature k;
    k.gaussian = (fxx * fyy - fxy * fxy) / (w2 * w2);
    k.mean =
        ((1 + fy * fy) * fxx - 2 * fx * fy * fxy + (1 + fx * fx) * fyy) / (2 * std::pow(w2, 1.5));
    const double disc = std::sqrt(std::max(0.0, k.mean * k.mean - k.gaussian));
    k.k1 = k.mean + disc;
    k.k2 = k.mean - disc;
    if (std::abs(q.x()) < 1e-12 || std::abs(q.y()) < 1e-12) {  // forms diagonal: along x and y
      k.dir1 = Vec3(Vec3(1, 0, fx).normalized());
      k.dir2 = Vec3(Vec3(0, 1, fy).normalized());
    }
    return k;
  };
  return s;
}

/// The sample plate's stand-in: 6 x 6 bicubic, knots [0,0,0,0,1/3,2/3,1,1,1,1], 949 x 799 mm,
/// z = 70 X^2 + 50 (X - 0.2) Y^2 at the Greville points (X, Y in [-1, 1]): elliptic where
/// X > 0.2, hyperbolic where X < 0.2. Optional weights make it a general NURBS.
inline Shape make_plate(bool rational) {
  const std::vector<double> k{0, 0, 0, 0, 1.0 / 3, 2.0 / 3, 1, 1, 1, 1};
  const auto g = greville(3, k);
  std::vector<Vec3> pts;
  std::vector<double> wts;
  for (std::size_t i = 0; i < 6; ++i)
    for (std::size_t j = 0; j < 6; ++j) {
      const double X = 2 * g[i] - 1, Y = 2 * g[j] - 1;
      pts.emplace_back(949 * g[i], 799 * g[j], 70 * X * X + 50 * (X - 0.2) * Y * Y);
      if (rational)
        wts.push_back(1 +
                      0.45 * std::sin(1.3 * static_cast<double>(i) + 0.7 * static_cast<double>(j)));
    }
  Shape s(rational ? "rational-plate" : "plate", BSplineSurface(3, 3, k, k, 6, 6, pts, wts));
  s.size_mm = 949;
  return s;
}

/// Degree 4 x 2 with a double interior knot in u (C2) and a v domain [10, 12].
inline Shape make_wavy() {
  const std::vector<double> ku{0, 0, 0, 0, 0, 0.25, 0.6, 0.6, 1, 1, 1, 1, 1};
  const std::vector<double> kv{10, 10, 10, 11, 12, 12, 12};
  const auto gu = greville(4, ku), gv = greville(2, kv);
  std::vector<Vec3> pts;
  for (std::size_t i = 0; i < gu.size(); ++i)
    for (std::size_t j = 0; j < gv.size(); ++j) {
      const double x = 600 * gu[i], y = 200 * (gv[j] - 10);
      const double jitter =
          8 * std::sin(12.9898 * static_cast<double>(i) + 78.233 * static_cast<double>(j));
      pts.emplace_back(x + jitter, y - 0.5 * jitter,
                       30 * std::sin(3 * gu[i]) * std::cos(2 * (gv[j] - 10)) + jitter);
    }
  Shape s("wavy-deg4x2", BSplineSurface(4, 2, ku, kv, static_cast<int>(gu.size()),
                                        static_cast<int>(gv.size()), pts));
  s.size_mm = 600;
  return s;
}

/// Every shape, built once.
inline const std::vector<Shape>& corpus() {
  static const std::vector<Shape> shapes = [] {
    std::vector<Shape> v;
    v.push_back(make_plane("plane-bilinear", 1, 1, {0, 0, 1, 1}, {0, 0, 1, 1}, Vec3(0, 0, 0),
                           Vec3(300, 0, 0), Vec3(0, 200, 0)));
    v.push_back(make_plane("plane-cubic-tilted", 3, 3, {2, 2, 2, 2, 2.9, 4.1, 5, 5, 5, 5},
                           {-1, -1, -1, -1, 0, 1, 1, 1, 1}, Vec3(10, -20, 5), Vec3(100, 20, 30),
                           Vec3(-15, 150, 40)));
    v.push_back(make_cylinder(500, 800));
    v.push_back(make_sphere_octant(400));
    v.push_back(make_saddle(300, 200, 1000));
    v.push_back(make_plate(false));
    v.push_back(make_plate(true));
    v.push_back(make_wavy());
    return v;
  }();
  return shapes;
}

inline const Shape& shape(const std::string& name) {
  for (const auto& s : corpus())
    if (s.name == name) return s;
  throw std::logic_error("no shape " + name);
}

/// A parameter pair drawn uniformly from the domain; with probability `on_boundary` it is put
/// exactly on an edge or a corner.
inline Vec2 random_uv(const ParamDomain& d, Rng& rng, double on_boundary = 0.0) {
  double u = rng.uniform(d.u_min, d.u_max), v = rng.uniform(d.v_min, d.v_max);
  if (rng.uniform(0, 1) < on_boundary) {
    const int k = rng.index(3);
    if (k != 1) u = rng.index(2) ? d.u_max : d.u_min;
    if (k != 0) v = rng.index(2) ? d.v_max : d.v_min;
  }
  return {u, v};
}

/// Tangent frame at (u, v) by central/one-sided finite differences of point() only.
inline void fd_frame(const BSplineSurface& s, double u, double v, Vec3& su, Vec3& sv, Vec3& n) {
  const ParamDomain d = s.domain();
  const double hu = 1e-6 * (d.u_max - d.u_min), hv = 1e-6 * (d.v_max - d.v_min);
  const double ua = std::max(d.u_min, u - hu), ub = std::min(d.u_max, u + hu);
  const double va = std::max(d.v_min, v - hv), vb = std::min(d.v_max, v + hv);
  su = (s.point(ub, v) - s.point(ua, v)) / (ub - ua);
  sv = (s.point(u, vb) - s.point(u, va)) / (vb - va);
  n = su.cross(sv);
  const bool collapsed = sv.norm() < 1e-6 * su.norm() || su.norm() < 1e-6 * sv.norm() ||
                         n.norm() < 1e-6 * su.norm() * sv.norm();
  if (collapsed) {  // collapsed row: the limit normal from just inside
    const double ui =
        std::clamp(u, d.u_min + 1e-3 * (d.u_max - d.u_min), d.u_max - 1e-3 * (d.u_max - d.u_min));
    const double vi =
        std::clamp(v, d.v_min + 1e-3 * (d.v_max - d.v_min), d.v_max - 1e-3 * (d.v_max - d.v_min));
    Vec3 a, b;
    fd_frame(s, ui, vi, a, b, n);
    return;
  }
  n.normalize();
}

/// Random query points within `offset_mm` of the surface; about `beyond` of them are placed
/// beyond an edge or a corner (parameters up to 30 % outside the domain, extrapolated along
/// the tangent plane of the boundary point). Placement uses point() only.
inline std::vector<Vec3> random_near_points(const BSplineSurface& s, Rng& rng, int n,
                                            double offset_mm, double beyond = 0.3) {
  const ParamDomain d = s.domain();
  const double ru = d.u_max - d.u_min, rv = d.v_max - d.v_min;
  std::vector<Vec3> out;
  for (int k = 0; k < n; ++k) {
    double u = rng.uniform(d.u_min, d.u_max), v = rng.uniform(d.v_min, d.v_max);
    if (rng.uniform(0, 1) < beyond) {
      const int which = rng.index(3);  // 0: u outside, 1: v outside, 2: both (corner)
      if (which != 1)
        u = rng.index(2) ? d.u_max + rng.uniform(0.01, 0.3) * ru
                         : d.u_min - rng.uniform(0.01, 0.3) * ru;
      if (which != 0)
        v = rng.index(2) ? d.v_max + rng.uniform(0.01, 0.3) * rv
                         : d.v_min - rng.uniform(0.01, 0.3) * rv;
    }
    const double uc = std::clamp(u, d.u_min, d.u_max), vc = std::clamp(v, d.v_min, d.v_max);
    Vec3 su, sv, nn;
    fd_frame(s, uc, vc, su, sv, nn);
    out.push_back(s.point(uc, vc) + (u - uc) * su + (v - vc) * sv +
                  rng.uniform(-offset_mm, offset_mm) * nn);
  }
  return out;
}

/// Brute-force footpoint oracle: a dense grid of surface points, then repeated local grid
/// refinement around the best few grid minima. Its distance is an upper bound of the true
/// minimum (it is attained at a surface point) and, for well-separated minima, equal to it to
/// far below 1e-9 mm. `lower_bound_slack_mm` bounds how far the true minimum can lie below the
/// coarse grid minimum (1.5 x the largest cell diagonal).
class BruteForceOracle {
 public:
  explicit BruteForceOracle(const BSplineSurface& s, int n = 121) : s_(s), n_(n), d_(s.domain()) {
    grid_.reserve(static_cast<std::size_t>(n * n));
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) grid_.push_back(s.point(gu(i), gv(j)));
    double diag = 0;
    for (int i = 0; i + 1 < n; ++i)
      for (int j = 0; j + 1 < n; ++j) {
        diag = std::max(diag, (at(i + 1, j + 1) - at(i, j)).norm());
        diag = std::max(diag, (at(i + 1, j) - at(i, j + 1)).norm());
      }
    lower_bound_slack_mm = 1.5 * diag;
  }

  struct Answer {
    double u, v, distance_mm, grid_min_mm;
    Vec3 point;
  };

  [[nodiscard]] Answer query(const Vec3& p) const {
    std::vector<std::pair<double, int>> dist(grid_.size());
    for (std::size_t k = 0; k < grid_.size(); ++k)
      dist[k] = {(grid_[k] - p).squaredNorm(), static_cast<int>(k)};
    // Seeds: the grid's local minima (8-neighbourhood), best first, at most 6.
    std::vector<std::pair<double, int>> seeds;
    for (int i = 0; i < n_; ++i)
      for (int j = 0; j < n_; ++j) {
        const double dij = dist[static_cast<std::size_t>(i * n_ + j)].first;
        bool local = true;
        for (int di = -1; di <= 1 && local; ++di)
          for (int dj = -1; dj <= 1 && local; ++dj) {
            const int a = i + di, b = j + dj;
            if ((di || dj) && a >= 0 && b >= 0 && a < n_ && b < n_ &&
                dist[static_cast<std::size_t>(a * n_ + b)].first < dij)
              local = false;
          }
        if (local) seeds.push_back({dij, i * n_ + j});
      }
    std::sort(seeds.begin(), seeds.end());
    if (seeds.size() > 6) seeds.resize(6);
    Answer best{0, 0, std::numeric_limits<double>::infinity(), std::sqrt(seeds.front().first),
                Vec3::Zero()};
    const double cu = (d_.u_max - d_.u_min) / (n_ - 1), cv = (d_.v_max - d_.v_min) / (n_ - 1);
    for (const auto& [d2, idx] : seeds) {
      double u = gu(idx / n_), v = gv(idx % n_), wu = 1.5 * cu, wv = 1.5 * cv;
      double bd = std::sqrt(d2);
      for (int round = 0; round < 9; ++round) {
        const int m = 6;
        double nu = u, nv = v;
        for (int a = -m; a <= m; ++a)
          for (int b = -m; b <= m; ++b) {
            const double uu = std::clamp(u + wu * a / m, d_.u_min, d_.u_max);
            const double vv = std::clamp(v + wv * b / m, d_.v_min, d_.v_max);
            const double dd = (s_.point(uu, vv) - p).norm();
            if (dd < bd) {
              bd = dd;
              nu = uu;
              nv = vv;
            }
          }
        u = nu;
        v = nv;
        wu *= 0.25;
        wv *= 0.25;
      }
      if (bd < best.distance_mm) {
        best.distance_mm = bd;
        best.u = u;
        best.v = v;
        best.point = s_.point(u, v);
      }
    }
    return best;
  }

  double lower_bound_slack_mm = 0;

 private:
  double gu(int i) const {
    return i == n_ - 1 ? d_.u_max : d_.u_min + (d_.u_max - d_.u_min) * i / (n_ - 1);
  }
  double gv(int j) const {
    return j == n_ - 1 ? d_.v_max : d_.v_min + (d_.v_max - d_.v_min) * j / (n_ - 1);
  }
  const Vec3& at(int i, int j) const { return grid_[static_cast<std::size_t>(i * n_ + j)]; }
  const BSplineSurface& s_;
  int n_;
  ParamDomain d_;
  std::vector<Vec3> grid_;
};

/// Checks what every footpoint must satisfy whatever the surface: finite, (u, v) in the
/// domain, point = S(u, v), distance = |p - point|, |signed| = distance with the sign of
/// (p - point) . n, region agreeing with where (u, v) lies, and the first-order optimality
/// (KKT) conditions of min |p - S(u, v)|^2 over the closed rectangle.
inline ::testing::AssertionResult footpoint_is_consistent(const BSplineSurface& s, const Vec3& p,
                                                          const Footpoint& f) {
  auto fail = [&]() {
    return ::testing::AssertionFailure()
           << "p=" << str(p) << " footpoint " << str(f.u, f.v) << " point=" << str(f.point)
           << " d=" << f.distance_mm << " signed=" << f.signed_distance_mm
           << " region=" << to_string(f.region) << ": ";
  };
  if (!std::isfinite(f.u) || !std::isfinite(f.v) || !f.point.allFinite() ||
      !std::isfinite(f.distance_mm) || !std::isfinite(f.signed_distance_mm))
    return fail() << "not finite";
  const ParamDomain d = s.domain();
  if (!d.contains(f.u, f.v)) return fail() << "(u, v) outside the domain";
  const double scale = 1 + p.norm();
  if ((s.point(f.u, f.v) - f.point).norm() > 1e-9 + 1e-15 * scale)
    return fail() << "point != S(u, v)";
  const double dist = (p - f.point).norm();
  if (std::abs(dist - f.distance_mm) > 1e-9 + 1e-14 * scale)
    return fail() << "distance != |p - point| = " << dist;
  if (std::abs(std::abs(f.signed_distance_mm) - f.distance_mm) > 1e-12 * scale)
    return fail() << "|signed| != distance";
  // The sign against a normal from finite differences of point() (the limit normal from
  // just inside at a collapsed row, so only gross disagreement counts there).
  Vec3 fsu, fsv, n;
  fd_frame(s, f.u, f.v, fsu, fsv, n);
  const bool collapsed_here = fsv.norm() < 1e-6 * fsu.norm() || fsu.norm() < 1e-6 * fsv.norm();
  const double along = (p - f.point).dot(n);
  if (std::abs(along) > (collapsed_here ? 1e-2 : 1e-4) * dist + 1e-9 &&
      (along > 0) != (f.signed_distance_mm > 0))
    return fail() << "sign disagrees with (p - point).n = " << along << " (n = " << str(n) << ")";
  const double eu = 1e-13 * (d.u_max - d.u_min), ev = 1e-13 * (d.v_max - d.v_min);
  const bool at_u0 = f.u <= d.u_min + eu, at_u1 = f.u >= d.u_max - eu;
  const bool at_v0 = f.v <= d.v_min + ev, at_v1 = f.v >= d.v_max - ev;
  const int on = ((at_u0 || at_u1) ? 1 : 0) + ((at_v0 || at_v1) ? 1 : 0);
  // An edge footpoint has a parameter on its bound, a corner both. (An interior label with a
  // parameter within rounding of its bound is a border case and allowed.)
  if (f.region == FootpointRegion::Edge && on < 1)
    return fail() << "edge, but no parameter on a bound";
  if (f.region == FootpointRegion::Corner && on != 2)
    return fail() << "corner, but " << on << " parameter(s) on a bound";
  // First-order conditions: g = (p - S) . S_u etc.; at u_min moving inwards must not help.
  const SurfaceDerivatives der = s.derivatives(f.u, f.v);
  const double gu = (p - der.point).dot(der.du), gv = (p - der.point).dot(der.dv);
  // (A collapsed row has S_v = 0 up to rounding: floor the scale with the other derivative.)
  const double floor_scale = 1e-6 * (der.du.norm() + der.dv.norm());
  const double tu = 1e-8 * (der.du.norm() + floor_scale) * std::max(dist, 1.0);
  const double tv = 1e-8 * (der.dv.norm() + floor_scale) * std::max(dist, 1.0);
  if (!at_u0 && !at_u1 && std::abs(gu) > tu)
    return fail() << "not stationary in u: (p-S).Su = " << gu;
  if (!at_v0 && !at_v1 && std::abs(gv) > tv)
    return fail() << "not stationary in v: (p-S).Sv = " << gv;
  if (at_u0 && !at_u1 && gu > tu)
    return fail() << "moving into the domain from u_min gets nearer: " << gu;
  if (at_u1 && !at_u0 && gu < -tu)
    return fail() << "moving into the domain from u_max gets nearer: " << gu;
  if (at_v0 && !at_v1 && gv > tv)
    return fail() << "moving into the domain from v_min gets nearer: " << gv;
  if (at_v1 && !at_v0 && gv < -tv)
    return fail() << "moving into the domain from v_max gets nearer: " << gv;
  return ::testing::AssertionSuccess();
}

}  // namespace hullform::geometry::test
