/// \file
/// bench/links: register throughput and request latency of a scan transfer over loopback TCP,
/// the drivers' link (hullform_drivers) side by side with a plain libmodbus loop reading the
/// same registers in the same requests (the protocol's limit on this machine).
///
/// The transfer is the gantry map's paged scan buffer: for each page of 160 points, one write
/// of the page select, then the page block (echo, count, CRC-32, 480 f32 coordinates, 160
/// profile indices: 1124 registers in 9 reads of at most 125). The peer is a libmodbus TCP
/// server in this process, on its own thread.
///
/// Usage: bench/links [--points N]... [--runs R]   (default: 1433 and 100000 points, 3 runs;
/// the median run is printed)

#include <arpa/inet.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "hullform/drivers/link.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using hullform::Result;
using namespace hullform::drivers;

constexpr int kPointsPerPage = 160;
constexpr int kPageSelect = 40;    // gantry.yaml: scan_page (holding)
constexpr int kPageBuffer = 1000;  // gantry.yaml: scan_page_echo .. scan_page_profile (input)
constexpr int kPageRegisters = 1124;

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

// The peer: one connection at a time, every request answered from one mapping.
class Server {
 public:
  explicit Server(int port) : port_(port) {
    ctx_ = modbus_new_tcp("127.0.0.1", port);
    mapping_ = modbus_mapping_new(0, 0, 100, kPageBuffer + kPageRegisters);
    for (int i = 0; i < kPageBuffer + kPageRegisters; ++i)
      mapping_->tab_input_registers[i] = static_cast<std::uint16_t>(i * 7);
    listen_ = modbus_tcp_listen(ctx_, 1);
    thread_ = std::thread([this] { serve(); });
  }
  ~Server() {
    stop_ = true;
    shutdown(listen_, SHUT_RDWR);
    close(listen_);
    thread_.join();
    modbus_mapping_free(mapping_);
    modbus_free(ctx_);
  }

 private:
  void serve() {
    std::vector<std::uint8_t> query(MODBUS_TCP_MAX_ADU_LENGTH);
    while (!stop_) {
      int fd = listen_;
      if (modbus_tcp_accept(ctx_, &fd) < 0) return;
      while (true) {
        const int n = modbus_receive(ctx_, query.data());
        if (n < 0) break;
        if (n > 0) modbus_reply(ctx_, query.data(), n, mapping_);
      }
      close(modbus_get_socket(ctx_));
    }
  }
  int port_;
  modbus_t* ctx_ = nullptr;
  modbus_mapping_t* mapping_ = nullptr;
  int listen_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

struct Figures {
  double seconds = 0;
  std::size_t registers = 0;
  std::size_t requests = 0;
  double p50_ms = 0, p99_ms = 0;
};

int pages_of(int points) { return (points + kPointsPerPage - 1) / kPointsPerPage; }

Figures plain_loop(int port, int points) {
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", port);
  modbus_set_response_timeout(ctx, 1, 0);
  modbus_connect(ctx);
  std::vector<std::uint16_t> page(kPageRegisters);
  std::vector<double> latencies;
  Figures f;
  const auto start = Clock::now();
  for (int k = 0; k < pages_of(points); ++k) {
    auto t = Clock::now();
    const std::uint16_t select = static_cast<std::uint16_t>(k);
    if (modbus_write_registers(ctx, kPageSelect, 1, &select) != 1) std::abort();
    latencies.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t).count());
    for (int done = 0; done < kPageRegisters; done += 125) {
      const int n = std::min(125, kPageRegisters - done);
      t = Clock::now();
      if (modbus_read_input_registers(ctx, kPageBuffer + done, n, page.data() + done) != n)
        std::abort();
      latencies.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t).count());
    }
    f.registers += kPageRegisters + 1;
  }
  f.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  modbus_close(ctx);
  modbus_free(ctx);
  f.requests = latencies.size();
  std::sort(latencies.begin(), latencies.end());
  f.p50_ms = latencies[latencies.size() / 2];
  f.p99_ms = latencies[std::min(latencies.size() - 1, latencies.size() * 99 / 100)];
  return f;
}

// `per_page`: one job a page, each result posted back to the io_context (how a caller that
// wants progress would use it); otherwise the whole transfer in one job, as gantry_collect.
Figures driver(int port, int points, bool per_page) {
  boost::asio::io_context io;
  LinkOptions o;
  o.port = port;
  o.response_timeout = std::chrono::milliseconds(1000);
  Link link(io, o);
  auto page_job = [](Session& s, int k) -> Result<std::size_t> {
    const std::uint16_t select = static_cast<std::uint16_t>(k);
    if (auto w = s.write_registers(1, kPageSelect, std::span(&select, 1)); !w)
      return tl::unexpected(w.error());
    auto words = s.read_registers(1, Table::input, kPageBuffer, kPageRegisters);
    if (!words) return tl::unexpected(words.error());
    return words->size() + 1;
  };
  // Connect first, outside the timing (the plain loop connects before its clock too).
  if (!run_job<std::size_t>(io, link, [&](Session& s) { return page_job(s, 0); })) std::abort();
  const auto before = link.counters();
  Figures f;
  const auto start = Clock::now();
  if (per_page) {
    for (int k = 0; k < pages_of(points); ++k) {
      auto r = run_job<std::size_t>(io, link, [&, k](Session& s) { return page_job(s, k); });
      if (!r) std::abort();
      f.registers += *r;
    }
  } else {
    auto r = run_job<std::size_t>(io, link, [&](Session& s) -> Result<std::size_t> {
      std::size_t total = 0;
      for (int k = 0; k < pages_of(points); ++k) {
        auto n = page_job(s, k);
        if (!n) return n;
        total += *n;
      }
      return total;
    });
    if (!r) std::abort();
    f.registers = *r;
  }
  f.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  const auto c = link.counters();
  f.requests = c.requests - before.requests;
  f.p50_ms = c.latency_p50_ms;  // over the link's last 4096 requests
  f.p99_ms = c.latency_p99_ms;
  return f;
}

void print(const char* name, const Figures& f, double plain_rate) {
  const double rate = static_cast<double>(f.registers) / f.seconds;
  std::printf(
      "  %-28s %8.3f s  %7zu requests  %9.0f registers/s  %5.1f %% of plain  "
      "p50 %.3f ms  p99 %.3f ms\n",
      name, f.seconds, f.requests, rate, 100 * rate / plain_rate, f.p50_ms, f.p99_ms);
}

Figures median(std::vector<Figures> runs) {
  std::sort(runs.begin(), runs.end(),
            [](const Figures& a, const Figures& b) { return a.seconds < b.seconds; });
  return runs[runs.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> sizes;
  int runs = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--points" && i + 1 < argc) {
      sizes.push_back(std::atoi(argv[++i]));
    } else if (arg == "--runs" && i + 1 < argc) {
      runs = std::max(1, std::atoi(argv[++i]));
    } else {
      std::fprintf(stderr, "usage: bench/links [--points N]... [--runs R]\n");
      return 2;
    }
  }
  if (sizes.empty()) sizes = {1433, 100000};
  const int port = free_port();
  Server server(port);
  std::printf("bench/links: scan transfer over loopback TCP (libmodbus %s), median of %d runs\n",
              LIBMODBUS_VERSION_STRING, runs);
  for (const int points : sizes) {
    std::vector<Figures> plain, one_job, job_per_page;
    for (int r = 0; r < runs; ++r) {
      plain.push_back(plain_loop(port, points));
      one_job.push_back(driver(port, points, false));
      job_per_page.push_back(driver(port, points, true));
    }
    const Figures p = median(plain);
    const double plain_rate = static_cast<double>(p.registers) / p.seconds;
    std::printf("%d points (%d pages of %d, %d registers a page):\n", points, pages_of(points),
                kPointsPerPage, kPageRegisters + 1);
    print("plain libmodbus loop", p, plain_rate);
    print("driver, one job", median(one_job), plain_rate);
    print("driver, a job per page", median(job_per_page), plain_rate);
  }
  return 0;
}
