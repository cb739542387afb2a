// Calibration: over synthetic rounds against a plant whose constants differ from the
// model's, the constants move toward the plant's; no response, no passes and mismatched
// scans are handled.

#include "hullform/forming/calibration.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "grids.hpp"
#include "hullform/forming/planner.hpp"
#include "hullform/forming/response.hpp"

namespace hullform::forming {
namespace {

using geometry::Vec3;
using test::make_grid;

constexpr int kRows = 33;
constexpr int kCols = 28;
constexpr double kWidth = 949.0;
constexpr double kLength = 799.0;
constexpr double kThickness = 29.0;
constexpr double kRadius = 5000.0;

geometry::MappingGrid flat_start() {
  return make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(kRadius), test::flat());
}

// The plant: each pass (straight, along y, one speed) folds the flat plate by the angle of
// the plant's own constants and takes out its shrinkage, both in a narrow band (σ = 10 mm)
// at the pass. The plate's cross-section is integrated along the material coordinate x.
test::Shape plant_response(const HeatingJob& job, const ProcessConstants& truth) {
  struct Fold {
    double x;
    double angle;
    double shrink;
  };
  std::vector<Fold> folds;
  for (const HeatingPass& p : job.passes) {
    const double v = p.speed_mm_s.front();
    folds.push_back({p.path_plate_mm.front().x(),
                     pass_angle_rad(truth, job.thickness_mm, p.power_kw, v),
                     pass_shrink_mm(truth, job.thickness_mm, p.power_kw, v)});
  }
  const double sigma = 10.0;
  const auto density = [&](double x, bool angle) {
    double sum = 0.0;
    for (const Fold& f : folds) {
      const double t = (x - f.x) / sigma;
      sum += (angle ? f.angle : f.shrink) * std::exp(-0.5 * t * t) /
             (sigma * std::sqrt(2.0 * std::numbers::pi));
    }
    return sum;
  };
  // Tabulate X(x), Z(x) from the centre outward, every 0.25 mm.
  const double h = 0.25;
  const int n = static_cast<int>(std::ceil(0.5 * kWidth / h)) + 1;
  auto table = std::make_shared<std::vector<Eigen::Vector2d>>(2 * n + 1);
  (*table)[n] = Eigen::Vector2d::Zero();
  for (const int dir : {1, -1}) {
    double phi = 0.0;
    Eigen::Vector2d p = Eigen::Vector2d::Zero();
    for (int k = 0; k < n; ++k) {
      const double x = dir * (k + 0.5) * h;
      const double stretch = 1.0 - density(x, false);
      const double turn = dir * density(x, true) * h;
      const double mid = phi + 0.5 * turn;
      p += dir * stretch * h * Eigen::Vector2d(std::cos(mid), std::sin(mid));
      phi += turn;
      (*table)[n + dir * (k + 1)] = p;
    }
  }
  return [table, n, h](double x, double y) {
    const double s = x / h + n;
    const int k = std::clamp(static_cast<int>(std::floor(s)), 0, 2 * n - 1);
    const double f = s - k;
    const Eigen::Vector2d p = (1.0 - f) * (*table)[k] + f * (*table)[k + 1];
    return Vec3(p.x(), y, p.y());
  };
}

PlanOptions options(const ProcessConstants& model) {
  PlanOptions o;
  o.thickness_mm = kThickness;
  o.model = model;
  return o;
}

TEST(Calibration, PullsTheConstantsTowardThePlantsOverRounds) {
  ProcessConstants model;  // C_θ = C_T = 0.3
  ProcessConstants truth;
  truth.angle_coefficient = 0.4;    // the plant bends a third more
  truth.shrink_coefficient = 0.24;  // and shrinks a fifth less
  double angle_error = std::abs(model.angle_coefficient - truth.angle_coefficient);
  double shrink_error = std::abs(model.shrink_coefficient - truth.shrink_coefficient);
  const double angle_error_0 = angle_error;
  const double shrink_error_0 = shrink_error;
  for (int round = 0; round < 4; ++round) {
    SCOPED_TRACE(round);
    const auto before = flat_start();
    auto planned = plan_heating(before, options(model));
    ASSERT_TRUE(planned) << planned.error().message;
    const HeatingJob& job = planned->job;
    ASSERT_EQ(job.passes.size(), 7u);
    const auto after = make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(kRadius),
                                 plant_response(job, truth));
    CalibrationOptions o;
    o.update_shrink = true;  // the synthetic plant moves the points with the material
    // The hinge plant folds the whole length of every line: the free plate's θ/s.
    o.structural_prediction = false;
    auto calibrated = calibrate(job, before, after, model, o);
    ASSERT_TRUE(calibrated) << calibrated.error().message;
    EXPECT_TRUE(calibrated->angle_updated);
    EXPECT_TRUE(calibrated->shrink_updated);
    EXPECT_EQ(calibrated->constants.calibration_rounds, round + 1);
    EXPECT_EQ(calibrated->constants.efficiency, model.efficiency);  // never identifiable
    // The observed/predicted ratio is the plant's over the model's constant. (Shrinkage read
    // through the smoothed metric comes out a few percent high: smoothing a folded section
    // shortens its chord.)
    EXPECT_NEAR(calibrated->angle_ratio, truth.angle_coefficient / model.angle_coefficient, 0.03);
    EXPECT_NEAR(calibrated->shrink_ratio, truth.shrink_coefficient / model.shrink_coefficient,
                0.05);
    for (const PassResponse& p : calibrated->passes) {
      EXPECT_TRUE(p.used);
      EXPECT_GE(p.band_nodes, 3 * kCols);
    }
    model = calibrated->constants;
    const double new_angle_error = std::abs(model.angle_coefficient - truth.angle_coefficient);
    const double new_shrink_error = std::abs(model.shrink_coefficient - truth.shrink_coefficient);
    EXPECT_LT(new_angle_error, angle_error);
    EXPECT_LT(new_shrink_error, shrink_error);
    angle_error = new_angle_error;
    shrink_error = new_shrink_error;
  }
  EXPECT_LT(angle_error, 0.1 * angle_error_0);
  EXPECT_LT(shrink_error, 0.25 * shrink_error_0);
}

TEST(Calibration, AResponseNoPlantGivesLeavesTheConstantsAlone) {
  const ProcessConstants model;
  ProcessConstants truth;
  truth.angle_coefficient = 0.03;  // a tenth of the model
  truth.shrink_coefficient = 0.03;
  const auto before = flat_start();
  auto planned = plan_heating(before, options(model));
  ASSERT_TRUE(planned);
  const auto after = make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(kRadius),
                               plant_response(planned->job, truth));
  CalibrationOptions o;
  o.update_shrink = true;
  o.structural_prediction = false;  // a hinge plant, as above
  auto calibrated = calibrate(planned->job, before, after, model, o);
  ASSERT_TRUE(calibrated) << calibrated.error().message;
  EXPECT_NEAR(calibrated->angle_ratio, 0.1, 0.02);
  // A tenth is beyond [1 / max_ratio, max_ratio]: the scans disagree with the model about
  // something other than the constants, and neither moves.
  EXPECT_FALSE(calibrated->angle_updated);
  EXPECT_FALSE(calibrated->shrink_updated);
  EXPECT_EQ(calibrated->constants.angle_coefficient, model.angle_coefficient);
  EXPECT_EQ(calibrated->constants.shrink_coefficient, model.shrink_coefficient);
  EXPECT_NE(calibrated->note.find("beyond"), std::string::npos) << calibrated->note;
}

TEST(Calibration, AStrongButPossibleResponseMovesTheConstantsByTheBoundedStepOnly) {
  const ProcessConstants model;
  ProcessConstants truth;
  truth.angle_coefficient = 0.3 * 1.5;  // within max_ratio, above what one step may take
  truth.shrink_coefficient = 0.3;
  const auto before = flat_start();
  auto planned = plan_heating(before, options(model));
  ASSERT_TRUE(planned);
  const auto after = make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(kRadius),
                               plant_response(planned->job, truth));
  CalibrationOptions o;
  o.structural_prediction = false;
  o.learning_rate = 1.0;
  o.max_step = 0.2;
  auto calibrated = calibrate(planned->job, before, after, model, o);
  ASSERT_TRUE(calibrated) << calibrated.error().message;
  ASSERT_TRUE(calibrated->angle_updated) << calibrated->note;
  EXPECT_NEAR(calibrated->angle_ratio, 1.5, 0.1);
  EXPECT_NEAR(calibrated->constants.angle_coefficient, 1.2 * model.angle_coefficient, 1e-12);
}

TEST(Calibration, NoChangeAtAllIsNoEvidence) {
  // The same scan twice, or a heater that did not fire: nothing to learn from.
  const ProcessConstants model;
  const auto before = flat_start();
  auto planned = plan_heating(before, options(model));
  ASSERT_TRUE(planned);
  auto calibrated = calibrate(planned->job, before, before, model);
  ASSERT_TRUE(calibrated);
  EXPECT_NEAR(calibrated->angle_ratio, 0.0, 1e-12);
  EXPECT_FALSE(calibrated->angle_updated);
  EXPECT_EQ(calibrated->constants.angle_coefficient, model.angle_coefficient);
}

TEST(Calibration, WithoutSignalTheConstantsStay) {
  const ProcessConstants model;
  const auto before = flat_start();
  HeatingJob empty;
  empty.thickness_mm = kThickness;
  auto calibrated = calibrate(empty, before, before, model);
  ASSERT_TRUE(calibrated);
  EXPECT_FALSE(calibrated->angle_updated);
  EXPECT_FALSE(calibrated->shrink_updated);
  EXPECT_EQ(calibrated->constants.angle_coefficient, model.angle_coefficient);
  EXPECT_EQ(calibrated->constants.calibration_rounds, 0);
  EXPECT_FALSE(calibrated->note.empty());
  // A job whose passes predict almost nothing: below the signal floor.
  auto planned = plan_heating(before, options(model));
  ASSERT_TRUE(planned);
  HeatingJob faint = planned->job;
  for (HeatingPass& p : faint.passes) p.power_kw = 1e-3;
  calibrated = calibrate(faint, before, before, model);
  ASSERT_TRUE(calibrated);
  EXPECT_FALSE(calibrated->angle_updated);
  EXPECT_EQ(calibrated->constants.angle_coefficient, model.angle_coefficient);
}

TEST(Calibration, ShrinkUpdateIsOffUnlessAskedFor) {
  ProcessConstants model;
  ProcessConstants truth;
  truth.angle_coefficient = 0.36;
  truth.shrink_coefficient = 0.2;
  const auto before = flat_start();
  auto planned = plan_heating(before, options(model));
  ASSERT_TRUE(planned);
  const auto after = make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(kRadius),
                               plant_response(planned->job, truth));
  auto calibrated = calibrate(planned->job, before, after, model);
  ASSERT_TRUE(calibrated);
  EXPECT_TRUE(calibrated->angle_updated);
  EXPECT_FALSE(calibrated->shrink_updated);
  EXPECT_EQ(calibrated->constants.shrink_coefficient, model.shrink_coefficient);
  EXPECT_GT(calibrated->constants.angle_coefficient, model.angle_coefficient);
  EXPECT_NE(calibrated->note.find("shrink update off"), std::string::npos);
}

TEST(Calibration, AChangeOppositeToThePredictionChangesNothing) {
  // The scan after the job is bent the other way: not a weak plant but inconsistent scans
  // (a turn-over registered with the wrong face up).
  const ProcessConstants model;
  const auto before = flat_start();
  auto planned = plan_heating(before, options(model));
  ASSERT_TRUE(planned);
  const auto after = make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(kRadius),
                               test::cylinder_across_x(-20000.0));
  auto calibrated = calibrate(planned->job, before, after, model);
  ASSERT_TRUE(calibrated);
  EXPECT_LT(calibrated->angle_ratio, 0.0);
  EXPECT_FALSE(calibrated->angle_updated);
  EXPECT_EQ(calibrated->constants.angle_coefficient, model.angle_coefficient);
  EXPECT_EQ(calibrated->constants.calibration_rounds, 0);
  EXPECT_NE(calibrated->note.find("opposite"), std::string::npos) << calibrated->note;
}

TEST(Calibration, RejectsScansThatDoNotMatch) {
  const ProcessConstants model;
  const auto before = flat_start();
  auto planned = plan_heating(before, options(model));
  ASSERT_TRUE(planned);
  const auto other = make_grid(kRows - 1, kCols, kWidth, kLength, test::flat(), test::flat());
  auto calibrated = calibrate(planned->job, before, other, model);
  ASSERT_FALSE(calibrated);
  EXPECT_EQ(calibrated.error().code, ErrorCode::InvalidInput);
  auto field_up = analyse_strain(before, Vec3::UnitZ());
  auto field_down = analyse_strain(before, -Vec3::UnitZ());
  ASSERT_TRUE(field_up && field_down);
  EXPECT_FALSE(calibrate(planned->job, *field_up, *field_down, model));
  ProcessConstants bad;
  bad.angle_coefficient = 0.0;
  EXPECT_FALSE(calibrate(planned->job, before, before, bad));
}

}  // namespace
}  // namespace hullform::forming

namespace hullform::forming {
namespace {

// With the plate model on, the prediction knows the plate's stiffness: the cylinder's
// parallel lines stop at the edge margin (max(30 mm, 1.5 h) = 43.5 mm), so the flat panels
// between them cannot fold by the whole θ there and, being nearly rigid, not much more
// elsewhere (2 × 43.5 / 799 = 11 %); and each line gives less over its last 100 mm (half at
// the end: another 2 × 25 / 712 = 7 %).
TEST(Calibration, ThePlateModelExpectsLessFoldFromLinesThatStopShortOfTheEdge) {
  const auto before = flat_start();
  auto planned = plan_heating(before, options(ProcessConstants{}));
  ASSERT_TRUE(planned) << planned.error().message;
  CalibrationOptions o;
  auto calibrated = calibrate(planned->job, before, before, ProcessConstants{}, o);
  ASSERT_TRUE(calibrated) << calibrated.error().message;
  EXPECT_GT(calibrated->structural_share, 0.72);
  EXPECT_LT(calibrated->structural_share, 0.88);
  o.structural_prediction = false;
  calibrated = calibrate(planned->job, before, before, ProcessConstants{}, o);
  ASSERT_TRUE(calibrated) << calibrated.error().message;
  EXPECT_EQ(calibrated->structural_share, 1.0);
}

// The planner's question, asked of the plate model before any rescan, gets the share that
// calibration expects of the same job; grids that do not match are refused.
TEST(Calibration, TheBendingShareBeforeTheJobIsTheOneCalibrationExpects) {
  const auto before = flat_start();
  auto planned = plan_heating(before, options(ProcessConstants{}));
  ASSERT_TRUE(planned) << planned.error().message;
  const HeatingJob& job = planned->job;
  auto field = analyse_strain(before, up_in_plate(job.cell_from_plate));
  ASSERT_TRUE(field) << field.error().message;
  auto share = predicted_bending_share(job, *field, before, ProcessConstants{});
  ASSERT_TRUE(share) << share.error().message;
  auto calibrated = calibrate(job, before, before, ProcessConstants{});
  ASSERT_TRUE(calibrated) << calibrated.error().message;
  EXPECT_NEAR(*share, calibrated->structural_share, 1e-12);
  EXPECT_LT(*share, 0.9);
  const auto smaller = make_grid(kRows - 1, kCols, kWidth, kLength, test::flat(), test::flat());
  auto refused = predicted_bending_share(job, *field, smaller, ProcessConstants{});
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::InvalidInput);
}

// Against a plant that answers like the plate model but with its own constants, calibration
// with the model recovers their ratio and converges on the plant's constant over rounds.
TEST(Calibration, WithThePlateModelItConvergesOnAPlantThatAnswersLikeIt) {
  const auto design = test::cylinder_across_x(kRadius);
  ProcessConstants model;
  ProcessConstants truth;
  truth.angle_coefficient = 0.4;
  const double error_0 = std::abs(model.angle_coefficient - truth.angle_coefficient);
  for (int round = 0; round < 3; ++round) {
    SCOPED_TRACE(round);
    const auto before = flat_start();
    auto planned = plan_heating(before, options(model));
    ASSERT_TRUE(planned) << planned.error().message;
    const HeatingJob& job = planned->job;
    auto field = analyse_strain(before, up_in_plate(job.cell_from_plate));
    ASSERT_TRUE(field) << field.error().message;
    auto answer = predict_response(*field, job.thickness_mm, job_inherent_load(job, *field, truth));
    ASSERT_TRUE(answer) << answer.error().message;
    geometry::MappingGrid after = before;
    for (std::size_t k = 0; k < after.nodes.size(); ++k) {
      after.nodes[k].measured_point = answer->position_mm[k];
    }
    auto calibrated = calibrate(job, before, after, model);
    ASSERT_TRUE(calibrated) << calibrated.error().message;
    EXPECT_TRUE(calibrated->angle_updated);
    // The plate answers the angle almost linearly: the ratio is the constants' ratio.
    EXPECT_NEAR(calibrated->angle_ratio, truth.angle_coefficient / model.angle_coefficient, 0.03);
    model = calibrated->constants;
  }
  EXPECT_LT(std::abs(model.angle_coefficient - truth.angle_coefficient), 0.15 * error_0);
}

}  // namespace
}  // namespace hullform::forming
