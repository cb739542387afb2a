// Evaluation, differential geometry and exact editing of B-spline / NURBS surfaces, checked
// against analytic shapes (known answers) and as invariants over the whole corpus.

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <vector>

#include "hullform/geometry/bspline_curve.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "shapes.hpp"

namespace hullform::geometry {
namespace {

using test::corpus;
using test::Rng;
using test::Shape;
using test::str;

/// Distinct knot values strictly inside the domain (where smoothness may drop).
std::vector<double> interior_knots(const std::vector<double>& k) {
  std::set<double> s(k.begin(), k.end());
  s.erase(k.front());
  s.erase(k.back());
  return {s.begin(), s.end()};
}
bool near_any(double x, const std::vector<double>& ks, double h) {
  for (double k : ks)
    if (std::abs(x - k) < h) return true;
  return false;
}
int multiplicity(const std::vector<double>& k, double x) {
  return static_cast<int>(std::count(k.begin(), k.end(), x));
}
/// Parameter grid over the closed domain, n x n.
std::vector<Vec2> grid_uv(const ParamDomain& d, int n) {
  std::vector<Vec2> g;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      g.emplace_back(d.u_min + (d.u_max - d.u_min) * i / (n - 1),
                     d.v_min + (d.v_max - d.v_min) * j / (n - 1));
  return g;
}
/// Same-shape check: max |a(u, v) - b(u, v)| on a grid, a's parameters mapped linearly onto b's.
double max_shape_difference(const BSplineSurface& a, const BSplineSurface& b, int n = 25) {
  const ParamDomain da = a.domain(), db = b.domain();
  double worst = 0;
  for (const Vec2& uv : grid_uv(db, n)) {
    const double ua =
        da.u_min + (uv.x() - db.u_min) / (db.u_max - db.u_min) * (da.u_max - da.u_min);
    const double va =
        da.v_min + (uv.y() - db.v_min) / (db.v_max - db.v_min) * (da.v_max - da.v_min);
    worst = std::max(worst, (a.point(ua, va) - b.point(uv.x(), uv.y())).norm());
  }
  return worst;
}

// ============================================================ Definition

TEST(Surface, CorpusDefinitionsAreValid) {
  for (const Shape& s : corpus()) {
    const BSplineSurface& f = s.surface;
    EXPECT_EQ(
        BSplineSurface::check_definition(f.degree_u(), f.degree_v(), f.knots_u(), f.knots_v(),
                                         f.count_u(), f.count_v(), f.control_points(), f.weights()),
        std::nullopt)
        << s.name;
  }
}

TEST(Surface, CheckDefinitionRejectsBadInput) {
  const std::vector<double> k2{0, 0, 0, 1, 1, 1};
  const std::vector<Vec3> p9(9, Vec3(1, 2, 3));
  struct Bad {
    const char* what;
    int pu, pv;
    std::vector<double> ku, kv;
    int nu, nv;
    std::vector<Vec3> pts;
    std::vector<double> w;
  };
  const std::vector<Bad> bad{
      {"knot count != n + p + 1", 2, 2, {0, 0, 0, 0.5, 1, 1, 1}, k2, 3, 3, p9, {}},
      {"not clamped at the start", 2, 2, {0, 0, 0.2, 1, 1, 1}, k2, 3, 3, p9, {}},
      {"not clamped at the end", 2, 2, k2, {0, 0, 0, 0.8, 1, 1}, 3, 3, p9, {}},
      {"decreasing knots",
       2,
       2,
       {0, 0, 0, 0.7, 0.3, 1, 1, 1},
       k2,
       5,
       3,
       std::vector<Vec3>(15, Vec3::Zero()),
       {}},
      {"points != n_u * n_v", 2, 2, k2, k2, 3, 3, std::vector<Vec3>(8, Vec3::Zero()), {}},
      {"weight count mismatch", 2, 2, k2, k2, 3, 3, p9, std::vector<double>(8, 1.0)},
      {"zero weight", 2, 2, k2, k2, 3, 3, p9, {1, 1, 1, 1, 0, 1, 1, 1, 1}},
      {"negative weight", 2, 2, k2, k2, 3, 3, p9, {1, 1, 1, 1, -2, 1, 1, 1, 1}},
      {"degree 0", 0, 2, {0, 1}, k2, 1, 3, std::vector<Vec3>(3, Vec3::Zero()), {}},
      {"empty domain", 2, 2, {0, 0, 0, 0, 0, 0}, k2, 3, 3, p9, {}},
      {"non-finite knot",
       2,
       2,
       {0, 0, 0, std::nan(""), 1, 1, 1},
       k2,
       4,
       3,
       std::vector<Vec3>(12, Vec3::Zero()),
       {}},
      {"non-finite point",
       2,
       2,
       k2,
       k2,
       3,
       3,
       {p9[0], p9[0], p9[0], p9[0], Vec3(std::nan(""), 0, 0), p9[0], p9[0], p9[0], p9[0]},
       {}},
      {"degree above kMaxDegree",
       kMaxDegree + 1,
       1,
       [] {
         std::vector<double> k(static_cast<std::size_t>(2 * (kMaxDegree + 2)), 0.0);
         std::fill(k.begin() + kMaxDegree + 2, k.end(), 1.0);
         return k;
       }(),
       {0, 0, 1, 1},
       kMaxDegree + 2,
       2,
       std::vector<Vec3>(static_cast<std::size_t>(2 * (kMaxDegree + 2)), Vec3::Zero()),
       {}},
  };
  for (const Bad& b : bad) {
    SCOPED_TRACE(b.what);
    const auto msg =
        BSplineSurface::check_definition(b.pu, b.pv, b.ku, b.kv, b.nu, b.nv, b.pts, b.w);
    ASSERT_TRUE(msg.has_value());
    EXPECT_FALSE(msg->empty());
    EXPECT_THROW(BSplineSurface(b.pu, b.pv, b.ku, b.kv, b.nu, b.nv, b.pts, b.w), std::logic_error);
  }
}

TEST(Surface, DomainAndBreakpointsComeFromTheKnots) {
  const BSplineSurface& plate = test::shape("plate").surface;
  const ParamDomain d = plate.domain();
  EXPECT_EQ(d.u_min, 0.0);
  EXPECT_EQ(d.u_max, 1.0);
  EXPECT_EQ(plate.breakpoints_u(), (std::vector<double>{0, 1.0 / 3, 2.0 / 3, 1}));
  EXPECT_EQ(plate.breakpoints_v(), (std::vector<double>{0, 1.0 / 3, 2.0 / 3, 1}));
  const BSplineSurface& wavy = test::shape("wavy-deg4x2").surface;
  EXPECT_EQ(wavy.domain().v_min, 10.0);
  EXPECT_EQ(wavy.domain().v_max, 12.0);
  EXPECT_EQ(wavy.breakpoints_u(),
            (std::vector<double>{0, 0.25, 0.6, 1}));  // double knot counted once
  EXPECT_EQ(wavy.breakpoints_v(), (std::vector<double>{10, 11, 12}));
  const BSplineSurface& tilted = test::shape("plane-cubic-tilted").surface;
  EXPECT_EQ(tilted.domain().u_min, 2.0);
  EXPECT_EQ(tilted.domain().u_max, 5.0);
  EXPECT_EQ(tilted.domain().v_min, -1.0);
}

// ============================================================ Evaluation

TEST(Surface, PointsLieAtTheAnalyticPosition) {
  for (const Shape& s : corpus()) {
    if (!s.exact_point) continue;
    SCOPED_TRACE(s.name);
    for (const Vec2& uv : grid_uv(s.surface.domain(), 21)) {
      const Vec3 got = s.surface.point(uv.x(), uv.y());
      EXPECT_LE((got - s.exact_point(uv.x(), uv.y())).norm(), 1e-9)
          << str(uv.x(), uv.y()) << " got " << str(got) << " want "
          << str(s.exact_point(uv.x(), uv.y()));
    }
  }
}

TEST(Surface, CylinderAndSpherePointsAreAtRadius) {
  Rng rng(11);
  SCOPED_TRACE(rng.trace());
  const BSplineSurface& cyl = test::shape("quarter-cylinder").surface;
  const BSplineSurface& sph = test::shape("sphere-octant").surface;
  for (int k = 0; k < 400; ++k) {
    const Vec2 uv = test::random_uv(cyl.domain(), rng, 0.2);
    const Vec3 c = cyl.point(uv.x(), uv.y());
    EXPECT_NEAR(std::hypot(c.x(), c.z()), 500.0, 1e-9) << str(uv.x(), uv.y());
    EXPECT_GE(c.x(), -1e-12);
    EXPECT_GE(c.z(), -1e-12);
    const Vec3 p = sph.point(uv.x(), uv.y());
    EXPECT_NEAR(p.norm(), 400.0, 1e-9) << str(uv.x(), uv.y());
    EXPECT_GE(p.minCoeff(), -1e-12);
  }
}

TEST(Surface, CornersInterpolateTheControlNet) {
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const BSplineSurface& f = s.surface;
    const ParamDomain d = f.domain();
    const int iu = f.count_u() - 1, iv = f.count_v() - 1;
    EXPECT_LE((f.point(d.u_min, d.v_min) - f.control_point(0, 0)).norm(), 1e-12 * s.size_mm);
    EXPECT_LE((f.point(d.u_max, d.v_min) - f.control_point(iu, 0)).norm(), 1e-12 * s.size_mm);
    EXPECT_LE((f.point(d.u_min, d.v_max) - f.control_point(0, iv)).norm(), 1e-12 * s.size_mm);
    EXPECT_LE((f.point(d.u_max, d.v_max) - f.control_point(iu, iv)).norm(), 1e-12 * s.size_mm);
  }
}

TEST(Surface, ParametersOutsideTheDomainAreClamped) {
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const ParamDomain d = s.surface.domain();
    const double vm = 0.5 * (d.v_min + d.v_max), um = 0.5 * (d.u_min + d.u_max);
    EXPECT_EQ(s.surface.point(d.u_min - 1, vm), s.surface.point(d.u_min, vm));
    EXPECT_EQ(s.surface.point(d.u_max + 7, vm), s.surface.point(d.u_max, vm));
    EXPECT_EQ(s.surface.point(um, d.v_min - 3), s.surface.point(um, d.v_min));
    EXPECT_EQ(s.surface.point(d.u_max + 1, d.v_max + 1), s.surface.point(d.u_max, d.v_max));
  }
}

TEST(Surface, DerivativesPointEqualsPoint) {
  Rng rng(12);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    for (int k = 0; k < 100; ++k) {
      const Vec2 uv = test::random_uv(s.surface.domain(), rng, 0.2);
      EXPECT_LE(
          (s.surface.derivatives(uv.x(), uv.y()).point - s.surface.point(uv.x(), uv.y())).norm(),
          1e-12 * s.size_mm)
          << str(uv.x(), uv.y());
    }
  }
}

TEST(Surface, FirstDerivativesMatchCentralDifferences) {
  Rng rng(13);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const ParamDomain d = s.surface.domain();
    const double ru = d.u_max - d.u_min, rv = d.v_max - d.v_min;
    const double hu = 1e-5 * ru, hv = 1e-5 * rv;
    for (int k = 0; k < 150; ++k) {
      const double u = rng.uniform(d.u_min + 2 * hu, d.u_max - 2 * hu);
      const double v = rng.uniform(d.v_min + 2 * hv, d.v_max - 2 * hv);
      const SurfaceDerivatives der = s.surface.derivatives(u, v);
      const Vec3 fu = (s.surface.point(u + hu, v) - s.surface.point(u - hu, v)) / (2 * hu);
      const Vec3 fv = (s.surface.point(u, v + hv) - s.surface.point(u, v - hv)) / (2 * hv);
      EXPECT_LE((der.du - fu).norm(), 1e-6 * (fu.norm() + s.size_mm / ru))
          << str(u, v) << " du=" << str(der.du) << " fd=" << str(fu);
      EXPECT_LE((der.dv - fv).norm(), 1e-6 * (fv.norm() + s.size_mm / rv))
          << str(u, v) << " dv=" << str(der.dv) << " fd=" << str(fv);
    }
  }
}

TEST(Surface, SecondDerivativesMatchCentralDifferences) {
  Rng rng(14);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const BSplineSurface& f = s.surface;
    const ParamDomain d = f.domain();
    const double ru = d.u_max - d.u_min, rv = d.v_max - d.v_min;
    const double hu = 1e-5 * ru, hv = 1e-5 * rv;
    const auto ku = interior_knots(f.knots_u()), kv = interior_knots(f.knots_v());
    int checked = 0;
    for (int k = 0; k < 300 && checked < 150; ++k) {
      const double u = rng.uniform(d.u_min + 2 * hu, d.u_max - 2 * hu);
      const double v = rng.uniform(d.v_min + 2 * hv, d.v_max - 2 * hv);
      if (near_any(u, ku, 4 * hu) || near_any(v, kv, 4 * hv))
        continue;  // second derivative may jump
      ++checked;
      const SurfaceDerivatives der = f.derivatives(u, v);
      const SurfaceDerivatives up = f.derivatives(u + hu, v), um = f.derivatives(u - hu, v);
      const SurfaceDerivatives vp = f.derivatives(u, v + hv), vm = f.derivatives(u, v - hv);
      const Vec3 fuu = (up.du - um.du) / (2 * hu);
      const Vec3 fvv = (vp.dv - vm.dv) / (2 * hv);
      const Vec3 fuv = (vp.du - vm.du) / (2 * hv);
      const Vec3 fvu = (up.dv - um.dv) / (2 * hu);
      const double su = s.size_mm / (ru * ru), sv = s.size_mm / (rv * rv),
                   suv = s.size_mm / (ru * rv);
      EXPECT_LE((der.duu - fuu).norm(), 1e-6 * (fuu.norm() + su))
          << str(u, v) << " duu=" << str(der.duu) << " fd=" << str(fuu);
      EXPECT_LE((der.dvv - fvv).norm(), 1e-6 * (fvv.norm() + sv))
          << str(u, v) << " dvv=" << str(der.dvv) << " fd=" << str(fvv);
      EXPECT_LE((der.duv - fuv).norm(), 1e-6 * (fuv.norm() + suv))
          << str(u, v) << " duv=" << str(der.duv) << " fd=" << str(fuv);
      EXPECT_LE((der.duv - fvu).norm(), 1e-6 * (fvu.norm() + suv))
          << str(u, v) << " duv=" << str(der.duv) << " fd(v of u)=" << str(fvu);
    }
    EXPECT_GT(checked, 50);
  }
}

TEST(Surface, NormalIsUnitAndPerpendicularToTangents) {
  Rng rng(15);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    for (int k = 0; k < 200; ++k) {
      const Vec2 uv = test::random_uv(s.surface.domain(), rng, 0.25);
      const Vec3 n = s.surface.normal(uv.x(), uv.y());
      ASSERT_TRUE(n.allFinite()) << str(uv.x(), uv.y());
      EXPECT_NEAR(n.norm(), 1.0, 1e-12) << str(uv.x(), uv.y());
      const SurfaceDerivatives der = s.surface.derivatives(uv.x(), uv.y());
      const Vec3 c = der.du.cross(der.dv);
      if (c.norm() < 1e-6 * der.du.norm() * der.du.norm()) continue;  // collapsed row: see below
      EXPECT_NEAR(n.dot(der.du) / der.du.norm(), 0.0, 1e-12) << str(uv.x(), uv.y());
      EXPECT_NEAR(n.dot(der.dv) / der.dv.norm(), 0.0, 1e-12) << str(uv.x(), uv.y());
      EXPECT_GT(n.dot(c), 0.0) << "normal must be along Su x Sv " << str(uv.x(), uv.y());
    }
  }
}

TEST(Surface, NormalMatchesAnalytic) {
  for (const Shape& s : corpus()) {
    if (!s.exact_normal) continue;
    SCOPED_TRACE(s.name);
    for (const Vec2& uv : grid_uv(s.surface.domain(), 15)) {
      const Vec3 n = s.surface.normal(uv.x(), uv.y());
      const Vec3 want = s.exact_normal(uv.x(), uv.y());
      EXPECT_LE((n - want).norm(), 1e-9)
          << str(uv.x(), uv.y()) << " got " << str(n) << " want " << str(want);
    }
  }
}

TEST(Surface, CollapsedRowHasTheLimitNormal) {
  // The octant's row u = 1 is the pole: S_v = 0 there, the limit normal is -z (inwards).
  const BSplineSurface& sph = test::shape("sphere-octant").surface;
  for (double v : {0.0, 0.1, 0.5, 0.77, 1.0}) {
    const Vec3 n = sph.normal(1.0, v);
    ASSERT_TRUE(n.allFinite()) << "v=" << v;
    EXPECT_LE((n - Vec3(0, 0, -1)).norm(), 1e-6) << "v=" << v << " n=" << str(n);
    const Vec3 near = sph.normal(1.0 - 1e-9, v);
    ASSERT_TRUE(near.allFinite());
    EXPECT_LE((near - Vec3(0, 0, -1)).norm(), 1e-6) << "v=" << v << " n=" << str(near);
  }
}

// ============================================================ Differential geometry

TEST(Surface, FundamentalFormsMatchDerivatives) {
  Rng rng(16);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    for (int k = 0; k < 100; ++k) {
      Vec2 uv = test::random_uv(s.surface.domain(), rng, 0.2);
      if (s.degenerate) uv.x() = std::min(uv.x(), 0.95);
      const SurfaceDerivatives d = s.surface.derivatives(uv.x(), uv.y());
      const FundamentalForms f = s.surface.fundamental_forms(uv.x(), uv.y());
      const Vec3 n = d.du.cross(d.dv).normalized();
      const double s1 = d.du.squaredNorm() + d.dv.squaredNorm();
      const double s2 = d.duu.norm() + d.duv.norm() + d.dvv.norm();
      EXPECT_NEAR(f.E, d.du.dot(d.du), 1e-12 * s1) << str(uv.x(), uv.y());
      EXPECT_NEAR(f.F, d.du.dot(d.dv), 1e-12 * s1) << str(uv.x(), uv.y());
      EXPECT_NEAR(f.G, d.dv.dot(d.dv), 1e-12 * s1) << str(uv.x(), uv.y());
      EXPECT_NEAR(f.L, d.duu.dot(n), 1e-10 * s2 + 1e-12) << str(uv.x(), uv.y());
      EXPECT_NEAR(f.M, d.duv.dot(n), 1e-10 * s2 + 1e-12) << str(uv.x(), uv.y());
      EXPECT_NEAR(f.N, d.dvv.dot(n), 1e-10 * s2 + 1e-12) << str(uv.x(), uv.y());
    }
  }
}

TEST(Surface, CurvaturesMatchAnalytic) {
  for (const Shape& s : corpus()) {
    if (!s.exact_curvature) continue;
    SCOPED_TRACE(s.name);
    const ParamDomain d = s.surface.domain();
    for (Vec2 uv : grid_uv(d, 11)) {
      if (s.degenerate) uv.x() = std::min(uv.x(), d.u_min + 0.95 * (d.u_max - d.u_min));
      const Curvatures c = s.surface.curvatures(uv.x(), uv.y());
      const test::ExactCurvature e = s.exact_curvature(uv.x(), uv.y());
      const double ks = std::abs(e.k1) + std::abs(e.k2) + 1 / s.size_mm;
      EXPECT_NEAR(c.gaussian_per_mm2, e.gaussian, 1e-9 * ks * ks) << str(uv.x(), uv.y());
      EXPECT_NEAR(c.mean_per_mm, e.mean, 1e-9 * ks) << str(uv.x(), uv.y());
      EXPECT_NEAR(c.k1_per_mm, e.k1, 1e-9 * ks) << str(uv.x(), uv.y());
      EXPECT_NEAR(c.k2_per_mm, e.k2, 1e-9 * ks) << str(uv.x(), uv.y());
      if (e.dir1) {
        EXPECT_NEAR(std::abs(c.dir1.dot(*e.dir1)), 1.0, 1e-9)
            << str(uv.x(), uv.y()) << " dir1=" << str(c.dir1);
      }
      if (e.dir2) {
        EXPECT_NEAR(std::abs(c.dir2.dot(*e.dir2)), 1.0, 1e-9)
            << str(uv.x(), uv.y()) << " dir2=" << str(c.dir2);
      }
    }
  }
}

TEST(Surface, KnownCurvaturesAtChosenPoints) {
  // Known answers written out: the header's convention is positive where the surface bends
  // towards its normal; cylinder and sphere normals point to the centre, the saddle's up.
  const double R = 500, r = 400, c = 1000;
  const Curvatures cyl = test::shape("quarter-cylinder").surface.curvatures(0.3, 0.6);
  EXPECT_NEAR(cyl.k1_per_mm, 1 / R, 1e-12);
  EXPECT_NEAR(cyl.k2_per_mm, 0, 1e-12);
  EXPECT_NEAR(cyl.gaussian_per_mm2, 0, 1e-15);
  EXPECT_NEAR(cyl.mean_per_mm, 1 / (2 * R), 1e-12);
  EXPECT_NEAR(std::abs(cyl.dir2.y()), 1.0, 1e-9);  // along the axis: straight
  const Curvatures sph = test::shape("sphere-octant").surface.curvatures(0.4, 0.3);
  EXPECT_NEAR(sph.gaussian_per_mm2, 1 / (r * r), 1e-14);
  EXPECT_NEAR(sph.mean_per_mm, 1 / r, 1e-12);
  EXPECT_NEAR(sph.k1_per_mm, 1 / r, 1e-12);
  EXPECT_NEAR(sph.k2_per_mm, 1 / r, 1e-12);
  const Curvatures sad = test::shape("saddle").surface.curvatures(0.5, 0.5);  // the origin
  EXPECT_NEAR(sad.gaussian_per_mm2, -4 / (c * c), 1e-15);
  EXPECT_NEAR(sad.mean_per_mm, 0, 1e-12);
  EXPECT_NEAR(sad.k1_per_mm, 2 / c, 1e-12);
  EXPECT_NEAR(sad.k2_per_mm, -2 / c, 1e-12);
  EXPECT_NEAR(std::abs(sad.dir1.x()), 1.0, 1e-9) << str(sad.dir1);
  EXPECT_NEAR(std::abs(sad.dir2.y()), 1.0, 1e-9) << str(sad.dir2);
  for (const char* plane : {"plane-bilinear", "plane-cubic-tilted"}) {
    const BSplineSurface& f = test::shape(plane).surface;
    const ParamDomain d = f.domain();
    const Curvatures p = f.curvatures(0.3 * d.u_min + 0.7 * d.u_max, 0.6 * d.v_min + 0.4 * d.v_max);
    EXPECT_NEAR(p.gaussian_per_mm2, 0, 1e-15) << plane;
    EXPECT_NEAR(p.mean_per_mm, 0, 1e-12) << plane;
    EXPECT_NEAR(p.k1_per_mm, 0, 1e-12) << plane;
    EXPECT_NEAR(p.k2_per_mm, 0, 1e-12) << plane;
  }
}

TEST(Surface, CurvaturesAgreeWithFundamentalForms) {
  // K = (LN - M^2)/(EG - F^2), H = (EN - 2FM + GL)/(2(EG - F^2)); k1 >= k2 with k1 + k2 = 2H,
  // k1 k2 = K; dir1, dir2 orthonormal tangents with normal curvature II(d)/I(d) = k1, k2 and
  // II(d1, d2) = 0.
  Rng rng(17);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const ParamDomain d = s.surface.domain();
    for (int k = 0; k < 150; ++k) {
      Vec2 uv = test::random_uv(d, rng, 0.2);
      if (s.degenerate) uv.x() = std::min(uv.x(), d.u_min + 0.95 * (d.u_max - d.u_min));
      const SurfaceDerivatives der = s.surface.derivatives(uv.x(), uv.y());
      const FundamentalForms f = s.surface.fundamental_forms(uv.x(), uv.y());
      const Curvatures c = s.surface.curvatures(uv.x(), uv.y());
      const double det = f.E * f.G - f.F * f.F;
      const double K = (f.L * f.N - f.M * f.M) / det;
      const double H = (f.E * f.N - 2 * f.F * f.M + f.G * f.L) / (2 * det);
      const double ks = std::abs(c.k1_per_mm) + std::abs(c.k2_per_mm) + 1 / s.size_mm;
      const std::string at = str(uv.x(), uv.y());
      EXPECT_NEAR(c.gaussian_per_mm2, K, 1e-8 * ks * ks) << at;
      EXPECT_NEAR(c.mean_per_mm, H, 1e-8 * ks) << at;
      EXPECT_GE(c.k1_per_mm, c.k2_per_mm) << at;
      EXPECT_NEAR(c.k1_per_mm + c.k2_per_mm, 2 * H, 1e-8 * ks) << at;
      EXPECT_NEAR(c.k1_per_mm * c.k2_per_mm, K, 1e-8 * ks * ks) << at;
      // Principal directions.
      const Vec3 n = s.surface.normal(uv.x(), uv.y());
      EXPECT_NEAR(c.dir1.norm(), 1.0, 1e-9) << at;
      EXPECT_NEAR(c.dir2.norm(), 1.0, 1e-9) << at;
      EXPECT_NEAR(c.dir1.dot(c.dir2), 0.0, 1e-9) << at;
      EXPECT_NEAR(c.dir1.dot(n), 0.0, 1e-9) << at;
      EXPECT_NEAR(c.dir2.dot(n), 0.0, 1e-9) << at;
      Eigen::Matrix<double, 3, 2> J;
      J << der.du, der.dv;
      const Eigen::Matrix2d I{{f.E, f.F}, {f.F, f.G}}, II{{f.L, f.M}, {f.M, f.N}};
      const Eigen::Vector2d a1 = (J.transpose() * J).ldlt().solve(J.transpose() * c.dir1);
      const Eigen::Vector2d a2 = (J.transpose() * J).ldlt().solve(J.transpose() * c.dir2);
      const double kn1 = a1.dot(II * a1) / a1.dot(I * a1), kn2 = a2.dot(II * a2) / a2.dot(I * a2);
      EXPECT_NEAR(kn1, c.k1_per_mm, 1e-7 * ks) << at << " normal curvature along dir1";
      EXPECT_NEAR(kn2, c.k2_per_mm, 1e-7 * ks) << at << " normal curvature along dir2";
      EXPECT_NEAR(a1.dot(II * a2) / std::sqrt(a1.dot(I * a1) * a2.dot(I * a2)), 0.0, 1e-7 * ks)
          << at;
    }
  }
}

TEST(Surface, PlateHasEllipticAndHyperbolicParts) {
  const BSplineSurface& plate = test::shape("plate").surface;
  double kmin = 0, kmax = 0;
  for (const Vec2& uv : grid_uv(plate.domain(), 21)) {
    const double K = plate.curvatures(uv.x(), uv.y()).gaussian_per_mm2;
    kmin = std::min(kmin, K);
    kmax = std::max(kmax, K);
  }
  EXPECT_LT(kmin, -1e-8);
  EXPECT_GT(kmax, 1e-8);
}

TEST(Surface, CurvatureNearTheCollapsedRowStaysAccurate) {
  const Curvatures c = test::shape("sphere-octant").surface.curvatures(0.999, 0.4);
  EXPECT_NEAR(c.gaussian_per_mm2, 1.0 / (400.0 * 400.0), 1e-6 / (400.0 * 400.0));
  EXPECT_NEAR(c.mean_per_mm, 1.0 / 400.0, 1e-6 / 400.0);
}

// ============================================================ Whole-surface quantities

TEST(Surface, AreaMatchesAnalytic) {
  for (const Shape& s : corpus()) {
    if (!s.exact_area_mm2) continue;
    SCOPED_TRACE(s.name);
    EXPECT_NEAR(s.surface.area_mm2(), *s.exact_area_mm2, 1e-9 * *s.exact_area_mm2);
  }
  EXPECT_NEAR(test::shape("plane-bilinear").surface.area_mm2(), 300.0 * 200.0, 1e-9 * 60000);
}

TEST(Surface, AreaIsInvariantUnderMotionAndRefinementAndScalesSquared) {
  Rng rng(18);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const double a = s.surface.area_mm2();
    ASSERT_GT(a, 0);
    EXPECT_NEAR(s.surface.transformed(test::random_rigid(rng)).area_mm2(), a, 1e-10 * a);
    const ParamDomain d = s.surface.domain();
    const BSplineSurface refined = s.surface.with_knot_u(d.u_min + 0.37 * (d.u_max - d.u_min))
                                       .with_knot_v(d.v_min + 0.61 * (d.v_max - d.v_min));
    EXPECT_NEAR(refined.area_mm2(), a, 1e-8 * a);  // quadrature on more spans: a little different
    EXPECT_NEAR(s.surface.scaled(25.4).area_mm2(), a * 25.4 * 25.4, 1e-10 * a * 25.4 * 25.4);
    // The sum of the areas of two halves is the whole.
    const double um = d.u_min + 0.43 * (d.u_max - d.u_min);
    const double halves = s.surface.sub_patch(d.u_min, um, d.v_min, d.v_max).area_mm2() +
                          s.surface.sub_patch(um, d.u_max, d.v_min, d.v_max).area_mm2();
    EXPECT_NEAR(halves, a, 1e-8 * a);
  }
}

TEST(Surface, ControlBoxContainsTheSurface) {
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const Box3 b = s.surface.control_box();
    for (const Vec2& uv : grid_uv(s.surface.domain(), 21)) {
      const Vec3 p = s.surface.point(uv.x(), uv.y());
      EXPECT_TRUE((p.array() >= b.min.array() - 1e-9).all() &&
                  (p.array() <= b.max.array() + 1e-9).all())
          << str(p);
    }
    for (const Vec3& c : s.surface.control_points()) {
      EXPECT_TRUE((c.array() >= b.min.array()).all() && (c.array() <= b.max.array()).all());
    }
  }
}

// ============================================================ Exact editing

TEST(Surface, KnotInsertionLeavesTheShapeUnchanged) {
  Rng rng(19);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const BSplineSurface& f = s.surface;
    const ParamDomain d = f.domain();
    std::vector<double> us{d.u_min + rng.uniform(0.05, 0.95) * (d.u_max - d.u_min)};
    for (double k : interior_knots(f.knots_u())) us.push_back(k);  // raise an existing knot too
    for (double u : us) {
      for (int times = 1; times <= f.degree_u() + 1; ++times) {
        SCOPED_TRACE("u=" + std::to_string(u) + " times=" + std::to_string(times));
        const BSplineSurface g = f.with_knot_u(u, times);
        const int before = multiplicity(f.knots_u(), u);
        const int after = std::min(before + times, f.degree_u());
        EXPECT_EQ(multiplicity(g.knots_u(), u), after);
        EXPECT_EQ(g.count_u(), f.count_u() + (after - before));
        EXPECT_EQ(g.count_v(), f.count_v());
        EXPECT_EQ(g.knots_v(), f.knots_v());
        EXPECT_EQ(g.degree_u(), f.degree_u());
        EXPECT_EQ(g.is_rational(), f.is_rational());
        EXPECT_LE(max_shape_difference(f, g), 1e-9);
      }
    }
    std::vector<double> vs{d.v_min + rng.uniform(0.05, 0.95) * (d.v_max - d.v_min)};
    for (double k : interior_knots(f.knots_v())) vs.push_back(k);
    for (double v : vs) {
      for (int times = 1; times <= f.degree_v() + 1; ++times) {
        SCOPED_TRACE("v=" + std::to_string(v) + " times=" + std::to_string(times));
        const BSplineSurface g = f.with_knot_v(v, times);
        const int before = multiplicity(f.knots_v(), v);
        const int after = std::min(before + times, f.degree_v());
        EXPECT_EQ(multiplicity(g.knots_v(), v), after);
        EXPECT_EQ(g.count_v(), f.count_v() + (after - before));
        EXPECT_EQ(g.count_u(), f.count_u());
        EXPECT_LE(max_shape_difference(f, g), 1e-9);
      }
    }
  }
}

TEST(Surface, KnotInsertionKeepsDerivativesAndNormals) {
  Rng rng(20);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const ParamDomain d = s.surface.domain();
    const BSplineSurface g = s.surface.with_knot_u(d.u_min + 0.29 * (d.u_max - d.u_min), 2)
                                 .with_knot_v(d.v_min + 0.71 * (d.v_max - d.v_min));
    for (int k = 0; k < 50; ++k) {
      Vec2 uv = test::random_uv(d, rng, 0.2);
      if (s.degenerate) uv.x() = std::min(uv.x(), 0.95);
      const SurfaceDerivatives a = s.surface.derivatives(uv.x(), uv.y()),
                               b = g.derivatives(uv.x(), uv.y());
      const double sc = a.du.norm() + a.dv.norm() + 1;
      EXPECT_LE((a.du - b.du).norm(), 1e-9 * sc) << str(uv.x(), uv.y());
      EXPECT_LE((a.dv - b.dv).norm(), 1e-9 * sc) << str(uv.x(), uv.y());
      EXPECT_LE((s.surface.normal(uv.x(), uv.y()) - g.normal(uv.x(), uv.y())).norm(), 1e-9)
          << str(uv.x(), uv.y());
    }
  }
}

TEST(Surface, SubPatchLeavesTheShapeUnchanged) {
  Rng rng(21);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const BSplineSurface& f = s.surface;
    const ParamDomain d = f.domain();
    const double ru = d.u_max - d.u_min, rv = d.v_max - d.v_min;
    std::vector<std::array<double, 4>> windows;
    for (int k = 0; k < 4; ++k) {
      double a = rng.uniform(0, 1), b = rng.uniform(0, 1), c = rng.uniform(0, 1),
             e = rng.uniform(0, 1);
      if (a > b) std::swap(a, b);
      if (c > e) std::swap(c, e);
      if (b - a < 0.01) b = std::min(1.0, a + 0.01);
      if (e - c < 0.01) e = std::min(1.0, c + 0.01);
      windows.push_back({d.u_min + a * ru, d.u_min + b * ru, d.v_min + c * rv, d.v_min + e * rv});
    }
    windows.push_back({d.u_min, d.u_max, d.v_min, d.v_max});  // the whole
    windows.push_back(
        {d.u_min, d.u_min + 1e-3 * ru, d.v_max - 1e-3 * rv, d.v_max});  // a sliver at a corner
    const auto ku = interior_knots(f.knots_u()), kv = interior_knots(f.knots_v());
    if (!ku.empty() && !kv.empty())
      windows.push_back({ku.front(), d.u_max, d.v_min, kv.back()});  // on knots
    for (const auto& w : windows) {
      SCOPED_TRACE("window u [" + std::to_string(w[0]) + ", " + std::to_string(w[1]) + "] v [" +
                   std::to_string(w[2]) + ", " + std::to_string(w[3]) + "]");
      const BSplineSurface g = f.sub_patch(w[0], w[1], w[2], w[3]);
      EXPECT_EQ(g.degree_u(), f.degree_u());
      EXPECT_EQ(g.degree_v(), f.degree_v());
      const ParamDomain gd = g.domain();
      // Corners of the sub-patch are the original's points at the window corners.
      EXPECT_LE((g.point(gd.u_min, gd.v_min) - f.point(w[0], w[2])).norm(), 1e-9);
      EXPECT_LE((g.point(gd.u_max, gd.v_min) - f.point(w[1], w[2])).norm(), 1e-9);
      EXPECT_LE((g.point(gd.u_min, gd.v_max) - f.point(w[0], w[3])).norm(), 1e-9);
      EXPECT_LE((g.point(gd.u_max, gd.v_max) - f.point(w[1], w[3])).norm(), 1e-9);
      // Inside: the same surface under the linear map of the domains.
      double worst = 0;
      for (const Vec2& t : grid_uv(gd, 15)) {
        const double u = w[0] + (t.x() - gd.u_min) / (gd.u_max - gd.u_min) * (w[1] - w[0]);
        const double v = w[2] + (t.y() - gd.v_min) / (gd.v_max - gd.v_min) * (w[3] - w[2]);
        worst = std::max(worst, (g.point(t.x(), t.y()) - f.point(u, v)).norm());
      }
      EXPECT_LE(worst, 1e-9);
    }
  }
}

TEST(Surface, SubPatchKeepsTheWindowAsItsDomain) {
  // `hullform extract` passes windows in the surface's own parameters; the sub-patch is
  // expected to keep them (as OpenCASCADE's Segment does).
  const BSplineSurface& f = test::shape("plate").surface;
  const ParamDomain d = f.sub_patch(0.2, 0.7, 0.1, 0.45).domain();
  EXPECT_NEAR(d.u_min, 0.2, 1e-15);
  EXPECT_NEAR(d.u_max, 0.7, 1e-15);
  EXPECT_NEAR(d.v_min, 0.1, 1e-15);
  EXPECT_NEAR(d.v_max, 0.45, 1e-15);
}

TEST(Surface, BoundaryCurvesEqualTheSurfaceAlongItsEdges) {
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const ParamDomain d = s.surface.domain();
    struct E {
      SurfaceEdge edge;
      const char* name;
      bool along_v;
      double fixed;
    };
    for (const E& e :
         {E{SurfaceEdge::UMin, "UMin", true, d.u_min}, E{SurfaceEdge::UMax, "UMax", true, d.u_max},
          E{SurfaceEdge::VMin, "VMin", false, d.v_min},
          E{SurfaceEdge::VMax, "VMax", false, d.v_max}}) {
      SCOPED_TRACE(e.name);
      const BSplineCurve c = s.surface.boundary(e.edge);
      const double lo = e.along_v ? d.v_min : d.u_min, hi = e.along_v ? d.v_max : d.u_max;
      EXPECT_DOUBLE_EQ(c.t_min(), lo);
      EXPECT_DOUBLE_EQ(c.t_max(), hi);
      for (int k = 0; k <= 40; ++k) {
        const double t = lo + (hi - lo) * k / 40;
        const double tc = c.t_min() + (c.t_max() - c.t_min()) * k / 40;
        const Vec3 want = e.along_v ? s.surface.point(e.fixed, t) : s.surface.point(t, e.fixed);
        EXPECT_LE((c.point(tc) - want).norm(), 1e-9) << "t=" << t;
        Vec3 dc[3];
        c.derivatives(tc, dc);
        const SurfaceDerivatives sd =
            e.along_v ? s.surface.derivatives(e.fixed, t) : s.surface.derivatives(t, e.fixed);
        const Vec3 d1 = e.along_v ? sd.dv : sd.du, d2 = e.along_v ? sd.dvv : sd.duu;
        EXPECT_LE((dc[0] - want).norm(), 1e-9) << "t=" << t;
        EXPECT_LE((dc[1] - d1).norm(), 1e-9 * (d1.norm() + 1)) << "t=" << t;
        EXPECT_LE((dc[2] - d2).norm(), 1e-8 * (d2.norm() + d1.norm() + 1)) << "t=" << t;
      }
    }
  }
}

TEST(Surface, TransformedCommutesWithEvaluation) {
  Rng rng(22);
  SCOPED_TRACE(rng.trace());
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const Eigen::Isometry3d T = test::random_rigid(rng);
    const BSplineSurface g = s.surface.transformed(T);
    EXPECT_EQ(g.weights(), s.surface.weights());
    EXPECT_EQ(g.knots_u(), s.surface.knots_u());
    for (int k = 0; k < 60; ++k) {
      Vec2 uv = test::random_uv(s.surface.domain(), rng, 0.2);
      const std::string at = str(uv.x(), uv.y());
      EXPECT_LE((g.point(uv.x(), uv.y()) - T * s.surface.point(uv.x(), uv.y())).norm(), 1e-9) << at;
      EXPECT_LE((g.normal(uv.x(), uv.y()) - T.linear() * s.surface.normal(uv.x(), uv.y())).norm(),
                1e-9)
          << at;
      if (s.degenerate) uv.x() = std::min(uv.x(), 0.95);
      const Curvatures a = s.surface.curvatures(uv.x(), uv.y()), b = g.curvatures(uv.x(), uv.y());
      const double ks = std::abs(a.k1_per_mm) + std::abs(a.k2_per_mm) + 1 / s.size_mm;
      EXPECT_NEAR(a.k1_per_mm, b.k1_per_mm, 1e-9 * ks) << at;
      EXPECT_NEAR(a.k2_per_mm, b.k2_per_mm, 1e-9 * ks) << at;
      EXPECT_NEAR(a.gaussian_per_mm2, b.gaussian_per_mm2, 1e-9 * ks * ks) << at;
      if (a.k1_per_mm - a.k2_per_mm > 1e-3 * ks) {  // not umbilic: directions move with the surface
        EXPECT_NEAR(std::abs(b.dir1.dot(T.linear() * a.dir1)), 1.0, 1e-7) << at;
      }
    }
  }
}

TEST(Surface, ScaledScalesPointsAndCurvatures) {
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    const double f = 25.4;
    const BSplineSurface g = s.surface.scaled(f);
    const ParamDomain d = s.surface.domain();
    const double u = d.u_min + 0.31 * (d.u_max - d.u_min), v = d.v_min + 0.57 * (d.v_max - d.v_min);
    EXPECT_LE((g.point(u, v) - f * s.surface.point(u, v)).norm(), 1e-9 * f);
    const Curvatures a = s.surface.curvatures(u, v), b = g.curvatures(u, v);
    const double ks = std::abs(a.k1_per_mm) + std::abs(a.k2_per_mm) + 1 / s.size_mm;
    EXPECT_NEAR(b.k1_per_mm * f, a.k1_per_mm, 1e-9 * ks);
    EXPECT_NEAR(b.mean_per_mm * f, a.mean_per_mm, 1e-9 * ks);
    EXPECT_NEAR(b.gaussian_per_mm2 * f * f, a.gaussian_per_mm2, 1e-9 * ks * ks);
  }
}

// ============================================================ Curves

TEST(Curve, RationalQuarterCircleIsExact) {
  const double R = 250;
  const BSplineCurve c(2, {0, 0, 0, 1, 1, 1}, {Vec3(R, 0, 0), Vec3(R, R, 0), Vec3(0, R, 0)},
                       {1, test::kS, 1});
  EXPECT_TRUE(c.is_rational());
  for (int k = 0; k <= 50; ++k) {
    const double t = k / 50.0;
    const Vec3 p = c.point(t);
    const double a = test::quarter_angle(t);
    EXPECT_LE((p - Vec3(R * std::cos(a), R * std::sin(a), 0)).norm(), 1e-9) << "t=" << t;
  }
}

TEST(Curve, DerivativesMatchCentralDifferences) {
  const BSplineCurve c(
      3, {0, 0, 0, 0, 0.4, 1, 1, 1, 1},
      {Vec3(0, 0, 0), Vec3(100, 40, 0), Vec3(200, -30, 20), Vec3(300, 10, 50), Vec3(420, 0, 0)},
      {1, 0.7, 1.6, 0.9, 1});
  const double h = 1e-5;
  for (double t : {0.05, 0.2, 0.37, 0.55, 0.8, 0.95}) {
    Vec3 d[3];
    c.derivatives(t, d);
    Vec3 dp[3], dm[3];
    c.derivatives(t + h, dp);
    c.derivatives(t - h, dm);
    EXPECT_LE((d[0] - c.point(t)).norm(), 1e-12 * 500);
    const Vec3 f1 = (c.point(t + h) - c.point(t - h)) / (2 * h);
    const Vec3 f2 = (dp[1] - dm[1]) / (2 * h);
    EXPECT_LE((d[1] - f1).norm(), 1e-6 * (f1.norm() + 500)) << "t=" << t;
    EXPECT_LE((d[2] - f2).norm(), 1e-6 * (f2.norm() + 500)) << "t=" << t;
  }
}

TEST(Curve, RejectsBadDefinitionsAndClampsParameters) {
  const std::vector<Vec3> p3{Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0)};
  EXPECT_THROW(BSplineCurve(2, {0, 0, 0, 1, 1}, p3), std::logic_error);             // knot count
  EXPECT_THROW(BSplineCurve(2, {0, 0, 0.1, 1, 1, 1}, p3), std::logic_error);        // not clamped
  EXPECT_THROW(BSplineCurve(2, {0, 0, 0, 1, 1, 1}, p3, {1, 1}), std::logic_error);  // weight count
  EXPECT_THROW(BSplineCurve(2, {0, 0, 0, 1, 1, 1}, p3, {1, -1, 1}), std::logic_error);
  const BSplineCurve c(2, {0, 0, 0, 1, 1, 1}, p3);
  EXPECT_EQ(c.point(-3), c.point(0));
  EXPECT_EQ(c.point(4), c.point(1));
  EXPECT_LE((c.point(0.5) - Vec3(1, 0, 0)).norm(), 1e-15);
}

}  // namespace
}  // namespace hullform::geometry
