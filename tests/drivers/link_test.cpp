// The link layer and the devices against the real `hullform-sim serve` over TCP: what the
// driver does is judged by what the simulator saw (its --events log) wherever it logs it.

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <boost/asio/steady_timer.hpp>
#include <cmath>
#include <thread>

#include "hullform/drivers/device.hpp"
#include "peers.hpp"

namespace {

namespace fs = std::filesystem;
using namespace hullform::drivers;
using hullform::ErrorCode;
using hullform::Result;
using hullform::test::Sim;
using hullform::test::wait_until;
using std::chrono::milliseconds;

RegisterMap map_of(const char* name) {
  auto map = load_register_map(fs::path(HULLFORM_REGISTERS_DIR) / name);
  if (!map) throw std::runtime_error(map.error().message);
  return *map;
}

// A Modbus TCP proxy in front of the gantry that loses one reply: the first read of the scan
// page buffer while page `drop_page` is selected. It tallies the buffer reads per page, so the
// test sees on the wire which pages the driver read again.
class PageDroppingProxy {
 public:
  PageDroppingProxy(int upstream_port, int page_select_address, int buffer_address, int drop_page)
      : upstream_(upstream_port),
        select_(page_select_address),
        buffer_(buffer_address),
        drop_page_(drop_page) {
    listen_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    bind(listen_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t n = sizeof a;
    getsockname(listen_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
    listen(listen_, 4);
    thread_ = std::thread([this] { accept_loop(); });
  }
  ~PageDroppingProxy() {
    shutdown(listen_, SHUT_RDWR);
    close(listen_);
    thread_.join();
    for (auto& t : connections_) t.join();
  }
  int port() const { return port_; }
  std::map<int, int> buffer_reads() {
    std::lock_guard lock(mutex_);
    return reads_;
  }

 private:
  static bool read_all(int fd, std::uint8_t* p, std::size_t n) {
    while (n > 0) {
      const ssize_t got = ::read(fd, p, n);
      if (got <= 0) return false;
      p += got;
      n -= static_cast<std::size_t>(got);
    }
    return true;
  }
  // One MBAP frame: the 7-byte header, then length - 1 bytes of PDU.
  static bool frame(int fd, std::vector<std::uint8_t>& out) {
    out.resize(7);
    if (!read_all(fd, out.data(), 7)) return false;
    const int length = (out[4] << 8) | out[5];
    if (length < 1 || length > 254) return false;
    out.resize(static_cast<std::size_t>(6 + length));
    return read_all(fd, out.data() + 7, static_cast<std::size_t>(length - 1));
  }
  void accept_loop() {
    while (true) {
      const int client = accept(listen_, nullptr, nullptr);
      if (client < 0) return;
      connections_.emplace_back([this, client] { serve(client); });
    }
  }
  void serve(int client) {
    const int server = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(upstream_));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(server, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
      std::vector<std::uint8_t> request, reply;
      while (frame(client, request)) {
        const int function = request[7];
        const int address = (request[8] << 8) | request[9];
        bool drop = false;
        {
          std::lock_guard lock(mutex_);
          if (function == 0x10 && address == select_) page_ = (request[13] << 8) | request[14];
          if (function == 0x04 && address == buffer_) {
            ++reads_[page_];
            drop = page_ == drop_page_ && !dropped_;
            dropped_ = dropped_ || drop;
          }
        }
        if (::write(server, request.data(), request.size()) < 0 || !frame(server, reply)) break;
        if (drop) continue;  // the reply is lost on the way
        if (::write(client, reply.data(), reply.size()) < 0) break;
      }
    }
    close(server);
    close(client);
  }

  int upstream_, select_, buffer_, drop_page_;
  int listen_ = -1, port_ = 0;
  std::thread thread_;
  std::vector<std::thread> connections_;
  std::mutex mutex_;
  int page_ = -1;
  bool dropped_ = false;
  std::map<int, int> reads_;
};

class Links : public ::testing::Test {
 protected:
  LinkOptions tcp(int port, int timeout_ms = 200) const {
    LinkOptions o;
    o.host = "127.0.0.1";
    o.port = port;
    o.response_timeout = milliseconds(timeout_ms);
    o.backoff_min_s = 0.05;
    o.backoff_max_s = 0.4;
    return o;
  }
  template <typename T>
  Result<T> run(Link& link, const RegisterMap& map, std::function<Result<T>(DeviceIo&)> f,
                int unit = 1) {
    return run_job<T>(io_, link, [&, f](Session& s) {
      DeviceIo dev(s, map, unit);
      return f(dev);
    });
  }
  Result<double> number(Link& link, const RegisterMap& map, const char* name) {
    return run<double>(link, map, [name](DeviceIo& d) { return d.number(name); });
  }
  // The fault scripts fire at the head's reset: the reset is only sent (nothing polls it, so
  // the first request after the fault is the test's own).
  void trigger_fault(Link& link) {
    ASSERT_TRUE(
        run<Command>(link, head_map_, [](DeviceIo& d) { return send_command(d, "reset", {}); }));
    ASSERT_TRUE(wait_until([&] { return sim_->count("head", "fault") == 1; }, 5));
  }
  void TearDown() override {
    if (!sim_) return;
    // The simulator writes its state files as it exits: stop it before removing its folder.
    sim_->stop();
    std::error_code ignored;
    if (!HasFailure()) fs::remove_all(sim_->dir(), ignored);
  }
  // A one-pass job along X through the middle of the plate, on its top face.
  HeadJob job(std::uint32_t id, double length_mm, double speed_mm_s) const {
    std::ifstream in(sim_->dir() / "state" / "plate.ply");
    std::string line;
    while (std::getline(in, line) && line != "end_header") {
    }
    double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9, z = 0, x, y, zz;
    while (in >> x >> y >> zz) {
      x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
      z = zz;
    }
    const double cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
    HeadPass p;
    p.index = 0;
    p.power_kw = 30;
    p.path_mm = {{cx - length_mm / 2, cy, z}, {cx, cy, z}, {cx + length_mm / 2, cy, z}};
    p.speed_mm_s = {speed_mm_s, speed_mm_s};
    HeadJob j;
    j.job_id = id;
    j.passes = {p};
    return j;
  }

  boost::asio::io_context io_;
  RegisterMap gantry_map_ = map_of("gantry.yaml");
  RegisterMap head_map_ = map_of("head.yaml");
  std::unique_ptr<Sim> sim_;
};

TEST_F(Links, ResultsArePostedToTheIoContextWhichKeepsRunning) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 50);
  Link link(io_, tcp(sim_->port("head")));
  int ticks = 0;
  boost::asio::steady_timer timer(io_);
  std::function<void()> tick = [&] {
    ++ticks;
    timer.expires_after(milliseconds(1));
    timer.async_wait([&](auto) { tick(); });
  };
  tick();
  std::optional<Result<std::string>> name;
  std::thread::id delivered_on;
  link.submit<std::string>(
      [&](Session& s) -> Result<std::string> {
        DeviceIo d(s, head_map_, 1);
        // Slow on purpose: a thousand transactions while the io_context keeps ticking.
        for (int i = 0; i < 1000; ++i)
          if (auto r = d.number("device_heartbeat"); !r) return tl::unexpected(r.error());
        auto words = s.read_registers(1, Table::input, 0, 8);
        if (!words) return tl::unexpected(words.error());
        return decode_text(**head_map_.get("device_name"), *words, 0);
      },
      [&](Result<std::string> r) {
        name = std::move(r);
        delivered_on = std::this_thread::get_id();
      });
  const int ticks_before = ticks;
  while (!name) io_.run_one();
  timer.cancel();
  ASSERT_TRUE(*name) << name->error().message;
  EXPECT_EQ(**name, "heating-head");
  EXPECT_EQ(delivered_on, std::this_thread::get_id());
  EXPECT_GT(ticks - ticks_before, 1);  // the io_context was not blocked by the link
  const auto c = link.counters();
  EXPECT_EQ(c.requests, 1001u);
  EXPECT_EQ(c.good, 1001u);
  EXPECT_TRUE(c.up);
  EXPECT_GT(c.latency_p50_ms, 0.0);
  EXPECT_LE(c.latency_p50_ms, c.latency_p99_ms);
  EXPECT_EQ(sim_->count("head", "connected"), 1);
}

TEST_F(Links, ABlockTransferIsSplitAtTheProtocolsLimits) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 50);
  Link link(io_, tcp(sim_->port("head")));
  // pass_path_mm is 600 registers: 5 writes of <= 123 and 5 reads of <= 125.
  std::vector<double> path(300);
  for (std::size_t i = 0; i < path.size(); ++i) path[i] = 0.5 * static_cast<double>(i);
  auto back =
      run<std::vector<double>>(link, head_map_, [&](DeviceIo& d) -> Result<std::vector<double>> {
        if (auto w = d.write("pass_path_mm", path); !w) return tl::unexpected(w.error());
        return d.numbers("pass_path_mm");
      });
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(*back, path);
  EXPECT_EQ(link.counters().requests, 10u);
}

TEST_F(Links, APeerKilledAndRestartedIsReconnectedWithinTheBackoffCapWithoutAHotLoop) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 50);
  Link link(io_, tcp(sim_->port("head")));
  ASSERT_TRUE(attach_heartbeat(link, head_map_, 1, milliseconds(50)));
  ASSERT_TRUE(wait_until([&] { return link.counters().up; }, 5));
  sim_->kill_hard();
  ASSERT_TRUE(wait_until([&] { return !link.counters().up; }, 5));
  const auto attempts_at_down = link.counters().connect_attempts;
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const auto attempts_during = link.counters().connect_attempts - attempts_at_down;
  // Backoff 0.05 s doubling to 0.4 s: about 7 attempts in 1.5 s; a hot loop makes thousands.
  EXPECT_GE(attempts_during, 3u);
  EXPECT_LE(attempts_during, 12u);
  sim_->start("events-restarted.jsonl");
  const auto back_at = hullform::test::Clock::now();
  ASSERT_TRUE(wait_until([&] { return link.counters().up; }, 5))
      << link.counters().connect_attempts << " attempts, " << link.counters().transport_errors
      << " transport errors, " << link.counters().requests << " requests";
  const double back_s =
      std::chrono::duration<double>(hullform::test::Clock::now() - back_at).count();
  EXPECT_LT(back_s, 0.4 * 1.2 + 1.0);  // the cap (jittered) and one response timeout
  EXPECT_GE(link.counters().reconnects, 1u);
  // The restarted simulator saw the driver connect and its heartbeat keep it fresh.
  EXPECT_EQ(sim_->count("head", "connected"), 1);
  EXPECT_EQ(sim_->count("head", "heartbeat_lost"), 0);
}

TEST_F(Links, AFrozenPeerTakesTheLinkDownAlthoughConnectsSucceed) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 50,
                               "- at: {event: command, name: reset}\n"
                               "  device: head\n  action: freeze\n  for_s: 30\n");
  Link link(io_, tcp(sim_->port("head"), 100));
  trigger_fault(link);
  ASSERT_TRUE(link.counters().up);
  const auto before = link.counters();
  int requests_until_down = 0;
  while (link.counters().up && requests_until_down < 10) {
    auto r = number(link, head_map_, "device_heartbeat");
    EXPECT_FALSE(r);
    if (!r) {
      EXPECT_EQ(r.error().code, ErrorCode::Timeout) << r.error().message;
    }
    ++requests_until_down;
  }
  // Down after timeouts_before_down (2) timeouts, i.e. within 2 x 100 ms of I/O.
  EXPECT_EQ(requests_until_down, 2);
  const auto down = link.counters();
  EXPECT_EQ(down.timeouts - before.timeouts, 2u);
  // The kernel backlog accepted the reconnect in between: the peer saw two connections.
  EXPECT_EQ(down.connect_attempts - before.connect_attempts, 1u);
  EXPECT_EQ(down.transport_errors, before.transport_errors);
  // While down, requests fail at once until the backoff allows the next attempt.
  auto fast = number(link, head_map_, "device_heartbeat");
  ASSERT_FALSE(fast);
  EXPECT_EQ(fast.error().code, ErrorCode::Unavailable);
  EXPECT_NE(fast.error().message.find("link down"), std::string::npos) << fast.error().message;
  EXPECT_EQ(link.counters().requests, down.requests);
  EXPECT_GE(sim_->count("head", "connected"), 2);
}

TEST_F(Links, ALateReplyNeverReachesTheCallerAsAValue) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 50,
                               "- at: {event: command, name: reset}\n"
                               "  device: head\n  action: delay_replies\n  ms: 250\n"
                               "  for_s: 1.5\n");
  Link link(io_, tcp(sim_->port("head"), 100));
  trigger_fault(link);
  // Each round writes a new watchdog timeout and reads it back; a late reply to an earlier
  // read would show an older value.
  int good_rounds = 0, failed = 0;
  for (int i = 1; i <= 60; ++i) {
    const double value = 1000 + i;
    auto back = run<double>(link, head_map_, [&](DeviceIo& d) -> Result<double> {
      if (auto w = d.write("watchdog_timeout_ms", std::span(&value, 1)); !w)
        return tl::unexpected(w.error());
      return d.number("watchdog_timeout_ms");
    });
    if (back) {
      EXPECT_EQ(*back, value) << "round " << i;
      ++good_rounds;
    } else {
      ++failed;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  EXPECT_GT(failed, 0);
  EXPECT_GT(good_rounds, 0);
  EXPECT_TRUE(link.counters().up);
}

TEST_F(Links, AnExceptionReplyIsOneTypedErrorWithoutARetryStorm) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 50,
                               "- at: {event: command, name: reset}\n"
                               "  device: head\n  action: exception\n  code: 4\n  for_s: 30\n");
  Link link(io_, tcp(sim_->port("head")));
  trigger_fault(link);
  const auto before = link.counters();
  auto r = number(link, head_map_, "device_heartbeat");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::DeviceFault);
  EXPECT_NE(r.error().message.find("exception 04 (slave device failure)"), std::string::npos)
      << r.error().message;
  const auto after = link.counters();
  EXPECT_EQ(after.requests - before.requests, 1u);
  EXPECT_EQ(after.device_errors - before.device_errors, 1u);
  EXPECT_EQ(after.connect_attempts, before.connect_attempts);  // no reconnect for a refusal
  EXPECT_TRUE(after.up);                                       // the device answered
}

TEST_F(Links, ABusyReplyIsRetriedABoundedNumberOfTimes) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 50,
                               "- at: {event: command, name: reset}\n"
                               "  device: head\n  action: exception\n  code: 6\n  for_s: 30\n");
  auto options = tcp(sim_->port("head"));
  options.busy_retries = 2;
  options.busy_retry_delay = milliseconds(10);
  Link link(io_, options);
  trigger_fault(link);
  const auto before = link.counters();
  auto r = number(link, head_map_, "device_heartbeat");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::Unavailable);
  EXPECT_NE(r.error().message.find("busy"), std::string::npos) << r.error().message;
  EXPECT_EQ(link.counters().requests - before.requests, 3u);  // the first and two retries
}

TEST_F(Links, AStaleTransactionIdIsAProtocolErrorAndTheNextReadIsGood) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 50,
                               "- at: {event: command, name: reset}\n"
                               "  device: head\n  action: corrupt_transaction_id\n  count: 1\n");
  Link link(io_, tcp(sim_->port("head")));
  trigger_fault(link);
  auto bad = number(link, head_map_, "map_version");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ErrorCode::Unavailable);
  EXPECT_NE(bad.error().message.find("protocol error"), std::string::npos) << bad.error().message;
  EXPECT_EQ(link.counters().protocol_errors, 1u);
  auto r = number(link, head_map_, "map_version");
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(*r, 1);
}

TEST_F(Links, ACommandResentAfterADroppedLinkRunsOnce) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 20,
                               "- at: {event: command, name: start}\n"
                               "  device: head\n  action: drop_connection\n");
  Link link(io_, tcp(sim_->port("head")));
  ASSERT_TRUE(attach_heartbeat(link, head_map_, 1, milliseconds(100)));
  const HeadJob j = job(9, 200, 50);
  auto uploaded = run<bool>(link, head_map_, [&](DeviceIo& d) -> Result<bool> {
    if (auto r = head_upload(d, j, milliseconds(3000)); !r) return tl::unexpected(r.error());
    return true;
  });
  ASSERT_TRUE(uploaded) << uploaded.error().message;
  auto started = run<Command>(link, head_map_, [](DeviceIo& d) { return head_start(d, 0, 0); });
  // The link dropped right after the head took the start: whether the write's reply made it
  // or not, the caller does not know if the pass runs.
  Command start;
  if (started) {
    start = *started;
  } else {
    // The reply was lost: the command as it was sent is rebuilt from the head's next seq.
    FAIL() << "the start write itself failed: " << started.error().message;
  }
  // A fresh decision from above: resend, which reads command_ack_seq first.
  Result<CommandOutcome> again = hullform::make_error(ErrorCode::Internal, "not tried");
  ASSERT_TRUE(wait_until(
      [&] {
        again = run<CommandOutcome>(link, head_map_, [&](DeviceIo& d) { return resend(d, start); });
        return again.has_value();
      },
      5));
  EXPECT_FALSE(again->written);
  ASSERT_TRUE(wait_until([&] { return sim_->count("head", "pass_done") == 1; }, 20));
  EXPECT_EQ(sim_->count("head", "pass_started"), 1);
  EXPECT_EQ(sim_->count("head", "command",
                        [&](const nlohmann::json& e) {
                          return e["name"] == "start" && e["outcome"] == "accepted";
                        }),
            1);
  EXPECT_GE(sim_->count("head", "disconnected"), 1);
  auto progress = run<HeadProgress>(link, head_map_, [](DeviceIo& d) { return head_progress(d); });
  ASSERT_TRUE(progress) << progress.error().message;
  EXPECT_EQ(progress->job_id, 9u);
  EXPECT_EQ(progress->last_done_pass, 0);
  EXPECT_EQ(progress->passes_done, 1);
  EXPECT_FALSE(progress->heater_on);
}

TEST_F(Links, AScanComesBackThroughThePagesWithCountAndCrcChecked) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 2000);
  Link link(io_, tcp(sim_->port("gantry")));
  ASSERT_TRUE(attach_heartbeat(link, gantry_map_, 1, milliseconds(100)));
  auto scan = run<ScanResult>(link, gantry_map_, [](DeviceIo& d) -> Result<ScanResult> {
    if (auto h = gantry_home(d, milliseconds(5000)); !h) return tl::unexpected(h.error());
    ScanArea a{600, -600, 1700, 600, 25, 25};
    return gantry_scan(d, a, milliseconds(10000));
  });
  ASSERT_TRUE(scan) << scan.error().message;
  ASSERT_FALSE(scan->points_mm.empty());
  EXPECT_EQ(scan->pages, static_cast<int>((scan->points_mm.size() + 159) / 160));
  EXPECT_EQ(scan->pages_reread, 0);
  EXPECT_EQ(scan->profile.back() + 1, scan->profiles);
  for (const auto& p : scan->points_mm) {
    EXPECT_GE(p[0], 600 - 1e-3);
    EXPECT_LE(p[0], 1700 + 1e-3);
    EXPECT_NEAR(p[2], scan->points_mm.front()[2], 1e-3);  // the flat plate's top face
  }
  ASSERT_EQ(sim_->count("gantry", "scan_done"), 1);
  for (const auto& e : sim_->events())
    if (e["event"] == "scan_done") {
      EXPECT_EQ(e["points"], scan->points_mm.size());
    }
}

TEST_F(Links, ALostScanPageIsReadAgainAloneNotTheWholeScan) {
  sim_ = std::make_unique<Sim>(hullform::test::test_dir(""), 2000);
  PageDroppingProxy proxy(sim_->port("gantry"), (*gantry_map_.get("scan_page"))->address,
                          (*gantry_map_.get("scan_page_echo"))->address, 1);
  Link link(io_, tcp(proxy.port(), 200));
  ASSERT_TRUE(attach_heartbeat(link, gantry_map_, 1, milliseconds(100)));
  auto scan = run<ScanResult>(link, gantry_map_, [](DeviceIo& d) -> Result<ScanResult> {
    if (auto h = gantry_home(d, milliseconds(5000)); !h) return tl::unexpected(h.error());
    ScanArea a{600, -600, 1700, 600, 25, 25};
    return gantry_scan(d, a, milliseconds(10000));
  });
  ASSERT_TRUE(scan) << scan.error().message;
  ASSERT_GT(scan->pages, 3);
  EXPECT_EQ(scan->pages_reread, 1);
  const auto reads = proxy.buffer_reads();
  for (int page = 0; page < scan->pages; ++page) {
    EXPECT_EQ(reads.count(page) ? reads.at(page) : 0, page == 1 ? 2 : 1) << "page " << page;
  }
  EXPECT_EQ(link.counters().timeouts, 1u);
  for (const auto& e : sim_->events()) {
    if (e["event"] == "scan_done") {
      EXPECT_EQ(e["points"], scan->points_mm.size());
    }
  }
}

}  // namespace
