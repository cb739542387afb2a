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

// Runs a job as the cell does: its passes, the crane's turn-over when asked, the passes after
// the turn-over.
void run_job(plant::Plant& plate, const forming::HeatingJob& job) {
  if (!job.passes.empty()) {
    const auto heated = plate.heat(job);
    ASSERT_TRUE(heated) << heated.error().message;
  }
  if (!job.turn_over_after) return;
  plate.turn_over();
  if (!job.passes_after_turn_over.empty()) {
    const auto heated = plate.heat(job.after_turn_over());
    ASSERT_TRUE(heated) << heated.error().message;
  }
}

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
    run_job(plate, job);
    if (HasFatalFailure()) return;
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
    run_job(plate, job);
    if (HasFatalFailure()) return;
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
    run_job(plate, job);
    if (HasFatalFailure()) return;
    state = stepped->next;
  }
  EXPECT_GE(updates, 1) << "a job with passes ran and its outline change was seen\n" << notes;
  // λ = 0.5: each update on a true ratio halves the gap.
  EXPECT_LT(std::abs(state.model.shrink_coefficient - plant_shrink), 0.3 * start_gap) << notes;
}

// A job with passes on both faces, planned from one scan: the plant runs the up face's passes,
// is turned over by the crane and runs the other face's, landing where the planner expected
// the plate; the rescan after it shows the bending the planner predicted for both halves,
// within the plant's scatter (7 % per pass), with the plant answering as the model does.
TEST(CycleWithThePlant, ABothFaceJobRunsAndItsPredictionHolds) {
  PlateOptions plate_options;
  plate_options.thickness_mm = 29.0;
  plate_options.node_rows = plate_options.node_cols = 20;
  auto prepared = prepare_plate(test::sample_plate(), plate_options);
  ASSERT_TRUE(prepared) << prepared.error().message;

  plant::PlantOptions plant_options;
  plant_options.thickness_mm = 29.0;
  plant_options.target_edge_mm = 25.0;
  plant_options.truth.scatter = 0.07;
  plant_options.truth.seed = 11;
  Eigen::Isometry3d on_bed = Eigen::Isometry3d::Identity();
  on_bed.translation() = geometry::Vec3(300.0, -100.0, 0.0);
  auto made =
      plant::Plant::create(prepared->development().developed_surface, on_bed, plant_options);
  ASSERT_TRUE(made) << made.error().message;
  plant::Plant plate = std::move(*made);
  plant::ScannerOptions scanner;
  scanner.spacing_mm = 15.0;
  scanner.noise_mm = 0.3;

  CycleOptions options;
  options.scanner_noise_mm = 0.3;
  options.max_iterations = 2;
  CycleState state;
  auto scan = plate.scan(scanner, 300);
  ASSERT_TRUE(scan) << scan.error().message;
  const auto planned = step(*prepared, state, scan->points_cell_mm, options);
  ASSERT_TRUE(planned) << planned.error().message;
  ASSERT_TRUE(planned->plan);
  const forming::HeatingJob& job = planned->plan->job;
  ASSERT_TRUE(job.turn_over_after);
  ASSERT_FALSE(job.passes.empty()) << "the sample plate's up face has work";
  ASSERT_FALSE(job.passes_after_turn_over.empty()) << "and so has its other face";
  for (const auto& pass : job.passes_after_turn_over) {
    EXPECT_EQ(pass.side, forming::PlateSide::Top) << "the head heats from above";
  }

  ASSERT_TRUE(plate.heat(job));
  const Eigen::Isometry3d before_turn = plate.cell_from_plate();
  plate.turn_over();
  // Where the crane put the plate against where the planner drew the passes: the crane's
  // move, as the plant made it and as the job assumed it, takes the passes' points to within
  // a few millimetres of each other on the bed.
  const Eigen::Isometry3d crane = plate.cell_from_plate() * before_turn.inverse();
  const Eigen::Isometry3d assumed =
      job.cell_from_plate_after_turn_over * job.cell_from_plate.inverse();
  for (const auto& pass : job.passes_after_turn_over) {
    for (const geometry::Vec3& p : pass.path_cell_mm) {
      const geometry::Vec3 before = assumed.inverse() * p;
      EXPECT_LT((crane * before - p).head<2>().norm(), 10.0) << "pass " << pass.index;
    }
  }
  const auto second = plate.heat(job.after_turn_over());
  ASSERT_TRUE(second) << second.error().message;
  for (std::size_t k = 0; k < second->passes.size(); ++k) {
    EXPECT_GT(second->passes[k].path_on_plate_mm, 0.9 * job.passes_after_turn_over[k].length_mm())
        << "pass " << second->passes[k].index << " runs on the plate";
  }

  state = planned->next;
  EXPECT_TRUE(state.flipped);
  auto rescan = plate.scan(scanner, 301);
  ASSERT_TRUE(rescan) << rescan.error().message;
  const auto after = step(*prepared, state, rescan->points_cell_mm, options);
  ASSERT_TRUE(after) << after.error().message;
  ASSERT_TRUE(after->calibration);
  ASSERT_TRUE(*after->calibration) << after->calibration->error().message;
  const forming::CalibrationResult& c = **after->calibration;
  EXPECT_EQ(c.passes.size(), job.pass_count()) << "both halves are calibrated on";
  EXPECT_NEAR(c.angle_ratio, 1.0, 0.15) << c.note;
  EXPECT_LT(after->comparison.acceptance.least_squares.rms_mm,
            0.6 * planned->comparison.acceptance.least_squares.rms_mm);
}

}  // namespace
}  // namespace hullform::cycle
