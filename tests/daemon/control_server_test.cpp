#include "hullform/daemon/control_server.hpp"

#include <grp.h>
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/post.hpp>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "running_control_server.hpp"

namespace hullform::daemon {
namespace {

namespace fs = std::filesystem;

// A plain client on the socket, byte for byte, as any program might write to it.
class RawClient {
 public:
  explicit RawClient(const fs::path& socket) {
    fd_ = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::strncpy(address.sun_path, socket.c_str(), sizeof address.sun_path - 1);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
  }
  RawClient(const RawClient&) = delete;
  RawClient& operator=(const RawClient&) = delete;
  ~RawClient() { ::close(fd_); }

  [[nodiscard]] bool connected() const { return connected_; }
  void send(const std::string& bytes) const {
    ASSERT_EQ(::write(fd_, bytes.data(), bytes.size()), static_cast<ssize_t>(bytes.size()));
  }
  /// One line of the answer ("" when the server hung up first).
  [[nodiscard]] std::string line() const {
    std::string out;
    char c = 0;
    while (::read(fd_, &c, 1) == 1) {
      if (c == '\n') return out;
      out += c;
    }
    return out;
  }

 private:
  int fd_ = -1;
  bool connected_ = false;
};

class ControlServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    socket_ = fs::temp_directory_path() /
              ("hullform-control-" + std::to_string(::getpid()) + "-" +
               ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".sock");
    fs::remove(socket_);
    ControlServerOptions options;
    options.socket = socket_;
    options.operators_group = "";  // root only
    options.read_commands = {"status"};
    server_ = std::make_unique<test::RunningControlServer>(
        options, [this](const std::string& command, const nlohmann::json& args, const Peer& peer) {
          return handle(command, args, peer);
        });
    ASSERT_TRUE(server_->listening());
  }
  void TearDown() override { server_.reset(); }

  Result<nlohmann::json> handle(const std::string& command, const nlohmann::json& args,
                                const Peer& peer) {
    if (command == "status") return nlohmann::json{{"state", "Idle"}, {"uid", peer.uid}};
    if (command == "hold") {
      return make_error(ErrorCode::WrongState,
                        "Hold is not accepted in Idle (accepted: Start, Stop, Abort)");
    }
    if (command == "echo") return args;
    return make_error(ErrorCode::InvalidInput, "unknown command " + command);
  }

  fs::path socket_;
  std::unique_ptr<test::RunningControlServer> server_;
};

TEST_F(ControlServerTest, AnswersARequestWithItsResult) {
  const auto status = control_request(socket_, "status");
  ASSERT_TRUE(status) << status.error().message;
  EXPECT_EQ(status->at("state"), "Idle");
  EXPECT_EQ(status->at("uid"), ::getuid());
  const auto echoed = control_request(socket_, "echo", {{"plate", "P-7"}});
  ASSERT_TRUE(echoed) << echoed.error().message;
  EXPECT_EQ(echoed->at("plate"), "P-7");
}

TEST_F(ControlServerTest, ARefusalReachesTheClientWithItsReason) {
  const auto held = control_request(socket_, "hold");
  ASSERT_FALSE(held);
  EXPECT_EQ(held.error().code, ErrorCode::WrongState);
  EXPECT_EQ(held.error().message, "Hold is not accepted in Idle (accepted: Start, Stop, Abort)");
}

TEST_F(ControlServerTest, BadRequestsGetAnErrorAndTheConnectionGoesOn) {
  RawClient client(socket_);
  ASSERT_TRUE(client.connected());
  client.send("{\"command\": \"status\"\n");
  const auto not_json = nlohmann::json::parse(client.line());
  EXPECT_FALSE(not_json.at("ok").get<bool>());
  EXPECT_NE(not_json.at("error").get<std::string>().find("not JSON"), std::string::npos);
  client.send("{\"id\": 3, \"command\": 42}\n");
  const auto no_command = nlohmann::json::parse(client.line());
  EXPECT_EQ(no_command.at("id"), 3);
  EXPECT_NE(no_command.at("error").get<std::string>().find("\"command\""), std::string::npos);
  client.send("{\"id\": 4, \"command\": \"status\"}\n");
  const auto status = nlohmann::json::parse(client.line());
  EXPECT_EQ(status.at("id"), 4);
  EXPECT_TRUE(status.at("ok").get<bool>());
}

TEST_F(ControlServerTest, AnOverlongRequestIsRefusedAndOtherClientsAreServed) {
  RawClient idle(socket_);  // a client that connects and says nothing
  ASSERT_TRUE(idle.connected());
  RawClient flood(socket_);
  ASSERT_TRUE(flood.connected());
  flood.send(std::string(70 * 1024, 'x'));
  const auto refused = nlohmann::json::parse(flood.line());
  EXPECT_NE(refused.at("error").get<std::string>().find("longer than 65536 bytes"),
            std::string::npos);
  EXPECT_EQ(flood.line(), "");  // and hung up
  EXPECT_TRUE(control_request(socket_, "status"));
}

TEST_F(ControlServerTest, ASecondServerAtTheSamePathIsRefused) {
  boost::asio::io_context other;
  ControlServerOptions options;
  options.socket = socket_;
  const auto second = ControlServer::listen(
      other, options, [](const std::string&, const nlohmann::json&, const Peer&) {
        return Result<nlohmann::json>(nlohmann::json::object());
      });
  ASSERT_FALSE(second);
  EXPECT_NE(second.error().message.find("another process answers there"), std::string::npos);
  EXPECT_TRUE(control_request(socket_, "status"));
}

TEST_F(ControlServerTest, NothingListeningIsUnavailableNamingThePath) {
  const auto none = control_request(socket_.string() + ".absent", "status");
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().code, ErrorCode::Unavailable);
  EXPECT_NE(none.error().message.find(".absent"), std::string::npos);
}

// The answers to `requests` sent as user `uid` (group `gid`), one line each. Everything the
// child does after fork is a system call: no allocation in a copy of a process that has other
// threads.
std::vector<nlohmann::json> answers_as(uid_t uid, gid_t gid, const fs::path& socket,
                                       const std::vector<std::string>& requests) {
  int answers[2];
  if (::pipe(answers) != 0) return {};
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::strncpy(address.sun_path, socket.c_str(), sizeof address.sun_path - 1);
  const pid_t child = ::fork();
  if (child == 0) {
    if (::setgroups(0, nullptr) != 0 || ::setgid(gid) != 0 || ::setuid(uid) != 0) ::_exit(2);
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0) ::_exit(3);
    char buffer[4096];
    for (const std::string& request : requests) {
      if (::write(fd, request.data(), request.size()) < 0) ::_exit(4);
      ssize_t got = 0;
      char c = 0;
      while (got < static_cast<ssize_t>(sizeof buffer) - 1 && ::read(fd, &c, 1) == 1) {
        buffer[got++] = c;
        if (c == '\n') break;
      }
      if (::write(answers[1], buffer, static_cast<std::size_t>(got)) < 0) ::_exit(5);
    }
    ::_exit(0);
  }
  ::close(answers[1]);
  std::string lines;
  char c = 0;
  while (::read(answers[0], &c, 1) == 1) lines += c;
  ::close(answers[0]);
  int exit_status = 0;
  ::waitpid(child, &exit_status, 0);
  EXPECT_TRUE(WIFEXITED(exit_status) && WEXITSTATUS(exit_status) == 0)
      << "child exit " << WEXITSTATUS(exit_status);
  std::vector<nlohmann::json> out;
  std::size_t begin = 0;
  for (std::size_t end = lines.find('\n'); end != std::string::npos;
       begin = end + 1, end = lines.find('\n', begin)) {
    out.push_back(nlohmann::json::parse(lines.substr(begin, end - begin)));
  }
  return out;
}

const std::vector<std::string> kReadThenCommand = {"{\"id\": 1, \"command\": \"status\"}\n",
                                                   "{\"id\": 2, \"command\": \"echo\"}\n"};

// The kernel's word on who is calling decides: a uid outside the operators' group reads the
// status and is refused a command.
TEST_F(ControlServerTest, AUserOutsideTheOperatorsGroupMayOnlyRead) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to become another user";
  const auto answers = answers_as(65534, 65534, socket_, kReadThenCommand);
  ASSERT_EQ(answers.size(), 2u);
  EXPECT_TRUE(answers[0].at("ok").get<bool>());
  EXPECT_EQ(answers[0].at("result").at("uid"), 65534);
  EXPECT_FALSE(answers[1].at("ok").get<bool>());
  const auto error = answers[1].at("error").get<std::string>();
  EXPECT_NE(error.find("permission denied"), std::string::npos) << error;
  EXPECT_NE(error.find("uid 65534"), std::string::npos) << error;
}

TEST(ControlServerGroup, AMemberOfTheOperatorsGroupMayCommand) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to become another user";
  struct group* nogroup = ::getgrgid(65534);
  if (nogroup == nullptr) GTEST_SKIP() << "no group 65534 on this machine";
  const fs::path socket = fs::temp_directory_path() /
                          ("hullform-control-group-" + std::to_string(::getpid()) + ".sock");
  boost::asio::io_context io;
  ControlServerOptions options;
  options.socket = socket;
  options.operators_group = nogroup->gr_name;
  options.read_commands = {"status"};
  auto server = ControlServer::listen(
      io, options, [](const std::string&, const nlohmann::json&, const Peer& peer) {
        return Result<nlohmann::json>(nlohmann::json{{"may_command", peer.may_command}});
      });
  ASSERT_TRUE(server) << server.error().message;
  std::thread thread([&io] { io.run_for(std::chrono::seconds(10)); });
  const auto answers = answers_as(65534, 65534, socket, kReadThenCommand);
  boost::asio::post(io, [&] {
    (*server)->close();
    io.stop();
  });
  thread.join();
  ASSERT_EQ(answers.size(), 2u);
  EXPECT_TRUE(answers[1].at("ok").get<bool>()) << answers[1].dump();
  EXPECT_TRUE(answers[1].at("result").at("may_command").get<bool>());
}

}  // namespace
}  // namespace hullform::daemon
