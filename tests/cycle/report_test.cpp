// What one iteration leaves behind (hullform/cycle_report/iteration.hpp), on steps of the
// sample plate from synthetic scans: the row carries the step's figures, the table prints the
// text `hullform-sim form` has always printed, and the iteration's folder holds every file,
// each reading back as what was written, whole or not at all.

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "hullform/cycle/plate.hpp"
#include "hullform/cycle/step.hpp"
#include "hullform/cycle_report/iteration.hpp"
#include "hullform/geometry/sampling.hpp"
#include "hullform/io/job_file.hpp"
#include "hullform/io/mapping_file.hpp"
#include "hullform/io/point_file.hpp"
#include "hullform/io/surface_file.hpp"
#include "two_steps.hpp"

namespace hullform::cycle_report {
namespace {

namespace fs = std::filesystem;
using cycle::test::hidden_in;
using cycle::test::text_of;
using geometry::Vec3;

// One plate and two steps for the suite: the flat plate as delivered (a job is planned) and a
// scan of the design itself (within tolerance, no job).
class IterationReport : public cycle::test::TwoStepsTest {
 protected:
  static IterationRow flat_row() { return row_of(plate(), flat(), flat_scan().size(), 10.0); }
  static ArtifactNames names() { return {"plate.yaml", "sample scan 0", 10.0}; }
};

TEST_F(IterationReport, TheRowCarriesTheStepsFiguresJobAndModel) {
  ASSERT_TRUE(flat().plan);
  const IterationRow row = flat_row();
  const cycle::Acceptance& acceptance = flat().comparison.acceptance;
  EXPECT_EQ(row.iteration, 0);
  EXPECT_EQ(row.max_mm, acceptance.least_squares.max_mm);
  EXPECT_EQ(row.rms_mm, acceptance.least_squares.rms_mm);
  EXPECT_EQ(row.scan_points, static_cast<double>(flat_scan().size()));
  EXPECT_EQ(row.outliers,
            static_cast<double>(flat_scan().size() - acceptance.least_squares.points));
  EXPECT_FALSE(row.within_tolerance);
  EXPECT_EQ(row.passes, static_cast<int>(flat().plan->job.passes.size()));
  EXPECT_DOUBLE_EQ(row.heating_min, flat().plan->job.heating_time_s() / 60.0);
  EXPECT_EQ(row.turn_over, flat().plan->job.turn_over_after);
  EXPECT_EQ(row.model_angle_coefficient, flat().model.angle_coefficient);
  EXPECT_EQ(row.note, cycle::step_note(flat()));
  EXPECT_GT(row.dual_iterations, 0);
  EXPECT_GT(row.max_mm, 20.0) << "a flat plate is far from the bowl";
  EXPECT_GT(row.over_tolerance_near_edge, 0.0) << "a flat plate is off most at its edges";
  EXPECT_LE(row.over_tolerance_near_edge, 1.0);
  EXPECT_EQ(row.scan_min, 0.0) << "only the scanner knows its time";

  const IterationRow within = row_of(plate(), done(), design_scan().size(), 10.0);
  EXPECT_TRUE(within.within_tolerance);
  EXPECT_EQ(within.accepted_at, "least squares");
  EXPECT_EQ(within.passes, 0);
  EXPECT_EQ(within.over_tolerance_near_edge, 0.0) << "no point is over the tolerance";
}

TEST(IterationTable, TheHeaderAndRowsAreTheTextHullformSimFormPrints) {
  EXPECT_EQ(table_header(),
            "iter    rms_mm    max_mm  passes heat_min   turn compute_s   C_theta       C_T  note");
  IterationRow row;
  row.iteration = 2;
  row.rms_mm = 2.9512;
  row.max_mm = 12.4913;
  row.passes = 26;
  row.heating_min = 8.1371;
  row.turn_over = true;
  row.compute_s = 2.2412;
  row.model_angle_coefficient = 0.30941;
  row.model_shrink_coefficient = 0.3;
  row.note = "minimax placement: max 7.77 mm, RMS 4.39 mm; ";
  EXPECT_EQ(table_row(row),
            "   2      2.95     12.49      26      8.1    yes      2.24    0.3094    0.3000  "
            "minimax placement: max 7.77 mm, RMS 4.39 mm; ");
  row.iteration = 3;
  row.rms_mm = 1.4213;
  row.max_mm = 7.6712;
  row.passes = 0;
  row.heating_min = 0;
  row.turn_over = false;
  row.compute_s = 0.0812;
  row.note = "within tolerance";
  EXPECT_EQ(table_row(row),
            "   3      1.42      7.67       0      0.0      -      0.08    0.3094    0.3000  "
            "within tolerance");
}

TEST(IterationTable, TheRowsJsonHasTheKeysOfHullformSimFormJson) {
  IterationRow row;
  row.iteration = 4;
  row.max_mm = 9.5;
  row.accepted_at = "minimax";
  const nlohmann::ordered_json j = row_json(row);
  std::vector<std::string> keys;
  for (const auto& item : j.items()) keys.push_back(item.key());
  const std::vector<std::string> expected{"iteration",
                                          "max_mm",
                                          "rms_mm",
                                          "minimax_max_mm",
                                          "minimax_rms_mm",
                                          "within_tolerance",
                                          "accepted_max_mm",
                                          "accepted_rms_mm",
                                          "accepted_at",
                                          "scan_min",
                                          "passes",
                                          "heating_min",
                                          "turn_over",
                                          "compute_s",
                                          "compare_s",
                                          "fit_s",
                                          "map_s",
                                          "plan_s",
                                          "dual_iterations",
                                          "model_angle_coefficient",
                                          "model_shrink_coefficient"};
  EXPECT_EQ(keys, expected);
  EXPECT_EQ(j["iteration"], 4);
  EXPECT_EQ(j["max_mm"], 9.5);
  EXPECT_EQ(j["accepted_at"], "minimax");
  EXPECT_EQ(j.dump().find("NaN"), std::string::npos);
  EXPECT_TRUE(nlohmann::json::parse(j.dump())["minimax_max_mm"].is_null())
      << "a placement not tried is null";
}

TEST_F(IterationReport, EveryFileOfAPlannedIterationReadsBackAsWritten) {
  const IterationRow row = flat_row();
  const auto written =
      write_iteration_artifacts(dir_ / "cycles" / "7", plate(), flat(), flat_scan(), row, names());
  ASSERT_TRUE(written) << written.error().message;
  EXPECT_EQ(*written, dir_ / "cycles" / "7" / "iteration-0");

  const auto scan = io::read_points(*written / "scan.ply");
  ASSERT_TRUE(scan) << scan.error().message;
  EXPECT_EQ(*scan, flat_scan()) << "the scan as measured, cell frame, every double exact";

  const auto rd = io::read_surface(*written / "rd.yaml");
  ASSERT_TRUE(rd) << rd.error().message;
  const geometry::BSplineSurface& measured = flat().comparison.measured.surface;
  const geometry::ParamDomain d = measured.domain();
  for (int i = 0; i <= 6; ++i) {
    for (int j = 0; j <= 6; ++j) {
      const double u = d.u_min + (d.u_max - d.u_min) * i / 6.0;
      const double v = d.v_min + (d.v_max - d.v_min) * j / 6.0;
      EXPECT_LT((rd->surface.point(u, v) - measured.point(u, v)).norm(), 1e-9)
          << "RD at (" << u << ", " << v << ")";
    }
  }

  const auto job = io::read_job_file(*written / "job.json");
  ASSERT_TRUE(job) << job.error().message;
  EXPECT_EQ(io::job_to_json(*job), io::job_to_json(flat().plan->job));

  const auto grid = io::read_mapping_csv(*written / "map.csv");
  ASSERT_TRUE(grid) << grid.error().message;
  EXPECT_EQ(grid->rows, flat().mapping->grid.rows);
  EXPECT_EQ(grid->nodes.size(), flat().mapping->grid.nodes.size());

  const auto row_file = nlohmann::json::parse(text_of(*written / "row.json"));
  EXPECT_EQ(row_file.dump(), nlohmann::json::parse(row_json(row).dump()).dump());

  EXPECT_NE(text_of(*written / "index.html").find("sample scan 0"), std::string::npos);
  const auto summary = nlohmann::json::parse(text_of(*written / "summary.json"));
  EXPECT_EQ(summary["iteration"], 0);
  EXPECT_EQ(summary["max_mm"].get<double>(), row.max_mm);
  EXPECT_TRUE(hidden_in(dir_ / "cycles" / "7").empty()) << "no temporary folder stays";
}

TEST_F(IterationReport, AnIterationWithinToleranceHasNoMapOrJob) {
  const IterationRow row = row_of(plate(), done(), design_scan().size(), 10.0);
  const auto written =
      write_iteration_artifacts(dir_, plate(), done(), design_scan(), row, names());
  ASSERT_TRUE(written) << written.error().message;
  EXPECT_EQ(written->filename(), "iteration-1");
  for (const char* file : {"scan.ply", "rd.yaml", "index.html", "summary.json", "row.json"})
    EXPECT_TRUE(fs::exists(*written / file)) << file;
  EXPECT_FALSE(fs::exists(*written / "map.csv"));
  EXPECT_FALSE(fs::exists(*written / "job.json"));
}

TEST_F(IterationReport, ARewrittenIterationReplacesTheOldFolderWhole) {
  const fs::path old = dir_ / "iteration-0";
  fs::create_directories(old);
  std::ofstream(old / "stale.txt") << "from an earlier scan\n";
  std::ofstream(old / "scan.ply") << "not a scan\n";
  const auto written =
      write_iteration_artifacts(dir_, plate(), flat(), flat_scan(), flat_row(), names());
  ASSERT_TRUE(written) << written.error().message;
  EXPECT_FALSE(fs::exists(old / "stale.txt")) << "nothing of the old folder stays";
  const auto scan = io::read_points(old / "scan.ply");
  ASSERT_TRUE(scan) << scan.error().message;
  EXPECT_EQ(*scan, flat_scan());
  EXPECT_TRUE(hidden_in(dir_).empty()) << "the old folder went with the temporary name";
}

TEST_F(IterationReport, AFolderThatCannotBeMadeIsAnIoErrorNamingIt) {
  std::ofstream(dir_ / "a-file") << "x\n";
  const auto written = write_iteration_artifacts(dir_ / "a-file" / "cycles", plate(), flat(),
                                                 flat_scan(), flat_row(), names());
  ASSERT_FALSE(written);
  EXPECT_EQ(written.error().code, ErrorCode::IoError);
  EXPECT_NE(written.error().message.find((dir_ / "a-file" / "cycles").string()), std::string::npos)
      << written.error().message;
  if (::geteuid() != 0) {  // root writes through a folder's permissions
    const fs::path locked = dir_ / "locked";
    fs::create_directories(locked);
    fs::permissions(locked, fs::perms::owner_read | fs::perms::owner_exec);
    const auto refused =
        write_iteration_artifacts(locked, plate(), flat(), flat_scan(), flat_row(), names());
    fs::permissions(locked, fs::perms::owner_all);
    ASSERT_FALSE(refused);
    EXPECT_EQ(refused.error().code, ErrorCode::IoError);
    EXPECT_NE(refused.error().message.find(locked.string()), std::string::npos);
    EXPECT_TRUE(fs::is_empty(locked));
  }
}

// A write that fails part way (here: a file-size limit, as a full disk would) leaves neither a
// temporary folder nor a changed iteration-K: the old folder stays as it was.
TEST_F(IterationReport, AWriteThatFailsPartWayLeavesNothingAndKeepsTheOldFolder) {
  const fs::path old = dir_ / "iteration-0";
  fs::create_directories(old);
  std::ofstream(old / "stale.txt") << "from an earlier scan\n";
  rlimit saved{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  rlimit small = saved;
  small.rlim_cur = 4096;  // the scan alone is 36 kB
  const auto previous = std::signal(SIGXFSZ, SIG_IGN);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  const auto written =
      write_iteration_artifacts(dir_, plate(), flat(), flat_scan(), flat_row(), names());
  ::setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, previous);
  ASSERT_FALSE(written);
  EXPECT_EQ(written.error().code, ErrorCode::IoError);
  EXPECT_NE(written.error().message.find(old.string()), std::string::npos)
      << written.error().message;
  EXPECT_TRUE(hidden_in(dir_).empty()) << "the temporary folder is removed";
  EXPECT_TRUE(fs::exists(old / "stale.txt")) << "the old folder is kept whole";
  EXPECT_FALSE(fs::exists(old / "scan.ply"));
}

}  // namespace
}  // namespace hullform::cycle_report
