// The cycle's step driven the way `hullform-sim form` drives it: the plate plant (flat RB on
// the bed, a plant answering 20 % more angle than the planner's model) is scanned, stepped,
// heated and turned as each job asks, with the state each step returns fed into the next.
// What it shows: the calibration a step makes is the model its job is planned with and the
// one the next step starts from, and the jobs bring the plate toward its design.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "hullform/cycle/plate.hpp"
#include "hullform/cycle/step.hpp"
#include "hullform/plant/plant.hpp"
#include "sample_plate.hpp"

namespace hullform::cycle {
namespace {

TEST(CycleWithThePlant, TheCalibrationAStepMakesIsPlannedWithAndCarriedIntoTheNext) {
  PlateOptions plate_options;
  plate_options.thickness_mm = 29.0;
  plate_options.node_rows = plate_options.node_cols = 20;
  auto prepared = prepare_plate(test::sample_plate(), plate_options);
  ASSERT_TRUE(prepared) << prepared.error().message;

  plant::PlantOptions plant_options;
  plant_options.thickness_mm = 29.0;
  plant_options.target_edge_mm = 25.0;
  plant_options.truth.angle_gain = 1.2;
  plant_options.truth.seed = 3;
  Eigen::Isometry3d on_bed = Eigen::Isometry3d::Identity();
  on_bed.translation() = geometry::Vec3(500.0, 200.0, 0.0);
  auto made =
      plant::Plant::create(prepared->development().developed_surface, on_bed, plant_options);
  ASSERT_TRUE(made) << made.error().message;
  plant::Plant plate = std::move(*made);
  plant::ScannerOptions scanner;
  scanner.spacing_mm = 15.0;
  scanner.noise_mm = 0.5;

  CycleOptions options;
  options.scanner_noise_mm = 0.5;
  options.max_iterations = 4;
  options.plate_id = "sample";
  CycleState state;
  std::vector<double> rms_mm;
  bool calibrated = false;
  for (int k = 0; k <= options.max_iterations && !calibrated; ++k) {
    auto scan = plate.scan(scanner, 100 + static_cast<std::uint64_t>(k));
    ASSERT_TRUE(scan) << scan.error().message;
    const auto stepped = step(*prepared, state, scan->points_cell_mm, options);
    ASSERT_TRUE(stepped) << stepped.error().message;
    EXPECT_EQ(stepped->iteration, k);
    EXPECT_EQ(stepped->next.iteration, k + 1);
    rms_mm.push_back(stepped->comparison.acceptance.least_squares.rms_mm);
    if (stepped->calibration) {
      ASSERT_TRUE(*stepped->calibration) << stepped->calibration->error().message;
      const forming::CalibrationResult& calibration = **stepped->calibration;
      if (calibration.angle_updated) {
        calibrated = true;
        EXPECT_EQ(calibration.constants.calibration_rounds, state.model.calibration_rounds + 1);
        EXPECT_NE(calibration.constants.angle_coefficient, state.model.angle_coefficient);
        // Planned with the calibrated constants, and handed on with them.
        EXPECT_EQ(stepped->model.angle_coefficient, calibration.constants.angle_coefficient);
        EXPECT_EQ(stepped->next.model.angle_coefficient, calibration.constants.angle_coefficient);
        EXPECT_EQ(stepped->next.model.calibration_rounds, calibration.constants.calibration_rounds);
      }
    } else {
      EXPECT_EQ(stepped->model.angle_coefficient, state.model.angle_coefficient);
    }
    if (!stepped->plan) break;
    const forming::HeatingJob& job = stepped->plan->job;
    if (!job.passes.empty()) {
      const auto heated = plate.heat(job);
      ASSERT_TRUE(heated) << heated.error().message;
    }
    if (job.turn_over_after) plate.turn_over();
    EXPECT_EQ(stepped->next.flipped, !plate.initial_face_up()) << "the state follows the crane";
    state = stepped->next;
  }
  EXPECT_TRUE(calibrated) << "a job with passes ran and was rescanned within the budget";
  ASSERT_GE(rms_mm.size(), 2u);
  EXPECT_LT(rms_mm.back(), 0.8 * rms_mm.front()) << "the jobs bring the plate toward its design";
}

// A plant whose only error is its membrane response (shrinkage 0.75 of the planner's C_T and
// k_L, the bending as modelled, no scatter), calibrated with the shape-based C_T update on:
// an update is made only when the rescans tell the membrane load's answer from the bending
// load's, and then toward the plant; C_T never moves away from the plant's and C_theta, which
// is right, stays near it.
TEST(CycleWithThePlant, OnlyShrinkageOffNeverDrivesEitherConstantAway) {
  PlateOptions plate_options;
  plate_options.thickness_mm = 20.0;
  plate_options.node_rows = plate_options.node_cols = 20;
  auto prepared = prepare_plate(test::sample_plate(), plate_options);
  ASSERT_TRUE(prepared) << prepared.error().message;

  plant::PlantOptions plant_options;
  plant_options.thickness_mm = 20.0;
  plant_options.target_edge_mm = 25.0;
  plant_options.truth.shrink_gain = 0.75;
  plant_options.truth.seed = 5;
  auto made = plant::Plant::create(prepared->development().developed_surface,
                                   Eigen::Isometry3d::Identity(), plant_options);
  ASSERT_TRUE(made) << made.error().message;
  plant::Plant plate = std::move(*made);
  const double plant_shrink = plate.options().constants.transverse_shrink_coeff * 0.75;
  plant::ScannerOptions scanner;
  scanner.spacing_mm = 15.0;
  scanner.noise_mm = 0.3;

  CycleOptions options;
  options.scanner_noise_mm = 0.3;
  options.max_iterations = 3;
  options.shrink_from_shape = true;
  CycleState state;
  const double start_shrink = state.model.shrink_coefficient;
  int calibrations = 0;
  for (int k = 0; k <= options.max_iterations; ++k) {
    auto scan = plate.scan(scanner, 200 + static_cast<std::uint64_t>(k));
    ASSERT_TRUE(scan) << scan.error().message;
    const auto stepped = step(*prepared, state, scan->points_cell_mm, options);
    ASSERT_TRUE(stepped) << stepped.error().message;
    if (stepped->calibration && *stepped->calibration) {
      ++calibrations;
      const forming::CalibrationResult& c = **stepped->calibration;
      if (!c.shrink_updated) {
        EXPECT_EQ(c.constants.shrink_coefficient, state.model.shrink_coefficient) << c.note;
      }
    }
    EXPECT_LE(std::abs(stepped->model.shrink_coefficient - plant_shrink),
              std::abs(start_shrink - plant_shrink) + 1e-12);
    if (!stepped->plan) break;
    const forming::HeatingJob& job = stepped->plan->job;
    if (!job.passes.empty()) {
      ASSERT_TRUE(plate.heat(job));
    }
    if (job.turn_over_after) plate.turn_over();
    state = stepped->next;
  }
  EXPECT_GE(calibrations, 1) << "a job with passes ran and was rescanned";
  EXPECT_NEAR(state.model.angle_coefficient, plate.options().constants.angle_coeff, 0.06);
}

// A 900 x 800 mm dish, 30 mm deep, concave toward the face that is up: formed from its
// developed plate by heating that face, with no turn-over.
geometry::BSplineSurface dish_plate() {
  const std::vector<double> knots{0, 0, 0, 0, 1.0 / 3, 2.0 / 3, 1, 1, 1, 1};
  const double greville[6] = {0, 1.0 / 9, 1.0 / 3, 2.0 / 3, 8.0 / 9, 1};
  std::vector<geometry::Vec3> net;
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      const double u = greville[i] - 0.5, v = greville[j] - 0.5;
      net.emplace_back(900.0 * greville[i], 800.0 * greville[j], 140.0 * (u * u + v * v));
    }
  }
  return geometry::BSplineSurface(3, 3, knots, knots, 6, 6, net);
}

// A plant whose only error is its shrinkage (0.7 of the planner's C_T and k_L, no scatter),
// calibrated as the cycle does by default: the rescans' outline tells the shrinkage apart
// from the bending, and C_T moves toward the plant's, never past it or away from it.
TEST(CycleWithThePlant, OnlyShrinkageOffLearnsShrinkFromTheOutline) {
  PlateOptions plate_options;
  plate_options.thickness_mm = 20.0;
  plate_options.node_rows = plate_options.node_cols = 20;
  auto prepared = prepare_plate(dish_plate(), plate_options);
  ASSERT_TRUE(prepared) << prepared.error().message;

  plant::PlantOptions plant_options;
  plant_options.thickness_mm = 20.0;
  plant_options.target_edge_mm = 25.0;
  plant_options.truth.shrink_gain = 0.7;
  plant_options.truth.seed = 5;
  Eigen::Isometry3d on_bed = Eigen::Isometry3d::Identity();
  on_bed.linear() = Eigen::AngleAxisd(0.4, geometry::Vec3::UnitZ()).toRotationMatrix();
  auto made =
      plant::Plant::create(prepared->development().developed_surface, on_bed, plant_options);
  ASSERT_TRUE(made) << made.error().message;
  plant::Plant plate = std::move(*made);
  const double plant_shrink = plate.options().constants.transverse_shrink_coeff * 0.7;
  plant::ScannerOptions scanner;
  scanner.spacing_mm = 10.0;
  scanner.noise_mm = 0.3;

  CycleOptions options;
  options.scanner_noise_mm = 0.3;
  options.max_iterations = 4;
  CycleState state;
  const double start_gap = std::abs(state.model.shrink_coefficient - plant_shrink);
  int updates = 0;
  std::string notes;  // what each calibration saw, for a failure's message
  for (int k = 0; k <= options.max_iterations; ++k) {
    auto scan = plate.scan(scanner, 200 + static_cast<std::uint64_t>(k));
    ASSERT_TRUE(scan) << scan.error().message;
    const auto stepped = step(*prepared, state, scan->points_cell_mm, options);
    ASSERT_TRUE(stepped) << stepped.error().message;
    ASSERT_TRUE(stepped->comparison.plate_area) << "the scan is a raster with an outline";
    if (stepped->calibration && *stepped->calibration) {
      const forming::CalibrationResult& c = **stepped->calibration;
      notes += "scan " + std::to_string(k) + ": " + c.note + "\n";
      if (c.shrink_updated) {
        ++updates;
        EXPECT_LT(c.observed_area_change_mm2, 0.0) << "the outline shrank; " << c.note;
        EXPECT_LE(std::abs(c.constants.shrink_coefficient - plant_shrink),
                  std::abs(state.model.shrink_coefficient - plant_shrink))
            << "each update moves toward the plant";
      }
    }
    if (!stepped->plan) break;
    const forming::HeatingJob& job = stepped->plan->job;
    if (!job.passes.empty()) {
      ASSERT_TRUE(plate.heat(job));
    }
    if (job.turn_over_after) plate.turn_over();
    state = stepped->next;
  }
  EXPECT_GE(updates, 1) << "a job with passes ran and its outline change was seen\n" << notes;
  // λ = 0.5: each update on a true ratio halves the gap.
  EXPECT_LT(std::abs(state.model.shrink_coefficient - plant_shrink), 0.3 * start_gap) << notes;
}

}  // namespace
}  // namespace hullform::cycle
