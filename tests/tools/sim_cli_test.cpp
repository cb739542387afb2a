// End-to-end tests of `hullform-sim form`: scenario errors name file:line:col and the key, one
// short loop runs the whole chain (plant, scan, compare, map, plan, heat) on the sample plate and
// leaves every iteration's files, a plant the jobs cannot better stops for no progress, and
// every shipped scenario reaches tolerance within five heatings, its RMS falling from the
// second scan on.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "hullform/testing/process.hpp"

namespace {

namespace fs = std::filesystem;

using SimRun = hullform::testing::CommandRun;

class SimCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hullform_sim_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string write(const std::string& name, const std::string& text) const {
    const fs::path file = dir_ / name;
    std::ofstream(file) << text;
    return file.string();
  }
  SimRun run(const std::string& args) const {
    return hullform::testing::run_command(HULLFORM_SIM, args, dir_);
  }
  const std::string plate_ = std::string(HULLFORM_DATA_DIR) + "/samples/plate.yaml";
  fs::path dir_;
};

TEST_F(SimCli, ScenarioErrorsNameTheFileLineAndKey) {
  const std::string misspelt =
      write("a.yaml", "design: " + plate_ + "\nplant:\n  angle_gian: 1.2\n");
  SimRun r = run("form " + misspelt);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("a.yaml:3:3: unknown key 'angle_gian' in plant"), std::string::npos)
      << r.err;

  const std::string out_of_range = write("b.yaml", "design: " + plate_ + "\nthickness_mm: 500\n");
  r = run("form " + out_of_range);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("b.yaml:2:15: thickness_mm: 500 is outside"), std::string::npos) << r.err;

  const std::string not_a_number =
      write("c.yaml", "design: " + plate_ + "\nscanner: {noise_mm: loud}\n");
  r = run("form " + not_a_number);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("noise_mm: expected a number, found 'loud'"), std::string::npos) << r.err;

  const std::string no_design = write("d.yaml", "thickness_mm: 20\n");
  r = run("form " + no_design);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("'design'"), std::string::npos) << r.err;

  // An empty design (here an unterminated quote YAML reads as "") is no design either, not the
  // scenario's own folder.
  const std::string empty_design = write("i.yaml", "design: '");
  r = run("form " + empty_design);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("i.yaml:1:9: 'design' (a surface file) is required"), std::string::npos)
      << r.err;

  // A wrong type is an error with its place, not an exception that ends the program.
  const std::string list_name = write("f.yaml", "design: " + plate_ + "\nname: [a]\n");
  r = run("form " + list_name);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("f.yaml:2:7: name: expected a string, found a list"), std::string::npos)
      << r.err;

  const std::string two_documents = write("g.yaml", "design: " + plate_ + "\n---\nseed: 2\n");
  r = run("form " + two_documents);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("g.yaml:2:1: expected one YAML document"), std::string::npos) << r.err;

  const std::string map_key = write("h.yaml", "design: " + plate_ + "\n{a: 1}: 2\n");
  r = run("form " + map_key);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("h.yaml:2:1: expected a key name, found a mapping"), std::string::npos)
      << r.err;

  const std::string missing_design = write("e.yaml", "design: nowhere.yaml\n");
  r = run("form " + missing_design);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("nowhere.yaml"), std::string::npos) << r.err;
}

TEST_F(SimCli, TwoIterationsRunTheWholeChainAndHeatThePlateTowardsTheDesign) {
  const std::string scenario =
      write("s.yaml", "design: " + plate_ +
                          "\nthickness_mm: 29\nplant: {angle_gain: 1.2, shrink_gain: 0.85, "
                          "scatter: 0.05, mesh_edge_mm: 30}\nscanner: {spacing_mm: 20}\n"
                          "nodes: [16, 16]\nseed: 4\n");
  const SimRun r =
      run("form " + scenario + " --iterations 2 --json --report " + (dir_ / "report").string());
  ASSERT_TRUE(r.status == 0 || r.status == 3) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_GE(j["iterations"].size(), 2u);
  const auto& first = j["iterations"][0];
  const auto& last = j["iterations"][j["iterations"].size() - 1];
  EXPECT_GT(first["passes"].get<int>() + (first["turn_over"].get<bool>() ? 1 : 0), 0)
      << "a flat plate needs work";
  EXPECT_GT(first["rms_mm"].get<double>(), 5.0) << "the developed plate is far from the design";
  EXPECT_LT(last["rms_mm"].get<double>(), 0.8 * first["rms_mm"].get<double>())
      << "the jobs bring it closer";
  EXPECT_EQ(j["within_tolerance"].get<bool>(), r.status == 0);
  EXPECT_TRUE(fs::exists(dir_ / "report" / "iteration-0" / "index.html"));
  EXPECT_TRUE(fs::exists(dir_ / "report" / "iteration-0" / "map.csv"));
  for (const char* file : {"scan.ply", "rd.yaml", "job.json", "row.json"})
    EXPECT_TRUE(fs::exists(dir_ / "report" / "iteration-0" / file)) << file;
  std::ifstream summary_file(dir_ / "report" / "summary.json");
  const auto summary = nlohmann::json::parse(summary_file);
  EXPECT_EQ(summary["stop_reason"], j["stop_reason"]);
  EXPECT_EQ(j["stop_reason"], r.status == 0 ? "within tolerance" : "iteration budget spent");
}

// A plant that bends ten times what the planner expects: each job overshoots, calibration
// refuses a ratio that far off, and the loop stops on the no-progress rule (two scans in a
// row no better than the best before them) instead of heating out its budget.
TEST_F(SimCli, APlantTheJobsCannotBetterStopsForNoProgressBeforeTheBudget) {
  const std::string scenario =
      write("s.yaml", "design: " + plate_ +
                          "\nthickness_mm: 29\nplant: {angle_gain: 10, scatter: 0, "
                          "mesh_edge_mm: 30}\nscanner: {spacing_mm: 20}\nnodes: [16, 16]\n"
                          "seed: 4\n");
  // One run for both: the table on stdout, the JSON summary in the report.
  const SimRun r = run("form " + scenario + " --iterations 5 --report " + (dir_ / "r").string());
  ASSERT_EQ(r.status, 3) << r.out << r.err;
  EXPECT_NE(r.out.find("# NOT within tolerance after 3 scans, stopped: no progress for two "
                       "iterations;"),
            std::string::npos)
      << r.out;
  std::ifstream summary(dir_ / "r" / "summary.json");
  const auto j = nlohmann::json::parse(summary);
  EXPECT_EQ(j["stop_reason"], "no progress for two iterations");
  EXPECT_FALSE(j["within_tolerance"].get<bool>());
  const auto& rows = j["iterations"];
  ASSERT_EQ(rows.size(), 3u) << "the first scan and two without progress";
  const double best_rms_mm = rows[0]["rms_mm"].get<double>();
  const double best_max_mm = rows[0]["max_mm"].get<double>();
  for (std::size_t k = 1; k < rows.size(); ++k) {
    EXPECT_GT(rows[k]["rms_mm"].get<double>(), 0.98 * best_rms_mm) << "scan " << k;
    EXPECT_GT(rows[k]["max_mm"].get<double>(), 0.98 * best_max_mm) << "scan " << k;
  }
  EXPECT_GT(rows[2]["passes"].get<int>(), 0) << "a job was planned but not run";
}

// The closed loop on each shipped scenario (plant constants 10-30 % off the planner's, scattered
// per pass, scanner sigma 0.5 mm): within 10 mm max and 3 mm RMS after at most five heating
// jobs, and the RMS never rising from the second iteration on (a job asking only for a
// turn-over changes it by the scan's noise alone, hence the 0.1 mm).
class ShippedScenario : public SimCli, public ::testing::WithParamInterface<const char*> {};

TEST_P(ShippedScenario, ReachesToleranceWithinFiveHeatingsWithFallingRms) {
  const std::string scenario =
      std::string(HULLFORM_DATA_DIR) + "/../scenarios/" + GetParam() + ".yaml";
  const SimRun r = run("form " + scenario + " --json");
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["within_tolerance"].get<bool>());
  EXPECT_EQ(j["stop_reason"], "within tolerance");
  const auto& rows = j["iterations"];
  ASSERT_LE(rows.size(), 6u) << "at most five heating jobs before the accepting scan";
  const auto& last = rows[rows.size() - 1];
  EXPECT_TRUE(last["within_tolerance"].get<bool>());
  // At the least-squares placement, or one that trades some of its RMS for the largest deviation.
  EXPECT_LE(last["accepted_max_mm"].get<double>(), 10.0) << last.dump();
  EXPECT_LE(last["accepted_rms_mm"].get<double>(), 3.0) << last.dump();
  if (last["accepted_at"] == "least squares") {
    EXPECT_EQ(last["accepted_max_mm"], last["max_mm"]);
  } else {
    EXPECT_GT(last["max_mm"].get<double>(), 10.0)
        << "the minimax placement is tried only when least squares is out";
  }
  for (std::size_t k = 0; k + 1 < rows.size(); ++k) {
    EXPECT_FALSE(rows[k]["within_tolerance"].get<bool>())
        << "scan " << k << " was within: no job after it";
  }
  for (std::size_t k = 2; k < rows.size(); ++k) {
    EXPECT_LE(rows[k]["rms_mm"].get<double>(), rows[k - 1]["rms_mm"].get<double>() + 0.1)
        << "scan " << k;
  }
  EXPECT_GT(rows[0]["max_mm"].get<double>(), 30.0)
      << "the flat plate as delivered is far from its design";
}

INSTANTIATE_TEST_SUITE_P(Scenarios, ShippedScenario,
                         ::testing::Values("sample-plate", "saddle", "pillow", "twisted",
                                           "series60-stern"),
                         [](const ::testing::TestParamInfo<const char*>& param_info) {
                           std::string name = param_info.param;
                           for (char& c : name)
                             if (c == '-') c = '_';
                           return name;
                         });

}  // namespace
