// hullform <-> OpenCASCADE B-spline conversion: exact both ways, periodic and unclamped
// OpenCASCADE surfaces become clamped hullform surfaces of the same shape, and a surface that
// cannot become a valid one in millimetres is an InvalidInput error.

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

using test::error_of;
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
    const auto back = from_occt(*occt);
    ASSERT_TRUE(back) << error_of(back);
    EXPECT_TRUE(same_definition(original, *back));
    EXPECT_LT(max_evaluation_gap(*occt, original), 1e-9);
  }
}

TEST(OcctSurface, ScalesToMillimetres) {
  const geometry::BSplineSurface original = sample_surface();
  const auto converted = from_occt(*to_occt(original), 1000.0);
  ASSERT_TRUE(converted) << error_of(converted);
  const geometry::BSplineSurface& scaled = *converted;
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
  const auto converted = from_occt(*occt);
  ASSERT_TRUE(converted) << error_of(converted);
  const geometry::BSplineSurface& ours = *converted;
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
  const auto converted = from_occt(*occt);
  ASSERT_TRUE(converted) << error_of(converted);
  EXPECT_LT(max_evaluation_gap(*occt, *converted), 1e-9);
}

// A patch, quadratic in u with unclamped knots (multiplicity 1 at the ends) and the
// parametric domain [2, 2 + du] between them, linear in v; 3 x 3 poles on a grid of
// `spacing_mm`.
opencascade::handle<Geom_BSplineSurface> unclamped_patch(double du, double spacing_mm = 1.0) {
  TColgp_Array2OfPnt poles(1, 3, 1, 3);
  for (int i = 1; i <= 3; ++i) {
    for (int j = 1; j <= 3; ++j) poles.SetValue(i, j, gp_Pnt(spacing_mm * i, spacing_mm * j, 0));
  }
  TColStd_Array1OfReal ku(1, 6), kv(1, 3);
  TColStd_Array1OfInteger mu(1, 6), mv(1, 3);
  const double knots_u[] = {0, 1, 2, 2 + du, 3, 4};
  for (int k = 1; k <= 6; ++k) {
    ku.SetValue(k, knots_u[k - 1]);
    mu.SetValue(k, 1);
  }
  for (int k = 1; k <= 3; ++k) kv.SetValue(k, 0.5 * (k - 1));
  mv.SetValue(1, 2);
  mv.SetValue(2, 1);
  mv.SetValue(3, 2);
  return new Geom_BSplineSurface(poles, ku, kv, mu, mv, 2, 1);
}

TEST(OcctSurface, DomainBelowOpenCascadesResolutionIsInvalidInput) {
  // OpenCASCADE accepts the knots (they are distinct), but clamping the 1e-10 wide domain
  // leaves too few poles in u: the file's data cannot be a surface.
  const auto wide = from_occt(*unclamped_patch(1e-6));
  ASSERT_TRUE(wide) << error_of(wide);
  const auto converted = from_occt(*unclamped_patch(1e-10));
  ASSERT_FALSE(converted);
  EXPECT_EQ(converted.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(converted.error().message.find("invalid surface"), std::string::npos)
      << converted.error().message;
}

TEST(OcctSurface, PoleThatOverflowsInMillimetresIsInvalidInput) {
  // 1e300 in a unit of 1e21 mm (an exametre, which STEP allows) is not a finite millimetre.
  const auto converted = from_occt(*unclamped_patch(0.5, 1e300), 1e21);
  ASSERT_FALSE(converted);
  EXPECT_EQ(converted.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(converted.error().message.find("not finite"), std::string::npos)
      << converted.error().message;
}

}  // namespace
}  // namespace hullform::io::detail
