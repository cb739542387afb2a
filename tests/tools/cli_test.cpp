// End-to-end tests of the `hullform` command line: the binary is run as a user runs it.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "hullform/geometry/footpoint.hpp"
#include "hullform/io/job_file.hpp"
#include "hullform/io/point_file.hpp"
#include "hullform/io/surface_file.hpp"
#include "hullform/testing/process.hpp"

namespace {

namespace fs = std::filesystem;
using hullform::geometry::Vec3;

using CliRun = hullform::testing::CommandRun;

// Runs `hullform ARGS` with stdout and stderr captured.
CliRun run_cli(const std::string& args) {
  const fs::path dir = fs::temp_directory_path() / ("hullform_cli_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return hullform::testing::run_command(HULLFORM_CLI, args, dir);
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hullform_cli_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  [[nodiscard]] std::string path(const std::string& name) const { return (dir_ / name).string(); }

  const std::string plate_ = std::string(HULLFORM_DATA_DIR) + "/samples/plate.yaml";
  const std::string hull_ = std::string(HULLFORM_HULL_DATA_DIR) + "/ship_part4.igs";
  fs::path dir_;
};

std::string slurp(const std::string& file) {
  std::stringstream in;
  in << std::ifstream(file).rdbuf();
  return in.str();
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

std::vector<std::string> fields(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream in(line);
  for (std::string field; std::getline(in, field, ',');) out.push_back(field);
  return out;
}

TEST_F(Cli, ProjectWritesOneExactRowPerPointInInputOrder) {
  auto plate = hullform::io::read_surface(plate_);
  ASSERT_TRUE(plate) << plate.error().message;
  const auto& s = plate->surface;
  // Points at known offsets along the normal at known parameters, one beyond an edge.
  const std::array<std::array<double, 3>, 4> cases = {
      {{0.25, 0.5, 3.0}, {0.75, 0.1, -7.5}, {0.5, 0.5, 0.0}, {0.9, 0.8, 42.0}}};
  std::vector<Vec3> points;
  for (const auto& c : cases) points.push_back(s.point(c[0], c[1]) + c[2] * s.normal(c[0], c[1]));
  points.push_back(s.point(1.0, 0.5) + 50.0 * s.derivatives(1.0, 0.5).du.normalized());
  ASSERT_TRUE(hullform::io::write_points_xyz(points, path("points.xyz")));

  const CliRun run = run_cli("project " + plate_ + " " + path("points.xyz"));
  ASSERT_EQ(run.status, 0) << run.err;
  const auto rows = lines(run.out);
  ASSERT_EQ(rows.size(), points.size() + 1);
  EXPECT_EQ(rows[0], "u,v,x,y,z,distance_mm,signed_mm,region");
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto f = fields(rows[i + 1]);
    ASSERT_EQ(f.size(), 8U) << rows[i + 1];
    EXPECT_NEAR(std::stod(f[0]), cases[i][0], 1e-9);
    EXPECT_NEAR(std::stod(f[1]), cases[i][1], 1e-9);
    EXPECT_NEAR(std::stod(f[5]), std::abs(cases[i][2]), 1e-9);
    EXPECT_NEAR(std::stod(f[6]), cases[i][2], 1e-9);
    EXPECT_EQ(f[7], "interior");
  }
  const auto beyond = fields(rows.back());
  EXPECT_DOUBLE_EQ(std::stod(beyond[0]), 1.0);
  EXPECT_NEAR(std::stod(beyond[5]), 50.0, 1e-9);
  EXPECT_EQ(beyond[7], "edge");
}

TEST_F(Cli, SampleThenProjectSummaryRecoversNoiseFreeScan) {
  const CliRun sample =
      run_cli("sample " + plate_ + " --count 2000 --seed 5 --out " + path("s.ply"));
  ASSERT_EQ(sample.status, 0) << sample.err;
  const CliRun summary = run_cli("project " + plate_ + " " + path("s.ply") + " --summary");
  ASSERT_EQ(summary.status, 0) << summary.err;
  const auto j = nlohmann::json::parse(summary.out);
  EXPECT_EQ(j["count"], 2000);
  EXPECT_LT(j["max_mm"].get<double>(), 1e-9);
  for (const char* key : {"rms_mm", "mean_signed_mm", "p50_mm", "p95_mm", "p99_mm"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
}

TEST_F(Cli, SampleNoiseShowsInSummaryStatistics) {
  const CliRun sample =
      run_cli("sample " + plate_ + " --count 5000 --noise-mm 0.5 --seed 9 --out " + path("s.xyz"));
  ASSERT_EQ(sample.status, 0) << sample.err;
  const CliRun summary = run_cli("project " + plate_ + " " + path("s.xyz") + " --summary");
  ASSERT_EQ(summary.status, 0) << summary.err;
  const auto j = nlohmann::json::parse(summary.out);
  // 5000 draws of N(0, 0.5): the RMS lies within a few percent of sigma.
  EXPECT_NEAR(j["rms_mm"].get<double>(), 0.5, 0.03);
  EXPECT_NEAR(j["mean_signed_mm"].get<double>(), 0.0, 0.03);
}

TEST_F(Cli, SamplePrintsTheTransformItApplied) {
  const CliRun sample = run_cli("sample " + plate_ +
                                " --count 500 --seed 2 --rotate-deg 10,-20,135 "
                                "--translate-mm 5000,2000,300 --out " +
                                path("moved.ply"));
  ASSERT_EQ(sample.status, 0) << sample.err;
  const auto j = nlohmann::json::parse(sample.out);
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = j["scan_from_design"][r][c].get<double>();
  Eigen::Isometry3d scan_from_design(m);
  auto points = hullform::io::read_points(path("moved.ply"));
  ASSERT_TRUE(points) << points.error().message;
  auto plate = hullform::io::read_surface(plate_);
  ASSERT_TRUE(plate);
  const hullform::geometry::FootpointSolver solver(plate->surface);
  double worst = 0;
  for (const Vec3& p : *points) {
    worst = std::max(worst, solver.project(scan_from_design.inverse() * p).distance_mm);
  }
  EXPECT_LT(worst, 1e-8) << "points moved back by the printed transform lie on the design";
  EXPECT_NEAR(m(0, 3), 5000, 1e-12);
  EXPECT_NEAR((m.topLeftCorner<3, 3>().determinant()), 1.0, 1e-12);
}

TEST_F(Cli, GridSampleGivesProfiles) {
  const CliRun sample =
      run_cli("sample " + plate_ + " --count 400 --grid --out " + path("grid.xyz"));
  ASSERT_EQ(sample.status, 0) << sample.err;
  auto points = hullform::io::read_points(path("grid.xyz"));
  ASSERT_TRUE(points);
  EXPECT_NEAR(static_cast<double>(points->size()), 400.0, 40.0);
  // The first profile starts at the design's corner (u, v) = (0, 0).
  auto plate = hullform::io::read_surface(plate_);
  EXPECT_LT(((*points)[0] - plate->surface.point(0, 0)).norm(), 1e-9);
}

TEST_F(Cli, ExtractCutsAnExactSubPatchInMillimetres) {
  const CliRun run = run_cli("extract " + hull_ + " --surface 2 --u 0.2,0.6 --v 0.3,0.7 --out " +
                             path("plate.yaml"));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("surface 2"), std::string::npos) << run.err;
  auto hull = hullform::io::read_surface(hull_, 2);
  auto plate = hullform::io::read_surface(path("plate.yaml"));
  ASSERT_TRUE(hull) << hull.error().message;
  ASSERT_TRUE(plate) << plate.error().message;
  const auto hd = hull->surface.domain();
  const auto pd = plate->surface.domain();
  double worst = 0;
  for (int i = 0; i <= 10; ++i) {
    for (int j = 0; j <= 10; ++j) {
      const double a = i / 10.0;
      const double b = j / 10.0;
      const double hu = hd.u_min + (0.2 + 0.4 * a) * (hd.u_max - hd.u_min);
      const double hv = hd.v_min + (0.3 + 0.4 * b) * (hd.v_max - hd.v_min);
      const double pu = pd.u_min + a * (pd.u_max - pd.u_min);
      const double pv = pd.v_min + b * (pd.v_max - pd.v_min);
      worst = std::max(worst, (hull->surface.point(hu, hv) - plate->surface.point(pu, pv)).norm());
    }
  }
  EXPECT_LT(worst, 1e-6) << "mm, on a hull tens of metres long";
  // The hull file is in metres: the plate is metres across, in millimetres.
  EXPECT_GT(plate->surface.control_box().size().maxCoeff(), 100.0);
}

TEST_F(Cli, InfoJsonReportsTheSamplePlate) {
  const CliRun run = run_cli("info " + plate_ + " --json");
  ASSERT_EQ(run.status, 0) << run.err;
  const auto j = nlohmann::json::parse(run.out);
  EXPECT_EQ(j["degree"][0], 3);
  EXPECT_EQ(j["control_net"][0], 6);
  EXPECT_NEAR((j["bounding_box_mm"]["size"][0].get<double>()), 949.0, 1e-6);
  EXPECT_NEAR((j["bounding_box_mm"]["size"][1].get<double>()), 799.0, 1e-6);
  // Doubly curved with both signs of Gaussian curvature (a bowl and a saddle part).
  EXPECT_LT(j["gaussian_curvature_per_mm2"][0].get<double>(), 0.0);
  EXPECT_GT(j["gaussian_curvature_per_mm2"][1].get<double>(), 0.0);
  EXPECT_GT(j["area_mm2"].get<double>(), 949.0 * 799.0);
}

TEST_F(Cli, MissingFileIsAClearErrorNamingIt) {
  const CliRun run = run_cli("project " + plate_ + " " + path("nope.xyz"));
  EXPECT_EQ(run.status, 1);
  EXPECT_NE(run.err.find("nope.xyz"), std::string::npos) << run.err;
  EXPECT_TRUE(run.out.empty());
}

TEST_F(Cli, SurfaceIndexOutOfRangeSaysHowManyThereAre) {
  const CliRun run = run_cli("info " + hull_ + " --surface 99");
  EXPECT_EQ(run.status, 1);
  EXPECT_NE(run.err.find("6"), std::string::npos) << run.err;
}

TEST_F(Cli, BadWindowIsAUsageError) {
  const CliRun run = run_cli("extract " + hull_ + " --u 0.6,0.2 --v 0,1 --out " + path("p.yaml"));
  EXPECT_EQ(run.status, 2);
  EXPECT_FALSE(fs::exists(path("p.yaml")));
}

TEST_F(Cli, UnknownCommandIsAUsageError) { EXPECT_EQ(run_cli("frobnicate").status, 2); }

}  // namespace

namespace {

TEST_F(Cli, SummaryWithOutWritesTheCsvAndPrintsTheStatistics) {
  const CliRun sample =
      run_cli("sample " + plate_ + " --count 300 --seed 4 --out " + path("s.xyz"));
  ASSERT_EQ(sample.status, 0) << sample.err;
  const CliRun run =
      run_cli("project " + plate_ + " " + path("s.xyz") + " --summary --out " + path("d.csv"));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_EQ(nlohmann::json::parse(run.out)["count"], 300);
  std::stringstream csv;
  csv << std::ifstream(path("d.csv")).rdbuf();
  EXPECT_EQ(lines(csv.str()).size(), 301U);
  EXPECT_FALSE(fs::exists(path("d.csv.partial")));
}

}  // namespace

namespace {

Eigen::Isometry3d matrix_from_json(const nlohmann::json& rows) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = rows[r][c].get<double>();
  return Eigen::Isometry3d(m);
}

TEST_F(Cli, CompareFindsThePlacementAndPrintsTheJsonContract) {
  const CliRun sample = run_cli("sample " + plate_ +
                                " --count 1433 --seed 8 --rotate-deg 180,4,-110 "
                                "--translate-mm 7000,1500,250 --out " +
                                path("scan.ply"));
  ASSERT_EQ(sample.status, 0) << sample.err;
  const Eigen::Isometry3d scan_from_design =
      matrix_from_json(nlohmann::json::parse(sample.out)["scan_from_design"]);
  const CliRun run = run_cli("compare " + plate_ + " " + path("scan.ply") + " --json");
  ASSERT_EQ(run.status, 0) << run.err;
  const auto j = nlohmann::json::parse(run.out);
  for (const char* key : {"design_from_scan", "rms_mm", "max_mm", "mean_abs_mm", "p95_mm",
                          "iterations", "converged", "within_tolerance", "method",
                          "inlier_fraction", "pose_sigma_mm", "pose_sigma_deg", "elapsed_ms"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  const Eigen::Isometry3d error = matrix_from_json(j["design_from_scan"]) * scan_from_design;
  EXPECT_LT((error.matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_TRUE(j["within_tolerance"].get<bool>());
  EXPECT_EQ(j["method"], "point-to-plane");
  EXPECT_LT(j["max_mm"].get<double>(), 1e-6);
}

TEST_F(Cli, CompareWritesTheReport) {
  ASSERT_EQ(
      run_cli("sample " + plate_ + " --count 800 --noise-mm 0.5 --seed 3 --out " + path("scan.xyz"))
          .status,
      0);
  const CliRun run = run_cli("compare " + plate_ + " " + path("scan.xyz") +
                             " --method minimax --tolerance-mm 2 --report " + path("report"));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("max deviation"), std::string::npos) << run.out;
  for (const char* file :
       {"index.html", "deviation.svg", "curvature.svg", "histogram.svg", "template_gaps.svg",
        "template_gaps.csv", "points.csv", "summary.json"}) {
    EXPECT_TRUE(fs::exists(dir_ / "report" / file)) << file;
  }
}

TEST_F(Cli, CompareRejectsTooFewPointsAndBadOptions) {
  std::ofstream(path("few.xyz")) << "0 0 0\n1 0 0\n0 1 0\n";
  const CliRun few = run_cli("compare " + plate_ + " " + path("few.xyz"));
  EXPECT_EQ(few.status, 1);
  EXPECT_NE(few.err.find("at least 6"), std::string::npos) << few.err;
  EXPECT_NE(few.err.find("few.xyz"), std::string::npos) << few.err;
  EXPECT_EQ(run_cli("compare " + plate_ + " " + path("few.xyz") + " --method magic").status, 2);
}

TEST_F(Cli, CompareTakesTheOperatorsHint) {
  ASSERT_EQ(run_cli("sample " + plate_ + " --count 600 --seed 5 --translate-mm 100,200,0 --out " +
                    path("scan.xyz"))
                .status,
            0);
  std::ofstream(path("hint.json"))
      << R"({"cell_from_design": [[1,0,0,95],[0,1,0,210],[0,0,1,3],[0,0,0,1]]})";
  const CliRun run =
      run_cli("compare " + plate_ + " " + path("scan.xyz") + " --json --hint " + path("hint.json"));
  ASSERT_EQ(run.status, 0) << run.err;
  const auto j = nlohmann::json::parse(run.out);
  EXPECT_NEAR(j["design_from_scan"][0][3].get<double>(), -100.0, 1e-6);
  std::ofstream(path("bad.json"))
      << R"({"cell_from_design": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]})";
  const CliRun bad =
      run_cli("compare " + plate_ + " " + path("scan.xyz") + " --hint " + path("bad.json"));
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.err.find("rigid"), std::string::npos) << bad.err;
}

}  // namespace

// === develop, fit, map: the mapping data for the planner

TEST_F(Cli, DevelopWritesAPlanarRbAndPrintsItsStrain) {
  const CliRun run = run_cli("develop " + plate_ + " --nodes 20x16 --out " + path("rb.yaml") +
                             " --map " + path("nodes.csv"));
  ASSERT_EQ(run.status, 0) << run.err;
  const auto j = nlohmann::json::parse(run.out);
  for (const char* key : {"max_strain", "mean_strain", "area_design_mm2", "area_developed_mm2"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_GT(j["max_strain"].get<double>(), 0.0);
  EXPECT_LT(j["max_strain"].get<double>(), 0.01) << "the sample plate is nearly developable";
  EXPECT_NEAR(j["area_developed_mm2"].get<double>() / j["area_design_mm2"].get<double>(), 1.0,
              0.005);
  const auto rb = hullform::io::read_surface(path("rb.yaml"));
  ASSERT_TRUE(rb) << rb.error().message;
  for (int i = 0; i < rb->surface.count_u(); ++i)
    for (int k = 0; k < rb->surface.count_v(); ++k)
      EXPECT_EQ(rb->surface.control_point(i, k).z(), 0.0);
  const auto rows = lines(slurp(path("nodes.csv")));
  ASSERT_EQ(rows.size(), 1u + 20u * 16u);
  EXPECT_EQ(rows.front(), "i,j,u,v,a_x,a_y,a_z,b_x,b_y,b_z,strain_major,strain_minor");
}

TEST_F(Cli, FitRecoversTheSurfaceOfAScanAndRejectsABadNet) {
  ASSERT_EQ(run_cli("sample " + plate_ + " --count 3000 --noise-mm 0.3 --seed 5 --out " +
                    path("scan.xyz"))
                .status,
            0);
  const CliRun run = run_cli("fit " + path("scan.xyz") + " --ctrl 6x6 --out " + path("rd.yaml"));
  ASSERT_EQ(run.status, 0) << run.err;
  const auto j = nlohmann::json::parse(run.out);
  EXPECT_NEAR(j["rms_mm"].get<double>(), 0.3, 0.03) << "residual at the noise";
  EXPECT_GE(j["iterations"].get<int>(), 1);
  EXPECT_TRUE(fs::exists(path("rd.yaml")));
  const CliRun bad = run_cli("fit " + path("scan.xyz") + " --ctrl 6 --out " + path("x.yaml"));
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("NxM"), std::string::npos) << bad.err;
  const CliRun missing =
      run_cli("fit " + path("nothing.xyz") + " --ctrl 6x6 --out " + path("x.yaml"));
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.err.find("nothing.xyz"), std::string::npos) << missing.err;
}

TEST_F(Cli, MapPutsEveryNodeOnItsLineWithRaAboveRb) {
  ASSERT_EQ(run_cli("develop " + plate_ + " --out " + path("rb.yaml")).status, 0);
  ASSERT_EQ(run_cli("sample " + plate_ +
                    " --count 6000 --seed 9 --rotate-deg 180,0,75 "
                    "--translate-mm 5000,2000,100 --out " +
                    path("scan.ply"))
                .status,
            0);
  const CliRun run =
      run_cli("map --design " + plate_ + " --developed " + path("rb.yaml") + " --scan " +
              path("scan.ply") + " --nodes 12x10 --out " + path("map.csv"));
  ASSERT_EQ(run.status, 0) << run.err;
  const auto j = nlohmann::json::parse(run.out);
  EXPECT_EQ(j["inside"].get<int>() + j["margin"].get<int>() + j["none"].get<int>(), 120);
  EXPECT_GT(j["inside"].get<int>(), 90);
  EXPECT_LT(j["max_line_distance_mm"].get<double>(), 1e-6);
  const auto rows = lines(slurp(path("map.csv")));
  ASSERT_EQ(rows.size(), 121u);
  EXPECT_EQ(rows.front(), "i,j,a_x,a_y,a_z,b_x,b_y,b_z,d_x,d_y,d_z,line_distance_mm,case");
  // RB lies in z = 0 and RA above it (paper §5.1.1); d lies on the line a b wherever the line
  // meets RD, and every row names its case.
  for (std::size_t k = 1; k < rows.size(); ++k) {
    const auto f = fields(rows[k]);
    ASSERT_EQ(f.size(), 13u) << rows[k];
    EXPECT_TRUE(f[12] == "inside" || f[12] == "margin" || f[12] == "none") << rows[k];
    const Vec3 a(std::stod(f[2]), std::stod(f[3]), std::stod(f[4]));
    const Vec3 b(std::stod(f[5]), std::stod(f[6]), std::stod(f[7]));
    const Vec3 d(std::stod(f[8]), std::stod(f[9]), std::stod(f[10]));
    EXPECT_EQ(b.z(), 0.0) << rows[k];
    EXPECT_GE(a.z(), -1e-9) << rows[k];
    if (f[12] == "none") continue;
    const Vec3 dir = (b - a).normalized();
    EXPECT_LT(((d - a) - dir * dir.dot(d - a)).norm(), 1e-6) << rows[k];
  }
  const CliRun bad =
      run_cli("map --design " + plate_ + " --developed " + path("rb.yaml") + " --scan " +
              path("scan.ply") + " --nodes 1x5 --out " + path("m2.csv"));
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("at least 2"), std::string::npos) << bad.err;
}

// The flat plate as delivered (RB on the bed) against the sample plate's design: the job has
// passes that hullform's own job reader accepts (paths in both frames agree, one speed per
// segment), in the cell frame the map found, within the machine's speeds.
TEST_F(Cli, PlanTurnsTheMapOfAFlatPlateIntoACheckedJob) {
  ASSERT_EQ(run_cli("develop " + plate_ + " --out " + path("rb.yaml")).status, 0);
  ASSERT_EQ(run_cli("sample " + path("rb.yaml") +
                    " --count 20000 --noise-mm 0.5 --seed 3 "
                    "--rotate-deg 0,0,30 --translate-mm 1000,500,0 --out " +
                    path("flat.ply"))
                .status,
            0);
  const CliRun mapped =
      run_cli("map --design " + plate_ + " --developed " + path("rb.yaml") + " --scan " +
              path("flat.ply") + " --side-up design --out " + path("map.csv"));
  ASSERT_EQ(mapped.status, 0) << mapped.err;
  std::ofstream(path("map.json")) << mapped.out;
  const CliRun run = run_cli("plan --design " + plate_ + " --map " + path("map.csv") +
                             " --placement " + path("map.json") + " --out " + path("job.json"));
  ASSERT_EQ(run.status, 0) << run.err;
  const auto summary = nlohmann::json::parse(run.out);
  EXPECT_EQ(summary["scanned_face"], "top");
  EXPECT_GT(summary["improvement"].get<double>(), 0.2) << run.out;
  // What the plate model expects of the first plan is reported, and the job asks for the
  // default gain divided by it, never less than the gain and at most 1.1.
  const double share = summary["response_share"].get<double>();
  EXPECT_GT(share, 0.3) << run.out;
  EXPECT_LT(share, 1.5) << run.out;
  EXPECT_NEAR(summary["asked_share"].get<double>(), std::clamp(0.9 / share, 0.9, 1.1), 1e-12);
  const auto job = hullform::io::read_job_file(path("job.json"));
  ASSERT_TRUE(job) << job.error().message;
  ASSERT_FALSE(job->passes.empty()) << run.out;
  EXPECT_EQ(static_cast<int>(job->passes.size()), summary["passes"].get<int>());
  EXPECT_DOUBLE_EQ(job->thickness_mm, 29.0);
  for (const auto& pass : job->passes) {
    for (double speed : pass.speed_mm_s) {
      EXPECT_GE(speed, 5.0);
      EXPECT_LE(speed, 30.0);
    }
  }
  // cell_from_plate is the inverse of the map's reference_from_scan (the scan is in the cell).
  const auto map_json = nlohmann::json::parse(slurp(path("map.json")));
  Eigen::Matrix4d reference_from_scan;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      reference_from_scan(r, c) = map_json["reference_from_scan"][r][c].get<double>();
  EXPECT_LT((job->cell_from_plate.matrix() * reference_from_scan - Eigen::Matrix4d::Identity())
                .cwiseAbs()
                .maxCoeff(),
            1e-9);
}

TEST_F(Cli, PlanOfAPlateAlreadyAtItsDesignIsAnEmptyJob) {
  ASSERT_EQ(run_cli("develop " + plate_ + " --out " + path("rb.yaml")).status, 0);
  ASSERT_EQ(run_cli("sample " + plate_ + " --count 20000 --noise-mm 0.5 --seed 4 --out " +
                    path("done.ply"))
                .status,
            0);
  ASSERT_EQ(run_cli("map --design " + plate_ + " --developed " + path("rb.yaml") + " --scan " +
                    path("done.ply") + " --out " + path("map.csv"))
                .status,
            0);
  const CliRun run = run_cli("plan --design " + plate_ + " --map " + path("map.csv") + " --out " +
                             path("job.json"));
  ASSERT_EQ(run.status, 0) << run.err;
  const auto job = hullform::io::read_job_file(path("job.json"));
  ASSERT_TRUE(job) << job.error().message;
  EXPECT_TRUE(job->passes.empty()) << run.out;
  EXPECT_FALSE(job->turn_over_after) << run.out;
}

TEST_F(Cli, PlanRefusesAMapOfAnotherDesignAndBadOptions) {
  ASSERT_EQ(run_cli("develop " + plate_ + " --nodes 12x10 --out " + path("rb.yaml")).status, 0);
  ASSERT_EQ(run_cli("sample " + plate_ + " --count 6000 --seed 9 --out " + path("scan.ply")).status,
            0);
  ASSERT_EQ(run_cli("map --design " + plate_ + " --developed " + path("rb.yaml") + " --scan " +
                    path("scan.ply") + " --nodes 12x10 --out " + path("map.csv"))
                .status,
            0);
  const std::string saddle = std::string(HULLFORM_DATA_DIR) + "/samples/saddle.yaml";
  const CliRun other =
      run_cli("plan --design " + saddle + " --map " + path("map.csv") + " --out " + path("j.json"));
  EXPECT_EQ(other.status, 1);
  EXPECT_NE(other.err.find("another design"), std::string::npos) << other.err;
  EXPECT_FALSE(fs::exists(path("j.json")));
  const std::string base =
      "plan --design " + plate_ + " --map " + path("map.csv") + " --out " + path("j.json");
  const CliRun model = run_cli(base + " --model " + path("missing-model.yaml"));
  EXPECT_EQ(model.status, 1);
  EXPECT_NE(model.err.find("missing-model.yaml"), std::string::npos) << model.err;
  std::ofstream(path("bad-model.yaml"))
      << "kind: process-model\nefficiency: 0.6\nangle_coeficient: 0.3\n";
  const CliRun misspelt = run_cli(base + " --model " + path("bad-model.yaml"));
  EXPECT_EQ(misspelt.status, 1);
  EXPECT_NE(misspelt.err.find("angle_coeficient"), std::string::npos) << misspelt.err;
  EXPECT_EQ(run_cli(base + " --gain 1.5").status, 2);
  EXPECT_EQ(run_cli(base + " --thickness-mm -3").status, 2);
  std::ofstream(path("placement.json"))
      << R"({"cell_from_plate": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]})";
  const CliRun placement = run_cli(base + " --placement " + path("placement.json"));
  EXPECT_EQ(placement.status, 1);
  EXPECT_NE(placement.err.find("rigid"), std::string::npos) << placement.err;
  EXPECT_FALSE(fs::exists(path("j.json")));
}

// --thickness-mm develops the plate's middle in the design's parameterisation, so hullform
// map takes it as RB; bending keeps the middle's length, so its area is the face's moved by
// about h H (the sample plate's mean curvature is under 3e-4 / mm).
TEST_F(Cli, DevelopOfTheMidSurfaceIsAnRbThatMapAccepts) {
  const CliRun face = run_cli("develop " + plate_ + " --out " + path("rb-face.yaml"));
  ASSERT_EQ(face.status, 0) << face.err;
  const CliRun mid =
      run_cli("develop " + plate_ + " --thickness-mm 29 --out " + path("rb-mid.yaml"));
  ASSERT_EQ(mid.status, 0) << mid.err;
  const auto jf = nlohmann::json::parse(face.out);
  const auto jm = nlohmann::json::parse(mid.out);
  EXPECT_EQ(jm["developed_surface"], "mid-surface");
  EXPECT_EQ(jf["developed_surface"], "design");
  const double relative =
      jm["area_developed_mm2"].get<double>() / jf["area_developed_mm2"].get<double>() - 1.0;
  EXPECT_GT(std::abs(relative), 1e-4) << "the middle is not the face";
  EXPECT_LT(std::abs(relative), 29.0 * 3e-4) << "but within h H of it";
  ASSERT_EQ(run_cli("sample " + plate_ + " --count 6000 --seed 9 --out " + path("scan.ply")).status,
            0);
  const CliRun map =
      run_cli("map --design " + plate_ + " --developed " + path("rb-mid.yaml") + " --scan " +
              path("scan.ply") + " --nodes 12x10 --out " + path("map.csv"));
  EXPECT_EQ(map.status, 0) << map.err;
  EXPECT_EQ(run_cli("develop " + plate_ + " --thickness-mm -1 --out " + path("x.yaml")).status, 2);
}

namespace {

// `hullform registers`: the JSON has every entry of the map at its address; a broken map is
// exit 1 naming the file, the line and both entries.
TEST_F(Cli, RegistersPrintsTheMapAndRefusesAnInvalidOne) {
  const std::string map = std::string(HULLFORM_DATA_DIR) + "/../config/registers/plc.yaml";
  const CliRun json = run_cli("registers " + map + " --json");
  ASSERT_EQ(json.status, 0) << json.err;
  const auto j = nlohmann::json::parse(json.out);
  EXPECT_EQ(j["device"], "cell-plc");
  bool found_plate = false;
  for (const auto& reg : j["registers"]) {
    if (reg["name"] == "plate_id") {
      found_plate = true;
      EXPECT_EQ(reg["table"], "holding");
      EXPECT_EQ(reg["type"], "ascii");
      EXPECT_EQ(reg["size"], 16);
    }
  }
  EXPECT_TRUE(found_plate);
  const CliRun plain = run_cli("registers " + map);
  ASSERT_EQ(plain.status, 0) << plain.err;
  EXPECT_NE(plain.out.find("plc_heartbeat"), std::string::npos);

  std::ofstream(path("bad.yaml"))
      << "device: d\nword_order: big\nregisters:\n"
         "  - {name: a, table: holding, address: 4, type: u32, access: rw}\n"
         "  - {name: b, table: holding, address: 5, type: u16, access: rw}\n";
  const CliRun bad = run_cli("registers " + path("bad.yaml"));
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.err.find("bad.yaml:5: register 'b' (holding 5) overlaps 'a' (holding 4..5) at "),
            std::string::npos)
      << bad.err;
}

}  // namespace
