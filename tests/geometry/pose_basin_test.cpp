// The pose search's choice of basin against known placements: a long, nearly developable strip
// cut from a public hull (where a search that judges candidates before they have settled turns
// the plate 180 degrees once gross outliers are in the scan), an exactly symmetric plate (which
// no scan can place: it must be reported ambiguous), a near twin that a scan does tell apart,
// and the sample plate (in no danger: a large margin).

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

// A 4.3 x 1.0 m strip of the Series 60 hull (full scale) as an exact sub-patch, long along u.
BSplineSurface series60_strip() {
  auto hull = io::read_surface(std::string(HULLFORM_HULL_DATA_DIR) + "/wavebem_series_60.iges");
  EXPECT_TRUE(hull) << hull.error().message;
  const ParamDomain d = hull->surface.domain();
  const auto strip =
      hullform::testing::strip_of(hull->surface, d.u_min + 0.35 * (d.u_max - d.u_min),
                                  d.v_min + 0.4 * (d.v_max - d.v_min), 4300, 1000);
  EXPECT_TRUE(strip.has_value());
  return *strip;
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

// Gross outliers 20-200 mm off the plate along its own normal, either side, on about `share`
// of the points.
std::vector<Vec3> strip_scan(const BSplineSurface& s, const Eigen::Isometry3d& placement,
                             double share, std::uint64_t seed) {
  test::Rng rng(seed + 17);
  return hullform::testing::scan_with_outliers(s, placement, 1433, 0.5, share, seed, rng.gen);
}

TEST(PoseBasin, LongNearlyDevelopableStripIsFoundRightWithAndWithoutOutliers) {
  const BSplineSurface strip = series60_strip();
  ASSERT_LT(hullform::testing::max_abs_gaussian(strip, 10), 2e-8)
      << "not the nearly developable strip meant here";
  const FootpointSolver solver(strip);
  int k = 0;
  for (const double yaw : {0.0, 37.0, 143.0, 250.0}) {
    for (const bool upside_down : {false, true}) {
      for (const double share : {0.0, 0.05}) {
        SCOPED_TRACE(::testing::Message()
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

using hullform::testing::plate_with;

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

TEST(PoseBasin, NearTwinThatFitsHalfAMillimetreWorseIsToldApart) {
  // The bowl with a cubic term along its length: half turned, it fits about 0.4-0.5 mm RMS
  // worse than placed (the noise's own size), margins of 0.06-0.1, which a fixed threshold of
  // 0.1 called ambiguous; over the search's points they are 4-8 standard errors: the scan does
  // tell the two apart.
  const BSplineSurface plate =
      plate_with([](double x, double y) { return 60 * x * x + 40 * y * y + 2.2 * x * x * x; });
  const FootpointSolver solver(plate);
  test::Rng rng(91);
  for (int k = 0; k < 6; ++k) {
    SCOPED_TRACE("placement " + std::to_string(k));
    const Eigen::Isometry3d placement = test::random_placement(rng);
    auto scan = test::scan_of(plate, placement, 1433, 0.5, 900 + static_cast<std::uint64_t>(k));
    if (k % 2 == 1) test::add_outliers(scan, placement, 0.05, rng);
    const auto r = register_scan(solver, scan);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_LT(test::corner_error_mm(plate, r->design_from_scan, placement), kWrongBasinMm);
    ASSERT_TRUE(r->basin_margin.has_value());
    EXPECT_LT(*r->basin_margin, 0.25) << "not a near twin";
    EXPECT_FALSE(r->ambiguous) << "margin " << *r->basin_margin << ", "
                               << r->basin_margin_standard_errors << " standard errors";
  }
}

TEST(PoseBasin, AThresholdThatIsNoNumberIsRefused) {
  const BSplineSurface plate = test::shape("plate").surface;
  const FootpointSolver solver(plate);
  const auto scan = test::scan_of(plate, tilted_placement(30, 4, false), 200, 0.5, 5);
  RegistrationOptions o;
  o.ambiguous_standard_errors = std::nan("");
  const auto r = register_scan(solver, scan, o);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("ambiguous_standard_errors"), std::string::npos)
      << r.error().message;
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
