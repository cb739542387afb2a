#pragma once
/// \file
/// The report tests' plate and its two steps, computed once for the test binary (each step is
/// a compare, a fit and a plan: the suites of the iteration folder and of the morning report
/// share them): the sample plate flat as delivered (a job is planned), and a scan of the design
/// itself one job later (within tolerance, no job). Both scans lie rotated and shifted on the
/// bed, as the cell's scanner gives them. Also the small file helpers both suites use.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "hullform/cycle/plate.hpp"
#include "hullform/cycle/step.hpp"
#include "hullform/geometry/sampling.hpp"
#include "sample_plate.hpp"

namespace hullform::cycle::test {

struct TwoSteps {
  PreparedPlate plate;
  std::vector<geometry::Vec3> flat_scan;
  StepResult flat;
  std::vector<geometry::Vec3> design_scan;
  StepResult done;
};

inline Eigen::Isometry3d on_the_bed() {
  Eigen::Isometry3d cell_from_plate = Eigen::Isometry3d::Identity();
  cell_from_plate.linear() =
      Eigen::AngleAxisd(0.43633231299858238, geometry::Vec3::UnitZ()).toRotationMatrix();
  cell_from_plate.translation() = geometry::Vec3(800.0, -300.0, 120.0);
  return cell_from_plate;
}

inline std::vector<geometry::Vec3> scan_of(const geometry::BSplineSurface& surface,
                                           std::uint64_t seed) {
  geometry::SampleOptions o;
  o.count = 1500;
  o.noise_sigma_mm = 0.3;
  o.seed = seed;
  std::vector<geometry::Vec3> points;
  for (const auto& s : geometry::sample_surface(surface, o, on_the_bed()))
    points.push_back(s.point);
  return points;
}

inline TwoSteps make_two_steps() {
  PlateOptions o;
  o.thickness_mm = 29.0;
  o.node_rows = o.node_cols = 12;
  auto prepared = prepare_plate(sample_plate(), o);
  if (!prepared) throw std::runtime_error("preparing the plate: " + prepared.error().message);
  CycleOptions options;
  options.scanner_noise_mm = 0.3;
  options.plate_id = "sample";
  options.threads = 1;
  auto flat_scan = scan_of(prepared->development().developed_surface, 5);
  auto flat = step(*prepared, {}, flat_scan, options);
  if (!flat) throw std::runtime_error("the flat plate's step: " + flat.error().message);
  auto design_scan = scan_of(prepared->design(), 3);
  CycleState second;  // the design's face up, as delivered, one job later
  second.iteration = 1;
  auto done = step(*prepared, second, design_scan, options);
  if (!done) throw std::runtime_error("the design's step: " + done.error().message);
  return {std::move(*prepared), std::move(flat_scan), std::move(*flat), std::move(design_scan),
          std::move(*done)};
}

inline const TwoSteps& two_steps() {
  static const TwoSteps steps = make_two_steps();
  return steps;
}

inline std::string text_of(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

// Hidden entries of `dir`: the temporary folders a write leaves if it does not clean up.
inline std::vector<std::string> hidden_in(const std::filesystem::path& dir) {
  std::vector<std::string> out;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (!name.empty() && name[0] == '.') out.push_back(name);
  }
  return out;
}

// A suite over the two steps, each test in a fresh folder of its own (removed after it).
class TwoStepsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { (void)two_steps(); }
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("hullform_cycle_report_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->test_suite_name() + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  static const PreparedPlate& plate() { return two_steps().plate; }
  static const StepResult& flat() { return two_steps().flat; }
  static const StepResult& done() { return two_steps().done; }
  static const std::vector<geometry::Vec3>& flat_scan() { return two_steps().flat_scan; }
  static const std::vector<geometry::Vec3>& design_scan() { return two_steps().design_scan; }

  std::filesystem::path dir_;
};

}  // namespace hullform::cycle::test
