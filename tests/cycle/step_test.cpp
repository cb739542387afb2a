// The cycle library on synthetic scans of the sample plate (geometry sampling, no plant): the
// prepared plate's node pairs lie on RA and RB, a scan of the design itself is within
// tolerance with no job, a scan of the flat plate gets a job, the carried state goes from
// one step into the next and the calibration it carries is the one the next job is planned
// with.

#include "hullform/cycle/step.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "hullform/cycle/acceptance.hpp"
#include "hullform/cycle/plate.hpp"
#include "hullform/geometry/sampling.hpp"
#include "sample_plate.hpp"

namespace hullform::cycle {
namespace {

using geometry::BSplineSurface;
using geometry::Vec3;
using test::sample_plate;

constexpr double kThicknessMm = 29.0;

// Where the crane put the plate: turned 25 degrees on the bed, off the cell's origin.
Eigen::Isometry3d on_the_bed() {
  Eigen::Isometry3d cell_from_plate = Eigen::Isometry3d::Identity();
  cell_from_plate.linear() =
      Eigen::AngleAxisd(0.43633231299858238, Vec3::UnitZ()).toRotationMatrix();
  cell_from_plate.translation() = Vec3(800.0, -300.0, 120.0);
  return cell_from_plate;
}

std::vector<Vec3> scan_of(const BSplineSurface& surface, std::uint64_t seed) {
  geometry::SampleOptions o;
  o.count = 2000;
  o.noise_sigma_mm = 0.3;
  o.seed = seed;
  std::vector<Vec3> points;
  for (const auto& s : geometry::sample_surface(surface, o, on_the_bed()))
    points.push_back(s.point);
  return points;
}

CycleOptions options() {
  CycleOptions o;
  o.scanner_noise_mm = 0.3;
  o.plate_id = "sample";
  return o;
}

// One plate for the whole suite: preparing it develops RA and its mid-surface.
class CycleStep : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    PlateOptions o;
    o.thickness_mm = kThicknessMm;
    o.node_rows = o.node_cols = 20;
    auto prepared = prepare_plate(sample_plate(), o);
    ASSERT_TRUE(prepared) << prepared.error().message;
    plate_ = new PreparedPlate(std::move(*prepared));
  }
  static void TearDownTestSuite() {
    delete plate_;
    plate_ = nullptr;
  }
  static const PreparedPlate& plate() { return *plate_; }

 private:
  static inline PreparedPlate* plate_ = nullptr;
};

TEST_F(CycleStep, ThePreparedPlatesNodePairsLieOnTheDesignFaceAndTheFlatPlate) {
  const geometry::Development& development = plate().development();
  ASSERT_EQ(development.rows, 20);
  ASSERT_EQ(development.cols, 20);
  ASSERT_EQ(plate().design_nodes().size(), 400u);
  ASSERT_EQ(plate().developed_nodes().size(), 400u);
  EXPECT_DOUBLE_EQ(plate().thickness_mm(), kThicknessMm);
  for (std::size_t i = 0; i < plate().design_nodes().size(); ++i) {
    // a is put back on RA's face from the fitted mid-surface: within the mid-surface's fit.
    const auto on_design = plate().design_reference_solver().project(plate().design_nodes()[i]);
    EXPECT_LT(on_design.distance_mm, 0.05) << "node " << i;
    const Vec3& b = plate().developed_nodes()[i];
    EXPECT_NEAR(b.z(), 0.0, 1e-9) << "node " << i << ": RB lies in z = 0";
    EXPECT_LT(plate().developed_solver().project(b).distance_mm, 0.05) << "node " << i;
  }
}

TEST_F(CycleStep, PreparingRefusesAThicknessThatIsNoLength) {
  PlateOptions o;
  o.thickness_mm = 0.0;
  const auto prepared = prepare_plate(sample_plate(), o);
  ASSERT_FALSE(prepared);
  EXPECT_EQ(prepared.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(prepared.error().message.find("thickness_mm"), std::string::npos)
      << prepared.error().message;
}

TEST_F(CycleStep, AScanOfTheDesignIsWithinToleranceAndGetsNoJob) {
  const std::vector<Vec3> scan = scan_of(plate().design(), 3);
  const CycleState state;
  const auto result = step(plate(), state, scan, options());
  ASSERT_TRUE(result) << result.error().message;
  EXPECT_EQ(result->outcome, StepOutcome::WithinTolerance);
  EXPECT_TRUE(result->within_tolerance());
  const Acceptance& acceptance = result->comparison.acceptance;
  EXPECT_EQ(acceptance.at, AcceptedAt::LeastSquares);
  EXPECT_LT(acceptance.least_squares.max_mm, 2.0);
  EXPECT_LT(acceptance.least_squares.rms_mm, 0.5);
  EXPECT_EQ(acceptance.least_squares.points + result->comparison.outliers, scan.size());
  EXPECT_FALSE(acceptance.minimax) << "least squares is within: minimax is not tried";
  // The placement found is the crane's, inverted.
  const Eigen::Isometry3d error = result->comparison.registration.design_from_scan * on_the_bed();
  EXPECT_LT(error.translation().norm(), 2.0);
  EXPECT_FALSE(result->plan);
  EXPECT_FALSE(result->mapping);
  EXPECT_FALSE(result->calibration);
  EXPECT_EQ(result->next.iteration, 1);
  EXPECT_EQ(step_note(*result), "within tolerance");
}

TEST_F(CycleStep, AScanOfTheFlatPlateGetsAJobAndTheStateToFeedBack) {
  const std::vector<Vec3> scan = scan_of(plate().development().developed_surface, 5);
  const CycleState state;
  const auto result = step(plate(), state, scan, options());
  ASSERT_TRUE(result) << result.error().message;
  EXPECT_EQ(result->outcome, StepOutcome::JobPlanned);
  EXPECT_GT(result->comparison.acceptance.least_squares.max_mm, 20.0)
      << "a flat plate is far from a bowl";
  ASSERT_TRUE(result->plan);
  ASSERT_TRUE(result->mapping);
  const forming::HeatingJob& job = result->plan->job;
  EXPECT_GT(job.passes.size() + (job.turn_over_after ? 1u : 0u), 0u) << "the flat plate needs work";
  EXPECT_EQ(job.plate_id, "sample");
  EXPECT_DOUBLE_EQ(job.thickness_mm, kThicknessMm);
  // The job's cell frame is the scan's: cell_from_plate inverts the dual alignment.
  EXPECT_TRUE(job.cell_from_plate.isApprox(result->mapping->dual.reference_from_scan.inverse()));
  EXPECT_EQ(result->mapping->grid.rows, 20);
  EXPECT_EQ(result->mapping->grid.nodes.size(), 400u);
  EXPECT_DOUBLE_EQ(result->mapping->scanned_offset_mm, 0.0) << "the design's face is up";
  EXPECT_FALSE(result->calibration) << "no job has run yet";

  const CycleState& next = result->next;
  EXPECT_EQ(next.iteration, 1);
  ASSERT_TRUE(next.last);
  EXPECT_EQ(next.last->job.passes.size(), job.passes.size());
  EXPECT_EQ(next.last->grid.nodes.size(), 400u);
  EXPECT_FALSE(next.last->flipped);
  EXPECT_EQ(next.flipped, job.turn_over_after) << "the crane turns the plate when the job asks";
  EXPECT_EQ(next.model.calibration_rounds, 0);
}

TEST_F(CycleStep, TurnedOverTheScannerSeesTheOtherFaceAThicknessAway) {
  const std::vector<Vec3> scan = scan_of(plate().development().developed_surface, 5);
  CycleState state;
  state.flipped = true;
  const auto result = step(plate(), state, scan, options());
  ASSERT_TRUE(result) << result.error().message;
  EXPECT_TRUE(result->comparison.registration.flipped) << "the compare takes the cell's side up";
  ASSERT_TRUE(result->mapping);
  EXPECT_DOUBLE_EQ(result->mapping->scanned_offset_mm, kThicknessMm);
  ASSERT_TRUE(result->plan);
  ASSERT_TRUE(result->next.last);
  EXPECT_TRUE(result->next.last->flipped);
  EXPECT_EQ(result->next.flipped, !result->plan->job.turn_over_after);
}

TEST_F(CycleStep, TheBudgetsLastScanIsJudgedButNotPlanned) {
  const std::vector<Vec3> scan = scan_of(plate().development().developed_surface, 5);
  CycleState state;
  state.iteration = 3;
  CycleOptions o = options();
  o.max_iterations = 3;
  const auto result = step(plate(), state, scan, o);
  ASSERT_TRUE(result) << result.error().message;
  EXPECT_EQ(result->outcome, StepOutcome::BudgetSpent);
  EXPECT_FALSE(result->within_tolerance());
  EXPECT_FALSE(result->plan);
  EXPECT_FALSE(result->mapping);
  EXPECT_EQ(result->iteration, 3);
  EXPECT_EQ(step_note(*result), "");
}

// Two scans of the flat plate with the job of the first between them: the plate did not
// change, so calibration (which runs on the carried job and grid) finds no evidence and keeps
// the constants; with the carried state cleared there is nothing to calibrate on.
TEST_F(CycleStep, TheCarriedJobIsCalibratedOnAtTheNextScan) {
  const std::vector<Vec3> flat = scan_of(plate().development().developed_surface, 5);
  const auto first = step(plate(), CycleState{}, flat, options());
  ASSERT_TRUE(first) << first.error().message;
  ASSERT_TRUE(first->plan);
  CycleState carried = first->next;
  // The same side up as the first scan, as if the job did not ask for a turn-over (a flat
  // plate scans the same either way up).
  carried.flipped = false;
  ASSERT_TRUE(carried.last);
  ASSERT_FALSE(carried.last->job.passes.empty()) << "the flat plate's first job heats it";

  const std::vector<Vec3> again = scan_of(plate().development().developed_surface, 6);
  const auto second = step(plate(), carried, again, options());
  ASSERT_TRUE(second) << second.error().message;
  ASSERT_TRUE(second->calibration) << "a job with passes ran since the last scan";
  EXPECT_EQ(second->iteration, 1);
  EXPECT_EQ(second->next.iteration, 2);
  ASSERT_TRUE(*second->calibration) << second->calibration->error().message;
  EXPECT_FALSE((*second->calibration)->angle_updated) << "the plate did not change: no evidence";
  EXPECT_EQ(second->model.calibration_rounds, 0);
  EXPECT_DOUBLE_EQ(second->model.angle_coefficient, carried.model.angle_coefficient);
  EXPECT_DOUBLE_EQ(second->next.model.angle_coefficient, second->model.angle_coefficient);

  CycleState forgotten = carried;
  forgotten.last.reset();
  const auto without = step(plate(), forgotten, again, options());
  ASSERT_TRUE(without) << without.error().message;
  EXPECT_FALSE(without->calibration);
}

// A calibrated model in the state is the one the step plans with and hands on.
TEST_F(CycleStep, TheStatesModelIsTheOneThePlanUsesAndHandsOn) {
  const std::vector<Vec3> flat = scan_of(plate().development().developed_surface, 5);
  CycleState state;
  state.model.angle_coefficient = 0.45;
  state.model.calibration_rounds = 4;
  const auto hot = step(plate(), state, flat, options());
  const auto nominal = step(plate(), CycleState{}, flat, options());
  ASSERT_TRUE(hot) << hot.error().message;
  ASSERT_TRUE(nominal) << nominal.error().message;
  EXPECT_DOUBLE_EQ(hot->model.angle_coefficient, 0.45);
  EXPECT_EQ(hot->next.model.calibration_rounds, 4);
  ASSERT_TRUE(hot->plan && nominal->plan);
  // A larger C_theta bends more per pass: the planner asks for faster passes (less heat).
  double hot_time_s = hot->plan->job.heating_time_s(),
         nominal_time_s = nominal->plan->job.heating_time_s();
  if (hot->plan->job.passes.empty()) {
    hot_time_s = hot->plan->summary.other_face_heating_s;
    nominal_time_s = nominal->plan->summary.other_face_heating_s;
  }
  EXPECT_LT(hot_time_s, nominal_time_s);
}

TEST_F(CycleStep, ErrorsNameTheStepAndTheScan) {
  const std::vector<Vec3> three{Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  CycleState state;
  state.iteration = 2;
  const auto result = step(plate(), state, three, options());
  ASSERT_FALSE(result);
  EXPECT_EQ(result.error().message.rfind("compare 2: ", 0), 0u) << result.error().message;
}

TEST_F(CycleStep, OptionsOutOfRangeAndPointsThatAreNotFiniteAreRefused) {
  std::vector<Vec3> scan = scan_of(plate().design(), 3);
  CycleOptions o = options();
  o.tolerance.max_mm = 0.0;
  auto result = step(plate(), CycleState{}, scan, o);
  ASSERT_FALSE(result);
  EXPECT_EQ(result.error().code, ErrorCode::InvalidConfig);
  EXPECT_NE(result.error().message.find("tolerance.max_mm"), std::string::npos)
      << result.error().message;

  o = options();
  o.fit_ctrl = 3;
  result = step(plate(), CycleState{}, scan, o);
  ASSERT_FALSE(result);
  EXPECT_NE(result.error().message.find("fit_ctrl"), std::string::npos) << result.error().message;

  scan[17].y() = std::numeric_limits<double>::quiet_NaN();
  result = step(plate(), CycleState{}, scan, options());
  ASSERT_FALSE(result);
  EXPECT_EQ(result.error().code, ErrorCode::InvalidInput);
  EXPECT_EQ(result.error().message, "scan 0: point 17 is not finite");
}

TEST(Acceptance, AcceptedAtSpellsTheLoopsStrings) {
  EXPECT_STREQ(to_string(AcceptedAt::None), "");
  EXPECT_STREQ(to_string(AcceptedAt::LeastSquares), "least squares");
  EXPECT_STREQ(to_string(AcceptedAt::Minimax), "minimax");
  EXPECT_STREQ(to_string(AcceptedAt::Between), "between");
}

}  // namespace
}  // namespace hullform::cycle
