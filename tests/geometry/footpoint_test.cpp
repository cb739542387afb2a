// Footpoints CL(p, S) over the closed domain (paper §5.1.2): exact answers on planes,
// cylinders and spheres written as NURBS, every edge and corner, the wrong side, far points,
// the collapsed row of a sphere, and properties over the whole corpus checked against a
// brute-force oracle and the first-order optimality conditions.

#include "hullform/geometry/footpoint.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <iostream>
#include <limits>
#include <vector>

#include "shapes.hpp"

namespace hullform::geometry {
namespace {

using test::corpus;
using test::ExactFootpoint;
using test::footpoint_is_consistent;
using test::Rng;
using test::Shape;
using test::str;

constexpr double kDistanceTol = 1e-9;  // mm
constexpr double kPointTol = 1e-8;     // mm, where the nearest point is unique
constexpr double kParamTol = 1e-10;    // times the parameter range

std::string describe(const Footpoint& f) {
  std::ostringstream s;
  s << std::setprecision(17) << str(f.u, f.v) << " point=" << str(f.point) << " d=" << f.distance_mm
    << " signed=" << f.signed_distance_mm << " " << to_string(f.region);
  return s.str();
}
std::string describe(const ExactFootpoint& e) {
  std::ostringstream s;
  s << std::setprecision(17) << str(e.u, e.v) << " point=" << str(e.point) << " d=" << e.distance_mm
    << " " << to_string(e.region) << (e.unique ? "" : " (not unique)")
    << (e.at_pole ? " (pole)" : "");
  return s.str();
}
bool same_bits(const Footpoint& a, const Footpoint& b) {
  return std::memcmp(&a.u, &b.u, sizeof(double)) == 0 &&
         std::memcmp(&a.v, &b.v, sizeof(double)) == 0 &&
         std::memcmp(a.point.data(), b.point.data(), 3 * sizeof(double)) == 0 &&
         std::memcmp(&a.distance_mm, &b.distance_mm, sizeof(double)) == 0 &&
         std::memcmp(&a.signed_distance_mm, &b.signed_distance_mm, sizeof(double)) == 0 &&
         a.region == b.region;
}

/// Compares a footpoint with the analytic answer: distance always; point, parameters and
/// region where the answer is unique / sharply inside one region.
::testing::AssertionResult matches_exact(const Shape& s, const Vec3& p, const Footpoint& f,
                                         const ExactFootpoint& e, double dist_tol = kDistanceTol,
                                         double point_tol = kPointTol) {
  auto fail = [&]() {
    return ::testing::AssertionFailure()
           << "p=" << str(p) << "\n  got  " << describe(f) << "\n  want " << describe(e) << "\n  ";
  };
  if (!(std::abs(f.distance_mm - e.distance_mm) <= dist_tol))
    return fail() << "distance differs by " << f.distance_mm - e.distance_mm;
  if (!e.unique) return ::testing::AssertionSuccess();
  const ParamDomain d = s.surface.domain();
  const double tu = kParamTol * (d.u_max - d.u_min) * (point_tol / kPointTol);
  const double tv = kParamTol * (d.v_max - d.v_min) * (point_tol / kPointTol);
  if (e.at_pole) {
    if (!((f.point - e.point).norm() <= 1e-3))
      return fail() << "near the pole: point differs by " << (f.point - e.point).norm();
    return ::testing::AssertionSuccess();
  }
  if (!((f.point - e.point).norm() <= point_tol))
    return fail() << "point differs by " << (f.point - e.point).norm();
  if (!(std::abs(f.u - e.u) <= tu)) return fail() << "u differs by " << f.u - e.u;
  const bool v_ill_posed = s.degenerate && e.u > 0.95;  // near the pole v hardly moves the point
  if (!v_ill_posed && !(std::abs(f.v - e.v) <= tv)) return fail() << "v differs by " << f.v - e.v;
  if (e.region_sharp && f.region != e.region) return fail() << "region differs";
  return ::testing::AssertionSuccess();
}

std::vector<const Shape*> analytic_shapes() {
  std::vector<const Shape*> v;
  for (const Shape& s : corpus())
    if (s.exact_footpoint) v.push_back(&s);
  return v;
}

/// Frame at a boundary point by finite differences of point(): tangent along the edge, the
/// outward direction in the tangent plane perpendicular to it, and the unit normal.
struct EdgeFrame {
  Vec3 point, along, out, normal;
};
EdgeFrame edge_frame(const BSplineSurface& s, double u, double v, bool u_fixed, bool at_max) {
  Vec3 su, sv, n;
  test::fd_frame(s, u, v, su, sv, n);
  const Vec3 along = (u_fixed ? sv : su).normalized();
  Vec3 across = u_fixed ? su : sv;
  if (at_max) across = -across;  // pointing into the domain
  Vec3 out = -(across - across.dot(along) * along);
  return {s.point(u, v), along, out.normalized(), n};
}

// ============================================================ Known answers

TEST(Footpoint, RegionNames) {
  EXPECT_STREQ(to_string(FootpointRegion::Interior), "interior");
  EXPECT_STREQ(to_string(FootpointRegion::Edge), "edge");
  EXPECT_STREQ(to_string(FootpointRegion::Corner), "corner");
}

TEST(Footpoint, PlaneFootpointIsTheOrthogonalProjection) {
  Rng rng(101);
  SCOPED_TRACE(rng.trace());
  for (const char* name : {"plane-bilinear", "plane-cubic-tilted"}) {
    const Shape& s = test::shape(name);
    SCOPED_TRACE(s.name);
    const FootpointSolver solver(s.surface);
    const ParamDomain d = s.surface.domain();
    const Vec3 n = s.exact_normal(0, 0);
    for (int k = 0; k < 200; ++k) {
      const double u = rng.uniform(d.u_min, d.u_max), v = rng.uniform(d.v_min, d.v_max);
      const double h = rng.uniform(-300, 300);
      const Vec3 p = s.exact_point(u, v) + h * n;
      const Footpoint f = solver.project(p);
      EXPECT_NEAR(f.distance_mm, std::abs(h), kDistanceTol) << describe(f);
      EXPECT_NEAR(f.signed_distance_mm, h, kDistanceTol) << describe(f);
      EXPECT_NEAR(f.u, u, kParamTol * (d.u_max - d.u_min)) << describe(f);
      EXPECT_NEAR(f.v, v, kParamTol * (d.v_max - d.v_min)) << describe(f);
      EXPECT_LE((f.point - s.exact_point(u, v)).norm(), kPointTol) << describe(f);
      EXPECT_EQ(f.region, FootpointRegion::Interior) << describe(f);
    }
  }
}

TEST(Footpoint, CylinderAndSphereFootpointsAreRadial) {
  Rng rng(102);
  SCOPED_TRACE(rng.trace());
  {
    const Shape& s = test::shape("quarter-cylinder");
    const FootpointSolver solver(s.surface);
    for (int k = 0; k < 200; ++k) {
      const double t = rng.uniform(0.001, test::kHalfPi - 0.001), y = rng.uniform(1, 799);
      const double rho = rng.uniform(50, 1500);  // inside and outside the cylinder
      const Vec3 p(rho * std::cos(t), y, rho * std::sin(t));
      const Footpoint f = solver.project(p);
      const Vec3 want(500 * std::cos(t), y, 500 * std::sin(t));
      EXPECT_NEAR(f.distance_mm, std::abs(rho - 500), kDistanceTol)
          << "p=" << str(p) << " " << describe(f);
      EXPECT_LE((f.point - want).norm(), kPointTol) << "p=" << str(p) << " " << describe(f);
      EXPECT_NEAR(f.u, test::quarter_param(t), kParamTol) << describe(f);
      EXPECT_NEAR(f.v, y / 800, kParamTol) << describe(f);
      EXPECT_EQ(f.region, FootpointRegion::Interior) << describe(f);
      // The normal points to the axis: inside is in front (positive), outside behind.
      EXPECT_EQ(f.signed_distance_mm > 0, rho < 500) << "p=" << str(p) << " " << describe(f);
    }
  }
  {
    const Shape& s = test::shape("sphere-octant");
    const FootpointSolver solver(s.surface);
    for (int k = 0; k < 200; ++k) {
      const double la = rng.uniform(0.001, test::kHalfPi - 0.001),
                   lo = rng.uniform(0.001, test::kHalfPi - 0.001);
      const Vec3 dir(std::cos(la) * std::cos(lo), std::cos(la) * std::sin(lo), std::sin(la));
      const double rho = rng.uniform(20, 1500);
      const Vec3 p = rho * dir;
      const Footpoint f = solver.project(p);
      EXPECT_NEAR(f.distance_mm, std::abs(rho - 400), kDistanceTol)
          << "p=" << str(p) << " " << describe(f);
      EXPECT_LE((f.point - 400 * dir).norm(), kPointTol) << "p=" << str(p) << " " << describe(f);
      EXPECT_NEAR(f.u, test::quarter_param(la), kParamTol) << describe(f);
      if (la < 1.4) {
        EXPECT_NEAR(f.v, test::quarter_param(lo), kParamTol) << describe(f);
      }
      EXPECT_EQ(f.region, FootpointRegion::Interior) << describe(f);
      EXPECT_EQ(f.signed_distance_mm > 0, rho < 400) << "p=" << str(p) << " " << describe(f);
    }
  }
}

TEST(Footpoint, MatchesTheExactAnswerNearAnalyticShapes) {
  Rng rng(103);
  SCOPED_TRACE(rng.trace());
  for (const Shape* s : analytic_shapes()) {
    SCOPED_TRACE(s->name);
    const FootpointSolver solver(s->surface);
    for (const Vec3& p : test::random_near_points(s->surface, rng, 400, 100, 0.3)) {
      const Footpoint f = solver.project(p);
      EXPECT_TRUE(matches_exact(*s, p, f, s->exact_footpoint(p)));
      EXPECT_TRUE(footpoint_is_consistent(s->surface, p, f));
    }
  }
}

TEST(Footpoint, BeyondEachEdgeGivesTheEdge) {
  Rng rng(104);
  SCOPED_TRACE(rng.trace());
  for (const Shape* s : analytic_shapes()) {
    SCOPED_TRACE(s->name);
    const FootpointSolver solver(s->surface);
    const ParamDomain d = s->surface.domain();
    struct Edge {
      const char* name;
      bool u_fixed, at_max;
    };
    for (const Edge& e : {Edge{"u_min", true, false}, Edge{"u_max", true, true},
                          Edge{"v_min", false, false}, Edge{"v_max", false, true}}) {
      if (s->degenerate && e.u_fixed && e.at_max) continue;  // the pole row: see CollapsedRow tests
      SCOPED_TRACE(std::string("beyond ") + e.name);
      for (int k = 0; k < 40; ++k) {
        double u = rng.uniform(d.u_min, d.u_max), v = rng.uniform(d.v_min, d.v_max);
        if (e.u_fixed)
          u = e.at_max ? d.u_max : d.u_min;
        else
          v = e.at_max ? d.v_max : d.v_min;
        // keep clear of the corners' regions
        if (e.u_fixed)
          v = d.v_min + (0.02 + 0.96 * (v - d.v_min) / (d.v_max - d.v_min)) * (d.v_max - d.v_min);
        else
          u = d.u_min + (0.02 + 0.96 * (u - d.u_min) / (d.u_max - d.u_min)) * (d.u_max - d.u_min);
        if (s->degenerate && u > 0.9) u = 0.9;
        const EdgeFrame fr = edge_frame(s->surface, u, v, e.u_fixed, e.at_max);
        const Vec3 p = fr.point + rng.uniform(1, 100) * fr.out + rng.uniform(-100, 100) * fr.normal;
        const ExactFootpoint want = s->exact_footpoint(p);
        ASSERT_EQ(want.region, FootpointRegion::Edge) << "test construction: " << describe(want);
        ASSERT_LE((want.point - fr.point).norm(), 1e-6) << "test construction: " << describe(want);
        const Footpoint f = solver.project(p);
        EXPECT_EQ(f.region, FootpointRegion::Edge) << "p=" << str(p) << " " << describe(f);
        EXPECT_TRUE(matches_exact(*s, p, f, want));
        if (e.u_fixed) {
          EXPECT_EQ(f.u, e.at_max ? d.u_max : d.u_min) << describe(f);
        } else
          EXPECT_EQ(f.v, e.at_max ? d.v_max : d.v_min) << describe(f);
      }
    }
  }
}

TEST(Footpoint, BeyondEachCornerGivesTheCorner) {
  Rng rng(105);
  SCOPED_TRACE(rng.trace());
  for (const Shape* s : analytic_shapes()) {
    SCOPED_TRACE(s->name);
    const FootpointSolver solver(s->surface);
    const ParamDomain d = s->surface.domain();
    for (int corner = 0; corner < 4; ++corner) {
      const bool umax = corner & 1, vmax = corner & 2;
      if (s->degenerate && umax) continue;  // both u_max corners are the pole
      const double u = umax ? d.u_max : d.u_min, v = vmax ? d.v_max : d.v_min;
      SCOPED_TRACE("corner " + str(u, v));
      const EdgeFrame a = edge_frame(s->surface, u, v, true, umax),
                      b = edge_frame(s->surface, u, v, false, vmax);
      for (int k = 0; k < 40; ++k) {
        const Vec3 p = a.point + rng.uniform(1, 100) * a.out + rng.uniform(1, 100) * b.out +
                       rng.uniform(-100, 100) * a.normal;
        const ExactFootpoint want = s->exact_footpoint(p);
        ASSERT_EQ(want.region, FootpointRegion::Corner) << "test construction: " << describe(want);
        ASSERT_LE((want.point - a.point).norm(), 1e-6) << "test construction: " << describe(want);
        const Footpoint f = solver.project(p);
        EXPECT_EQ(f.region, FootpointRegion::Corner) << "p=" << str(p) << " " << describe(f);
        EXPECT_EQ(f.u, u) << describe(f);
        EXPECT_EQ(f.v, v) << describe(f);
        EXPECT_LE((f.point - s->surface.control_point(umax ? s->surface.count_u() - 1 : 0,
                                                      vmax ? s->surface.count_v() - 1 : 0))
                      .norm(),
                  1e-9);
        EXPECT_TRUE(matches_exact(*s, p, f, want));
      }
    }
  }
}

TEST(Footpoint, BeyondEdgesAndCornersOfFreeFormShapesNeverWorseThanBruteForce) {
  Rng rng(106);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    if (s.exact_footpoint) continue;
    SCOPED_TRACE(s.name);
    const FootpointSolver solver(s.surface);
    const test::BruteForceOracle oracle(s.surface);
    const ParamDomain d = s.surface.domain();
    for (int k = 0; k < 24; ++k) {
      const int kind = k % 8;  // 0..3 edges, 4..7 corners
      double u = rng.uniform(d.u_min, d.u_max), v = rng.uniform(d.v_min, d.v_max);
      Vec3 p;
      if (kind < 4) {
        const bool u_fixed = kind < 2, at_max = kind % 2;
        if (u_fixed)
          u = at_max ? d.u_max : d.u_min;
        else
          v = at_max ? d.v_max : d.v_min;
        const EdgeFrame fr = edge_frame(s.surface, u, v, u_fixed, at_max);
        p = fr.point + rng.uniform(1, 100) * fr.out + rng.uniform(-50, 50) * fr.normal;
      } else {
        const bool umax = kind & 1, vmax = kind & 2;
        u = umax ? d.u_max : d.u_min;
        v = vmax ? d.v_max : d.v_min;
        const EdgeFrame a = edge_frame(s.surface, u, v, true, umax),
                        b = edge_frame(s.surface, u, v, false, vmax);
        p = a.point + rng.uniform(1, 100) * a.out + rng.uniform(1, 100) * b.out +
            rng.uniform(-50, 50) * a.normal;
      }
      const Footpoint f = solver.project(p);
      const auto bf = oracle.query(p);
      EXPECT_LE(f.distance_mm, bf.distance_mm + kDistanceTol)
          << "p=" << str(p) << " " << describe(f) << " brute force " << str(bf.u, bf.v)
          << " d=" << bf.distance_mm;
      EXPECT_NE(f.region, FootpointRegion::Interior) << "p=" << str(p) << " " << describe(f);
      EXPECT_TRUE(footpoint_is_consistent(s.surface, p, f));
    }
  }
}

TEST(Footpoint, WrongSideGivesNegativeSignedDistance) {
  // Planes: below the normal; cylinder and sphere: outside (their normals point inwards).
  struct Case {
    const char* shape;
    Vec3 front, behind;
    double distance;
  };
  const Vec3 n_tilted = test::shape("plane-cubic-tilted").exact_normal(0, 0);
  const Vec3 c_tilted = test::shape("plane-cubic-tilted").exact_point(3.3, 0.2);
  const double la = 0.5, lo = 0.7;
  const Vec3 sd(std::cos(la) * std::cos(lo), std::cos(la) * std::sin(lo), std::sin(la));
  const std::vector<Case> cases{
      {"plane-bilinear", Vec3(120, 80, 7.5), Vec3(120, 80, -7.5), 7.5},
      {"plane-cubic-tilted", c_tilted + 42 * n_tilted, c_tilted - 42 * n_tilted, 42},
      {"quarter-cylinder", Vec3(470 * std::cos(0.4), 300, 470 * std::sin(0.4)),
       Vec3(530 * std::cos(0.4), 300, 530 * std::sin(0.4)), 30},
      {"sphere-octant", 390 * sd, 410 * sd, 10},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.shape);
    const FootpointSolver solver(test::shape(c.shape).surface);
    const Footpoint f = solver.project(c.front), b = solver.project(c.behind);
    EXPECT_NEAR(f.signed_distance_mm, c.distance, kDistanceTol) << describe(f);
    EXPECT_NEAR(b.signed_distance_mm, -c.distance, kDistanceTol) << describe(b);
    EXPECT_NEAR(b.distance_mm, c.distance, kDistanceTol) << describe(b);
    EXPECT_LE((f.point - b.point).norm(), kPointTol);
  }
}

TEST(Footpoint, FarAwayPoints) {
  Rng rng(107);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const FootpointSolver solver(s.surface);
    const ParamDomain d = s.surface.domain();
    const Vec3 centre = s.surface.point(0.5 * (d.u_min + d.u_max), 0.5 * (d.v_min + d.v_max));
    std::unique_ptr<test::BruteForceOracle> oracle;
    if (!s.exact_footpoint) oracle = std::make_unique<test::BruteForceOracle>(s.surface);
    for (int k = 0; k < 12; ++k) {
      Vec3 dir(rng.normal(), rng.normal(), rng.normal());
      dir.normalize();
      const Vec3 p = centre + 1e6 * dir;
      const Footpoint f = solver.project(p);
      ASSERT_TRUE(std::isfinite(f.distance_mm)) << "p=" << str(p);
      EXPECT_TRUE(footpoint_is_consistent(s.surface, p, f));
      if (s.exact_footpoint) {
        EXPECT_TRUE(matches_exact(s, p, f, s.exact_footpoint(p), 1e-6, 1e-3));
      } else {
        const auto bf = oracle->query(p);
        EXPECT_LE(f.distance_mm, bf.distance_mm + 1e-6) << "p=" << str(p) << " " << describe(f);
      }
    }
  }
}

// ============================================================ The sphere's centre and pole

TEST(Footpoint, SphereCentreRegionNeverGivesNaN) {
  const Shape& s = test::shape("sphere-octant");
  const FootpointSolver solver(s.surface);
  Rng rng(108);
  SCOPED_TRACE(rng.trace());
  {
    const Footpoint f = solver.project(Vec3::Zero());  // every point is at distance R
    EXPECT_NEAR(f.distance_mm, 400, kDistanceTol) << describe(f);
    EXPECT_TRUE(footpoint_is_consistent(s.surface, Vec3::Zero(), f));
  }
  for (double eps : {1e-9, 1e-6, 1e-3, 1.0, 10.0}) {
    for (int k = 0; k < 20; ++k) {
      Vec3 dir(rng.normal(), rng.normal(), rng.normal());
      dir.normalize();
      const Vec3 p = eps * dir;
      const Footpoint f = solver.project(p);
      const ExactFootpoint e = s.exact_footpoint(p);
      EXPECT_NEAR(f.distance_mm, e.distance_mm, kDistanceTol)
          << "eps=" << eps << " p=" << str(p) << " " << describe(f);
      EXPECT_TRUE(footpoint_is_consistent(s.surface, p, f)) << "eps=" << eps;
    }
  }
}

TEST(Footpoint, NearTheCollapsedRow) {
  const Shape& s = test::shape("sphere-octant");
  const FootpointSolver solver(s.surface);
  const test::BruteForceOracle oracle(s.surface);
  const Vec3 pole(0, 0, 400);
  int n = 0;
  for (double h : {-60.0, -1.0, 0.0, 1e-7, 1.0, 60.0}) {
    for (double eps : {0.0, 1e-9, 1e-4, 1.0, 20.0}) {
      for (int a = 0; a < 16; ++a) {
        const double az = 2 * test::kPi * a / 16 + 0.01;
        const Vec3 p = pole + Vec3(eps * std::cos(az), eps * std::sin(az), h);
        const Footpoint f = solver.project(p);
        const ExactFootpoint e = s.exact_footpoint(p);
        SCOPED_TRACE("h=" + std::to_string(h) + " eps=" + std::to_string(eps) +
                     " az=" + std::to_string(az));
        ASSERT_TRUE(std::isfinite(f.u) && std::isfinite(f.v) && f.point.allFinite() &&
                    std::isfinite(f.distance_mm))
            << describe(f);
        EXPECT_TRUE(matches_exact(s, p, f, e, kDistanceTol, 1e-6));
        EXPECT_TRUE(footpoint_is_consistent(s.surface, p, f));
        if (n++ % 8 == 0) {
          const auto bf = oracle.query(p);
          EXPECT_LE(f.distance_mm, bf.distance_mm + kDistanceTol) << describe(f);
        }
      }
    }
  }
}

TEST(Footpoint, BesideThePoleFindsTheAdjacentEdge) {
  // p just outside the octant's cone (y < 0) at the pole's height: the nearest point lies on
  // the meridian y = 0 (edge v = 0), a little way down from the pole, not at the pole.
  const FootpointSolver solver(test::shape("sphere-octant").surface);
  const double R = 400;
  for (const Vec2& ab :
       {Vec2(0.39190293969888312, 0.92000656837621198), Vec2(0.2, 20.0), Vec2(0.01, 1.0)}) {
    const Vec3 p(ab.x(), -ab.y(), R);
    const Vec3 q = R * Vec3(ab.x(), 0, R).normalized();  // nearest point of the meridian
    const double want = (p - q).norm();
    ASSERT_LT(want, (p - Vec3(0, 0, R)).norm());  // nearer than the pole
    const Footpoint f = solver.project(p);
    EXPECT_NEAR(f.distance_mm, want, kDistanceTol)
        << "p=" << str(p) << " " << describe(f) << " pole is at " << (p - Vec3(0, 0, R)).norm();
    EXPECT_EQ(f.v, 0.0) << describe(f);
  }
}

TEST(Footpoint, SignAtThePoleFollowsTheLimitNormal) {
  // The octant's normal points to the centre, at the pole too (the limit normal -z).
  // Above the pole (outside the sphere) the signed distance is negative, below it positive,
  // from whichever v of the collapsed row the footpoint reports.
  const FootpointSolver solver(test::shape("sphere-octant").surface);
  for (int a = 0; a < 24; ++a) {
    const double az = 2 * test::kPi * (a + 0.5) / 24;
    for (double rho : {0.0, 1e-3, 5.0}) {
      const Vec3 off(rho * std::cos(az), rho * std::sin(az), 0);
      const Vec3 above = Vec3(0, 0, 450) + off, below = Vec3(0, 0, 350) + off;
      const Footpoint fa = solver.project(above), fb = solver.project(below);
      EXPECT_LT(fa.signed_distance_mm, 0)
          << "outside the sphere, p=" << str(above) << " " << describe(fa);
      EXPECT_GT(fb.signed_distance_mm, 0)
          << "inside the sphere, p=" << str(below) << " " << describe(fb);
    }
  }
  // Points found by SatisfiesTheOptimalityConditions (seed 110) whose footpoint is the pole.
  for (const Vec3& p : {Vec3(-13.926314252434929, -20.104235609636902, 461.94191655467091),
                        Vec3(-0.00019399541695821137, -12.749707113695621, 304.74864109265758),
                        Vec3(-65.335817412783854, -131.54948120936302, 462.64097075741864),
                        Vec3(-11.850994492121043, -65.642818507910377, 307.93818933945283)}) {
    const Footpoint f = solver.project(p);
    EXPECT_LE((f.point - Vec3(0, 0, 400)).norm(), 1e-6) << "p=" << str(p) << " " << describe(f);
    EXPECT_EQ(f.signed_distance_mm > 0, p.norm() < 400)
        << "p=" << str(p) << " |p|=" << p.norm() << " " << describe(f);
  }
}

// ============================================================ Properties over the corpus

TEST(Footpoint, SurfacePointIsItsOwnFootpoint) {
  Rng rng(109);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const FootpointSolver solver(s.surface);
    const ParamDomain d = s.surface.domain();
    for (int k = 0; k < 300; ++k) {
      const Vec2 uv = test::random_uv(d, rng, 0.25);
      const Vec3 p = s.surface.point(uv.x(), uv.y());
      const Footpoint f = solver.project(p);
      const std::string at = str(uv.x(), uv.y()) + " p=" + str(p) + " got " + describe(f);
      EXPECT_LE(f.distance_mm, kDistanceTol) << at;
      EXPECT_LE((f.point - p).norm(), kDistanceTol) << at;
      if (!(s.degenerate && uv.x() > 0.95)) {
        EXPECT_NEAR(f.u, uv.x(), 1e-9 * (d.u_max - d.u_min)) << at;
        EXPECT_NEAR(f.v, uv.y(), 1e-9 * (d.v_max - d.v_min)) << at;
      }
      EXPECT_TRUE(footpoint_is_consistent(s.surface, p, f));
    }
  }
}

TEST(Footpoint, SatisfiesTheOptimalityConditions) {
  Rng rng(110);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const FootpointSolver solver(s.surface);
    for (const Vec3& p : test::random_near_points(s.surface, rng, 400, 100, 0.3))
      EXPECT_TRUE(footpoint_is_consistent(s.surface, p, solver.project(p)));
    for (const Vec3& p : test::random_near_points(s.surface, rng, 100, 1000, 0.5))
      EXPECT_TRUE(footpoint_is_consistent(s.surface, p, solver.project(p)));
  }
}

TEST(Footpoint, NeverWorseThanBruteForceSampling) {
  Rng rng(111);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const FootpointSolver solver(s.surface);
    const test::BruteForceOracle oracle(s.surface);
    auto points = test::random_near_points(s.surface, rng, 30, 100, 0.3);
    for (const Vec3& p : test::random_near_points(s.surface, rng, 8, 400, 0.3)) points.push_back(p);
    for (const Vec3& p : points) {
      const Footpoint f = solver.project(p);
      const auto bf = oracle.query(p);
      EXPECT_LE(f.distance_mm, bf.distance_mm + kDistanceTol)
          << "p=" << str(p) << " got " << describe(f) << "; brute force " << str(bf.u, bf.v)
          << " d=" << bf.distance_mm;
      EXPECT_GE(f.distance_mm, bf.grid_min_mm - oracle.lower_bound_slack_mm)
          << "p=" << str(p) << " " << describe(f);
      EXPECT_TRUE(footpoint_is_consistent(s.surface, p, f));
    }
  }
}

TEST(Footpoint, DistanceIsInvariantUnderRigidMotionOfBoth) {
  Rng rng(112);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const ParamDomain d = s.surface.domain();
    for (int m = 0; m < 3; ++m) {
      const Eigen::Isometry3d T = test::random_rigid(rng);
      const FootpointSolver a(s.surface), b(s.surface.transformed(T));
      for (const Vec3& p : test::random_near_points(s.surface, rng, 60, 100, 0.3)) {
        const Footpoint fa = a.project(p), fb = b.project(T * p);
        EXPECT_NEAR(fa.distance_mm, fb.distance_mm, kDistanceTol)
            << "p=" << str(p) << "\n  " << describe(fa) << "\n  " << describe(fb);
        EXPECT_NEAR(fa.signed_distance_mm, fb.signed_distance_mm, kDistanceTol) << "p=" << str(p);
        if ((T * fa.point - fb.point).norm() < 1e-6 && !(s.degenerate && fa.u > 0.95)) {
          EXPECT_NEAR(fa.u, fb.u, 1e-9 * (d.u_max - d.u_min)) << "p=" << str(p);
          EXPECT_NEAR(fa.v, fb.v, 1e-9 * (d.v_max - d.v_min)) << "p=" << str(p);
        }
      }
    }
  }
}

TEST(Footpoint, WarmStartAgreesWithCold) {
  Rng rng(113);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const FootpointSolver solver(s.surface);
    const ParamDomain d = s.surface.domain();
    for (const Vec3& p : test::random_near_points(s.surface, rng, 100, 100, 0.3)) {
      const Footpoint cold = solver.project(p);
      // The caller's previous answer, a little off.
      const Vec2 hint(
          std::clamp(cold.u + rng.uniform(-0.01, 0.01) * (d.u_max - d.u_min), d.u_min, d.u_max),
          std::clamp(cold.v + rng.uniform(-0.01, 0.01) * (d.v_max - d.v_min), d.v_min, d.v_max));
      const Footpoint warm = solver.project(p, hint);
      EXPECT_NEAR(warm.distance_mm, cold.distance_mm, kDistanceTol)
          << "p=" << str(p) << " hint " << str(hint.x(), hint.y());
      EXPECT_TRUE(footpoint_is_consistent(s.surface, p, warm));
      // The point moved a little; the hint is the old footpoint.
      const Vec3 q = p + Vec3(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2));
      const Footpoint moved = solver.project(q, Vec2(cold.u, cold.v));
      EXPECT_NEAR(moved.distance_mm, solver.project(q).distance_mm, kDistanceTol) << "q=" << str(q);
      // A non-finite hint falls back to a cold seed.
      const Footpoint nan_hint = solver.project(p, Vec2(std::nan(""), d.v_min));
      EXPECT_NEAR(nan_hint.distance_mm, cold.distance_mm, 1e-12 * (1 + cold.distance_mm))
          << "p=" << str(p);
      const Footpoint inf_hint =
          solver.project(p, Vec2(d.u_min, std::numeric_limits<double>::infinity()));
      EXPECT_NEAR(inf_hint.distance_mm, cold.distance_mm, 1e-12 * (1 + cold.distance_mm))
          << "p=" << str(p);
    }
  }
}

TEST(Footpoint, AnyHintGivesTheExactAnswerOnAnalyticShapes) {
  // On planes, the cylinder and the sphere the distance has one minimum over the domain, so a
  // warm start from anywhere (even outside the domain) must reach it.
  Rng rng(114);
  SCOPED_TRACE(rng.trace());
  for (const Shape* s : analytic_shapes()) {
    SCOPED_TRACE(s->name);
    const FootpointSolver solver(s->surface);
    const ParamDomain d = s->surface.domain();
    for (const Vec3& p : test::random_near_points(s->surface, rng, 100, 100, 0.3)) {
      const Vec2 hint(d.u_min + rng.uniform(-0.5, 1.5) * (d.u_max - d.u_min),
                      d.v_min + rng.uniform(-0.5, 1.5) * (d.v_max - d.v_min));
      const Footpoint f = solver.project(p, hint);
      EXPECT_TRUE(matches_exact(*s, p, f, s->exact_footpoint(p)))
          << "hint " << str(hint.x(), hint.y());
    }
  }
}

TEST(Footpoint, ClosestPointEqualsTheSolver) {
  Rng rng(115);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const FootpointSolver solver(s.surface);
    for (const Vec3& p : test::random_near_points(s.surface, rng, 5, 100, 0.4)) {
      const Footpoint a = closest_point(s.surface, p), b = solver.project(p);
      EXPECT_NEAR(a.distance_mm, b.distance_mm, 1e-12 * (1 + b.distance_mm));
      EXPECT_LE((a.point - b.point).norm(), 1e-9);
      EXPECT_EQ(a.region, b.region);
    }
  }
}

TEST(Footpoint, SolverIsMovable) {
  const Shape& s = test::shape("plate");
  FootpointSolver a(s.surface);
  const Vec3 p(400, 300, 150);
  const Footpoint before = a.project(p);
  FootpointSolver b(std::move(a));
  EXPECT_TRUE(same_bits(b.project(p), before));
  FootpointSolver c(test::shape("saddle").surface);
  c = std::move(b);
  EXPECT_TRUE(same_bits(c.project(p), before));
  EXPECT_EQ(c.surface().count_u(), s.surface.count_u());
}

TEST(Footpoint, CoarseIndexStillExactOnAnalyticShapes) {
  Rng rng(116);
  SCOPED_TRACE(rng.trace());
  FootpointOptions coarse;
  coarse.samples_per_span = 1;
  coarse.min_samples_per_direction = 2;
  for (const Shape* s : analytic_shapes()) {
    SCOPED_TRACE(s->name);
    const FootpointSolver solver(s->surface, coarse);
    for (const Vec3& p : test::random_near_points(s->surface, rng, 100, 100, 0.3))
      EXPECT_TRUE(matches_exact(*s, p, solver.project(p), s->exact_footpoint(p)));
  }
}

TEST(Footpoint, FewIterationsStillAnswer) {
  // Only finite input is promised a finite answer; with max_iterations = 0 or 1 the answer is
  // not exact but must still be a point of the surface with its true distance.
  Rng rng(117);
  SCOPED_TRACE(rng.trace());
  for (int iters : {0, 1}) {
    FootpointOptions o;
    o.max_iterations = iters;
    for (const Shape& s : corpus()) {
      SCOPED_TRACE(s.name + " max_iterations=" + std::to_string(iters));
      const FootpointSolver solver(s.surface, o);
      for (const Vec3& p : test::random_near_points(s.surface, rng, 20, 100, 0.3)) {
        const Footpoint f = solver.project(p);
        ASSERT_TRUE(std::isfinite(f.u) && std::isfinite(f.v) && std::isfinite(f.distance_mm))
            << describe(f);
        EXPECT_TRUE(s.surface.domain().contains(f.u, f.v)) << describe(f);
        EXPECT_LE((s.surface.point(f.u, f.v) - f.point).norm(), 1e-9) << describe(f);
        EXPECT_NEAR((p - f.point).norm(), f.distance_mm, 1e-9) << describe(f);
      }
    }
  }
}

TEST(Footpoint, NonFiniteInputDoesNotCrash) {
  // Documented behaviour: only finite input is promised a finite answer. Non-finite input
  // must neither throw nor crash nor disturb the other points of a batch.
  const Shape& s = test::shape("plate");
  const FootpointSolver solver(s.surface);
  const double nan = std::numeric_limits<double>::quiet_NaN(),
               inf = std::numeric_limits<double>::infinity();
  const std::vector<Vec3> bad{Vec3(nan, 0, 0),  Vec3(nan, nan, nan), Vec3(inf, 0, 0),
                              Vec3(-inf, 5, 5), Vec3(inf, -inf, 0),  Vec3(1e308, 1e308, 1e308)};
  for (const Vec3& p : bad) {
    Footpoint f;
    EXPECT_NO_THROW(f = solver.project(p)) << str(p);
    std::cout << "[ info     ] project" << str(p) << " -> " << describe(f) << "\n";
    // What the kernel answers (documented here): a point of the surface with (u, v) in the
    // domain; the distance is NaN for a non-finite p and never NaN for a finite one.
    EXPECT_TRUE(s.surface.domain().contains(f.u, f.v)) << describe(f);
    EXPECT_TRUE(f.point.allFinite()) << describe(f);
    if (p.allFinite()) {
      EXPECT_FALSE(std::isnan(f.distance_mm)) << describe(f);
    } else {
      EXPECT_TRUE(std::isnan(f.distance_mm)) << describe(f);
    }
    EXPECT_NO_THROW(f = solver.project(p, Vec2(0.5, 0.5))) << str(p);
    EXPECT_TRUE(s.surface.domain().contains(f.u, f.v)) << describe(f);
  }
  std::vector<Vec3> batch{Vec3(100, 100, 50), Vec3(nan, 1, 2), Vec3(500, 400, -30),
                          Vec3(inf, inf, inf), Vec3(900, 700, 10)};
  std::vector<Footpoint> out;
  EXPECT_NO_THROW(out = solver.project_all(batch, 2));
  ASSERT_EQ(out.size(), batch.size());
  for (std::size_t i : {0u, 2u, 4u}) {
    EXPECT_TRUE(same_bits(out[i], solver.project(batch[i]))) << i;
  }
}

// ============================================================ Batches and threads

TEST(FootpointBatch, EqualsSingleQueriesForAnyThreadCount) {
  Rng rng(118);
  SCOPED_TRACE(rng.trace());
  // The batches may use fewer threads for small counts (about one per 2048 points):
  // 14500 points let 7 threads run.
  for (const auto& [name, count] : {std::pair{"plate", 14500}, std::pair{"sphere-octant", 4500},
                                    std::pair{"rational-plate", 4500}}) {
    const Shape& s = test::shape(name);
    SCOPED_TRACE(s.name);
    const FootpointSolver solver(s.surface);
    const auto points = test::random_near_points(s.surface, rng, count, 100, 0.3);
    std::vector<Footpoint> single;
    std::vector<Vec2> hints;
    for (const Vec3& p : points) {
      single.push_back(solver.project(p));
      hints.emplace_back(rng.uniform(0, 1), rng.uniform(0, 1));
    }
    for (int threads : {1, 2, 3, 7, 0}) {
      SCOPED_TRACE("threads=" + std::to_string(threads));
      const auto batch = solver.project_all(points, threads);
      ASSERT_EQ(batch.size(), points.size());
      int differing = 0;
      for (std::size_t i = 0; i < points.size(); ++i)
        differing += same_bits(batch[i], single[i]) ? 0 : 1;
      EXPECT_EQ(differing, 0);
      const auto warm = solver.project_all(points, hints, threads);
      ASSERT_EQ(warm.size(), points.size());
      differing = 0;
      for (std::size_t i = 0; i < points.size(); ++i)
        differing += same_bits(warm[i], solver.project(points[i], hints[i])) ? 0 : 1;
      EXPECT_EQ(differing, 0);
    }
  }
}

TEST(FootpointBatch, EmptyAndTinyBatches) {
  const FootpointSolver solver(test::shape("saddle").surface);
  EXPECT_TRUE(solver.project_all(std::vector<Vec3>{}, 7).empty());
  EXPECT_TRUE(solver.project_all(std::vector<Vec3>{}, std::vector<Vec2>{}, 3).empty());
  const std::vector<Vec3> one{Vec3(10, 20, 30)};
  const auto r = solver.project_all(one, 7);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_TRUE(same_bits(r[0], solver.project(one[0])));
}

}  // namespace
}  // namespace hullform::geometry
