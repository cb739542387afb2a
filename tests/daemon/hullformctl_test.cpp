#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/post.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>

#include "hullform/daemon/control_server.hpp"
#include "hullform/testing/process.hpp"
#include "running_control_server.hpp"

namespace hullform::daemon {
namespace {

namespace fs = std::filesystem;

using hullform::testing::CommandRun;
using hullform::testing::TestDir;

class Hullformctl : public ::testing::Test {
 protected:
  void SetUp() override {
    ControlServerOptions options;
    options.socket = dir_ / "control.sock";
    options.read_commands = {"status", "history", "report"};
    server_ = std::make_unique<test::RunningControlServer>(
        options, [this](const std::string& command, const nlohmann::json& args, const Peer&) {
          std::lock_guard lock(mutex_);
          last_command_ = command;
          last_args_ = args;
          if (command == "status") {
            return Result<nlohmann::json>(
                nlohmann::json{{"state", "Execute"}, {"phase", "heating"}, {"pass", 3}});
          }
          if (command == "unhold") {
            return Result<nlohmann::json>(
                make_error(ErrorCode::WrongState,
                           "Unhold is not accepted in Execute (accepted: Stop, "
                           "Hold, Suspend, Abort, Complete)"));
          }
          return Result<nlohmann::json>(nlohmann::json{{"accepted", command}});
        });
    ASSERT_TRUE(server_->listening());
  }
  void TearDown() override { server_.reset(); }

  CommandRun run(const std::string& args) const {
    return hullform::testing::run_command(
        HULLFORMCTL, "--socket " + (dir_ / "control.sock").string() + " " + args, dir_.path());
  }

  std::string last_command() {
    std::lock_guard lock(mutex_);
    return last_command_;
  }
  nlohmann::json last_args() {
    std::lock_guard lock(mutex_);
    return last_args_;
  }

  TestDir dir_{"hullformctl"};
  std::unique_ptr<test::RunningControlServer> server_;
  std::mutex mutex_;
  std::string last_command_;
  nlohmann::json last_args_;
};

TEST_F(Hullformctl, StatusPrintsTheDaemonsAnswerAsTextOrJson) {
  const auto text = run("status");
  EXPECT_EQ(text.status, 0) << text.err;
  EXPECT_NE(text.out.find("state: Execute"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("phase: heating"), std::string::npos) << text.out;
  const auto json = run("status --json");
  ASSERT_EQ(json.status, 0) << json.err;
  const auto parsed = nlohmann::json::parse(json.out);
  EXPECT_EQ(parsed.at("state"), "Execute");
  EXPECT_EQ(parsed.at("pass"), 3);
}

TEST_F(Hullformctl, StartSendsThePlateTheDesignAndTheThickness) {
  const auto started = run("start --plate P-42 --design /designs/bow.igs --thickness-mm 25");
  ASSERT_EQ(started.status, 0) << started.err;
  EXPECT_EQ(last_command(), "start");
  const auto args = last_args();
  EXPECT_EQ(args.at("plate_id"), "P-42");
  EXPECT_EQ(args.at("design"), "/designs/bow.igs");
  EXPECT_DOUBLE_EQ(args.at("thickness_mm").get<double>(), 25.0);
  const auto report = run("report 17");
  ASSERT_EQ(report.status, 0) << report.err;
  EXPECT_EQ(last_command(), "report");
  EXPECT_EQ(last_args().at("cycle"), "17");
}

TEST_F(Hullformctl, ARefusedCommandExitsOneAndSaysWhy) {
  const auto refused = run("unhold");
  EXPECT_EQ(refused.status, 1);
  EXPECT_NE(refused.err.find("Unhold is not accepted in Execute"), std::string::npos)
      << refused.err;
}

TEST_F(Hullformctl, NoDaemonIsExitOneNamingTheSocket) {
  const auto none = hullform::testing::run_command(
      HULLFORMCTL, "--socket " + (dir_ / "absent.sock").string() + " status", dir_.path());
  EXPECT_EQ(none.status, 1);
  EXPECT_NE(none.err.find("absent.sock"), std::string::npos) << none.err;
}

TEST_F(Hullformctl, AMissingArgumentIsAUsageError) {
  const auto usage = run("start --plate P-1");
  EXPECT_EQ(usage.status, 2);
  EXPECT_NE(usage.err.find("--design"), std::string::npos) << usage.err;
  EXPECT_EQ(last_command(), "");  // nothing was sent
}

}  // namespace
}  // namespace hullform::daemon
