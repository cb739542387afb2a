// hullform <-> OpenCASCADE B-spline conversion: exact both ways, periodic and unclamped
// OpenCASCADE surfaces become clamped hullform surfaces of the same shape.

#include "occt_surface.hpp"

#include <gtest/gtest.h>

#include <Geom_BSplineSurface.hxx>
#include <TColStd_Array1OfInteger.hxx>
#include <TColStd_Array1OfReal.hxx>
#include <TColgp_Array2OfPnt.hxx>
#include <cmath>

#include "io_test_support.hpp"

namespace hullform::io::detail {
namespace {

using test::same_definition;
using test::sample_surface;

// Largest distance between OpenCASCADE's and hullform's evaluation on a grid over the domain.
double max_evaluation_gap(const Geom_BSplineSurface& occt, const geometry::BSplineSurface& ours,
                          double scale = 1.0) {
  double u1 = 0, u2 = 0, v1 = 0, v2 = 0;
  occt.Bounds(u1, u2, v1, v2);
  const geometry::ParamDomain d = ours.domain();
  double gap = 0;
  for (int a = 0; a <= 12; ++a) {
    for (int b = 0; b <= 12; ++b) {
      const double s = a / 12.0;
      const double t = b / 12.0;
      const gp_Pnt p = occt.Value(u1 + s * (u2 - u1), v1 + t * (v2 - v1));
      const geometry::Vec3 q =
          ours.point(d.u_min + s * (d.u_max - d.u_min), d.v_min + t * (d.v_max - d.v_min));
      gap = std::max(gap, (geometry::Vec3(p.X(), p.Y(), p.Z()) * scale - q).norm());
    }
  }
  return gap;
}

TEST(OcctSurface, RoundTripsExactly) {
  for (const bool rational : {false, true}) {
    const geometry::BSplineSurface original = sample_surface(rational);
    const opencascade::handle<Geom_BSplineSurface> occt = to_occt(original);
    ASSERT_FALSE(occt.IsNull());
    EXPECT_EQ(occt->UDegree(), 3);
    EXPECT_EQ(occt->VDegree(), 2);
    EXPECT_EQ(occt->NbUPoles(), 5);
    EXPECT_EQ(occt->NbVPoles(), 4);
    EXPECT_EQ(occt->IsURational() || occt->IsVRational(), rational);
    EXPECT_TRUE(same_definition(original, from_occt(*occt)));
    EXPECT_LT(max_evaluation_gap(*occt, original), 1e-9);
  }
}

TEST(OcctSurface, ScalesToMillimetres) {
  const geometry::BSplineSurface original = sample_surface();
  const geometry::BSplineSurface scaled = from_occt(*to_occt(original), 1000.0);
  for (int i = 0; i < original.count_u(); ++i) {
    for (int j = 0; j < original.count_v(); ++j) {
      EXPECT_EQ(scaled.control_point(i, j), original.control_point(i, j) * 1000.0);
    }
  }
  EXPECT_EQ(scaled.knots_u(), original.knots_u());
}

TEST(OcctSurface, UnclampedKnotsBecomeClampedWithTheSameShape) {
  // Uniform (unclamped) cubic x quadratic knots, 6 x 5 poles.
  const int n_u = 6, n_v = 5, p = 3, q = 2;
  TColgp_Array2OfPnt poles(1, n_u, 1, n_v);
  for (int i = 1; i <= n_u; ++i) {
    for (int j = 1; j <= n_v; ++j) {
      poles.SetValue(i, j, gp_Pnt(50.0 * i, 40.0 * j, 10.0 * std::sin(i + 0.5 * j)));
    }
  }
  TColStd_Array1OfReal ku(1, n_u + p + 1), kv(1, n_v + q + 1);
  TColStd_Array1OfInteger mu(1, n_u + p + 1), mv(1, n_v + q + 1);
  for (int k = 1; k <= n_u + p + 1; ++k) {
    ku.SetValue(k, k);
    mu.SetValue(k, 1);
  }
  for (int k = 1; k <= n_v + q + 1; ++k) {
    kv.SetValue(k, 0.5 * k);
    mv.SetValue(k, 1);
  }
  const opencascade::handle<Geom_BSplineSurface> occt =
      new Geom_BSplineSurface(poles, ku, kv, mu, mv, p, q);
  const geometry::BSplineSurface ours = from_occt(*occt);
  EXPECT_EQ(ours.knots_u().front(), ours.knots_u()[3]);
  EXPECT_EQ(ours.knots_u().back(), ours.knots_u()[ours.knots_u().size() - 4]);
  EXPECT_LT(max_evaluation_gap(*occt, ours), 1e-9);
}

TEST(OcctSurface, PeriodicSurfaceBecomesNonPeriodicWithTheSameShape) {
  // A closed ring of poles in u, made periodic by OpenCASCADE.
  const int n_u = 8, n_v = 3, p = 3, q = 2;
  TColgp_Array2OfPnt poles(1, n_u, 1, n_v);
  for (int i = 1; i <= n_u; ++i) {
    const double angle = 2 * M_PI * (i - 1) / n_u;
    for (int j = 1; j <= n_v; ++j) {
      poles.SetValue(i, j, gp_Pnt(100 * std::cos(angle), 100 * std::sin(angle), 30.0 * j));
    }
  }
  TColStd_Array1OfReal ku(1, n_u + 1), kv(1, 2);
  TColStd_Array1OfInteger mu(1, n_u + 1), mv(1, 2);
  for (int k = 1; k <= n_u + 1; ++k) {
    ku.SetValue(k, k - 1.0);
    mu.SetValue(k, 1);
  }
  kv.SetValue(1, 0);
  kv.SetValue(2, 1);
  mv.SetValue(1, q + 1);
  mv.SetValue(2, q + 1);
  const opencascade::handle<Geom_BSplineSurface> occt =
      new Geom_BSplineSurface(poles, ku, kv, mu, mv, p, q, Standard_True, Standard_False);
  ASSERT_TRUE(occt->IsUPeriodic());
  const geometry::BSplineSurface ours = from_occt(*occt);
  EXPECT_LT(max_evaluation_gap(*occt, ours), 1e-9);
}

}  // namespace
}  // namespace hullform::io::detail
