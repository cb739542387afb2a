// The process model: the research note's §2.2 table, the rising branch, and the inversion
// from a required angle or shrinkage to a speed.

#include "hullform/forming/process_model.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "hullform/core/units.hpp"

namespace hullform::forming {
namespace {

struct TableRow {
  double thickness_mm;
  double speed_mm_s;
  double depth_mm;   // rounded to 1 mm in the table
  double shrink_mm;  // rounded to 0.01 mm
  double angle_deg;  // rounded to 0.01°
};

// line-heating.md §2.2, P = 90 kW, η = 0.6, C_T = C_θ = 0.3.
constexpr TableRow kTable[] = {
    {20, 5, 18, 0.44, 0.81},  {20, 10, 13, 0.22, 1.40}, {20, 20, 9, 0.11, 1.06},
    {20, 30, 7, 0.07, 0.81},  {25, 5, 18, 0.36, 1.39},  {25, 10, 13, 0.18, 1.21},
    {25, 20, 9, 0.09, 0.79},  {25, 30, 7, 0.06, 0.58},  {29, 5, 18, 0.31, 1.39},
    {29, 10, 13, 0.15, 1.02}, {29, 20, 9, 0.08, 0.63},  {29, 30, 7, 0.05, 0.45},
};

TEST(ProcessModel, ReproducesTheResearchNoteTable) {
  const ProcessConstants c;  // the note's starting values
  for (const TableRow& row : kTable) {
    SCOPED_TRACE(testing::Message() << "h " << row.thickness_mm << " v " << row.speed_mm_s);
    EXPECT_DOUBLE_EQ(heat_input_j_per_mm(c, 90.0, row.speed_mm_s), 54000.0 / row.speed_mm_s);
    EXPECT_NEAR(heated_depth_mm(c, row.speed_mm_s), row.depth_mm, 0.5);
    EXPECT_NEAR(pass_shrink_mm(c, row.thickness_mm, 90.0, row.speed_mm_s), row.shrink_mm, 0.005);
    EXPECT_NEAR(rad_to_deg(pass_angle_rad(c, row.thickness_mm, 90.0, row.speed_mm_s)),
                row.angle_deg, 0.005);
  }
}

TEST(ProcessModel, AnglePeaksWhereTheHeatReachesTwoThirdsOfTheThickness) {
  const ProcessConstants c;
  for (const double h : {15.0, 20.0, 25.0}) {
    const double peak = peak_angle_speed_mm_s(c, h);
    EXPECT_NEAR(heated_depth_mm(c, peak), 2.0 * h / 3.0, 1e-9);
    const double dv = 1e-4 * peak;
    const double slope =
        (pass_angle_rad(c, h, 90, peak + dv) - pass_angle_rad(c, h, 90, peak - dv));
    EXPECT_NEAR(slope / (2 * dv), 0.0, 1e-9) << h;
    // Slower than the peak gives less angle: the falling branch.
    EXPECT_LT(pass_angle_rad(c, h, 90, 0.8 * peak), pass_angle_rad(c, h, 90, peak));
    EXPECT_LT(pass_angle_rad(c, h, 90, 1.2 * peak), pass_angle_rad(c, h, 90, peak));
  }
}

TEST(ProcessModel, SpeedRangeIsTheRisingBranchInsideTheMachineLimits) {
  const MachineLimits limits;
  auto thick = ProcessModel::create({}, 29.0, 90.0, limits);
  ASSERT_TRUE(thick) << thick.error().message;
  EXPECT_DOUBLE_EQ(thick->range().slowest_mm_s, 5.0);  // peak at 4.3 mm/s: all of 5-30 rises
  EXPECT_DOUBLE_EQ(thick->range().fastest_mm_s, 30.0);
  auto thin = ProcessModel::create({}, 20.0, 90.0, limits);
  ASSERT_TRUE(thin) << thin.error().message;
  EXPECT_DOUBLE_EQ(thin->range().slowest_mm_s, 9.0);  // 9 κ w / h² = 9 · 8 · 50 / 400
  // Every speed in range gives more angle when slower.
  for (double v = thin->range().slowest_mm_s + 0.01; v < 30.0; v += 0.5) {
    EXPECT_GT(thin->angle_rad(v - 0.01), thin->angle_rad(v)) << v;
  }
}

TEST(ProcessModel, InversionRoundTripsOnTheRisingBranch) {
  for (const double h : {20.0, 25.0, 29.0}) {
    auto model = ProcessModel::create({}, h, 90.0, MachineLimits{});
    ASSERT_TRUE(model) << model.error().message;
    const SpeedRange r = model->range();
    for (int k = 0; k <= 40; ++k) {
      const double v = r.slowest_mm_s + (r.fastest_mm_s - r.slowest_mm_s) * k / 40.0;
      const SpeedChoice by_angle = model->speed_for_angle(model->angle_rad(v));
      EXPECT_NEAR(by_angle.speed_mm_s, v, 1e-9 * v) << "h " << h;
      EXPECT_FALSE(by_angle.capped);
      const SpeedChoice by_shrink = model->speed_for_shrink(model->shrink_mm(v));
      EXPECT_NEAR(by_shrink.speed_mm_s, v, 1e-9 * v) << "h " << h;
      EXPECT_NEAR(by_angle.angle_rad, model->angle_rad(v), 1e-15);
    }
  }
}

TEST(ProcessModel, RequestsBeyondTheRangeAreCappedOrFloored) {
  auto model = ProcessModel::create({}, 20.0, 90.0, MachineLimits{});
  ASSERT_TRUE(model);
  const double most = model->angle_rad(model->range().slowest_mm_s);
  const SpeedChoice big = model->speed_for_angle(1.5 * most);
  EXPECT_TRUE(big.capped);
  EXPECT_DOUBLE_EQ(big.speed_mm_s, 9.0);  // the peak, never the falling branch below it
  EXPECT_DOUBLE_EQ(big.angle_rad, most);
  const SpeedChoice small = model->speed_for_angle(0.1 * model->angle_rad(30.0));
  EXPECT_TRUE(small.floored);
  EXPECT_DOUBLE_EQ(small.speed_mm_s, 30.0);
  EXPECT_TRUE(model->speed_for_shrink(10.0).capped);
}

TEST(ProcessModel, ThinPlateHasNoRisingBranch) {
  // 9 · 8 · 50 / h² > 30 mm/s for h < 11 mm.
  auto model = ProcessModel::create({}, 10.0, 90.0, MachineLimits{});
  ASSERT_FALSE(model);
  EXPECT_EQ(model.error().code, ErrorCode::Unsupported);
  EXPECT_NE(model.error().message.find("rising branch"), std::string::npos)
      << model.error().message;
}

TEST(ProcessModel, RejectsPowerAndConstantsOutsideTheirRange) {
  auto over = ProcessModel::create({}, 29.0, 120.0, MachineLimits{});
  ASSERT_FALSE(over);
  EXPECT_EQ(over.error().code, ErrorCode::InvalidConfig);
  EXPECT_NE(over.error().message.find("120 kW"), std::string::npos);
  ProcessConstants c;
  c.angle_coefficient = -0.1;
  auto bad = ProcessModel::create(c, 29.0, 90.0, MachineLimits{});
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("angle_coefficient"), std::string::npos);
  c = ProcessConstants{};
  c.efficiency = 1.5;
  EXPECT_FALSE(check_constants(c));
  MachineLimits limits;
  limits.min_speed_mm_s = 40.0;
  EXPECT_FALSE(check_limits(limits));
  EXPECT_FALSE(ProcessModel::create({}, 0.0, 90.0, MachineLimits{}));
}

TEST(ProcessModel, AngleScalesWithPowerAndTheConstants) {
  ProcessConstants c;
  const double base = pass_angle_rad(c, 29.0, 90.0, 12.0);
  EXPECT_NEAR(pass_angle_rad(c, 29.0, 45.0, 12.0), 0.5 * base, 1e-15);
  c.angle_coefficient *= 2.0;
  EXPECT_NEAR(pass_angle_rad(c, 29.0, 90.0, 12.0), 2.0 * base, 1e-15);
  // Heated through: shrinkage, no bending.
  EXPECT_EQ(pass_angle_rad(c, 5.0, 90.0, 5.0), 0.0);
  EXPECT_GT(pass_shrink_mm(c, 5.0, 90.0, 5.0), 0.0);
}

}  // namespace
}  // namespace hullform::forming
