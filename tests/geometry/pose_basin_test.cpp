// The pose search's choice of basin against known placements: a long, nearly developable strip
// cut from a public hull (where a search that judges candidates before they have settled turns
// the plate 180 degrees once gross outliers are in the scan), an exactly symmetric plate (which
// no scan can place: it must be reported ambiguous), and the sample plate (in no danger: a large
// margin).

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "hullform/core/units.hpp"
#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/sampling.hpp"
#include "hullform/io/surface_file.hpp"
#include "registration_scans.hpp"
#include "shapes.hpp"

namespace hullform::geometry {
namespace {

// A wrong basin puts a corner of the plate about the plate's size away.
constexpr double kWrongBasinMm = 25.0;

// A 4.3 x 1.0 m strip of the Series 60 hull (full scale) as an exact sub-patch, long along u:
// the window is sized from the surface's speed at its centre, as `hullform extract` cuts one.
BSplineSurface series60_strip() {
  auto hull = io::read_surface(std::string(HULLFORM_HULL_DATA_DIR) + "/wavebem_series_60.iges");
  EXPECT_TRUE(hull) << hull.error().message;
  const BSplineSurface& s = hull->surface;
  const ParamDomain d = s.domain();
  const double uc = d.u_min + 0.35 * (d.u_max - d.u_min);
  const double vc = d.v_min + 0.4 * (d.v_max - d.v_min);
  const SurfaceDerivatives at = s.derivatives(uc, vc);
  const double half_u = 0.5 * 4300 / at.du.norm(), half_v = 0.5 * 1000 / at.dv.norm();
  return s.sub_patch(uc - half_u, uc + half_u, vc - half_v, vc + half_v);
}

double max_abs_gaussian(const BSplineSurface& s) {
  const ParamDomain d = s.domain();
  double worst = 0;
  for (int i = 0; i <= 10; ++i)
    for (int j = 0; j <= 10; ++j)
      worst = std::max(worst, std::abs(s.curvatures(d.u_min + (d.u_max - d.u_min) * i / 10,
                                                    d.v_min + (d.v_max - d.v_min) * j / 10)
                                           .gaussian_per_mm2));
  return worst;
}

// Lying on the bed tilted by `tilt_deg`, yawed, either side up.
Eigen::Isometry3d tilted_placement(double yaw_deg, double tilt_deg, bool upside_down) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = (Eigen::AngleAxisd(hullform::deg_to_rad(tilt_deg), Vec3(0.6, 0.8, 0)) *
                Eigen::AngleAxisd(hullform::deg_to_rad(yaw_deg), Vec3::UnitZ()) *
                Eigen::AngleAxisd(upside_down ? std::numbers::pi : 0.0, Vec3::UnitX()))
                   .toRotationMatrix();
  t.translation() = Vec3(6000, 2000, 150);
  return t;
}

// Gross outliers 20-200 mm off the plate along its own normal (a hull strip's normal lies in any
// direction of the design frame), either side, on about `share` of the points.
std::vector<Vec3> strip_scan(const BSplineSurface& s, const Eigen::Isometry3d& placement,
                             double share, std::uint64_t seed) {
  SampleOptions o;
  o.count = 1433;
  o.noise_sigma_mm = 0.5;
  o.seed = seed;
  test::Rng rng(seed + 17);
  std::vector<Vec3> out;
  for (const SurfaceSample& p : sample_surface(s, o, placement)) {
    out.push_back(p.point);
    if (rng.uniform(0, 1) >= share) continue;
    const Vec3 normal = placement.linear() * s.normal(p.u, p.v);
    out.back() += (rng.uniform(0, 1) < 0.5 ? -1 : 1) * rng.uniform(20, 200) * normal;
  }
  return out;
}

TEST(PoseBasin, LongNearlyDevelopableStripIsFoundRightWithAndWithoutOutliers) {
  const BSplineSurface strip = series60_strip();
  ASSERT_LT(max_abs_gaussian(strip), 2e-8) << "not the nearly developable strip meant here";
  const FootpointSolver solver(strip);
  int k = 0;
  for (const double yaw : {0.0, 37.0, 143.0, 250.0}) {
    for (const bool upside_down : {false, true}) {
      for (const double share : {0.0, 0.05}) {
        SCOPED_TRACE(testing::Message()
                     << "yaw " << yaw << " upside down " << upside_down << " outliers " << share);
        const Eigen::Isometry3d placement = tilted_placement(yaw, 6.0, upside_down);
        const auto scan =
            strip_scan(strip, placement, share, 500 + static_cast<std::uint64_t>(++k));
        const auto r = register_scan(solver, scan);
        ASSERT_TRUE(r) << r.error().message;
        EXPECT_LT(test::corner_error_mm(strip, r->design_from_scan, placement), kWrongBasinMm);
        ASSERT_TRUE(r->basin_margin.has_value());
        EXPECT_FALSE(r->ambiguous) << "margin " << *r->basin_margin;
        EXPECT_GT(*r->basin_margin, 0.3);
        // The inliers fit at the scanner's noise.
        EXPECT_NEAR(r->noise_sigma_mm, 0.5, 0.1);
      }
    }
  }
}

// A 949 x 799 mm bicubic plate with height z(X, Y) on the Greville grid.
template <typename Height>
BSplineSurface plate_with(Height z) {
  const std::vector<double> k{0, 0, 0, 0, 1.0 / 3, 2.0 / 3, 1, 1, 1, 1};
  const double g[6] = {0, 1.0 / 9, 1.0 / 3, 2.0 / 3, 8.0 / 9, 1};
  std::vector<Vec3> pts;
  for (double gu : g)
    for (double gv : g) pts.emplace_back(949 * gu, 799 * gv, z(2 * gu - 1, 2 * gv - 1));
  return BSplineSurface(3, 3, k, k, 6, 6, pts);
}

TEST(PoseBasin, ExactlySymmetricPlateIsReportedAmbiguous) {
  // A bowl symmetric under a half turn about its normal: the turned placement fits exactly as
  // well, so the scan cannot tell which way round the plate lies.
  const BSplineSurface bowl =
      plate_with([](double x, double y) { return 60 * x * x + 40 * y * y; });
  const FootpointSolver solver(bowl);
  test::Rng rng(71);
  for (int k = 0; k < 6; ++k) {
    SCOPED_TRACE("placement " + std::to_string(k));
    const Eigen::Isometry3d placement = test::random_placement(rng);
    auto scan = test::scan_of(bowl, placement, 1433, 0.5, 700 + static_cast<std::uint64_t>(k));
    if (k % 2 == 1) test::add_outliers(scan, placement, 0.05, rng);
    const auto r = register_scan(solver, scan);
    ASSERT_TRUE(r) << r.error().message;
    ASSERT_TRUE(r->basin_margin.has_value());
    EXPECT_TRUE(r->ambiguous) << "margin " << *r->basin_margin;
    EXPECT_LT(std::abs(*r->basin_margin), 0.05);
  }
}

TEST(PoseBasin, PlateInNoDangerHasALargeMargin) {
  const BSplineSurface plate = test::shape("plate").surface;
  const FootpointSolver solver(plate);
  test::Rng rng(83);
  for (int k = 0; k < 6; ++k) {
    SCOPED_TRACE("placement " + std::to_string(k));
    const Eigen::Isometry3d placement = test::random_placement(rng);
    auto scan = test::scan_of(plate, placement, 1433, 0.5, 800 + static_cast<std::uint64_t>(k));
    if (k % 2 == 1) test::add_outliers(scan, placement, 0.1, rng);
    const auto r = register_scan(solver, scan);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_LT(test::corner_error_mm(plate, r->design_from_scan, placement), kWrongBasinMm);
    ASSERT_TRUE(r->basin_margin.has_value());
    EXPECT_FALSE(r->ambiguous);
    EXPECT_GT(*r->basin_margin, 0.4);
  }
}

TEST(PoseBasin, AHintMeansNoSearchAndNoMargin) {
  const BSplineSurface plate = test::shape("plate").surface;
  const FootpointSolver solver(plate);
  const Eigen::Isometry3d placement = tilted_placement(30, 4, false);
  RegistrationOptions o;
  o.design_from_scan_hint = placement.inverse();
  const auto r = register_scan(solver, test::scan_of(plate, placement, 1433, 0.5, 9), o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_FALSE(r->basin_margin.has_value());
  EXPECT_FALSE(r->ambiguous);
}

}  // namespace
}  // namespace hullform::geometry
