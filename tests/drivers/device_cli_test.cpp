// `hullform device` against the real `hullform-sim serve`, judged by the simulator's events and
// the plant's own top face.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "hullform/drivers/register_map.hpp"
#include "hullform/io/job_file.hpp"
#include "hullform/io/point_file.hpp"
#include "peers.hpp"

namespace {

namespace fs = std::filesystem;
using hullform::test::Sim;

const std::string kCell = std::string(HULLFORM_CONFIG_DIR) + "/examples/sim-cell.yaml";

struct CliRun {
  int status = -1;
  std::string out, err;
};

CliRun run_cli(const std::string& args, const fs::path& dir) {
  const std::string command = std::string(HULLFORM_CLI) + " " + args + " >" +
                              (dir / "out.txt").string() + " 2>" + (dir / "err.txt").string();
  const int raw = std::system(command.c_str());
  CliRun r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  std::stringstream out, err;
  out << std::ifstream(dir / "out.txt").rdbuf();
  err << std::ifstream(dir / "err.txt").rdbuf();
  r.out = out.str();
  r.err = err.str();
  return r;
}

struct Box {
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9, z = 0;
};
Box plate_box(const fs::path& ply) {
  auto points = hullform::io::read_points(ply);
  Box b;
  for (const auto& p : *points) {
    b.x0 = std::min(b.x0, p.x()), b.x1 = std::max(b.x1, p.x());
    b.y0 = std::min(b.y0, p.y()), b.y1 = std::max(b.y1, p.y());
    b.z = p.z();
  }
  return b;
}

class DeviceCli : public ::testing::Test {
 protected:
  void start(double time_scale, const std::string& scenario_extra = "") {
    sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), time_scale, "",
                                 std::vector<std::string>{}, scenario_extra);
  }
  std::string set_ports() const {
    return " --set devices.gantry.port=" + std::to_string(sim_->port("gantry")) +
           " --set devices.head.port=" + std::to_string(sim_->port("head"));
  }
  void TearDown() override {
    if (sim_) {
      sim_->stop();
      if (!HasFailure()) fs::remove_all(sim_->dir());
    }
  }
  // A one-pass job along X through the plate's middle, as `hullform plan` writes jobs.
  std::string write_job(double length_mm, double speed_mm_s) {
    const Box b = plate_box(sim_->dir() / "state" / "plate.ply");
    hullform::forming::HeatingJob job;
    job.plate_id = "cli-test";
    job.thickness_mm = 29;
    hullform::forming::HeatingPass pass;
    const double cx = (b.x0 + b.x1) / 2, cy = (b.y0 + b.y1) / 2;
    pass.path_cell_mm = {{cx - length_mm / 2, cy, b.z}, {cx + length_mm / 2, cy, b.z}};
    pass.path_plate_mm = pass.path_cell_mm;
    pass.speed_mm_s = {speed_mm_s};
    pass.power_kw = 30;
    job.passes = {pass};
    const fs::path file = sim_->dir() / "job.json";
    EXPECT_TRUE(hullform::io::write_job_file(job, file));
    return file.string();
  }
  std::unique_ptr<Sim> sim_;
};

TEST_F(DeviceCli, ReadPrintsEveryRegisterOfTheMapDecodedWithItsQuality) {
  start(50);
  const CliRun r = run_cli("device read " + kCell + " head --json" + set_ports(), sim_->dir());
  ASSERT_EQ(r.status, 0) << r.err;
  const auto doc = nlohmann::json::parse(r.out);
  EXPECT_EQ(doc["device"], "heating-head");
  auto map = hullform::drivers::load_register_map(fs::path(HULLFORM_REGISTERS_DIR) / "head.yaml");
  ASSERT_EQ(doc["registers"].size(), map->registers.size());
  for (const auto& reg : doc["registers"]) EXPECT_EQ(reg["quality"], "good") << reg.dump();
  for (const auto& reg : doc["registers"]) {
    if (reg["name"] == "device_name") {
      EXPECT_EQ(reg["text"], "heating-head");
    }
    if (reg["name"] == "state") {
      EXPECT_EQ(reg["label"], "idle, no job");
    }
  }
}

TEST_F(DeviceCli, ADeviceThatDoesNotAnswerIsExitOneNamingTheEndpoint) {
  start(50);
  const int port = sim_->port("head");
  sim_->stop();
  const CliRun r =
      run_cli("device read " + kCell + " head --set devices.head.port=" + std::to_string(port),
              sim_->dir());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("tcp 127.0.0.1:" + std::to_string(port) + " unit 1"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("connection refused"), std::string::npos) << r.err;
}

TEST_F(DeviceCli, ScanReturnsThePlantsTopFaceWithinTheScannersNoise) {
  start(2000, "scanner: {noise_mm: 0.05, dropout_fraction: 0, outlier_fraction: 0}\n");
  const Box b = plate_box(sim_->dir() / "state" / "plate.ply");
  const fs::path out = sim_->dir() / "scan.ply";
  char area[128];
  std::snprintf(area, sizeof area, "%.1f,%.1f,%.1f,%.1f", b.x0 - 50, b.y0 - 50, b.x1 + 50,
                b.y1 + 50);
  const CliRun r = run_cli("device scan " + kCell + " --out " + out.string() + " --area " + area +
                               " --spacing-mm 25" + set_ports(),
                           sim_->dir());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("points "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("profiles "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("seconds "), std::string::npos) << r.out;
  auto points = hullform::io::read_points(out);
  ASSERT_TRUE(points) << points.error().message;
  ASSERT_GT(points->size(), 500u);
  double sum2 = 0;
  for (const auto& p : *points) sum2 += (p.z() - b.z) * (p.z() - b.z);
  const double rms = std::sqrt(sum2 / static_cast<double>(points->size()));
  EXPECT_LT(rms, 2 * 0.05);  // the flat delivered plate, seen through 0.05 mm noise
  EXPECT_GT(rms, 0.0);
  EXPECT_EQ(sim_->count("gantry", "scan_done"), 1);
  for (const auto& e : sim_->events()) {
    if (e["event"] == "scan_done") {
      EXPECT_EQ(e["points"], points->size());
    }
  }
}

TEST_F(DeviceCli, RunJobNeedsConfirmThenUploadsVerifiesAndRunsTheJobOnce) {
  start(50);
  const std::string job = write_job(300, 60);
  const CliRun refused = run_cli("device run-job " + kCell + " " + job + set_ports(), sim_->dir());
  EXPECT_EQ(refused.status, 2);
  EXPECT_NE(refused.err.find("--confirm"), std::string::npos);
  EXPECT_EQ(sim_->count("head", "job_uploaded"), 0);
  const CliRun r =
      run_cli("device run-job " + kCell + " " + job + " --confirm" + set_ports(), sim_->dir());
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("job 1 done: 1 of 1 passes heated"), std::string::npos) << r.out;
  EXPECT_EQ(sim_->count("head", "job_uploaded"), 1);
  EXPECT_EQ(sim_->count("head", "pass_started"), 1);
  EXPECT_EQ(sim_->count("head", "pass_done"), 1);
  EXPECT_EQ(sim_->count("head", "heartbeat_lost"), 0);
}

TEST_F(DeviceCli, CtrlCDuringRunJobAbortsTheJobAndLeavesTheHeaterOff) {
  start(5);
  const std::string job = write_job(600, 20);
  hullform::test::Child cli({HULLFORM_CLI, "device", "run-job", kCell, job, "--confirm", "--set",
                             "devices.head.port=" + std::to_string(sim_->port("head"))},
                            sim_->dir() / "cli-err.txt", true);
  ASSERT_NE(cli.first_line(20).find("uploaded and verified"), std::string::npos);
  ASSERT_TRUE(
      hullform::test::wait_until([&] { return sim_->count("head", "heater_on") == 1; }, 20));
  cli.signal(SIGINT);
  std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const int status = cli.stop(0);  // already signalled: waits for its exit
  EXPECT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1);
  ASSERT_TRUE(
      hullform::test::wait_until([&] { return sim_->count("head", "pass_interrupted") == 1; }, 5));
  EXPECT_EQ(sim_->count("head", "heater_off"), 1);
  EXPECT_EQ(sim_->count("head", "pass_done"), 0);
  EXPECT_EQ(sim_->count("head", "command",
                        [](const nlohmann::json& e) {
                          return e["name"] == "abort" && e["outcome"] == "accepted";
                        }),
            1);
}

}  // namespace
