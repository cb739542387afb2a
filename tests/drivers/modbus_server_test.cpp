// The Modbus TCP server hullformd serves to the cell PLC, laid out by config/registers/plc.yaml,
// in this process: libmodbus clients by address in every table, the exceptions, on_write and
// with_bank, broken frames, max_clients, stop(), and foreign peers (mbpoll, Debian's pymodbus)
// as child processes.

#include "hullform/drivers/modbus_server.hpp"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "hullform/testing/process.hpp"

namespace {

namespace fs = std::filesystem;
using hullform::drivers::Access;
using hullform::drivers::ModbusServer;
using hullform::drivers::RegisterBank;
using hullform::drivers::RegisterMap;
using hullform::drivers::RequestRange;
using hullform::drivers::ServerOptions;
using hullform::drivers::Table;
using hullform::testing::run_command;
using hullform::testing::TestDir;
using Clock = std::chrono::steady_clock;

RegisterMap plc_map() {
  auto map = hullform::drivers::load_register_map(fs::path(HULLFORM_REGISTERS_DIR) / "plc.yaml");
  if (!map) throw std::runtime_error(map.error().message);
  return *map;
}

bool wait_until(const std::function<bool()>& condition, double timeout_s) {
  const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return condition();
}

// A plain libmodbus client, as a PLC's Modbus stack would be.
class Client {
 public:
  explicit Client(int port, int timeout_ms = 1000)
      : ctx_(modbus_new_tcp_pi("127.0.0.1", std::to_string(port).c_str())) {
    modbus_set_response_timeout(ctx_, static_cast<std::uint32_t>(timeout_ms / 1000),
                                static_cast<std::uint32_t>(timeout_ms % 1000) * 1000);
    connected_ = modbus_connect(ctx_) == 0;
  }
  ~Client() {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;
  [[nodiscard]] bool connected() const { return connected_; }
  modbus_t* ctx() { return ctx_; }
  // One holding/input register, or -1 (errno says why).
  int holding(int address) {
    std::uint16_t v = 0;
    return modbus_read_registers(ctx_, address, 1, &v) == 1 ? v : -1;
  }
  int input(int address) {
    std::uint16_t v = 0;
    return modbus_read_input_registers(ctx_, address, 1, &v) == 1 ? v : -1;
  }

 private:
  modbus_t* ctx_;
  bool connected_ = false;
};

// A raw TCP connection, for frames no Modbus stack would send.
int raw_connect(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

// True when the server closes `fd` (end of stream) within timeout_s.
bool closed_by_server(int fd, double timeout_s) {
  const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < until) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 20) == 1) {
      char c = 0;
      const ssize_t got = recv(fd, &c, 1, 0);
      if (got == 0 || (got < 0 && errno == ECONNRESET)) return true;
    }
  }
  return false;
}

class ModbusServerPlc : public ::testing::Test {
 protected:
  void SetUp() override { start(plc_map()); }
  void start(RegisterMap map, ServerOptions options = {}) {
    map_ = map;
    auto server = ModbusServer::start(std::move(map), std::move(options));
    ASSERT_TRUE(server) << server.error().message;
    server_ = std::move(*server);
  }
  const hullform::drivers::Register& reg(const char* name) const { return **map_.get(name); }
  [[nodiscard]] int port() const { return server_->port(); }

  RegisterMap map_;
  std::unique_ptr<ModbusServer> server_;
};

// === By address, every table

TEST_F(ModbusServerPlc, AClientReadsWhatTheOwnerWroteInTheInputRegistersAndDiscreteInputs) {
  server_->with_bank([](RegisterBank& bank) {
    bank.set_text("device_name", "hullformd");
    bank.set_raw("state", 6);
    bank.set_number("last_max_mm", 12.5);
    bank.set_raw("cycle_id", 0x12345678);
    bank.set_bit("heating_active", true);
  });
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  std::uint16_t name[8] = {};
  ASSERT_EQ(modbus_read_input_registers(plc.ctx(), reg("device_name").address, 8, name), 8);
  EXPECT_EQ(name[0], ('h' << 8) | 'u');
  EXPECT_EQ(name[4], ('d' << 8) | 0);
  EXPECT_EQ(plc.input(reg("state").address), 6);
  std::uint16_t words[2] = {};
  ASSERT_EQ(modbus_read_input_registers(plc.ctx(), reg("last_max_mm").address, 2, words), 2);
  EXPECT_FLOAT_EQ(modbus_get_float_abcd(words), 12.5F);  // high word first
  ASSERT_EQ(modbus_read_input_registers(plc.ctx(), reg("cycle_id").address, 2, words), 2);
  EXPECT_EQ(words[0], 0x1234);
  EXPECT_EQ(words[1], 0x5678);
  std::uint8_t bits[3] = {9, 9, 9};
  ASSERT_EQ(modbus_read_input_bits(plc.ctx(), 0, 3, bits), 3);
  EXPECT_EQ(bits[0], 0);  // cycle_active
  EXPECT_EQ(bits[1], 1);  // heating_active
  EXPECT_EQ(bits[2], 0);  // alarm_active
}

TEST_F(ModbusServerPlc, WithBankSeesAClientsWritesToHoldingRegistersAndCoils) {
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  ASSERT_EQ(modbus_write_register(plc.ctx(), reg("plc_heartbeat").address, 4711), 1);
  const std::uint16_t command[2] = {2, 7};  // Start, command_seq 7
  ASSERT_EQ(modbus_write_registers(plc.ctx(), reg("command").address, 2, command), 2);
  ASSERT_EQ(modbus_write_bit(plc.ctx(), reg("estop_ok").address, 1), 1);
  const std::uint8_t coils[3] = {1, 1, 1};
  ASSERT_EQ(modbus_write_bits(plc.ctx(), 0, 3, coils), 3);
  ASSERT_EQ(modbus_write_bit(plc.ctx(), reg("plate_present").address, 0), 1);
  server_->with_bank([](RegisterBank& bank) {
    EXPECT_EQ(bank.raw("plc_heartbeat"), 4711U);
    EXPECT_EQ(bank.raw("command"), 2U);
    EXPECT_EQ(bank.raw("command_seq"), 7U);
    EXPECT_TRUE(bank.bit("heater_permission"));
    EXPECT_TRUE(bank.bit("estop_ok"));
    EXPECT_FALSE(bank.bit("plate_present"));
  });
  // And the client reads its own writes back.
  EXPECT_EQ(plc.holding(reg("command_seq").address), 7);
  std::uint8_t bits[3] = {};
  ASSERT_EQ(modbus_read_bits(plc.ctx(), 0, 3, bits), 3);
  EXPECT_EQ(bits[0], 1);
  EXPECT_EQ(bits[2], 0);
}

TEST_F(ModbusServerPlc, AClientSeesWithBanksWritesToHoldingRegisters) {
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  EXPECT_EQ(plc.holding(reg("turn_over_done").address), 0);
  server_->with_bank([](RegisterBank& bank) { bank.set_raw("turn_over_done", 3); });
  EXPECT_EQ(plc.holding(reg("turn_over_done").address), 3);
}

// === Exceptions

TEST_F(ModbusServerPlc, AnAddressOutsideEveryEntryGetsException02) {
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  EXPECT_EQ(plc.holding(2), -1);  // between unit_mode (1) and plate_id (10)
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(plc.input(36), -1);  // between turn_over_request (34) and active_plate_id (40)
  EXPECT_EQ(errno, EMBXILADD);
  std::uint16_t words[3] = {};
  // A read that starts inside the map and runs past its end.
  EXPECT_EQ(modbus_read_registers(plc.ctx(), reg("turn_over_done").address, 2, words), -1);
  EXPECT_EQ(errno, EMBXILADD);
  std::uint8_t bit = 0;
  EXPECT_EQ(modbus_read_bits(plc.ctx(), 3, 1, &bit), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_register(plc.ctx(), 5, 1), -1);
  EXPECT_EQ(errno, EMBXILADD);
  // Counted once the reply has gone out, so perhaps just after the client has it.
  EXPECT_TRUE(wait_until([&] { return server_->counters().exceptions == 5; }, 2));
}

TEST_F(ModbusServerPlc, AWriteAtAnInputEntrysAddressGetsException02AndChangesNothing) {
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  // Holding 34 is where the input table has turn_over_request; the holding table ends at 28.
  EXPECT_EQ(modbus_write_register(plc.ctx(), reg("turn_over_request").address, 6), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(server_->with_bank([](RegisterBank& bank) { return bank.raw("turn_over_request"); }),
            0U);
  EXPECT_EQ(plc.input(reg("turn_over_request").address), 0);
}

TEST_F(ModbusServerPlc, AWriteToAnREntryGetsException02AndChangesNothing) {
  RegisterMap map = plc_map();
  for (auto& r : map.registers)
    if (r.name == "unit_mode") r.access = Access::read;
  server_.reset();
  start(std::move(map));
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  EXPECT_EQ(modbus_write_register(plc.ctx(), reg("unit_mode").address, 1), -1);
  EXPECT_EQ(errno, EMBXILADD);
  // A block write that covers it is refused whole: plc_heartbeat keeps its value.
  const std::uint16_t both[2] = {5, 1};
  EXPECT_EQ(modbus_write_registers(plc.ctx(), reg("plc_heartbeat").address, 2, both), -1);
  EXPECT_EQ(errno, EMBXILADD);
  server_->with_bank([](RegisterBank& bank) {
    EXPECT_EQ(bank.raw("unit_mode"), 0U);
    EXPECT_EQ(bank.raw("plc_heartbeat"), 0U);
  });
  EXPECT_EQ(plc.holding(reg("unit_mode").address), 0);  // still readable
}

TEST_F(ModbusServerPlc, AFunctionTheServerDoesNotServeGetsException01) {
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  std::uint8_t id[64] = {};
  EXPECT_EQ(modbus_report_slave_id(plc.ctx(), sizeof id, id), -1);  // FC 0x11
  EXPECT_EQ(errno, EMBXILFUN);
  // libmodbus would serve mask write (FC 0x16); the server does not.
  EXPECT_EQ(modbus_mask_write_register(plc.ctx(), reg("plc_heartbeat").address, 0, 1), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(plc.holding(reg("plc_heartbeat").address), 0);
}

// === on_write

TEST_F(ModbusServerPlc, OnWriteIsCalledOncePerWriteWithItsRange) {
  std::mutex mutex;
  std::vector<RequestRange> seen;
  server_->on_write([&](const RequestRange& range) {
    std::lock_guard lock(mutex);
    seen.push_back(range);
  });
  auto writes = [&] {
    std::lock_guard lock(mutex);
    return seen;
  };
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  // plate_id, command and command_seq in one write (holding 10..27).
  std::vector<std::uint16_t> start(18, 0);
  start[16] = 2;
  start[17] = 1;
  ASSERT_EQ(modbus_write_registers(plc.ctx(), reg("plate_id").address, 18, start.data()), 18);
  ASSERT_EQ(modbus_write_bit(plc.ctx(), reg("plate_present").address, 1), 1);
  EXPECT_EQ(plc.holding(reg("command").address), 2);      // a read: no call
  EXPECT_EQ(modbus_write_register(plc.ctx(), 5, 1), -1);  // refused: no call
  // The server answers this connection's requests in order on one thread: once this read is
  // answered, every call for the writes before it has returned.
  EXPECT_EQ(plc.holding(reg("command_seq").address), 1);
  const auto calls = writes();
  ASSERT_EQ(calls.size(), 2U);
  EXPECT_EQ(calls[0].function, 0x10);
  EXPECT_EQ(calls[0].table, Table::holding);
  EXPECT_EQ(calls[0].address, 10);
  EXPECT_EQ(calls[0].count, 18);
  EXPECT_TRUE(calls[0].write);
  EXPECT_EQ(calls[1].function, 0x05);
  EXPECT_EQ(calls[1].table, Table::coil);
  EXPECT_EQ(calls[1].address, reg("plate_present").address);
  EXPECT_EQ(calls[1].count, 1);
}

TEST_F(ModbusServerPlc, OnWriteSeesTheWriteAppliedAndMayTakeTheBank) {
  std::mutex mutex;
  std::vector<std::uint32_t> seqs;
  server_->on_write([&](const RequestRange&) {
    // Outside the lock: the owner may read the bank from here.
    const auto seq = server_->with_bank([](RegisterBank& bank) { return bank.raw("command_seq"); });
    std::lock_guard lock(mutex);
    seqs.push_back(seq);
  });
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  ASSERT_EQ(modbus_write_register(plc.ctx(), reg("command_seq").address, 9), 1);
  EXPECT_EQ(plc.holding(reg("command_seq").address), 9);
  std::lock_guard lock(mutex);
  ASSERT_EQ(seqs.size(), 1U);
  EXPECT_EQ(seqs[0], 9U);
}

// === Connections

TEST_F(ModbusServerPlc, AHalfFrameOnOneConnectionDoesNotStallAnother) {
  Client plc(port(), 300);  // shorter than the time a half frame is waited for
  ASSERT_TRUE(plc.connected());
  const int stalled = raw_connect(port());
  ASSERT_GE(stalled, 0);
  const std::uint8_t half[] = {0x00, 0x02, 0x00, 0x00, 0x00, 0x06, 0x01, 0x03};
  ASSERT_EQ(write(stalled, half, sizeof half), static_cast<ssize_t>(sizeof half));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  for (int i = 0; i < 3; ++i) EXPECT_EQ(plc.holding(reg("plc_heartbeat").address), 0) << i;
  // The half frame is given up on: that connection is closed, the other keeps being served.
  EXPECT_TRUE(closed_by_server(stalled, 5));
  close(stalled);
  EXPECT_EQ(plc.holding(reg("plc_heartbeat").address), 0);
  EXPECT_TRUE(wait_until([&] { return server_->counters().dropped == 1; }, 2));
}

TEST_F(ModbusServerPlc, ABrokenHeaderClosesThatConnectionOnly) {
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  const int broken = raw_connect(port());
  ASSERT_GE(broken, 0);
  // Protocol id 0x1234: not Modbus.
  const std::uint8_t frame[] = {0x00, 0x01, 0x12, 0x34, 0x00, 0x06, 0x01, 0x03, 0, 0, 0, 1};
  ASSERT_EQ(write(broken, frame, sizeof frame), static_cast<ssize_t>(sizeof frame));
  EXPECT_TRUE(closed_by_server(broken, 2));
  close(broken);
  EXPECT_EQ(plc.holding(reg("plc_heartbeat").address), 0);
  EXPECT_TRUE(wait_until([&] { return server_->counters().dropped == 1; }, 2));
}

TEST_F(ModbusServerPlc, TwoRequestsInOneSegmentAreBothAnswered) {
  const int fd = raw_connect(port());
  ASSERT_GE(fd, 0);
  // Read heartbeat (tid 1), then write it to 0x0102 (tid 2), in one send.
  const std::uint8_t two[] = {0x00, 0x01, 0, 0, 0x00, 0x06, 0x01, 0x03, 0, 0, 0, 1,
                              0x00, 0x02, 0, 0, 0x00, 0x06, 0x01, 0x06, 0, 0, 1, 2};
  ASSERT_EQ(write(fd, two, sizeof two), static_cast<ssize_t>(sizeof two));
  std::vector<std::uint8_t> got;
  ASSERT_TRUE(wait_until(
      [&] {
        std::uint8_t buffer[64];
        const ssize_t n = recv(fd, buffer, sizeof buffer, MSG_DONTWAIT);
        if (n > 0) got.insert(got.end(), buffer, buffer + n);
        return got.size() >= 11 + 12;
      },
      2));
  close(fd);
  ASSERT_EQ(got.size(), 23U);
  EXPECT_EQ(got[1], 0x01);  // the read's reply first
  EXPECT_EQ(got[7], 0x03);
  EXPECT_EQ(got[12], 0x02);
  EXPECT_EQ(got[18], 0x06);
  EXPECT_EQ(server_->with_bank([](RegisterBank& bank) { return bank.raw("plc_heartbeat"); }),
            0x0102U);
}

TEST_F(ModbusServerPlc, TheConnectionBeyondMaxClientsIsClosedAndTheOthersServed) {
  server_.reset();
  ServerOptions options;
  options.max_clients = 2;
  start(plc_map(), options);
  Client first(port()), second(port());
  ASSERT_TRUE(first.connected() && second.connected());
  EXPECT_EQ(first.holding(0), 0);
  EXPECT_EQ(second.holding(0), 0);
  const int third = raw_connect(port());
  ASSERT_GE(third, 0);
  EXPECT_TRUE(closed_by_server(third, 2));
  close(third);
  EXPECT_EQ(first.holding(0), 0);
  EXPECT_EQ(second.holding(0), 0);
  const auto c = server_->counters();
  EXPECT_EQ(c.connections, 3U);
  EXPECT_EQ(c.refused, 1U);
  EXPECT_EQ(c.clients, 2U);
  // A place freed is taken again.
  modbus_close(second.ctx());
  ASSERT_TRUE(wait_until([&] { return server_->counters().clients == 1; }, 2));
  Client again(port());
  EXPECT_EQ(again.holding(0), 0);
}

TEST_F(ModbusServerPlc, StopWithClientsConnectedReturnsPromptlyAndClosesThem) {
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  EXPECT_EQ(plc.holding(0), 0);
  const int stalled = raw_connect(port());
  const std::uint8_t half[] = {0x00, 0x02, 0x00, 0x00, 0x00, 0x06, 0x01};
  ASSERT_EQ(write(stalled, half, sizeof half), static_cast<ssize_t>(sizeof half));
  ASSERT_TRUE(wait_until([&] { return server_->counters().clients == 2; }, 2));
  const auto t0 = Clock::now();
  server_->stop();
  // A bound for a hang, not a speed: a stop that waited on its clients would not return.
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 1.0);
  EXPECT_TRUE(closed_by_server(stalled, 1));
  close(stalled);
  EXPECT_EQ(plc.holding(0), -1);
  EXPECT_EQ(server_->counters().clients, 0U);
  server_->stop();  // twice is harmless
}

TEST_F(ModbusServerPlc, EndpointAndCountersSayWhatHappened) {
  EXPECT_EQ(server_->endpoint(), "127.0.0.1:" + std::to_string(port()));
  Client plc(port());
  ASSERT_TRUE(plc.connected());
  EXPECT_EQ(plc.holding(0), 0);
  EXPECT_EQ(plc.holding(2), -1);
  // Counted once the reply has gone out, so perhaps just after the client has it.
  ASSERT_TRUE(wait_until([&] { return server_->counters().exceptions == 1; }, 2));
  const auto c = server_->counters();
  EXPECT_EQ(c.connections, 1U);
  EXPECT_EQ(c.requests, 1U);
  EXPECT_EQ(c.exceptions, 1U);
  EXPECT_EQ(c.clients, 1U);
  EXPECT_EQ(c.dropped, 0U);
}

TEST_F(ModbusServerPlc, APortInUseIsUnavailableNamingHostAndPort) {
  ServerOptions options;
  options.port = port();
  auto second = ModbusServer::start(plc_map(), options);
  ASSERT_FALSE(second);
  EXPECT_EQ(second.error().code, hullform::ErrorCode::Unavailable);
  EXPECT_NE(second.error().message.find("127.0.0.1:" + std::to_string(port())), std::string::npos)
      << second.error().message;
}

// === The request hook (TcpServer), as the simulated devices use it

// Answers from a bank; holds requests for holding address 1 for hold_ms, never answers
// address 28, records connects and disconnects.
class HookedBank final : public hullform::drivers::RequestHandler {
 public:
  explicit HookedBank(int hold_ms) : bank_(plc_map()), hold_ms_(hold_ms) {}
  std::optional<std::chrono::milliseconds> hold(
      const hullform::drivers::ServerRequest& request) override {
    const auto pdu = request.pdu();
    const int address = (pdu[1] << 8) | pdu[2];
    if (address == 28) return std::nullopt;
    if (address != 1) return std::chrono::milliseconds(0);
    held_ = true;
    return std::chrono::milliseconds(hold_ms_);
  }
  void answer(hullform::drivers::ServerRequest& request) override {
    RequestRange range;
    if (auto refused = bank_.check(request.pdu(), range)) {
      request.reply_exception(*refused);
    } else {
      request.reply(bank_.mapping());
    }
  }
  void connected(const std::string& peer) override {
    std::lock_guard lock(mutex_);
    log_.push_back("connected " + peer);
  }
  void disconnected(const std::string& peer, const std::string& reason) override {
    std::lock_guard lock(mutex_);
    log_.push_back("disconnected " + peer + " " + reason);
  }
  std::vector<std::string> log() {
    std::lock_guard lock(mutex_);
    return log_;
  }
  std::atomic<bool> held_{false};

 private:
  RegisterBank bank_;
  int hold_ms_;
  std::mutex mutex_;
  std::vector<std::string> log_;
};

TEST(ModbusServerHook, AHeldRequestHoldsItsConnectionOnly) {
  HookedBank hook(1000);
  auto server = hullform::drivers::TcpServer::bind({}, hook);
  ASSERT_TRUE(server) << server.error().message;
  (*server)->serve();
  const int port = (*server)->port();
  std::atomic<bool> slow_answered{false};
  int slow_value = -2;
  std::thread slow([&] {
    Client patient(port, 3000);
    slow_value = patient.holding(1);
    slow_answered = true;
  });
  ASSERT_TRUE(wait_until([&] { return hook.held_.load(); }, 2));
  Client other(port, 500);
  EXPECT_EQ(other.holding(0), 0);
  EXPECT_FALSE(slow_answered.load());  // still held while the other was answered
  slow.join();
  EXPECT_EQ(slow_value, 0);  // and answered once the hold is over
}

TEST(ModbusServerHook, AnUnansweredRequestLeavesTheConnectionOpen) {
  HookedBank hook(0);
  auto server = hullform::drivers::TcpServer::bind({}, hook);
  ASSERT_TRUE(server) << server.error().message;
  (*server)->serve();
  Client plc((*server)->port(), 200);
  EXPECT_EQ(plc.holding(28), -1);
  EXPECT_EQ(errno, ETIMEDOUT);
  modbus_flush(plc.ctx());
  EXPECT_EQ(plc.holding(0), 0);  // the same connection, answered again
  EXPECT_EQ((*server)->counters().connections, 1U);
}

TEST(ModbusServerHook, DropConnectionsClosesTheOpenOnesWithTheReason) {
  HookedBank hook(0);
  auto server = hullform::drivers::TcpServer::bind({}, hook);
  ASSERT_TRUE(server) << server.error().message;
  (*server)->serve();
  const int port = (*server)->port();
  {
    Client plc(port);
    EXPECT_EQ(plc.holding(0), 0);
    (*server)->drop_connections("dropped by a fault");
    EXPECT_TRUE(wait_until([&] { return (*server)->counters().clients == 0; }, 2));
    EXPECT_EQ(plc.holding(0), -1);
  }
  Client again(port);
  EXPECT_EQ(again.holding(0), 0);  // a connection made after the drop is served
  const auto log = hook.log();
  ASSERT_GE(log.size(), 3U);
  EXPECT_EQ(log[0].rfind("connected 127.0.0.1:", 0), 0U) << log[0];
  EXPECT_NE(log[1].find(" dropped by a fault"), std::string::npos) << log[1];
  EXPECT_EQ(log[1].rfind("disconnected 127.0.0.1:", 0), 0U) << log[1];
  EXPECT_EQ(log[2].rfind("connected 127.0.0.1:", 0), 0U) << log[2];
  (*server)->stop();
  EXPECT_NE(hook.log().back().find(" shutdown"), std::string::npos) << hook.log().back();
}

// === Foreign peers

TEST_F(ModbusServerPlc, MbpollReadsAndWritesThePlcRegistersAtTheirDocumentedAddresses) {
  TestDir dir("hullform-modbus-server");
  server_->with_bank([](RegisterBank& bank) {
    bank.set_raw("host_heartbeat", 321);
    bank.set_number("last_max_mm", 12.5);
    bank.set_number("last_rms_mm", 2.25);
  });
  const std::string target = " -1 -o 2 127.0.0.1 -p " + std::to_string(port());
  // Input register 10 (host_heartbeat), PDU addressing (-0).
  auto run = run_command("mbpoll", "-m tcp -a 1 -0 -t 3 -r 10 -c 1" + target, dir);
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("[10]: \t321"), std::string::npos) << run.out;
  // The two f32 at input 22 and 24, high word first (-B).
  run = run_command("mbpoll", "-m tcp -a 1 -0 -t 3:float -B -r 22 -c 2" + target, dir);
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("[22]: \t12.5"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("[24]: \t2.25"), std::string::npos) << run.out;
  // Writes: plc_heartbeat (holding 0), estop_ok (coil 1).
  run = run_command("mbpoll", "-m tcp -a 1 -0 -t 4 -r 0" + target + " 4242", dir);
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  run = run_command("mbpoll", "-m tcp -a 1 -0 -t 0 -r 1" + target + " 1", dir);
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  server_->with_bank([](RegisterBank& bank) {
    EXPECT_EQ(bank.raw("plc_heartbeat"), 4242U);
    EXPECT_TRUE(bank.bit("estop_ok"));
    EXPECT_FALSE(bank.bit("heater_permission"));
  });
  // Outside every entry: mbpoll reports the exception.
  run = run_command("mbpoll", "-m tcp -a 1 -0 -t 4 -r 2 -c 1" + target, dir);
  const bool refused = run.out.find("Illegal data address") != std::string::npos ||
                       run.err.find("Illegal data address") != std::string::npos;
  EXPECT_TRUE(refused) << run.out << run.err;
}

TEST_F(ModbusServerPlc, DebiansPymodbusReadsAndWritesThePlcRegistersAtTheirDocumentedAddresses) {
  TestDir dir("hullform-modbus-server");
  server_->with_bank([](RegisterBank& bank) {
    bank.set_text("device_name", "hullformd");
    bank.set_raw("map_version", 1);
    bank.set_raw("state", 4);
    bank.set_number("last_max_mm", 8.75);
    bank.set_number("last_rms_mm", 1.5);
    bank.set_bit("alarm_active", true);
  });
  const auto run = run_command(
      "/usr/bin/python3",
      std::string(HULLFORM_TEST_SOURCE_DIR) + "/pymodbus_plc.py " + std::to_string(port()), dir);
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  const auto seen = nlohmann::json::parse(run.out);
  EXPECT_EQ(seen["device_name"], "hullformd");
  EXPECT_EQ(seen["map_version"], nlohmann::json::array({1}));
  EXPECT_EQ(seen["state"], nlohmann::json::array({4}));
  EXPECT_DOUBLE_EQ(seen["last_max_mm"].get<double>(), 8.75);
  EXPECT_DOUBLE_EQ(seen["last_rms_mm"].get<double>(), 1.5);
  EXPECT_EQ(seen["discrete"], nlohmann::json::array({0, 0, 1}));
  EXPECT_EQ(seen["heartbeat_written"], true);
  EXPECT_EQ(seen["command_written"], true);
  EXPECT_EQ(seen["coils_written"], true);
  EXPECT_EQ(seen["coils"], nlohmann::json::array({1, 1, 0}));
  EXPECT_EQ(seen["command"], nlohmann::json::array({2, 7}));
  EXPECT_EQ(seen["gap_exception"], 2);
  server_->with_bank([](RegisterBank& bank) {
    EXPECT_EQ(bank.raw("plc_heartbeat"), 4711U);
    const auto& plate_id = bank.entry("plate_id");
    auto text = hullform::drivers::decode_text(plate_id, bank.words("plate_id"), plate_id.address);
    ASSERT_TRUE(text);
    EXPECT_EQ(*text, "P-1001");
    EXPECT_EQ(bank.raw("command"), 2U);
    EXPECT_EQ(bank.raw("command_seq"), 7U);
    EXPECT_TRUE(bank.bit("heater_permission"));
    EXPECT_TRUE(bank.bit("estop_ok"));
    EXPECT_FALSE(bank.bit("plate_present"));
  });
}

}  // namespace
