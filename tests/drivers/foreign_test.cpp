// The link layer against peers other than hullform-sim over TCP: hullform-sim serving RTU on a
// socat pty pair (two units on one bus, one of them absent), and Debian's python3-pymodbus
// server as a foreign device (reads, writes, an exception, killed and restarted, frozen).

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <cstdlib>
#include <thread>

#include "hullform/drivers/device.hpp"
#include "peers.hpp"

namespace {

namespace fs = std::filesystem;
using namespace hullform::drivers;
using hullform::ErrorCode;
using hullform::Result;
using hullform::test::Child;
using hullform::test::wait_until;
using std::chrono::milliseconds;

int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  close(fd);
  return ntohs(a.sin_port);
}

class Foreign : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = hullform::test::test_dir("");
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  Result<std::vector<std::uint16_t>> read(Link& link, int unit, int address, int count) {
    return run_job<std::vector<std::uint16_t>>(io_, link, [=](Session& s) {
      return s.read_registers(unit, Table::holding, address, count);
    });
  }
  Child start_pymodbus(int port) {
    Child peer({"/usr/bin/python3", std::string(HULLFORM_TEST_SOURCE_DIR) + "/pymodbus_peer.py",
                "tcp", std::to_string(port)},
               dir_ / "pymodbus.txt", false);
    return peer;
  }
  LinkOptions tcp(int port) const {
    LinkOptions o;
    o.port = port;
    o.response_timeout = milliseconds(200);
    o.backoff_min_s = 0.05;
    o.backoff_max_s = 0.4;
    return o;
  }

  fs::path dir_;
  boost::asio::io_context io_;
  Child pty_pair() {
    Child socat({"/usr/bin/socat", "pty,raw,echo=0,link=" + (dir_ / "ttyV0").string(),
                 "pty,raw,echo=0,link=" + (dir_ / "ttyV1").string()},
                dir_ / "socat.txt", false);
    EXPECT_TRUE(wait_until([&] { return fs::exists(dir_ / "ttyV1"); }, 5));
    return socat;
  }
  LinkOptions rtu(int baud) const {
    LinkOptions o;
    o.transport = hullform::config::Transport::rtu;
    o.serial = (dir_ / "ttyV1").string();
    o.baud = baud;
    o.response_timeout = milliseconds(150);
    o.backoff_min_s = 2.0;  // a unit that stopped answering is probed again after this
    return o;
  }
};

TEST_F(Foreign, APymodbusDeviceIsReadWrittenAndRefusesOnceWithATypedError) {
  const int port = free_port();
  Child peer = start_pymodbus(port);
  Link link(io_, tcp(port));
  ASSERT_TRUE(wait_until([&] { return read(link, 1, 0, 1).has_value(); }, 20));
  auto words = read(link, 1, 0, 10);
  ASSERT_TRUE(words) << words.error().message;
  EXPECT_EQ(*words, (std::vector<std::uint16_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
  const std::vector<std::uint16_t> values = {111, 222, 333};
  ASSERT_TRUE(run_job<bool>(io_, link, [&](Session& s) -> Result<bool> {
    if (auto w = s.write_registers(1, 20, values); !w) return tl::unexpected(w.error());
    return true;
  }));
  EXPECT_EQ(*read(link, 1, 20, 3), values);
  const auto before = link.counters();
  auto refused = read(link, 1, 60, 2);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::DeviceFault);
  EXPECT_NE(refused.error().message.find("exception 04"), std::string::npos)
      << refused.error().message;
  EXPECT_EQ(link.counters().requests - before.requests, 1u);
  EXPECT_EQ(link.counters().device_errors - before.device_errors, 1u);
}

TEST_F(Foreign, APymodbusPeerKilledAndRestartedIsReconnectedWithoutAHotLoop) {
  const int port = free_port();
  Child peer = start_pymodbus(port);
  Link link(io_, tcp(port));
  ASSERT_TRUE(wait_until([&] { return read(link, 1, 0, 1).has_value(); }, 20));
  peer.stop(SIGKILL);
  const auto before = link.counters();
  // A caller polling as fast as it can: the link answers from its backoff, not the wire.
  const auto until = hullform::test::Clock::now() + std::chrono::seconds(1);
  int polls = 0;
  while (hullform::test::Clock::now() < until) {
    EXPECT_FALSE(read(link, 1, 0, 1));
    ++polls;
  }
  const auto attempts = link.counters().connect_attempts - before.connect_attempts;
  EXPECT_GT(polls, 50);
  EXPECT_LE(attempts, 10u);  // backoff 0.05 s doubling to 0.4 s
  peer = start_pymodbus(port);
  EXPECT_TRUE(wait_until([&] { return read(link, 1, 3, 1).has_value(); }, 20));
  EXPECT_GE(link.counters().reconnects, 1u);
}

TEST_F(Foreign, AStoppedPymodbusPeerTakesTheLinkDownThoughItStillAcceptsConnections) {
  const int port = free_port();
  Child peer = start_pymodbus(port);
  Link link(io_, tcp(port));
  ASSERT_TRUE(wait_until([&] { return read(link, 1, 0, 1).has_value(); }, 20));
  peer.signal(SIGSTOP);
  const auto before = link.counters();
  auto first = read(link, 1, 0, 1);
  auto second = read(link, 1, 0, 1);
  EXPECT_FALSE(first);
  ASSERT_FALSE(second);
  EXPECT_EQ(second.error().code, ErrorCode::Timeout);
  const auto down = link.counters();
  EXPECT_FALSE(down.up);
  EXPECT_EQ(down.timeouts - before.timeouts, 2u);
  EXPECT_EQ(down.transport_errors, before.transport_errors);  // the reconnect between succeeded
  peer.signal(SIGCONT);
  EXPECT_TRUE(wait_until([&] { return read(link, 1, 0, 1).has_value(); }, 10));
}

TEST_F(Foreign, TheSimulatedHeadIsReadOverRtu) {
  Child socat = pty_pair();
  std::ofstream(dir_ / "scenario.yaml") << hullform::test::scenario_text();
  Child sim({HULLFORM_SIM, "serve", (dir_ / "scenario.yaml").string(), "--head-serial",
             (dir_ / "ttyV0").string(), "--baud", "115200", "--parity", "N", "--unit", "7",
             "--events", (dir_ / "events.jsonl").string(), "--time-scale", "50"},
            dir_ / "sim.txt", true);
  ASSERT_FALSE(sim.first_line().empty());
  LinkOptions o = rtu(115200);
  o.rs485 = true;  // a pty has no RS-485 control (ENOTTY): set up anyway, harmlessly
  Link link(io_, o);
  auto map = load_register_map(fs::path(HULLFORM_REGISTERS_DIR) / "head.yaml");
  auto name = run_job<std::string>(io_, link, [&](Session& s) -> Result<std::string> {
    auto words = s.read_registers(7, Table::input, 0, 8);
    if (!words) return tl::unexpected(words.error());
    return decode_text(**map->get("device_name"), *words, 0);
  });
  ASSERT_TRUE(name) << name.error().message;
  EXPECT_EQ(*name, "heating-head");
  EXPECT_EQ(link.counters().good, 1u);
}

TEST_F(Foreign, TwoUnitsOnOneRtuBusWithOneAbsentDoNotStarveThePresentOne) {
  Child socat = pty_pair();
  Child peer({"/usr/bin/python3", std::string(HULLFORM_TEST_SOURCE_DIR) + "/pymodbus_peer.py",
              "rtu", (dir_ / "ttyV0").string(), "7"},
             dir_ / "pymodbus.txt", false);
  Link link(io_, rtu(19200));
  auto read_unit = [&](int unit) {
    return run_job<std::vector<std::uint16_t>>(
        io_, link, [=](Session& s) { return s.read_registers(unit, Table::input, 0, 1); });
  };
  ASSERT_TRUE(wait_until([&] { return read_unit(7).has_value(); }, 20));
  int present_good = 0, absent_sent = 0, absent_skipped = 0;
  for (int round = 0; round < 20; ++round) {
    auto present = read_unit(7);
    if (present && present->front() == 7) ++present_good;
    if (!present) ADD_FAILURE() << "round " << round << ": " << present.error().message;
    const auto before = link.counters().requests;
    auto absent = read_unit(9);
    EXPECT_FALSE(absent);
    if (link.counters().requests > before) {
      ++absent_sent;
      EXPECT_EQ(absent.error().code, ErrorCode::Timeout) << absent.error().message;
    } else {
      ++absent_skipped;
      EXPECT_NE(absent.error().message.find("unit 9: not answering"), std::string::npos)
          << absent.error().message;
    }
  }
  EXPECT_EQ(present_good, 20);  // every request to the present unit answered
  EXPECT_EQ(absent_sent, 2);    // the absent unit cost two timeouts, then was skipped
  EXPECT_EQ(absent_skipped, 18);
  EXPECT_EQ(link.counters().transport_errors, 0u);
}

}  // namespace
