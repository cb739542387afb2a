// The child-process runner that keeps OpenCASCADE's parsers out of the caller's process.

#include "child_process.hpp"

#include <gtest/gtest.h>

#include <csignal>
#include <thread>

namespace hullform::io::detail {
namespace {

TEST(ChildProcess, ReturnsTheChildsBytes) {
  std::string big(300000, 'x');  // larger than a pipe buffer
  big += "end";
  auto bytes = run_in_child([&]() { return big; }, std::chrono::seconds(60), "test");
  ASSERT_TRUE(bytes) << bytes.error().message;
  EXPECT_EQ(*bytes, big);
}

TEST(ChildProcess, ACrashInTheChildIsAnErrorNotACrash) {
  auto bytes = run_in_child(
      []() -> std::string {
        std::raise(SIGSEGV);
        return "unreachable";
      },
      std::chrono::seconds(60), "hull.igs: reading the IGES file");
  ASSERT_FALSE(bytes);
  EXPECT_EQ(bytes.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(bytes.error().message.find("hull.igs: reading the IGES file: the reader"),
            std::string::npos)
      << bytes.error().message;
}

TEST(ChildProcess, AHangingChildIsKilledAfterTheTimeout) {
  auto bytes = run_in_child(
      []() -> std::string {
        std::this_thread::sleep_for(std::chrono::seconds(30));
        return "late";
      },
      std::chrono::seconds(1), "slow.stp");
  ASSERT_FALSE(bytes);
  EXPECT_EQ(bytes.error().code, ErrorCode::Timeout);
}

}  // namespace
}  // namespace hullform::io::detail
