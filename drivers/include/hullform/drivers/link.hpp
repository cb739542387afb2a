#pragma once
/// \file
/// A Modbus link: one libmodbus context (a TCP endpoint or a serial bus) owned by its own
/// thread, the only code that calls libmodbus for it. Work goes in through a bounded queue as
/// jobs (a function of the link's Session, run on the link thread); each result is posted back
/// to the caller's io_context, which is never blocked.
///
/// Failures are classified as the libmodbus 3.1.6 measurements say:
/// - transport (ECONNRESET, EPIPE, EBADF, ECONNREFUSED, a failed connect): close, reconnect
///   with capped, jittered exponential backoff (0.2 s -> 5 s by default);
/// - timeout: flush; on TCP also reconnect, which is the one reliable way to drop a late
///   reply; `timeouts_before_down` timeouts in a row count as a transport failure;
/// - protocol (bad data, CRC, a stale transaction id): flush, reconnect on TCP;
/// - device exception: a typed DeviceFault, retried only for busy (06) / acknowledge (05).
/// The link is up only after a successful transaction: a frozen peer still accepts connects.
/// MODBUS_ERROR_RECOVERY_LINK is never used (it can block forever in 3.1.6).

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "hullform/config/cell.hpp"
#include "hullform/core/result.hpp"
#include "hullform/drivers/register_map.hpp"

namespace hullform::drivers {

using SteadyClock = std::chrono::steady_clock;

/// Quality of a value: good (read now), stale (older than the caller's limit), bad (the read
/// failed; the value must not be used).
enum class Quality { good, stale, bad };
[[nodiscard]] const char* to_string(Quality quality);

/// A value with the time it was read and its quality at that time.
template <typename T>
struct Sample {
  T value{};
  SteadyClock::time_point at{};
  Quality quality = Quality::bad;

  /// The quality when used at `now`: stale once older than `max_age`.
  [[nodiscard]] Quality quality_at(SteadyClock::time_point now,
                                   SteadyClock::duration max_age) const {
    if (quality == Quality::good && now - at > max_age) return Quality::stale;
    return quality;
  }
};

/// The class of a failed transaction (what the link does next).
enum class FailureClass { transport, timeout, protocol, device, local };
[[nodiscard]] const char* to_string(FailureClass failure);

struct LinkOptions {
  config::Transport transport = config::Transport::tcp;
  std::string host = "127.0.0.1";
  int port = 502;
  std::string serial;
  int baud = 19200;
  char parity = 'N';
  int data_bits = 8;
  int stop_bits = 1;
  bool rs485 = false;  ///< set RS-485 direction control (TIOCSRS485) after opening the port
  std::chrono::milliseconds response_timeout{300};
  double backoff_min_s = 0.2;
  double backoff_max_s = 5.0;
  /// Timeouts in a row after which the link (TCP) or the unit (RTU) counts as down.
  int timeouts_before_down = 2;
  std::size_t queue_capacity = 64;
  /// Retries of a request the device answered busy (06) or acknowledge (05).
  int busy_retries = 3;
  std::chrono::milliseconds busy_retry_delay{50};
};

/// The link options of a configured device (transport, endpoint, timeout).
[[nodiscard]] LinkOptions link_options(const config::DeviceConfig& device);

/// Figures of one link since it was opened.
struct LinkCounters {
  std::uint64_t requests = 0;  ///< transactions sent
  std::uint64_t good = 0;      ///< transactions answered
  std::uint64_t transport_errors = 0;
  std::uint64_t timeouts = 0;
  std::uint64_t protocol_errors = 0;
  std::uint64_t device_errors = 0;  ///< exception replies
  std::uint64_t connect_attempts = 0;
  std::uint64_t reconnects = 0;  ///< successful connects after the first
  std::uint64_t rejected = 0;    ///< jobs refused because the queue was full
  double latency_p50_ms = 0, latency_p90_ms = 0, latency_p99_ms = 0, latency_max_ms = 0;
  bool up = false;  ///< the last transaction succeeded
};

/// Synchronous access to the link, for jobs running on the link thread only. Block transfers
/// are split at the protocol's limits (split_transfer). Every call services the link's
/// heartbeats first.
class Session {
 public:
  virtual ~Session() = default;
  [[nodiscard]] virtual Result<std::vector<std::uint16_t>> read_registers(int unit, Table table,
                                                                          int address,
                                                                          int count) = 0;
  [[nodiscard]] virtual Result<void> write_registers(int unit, int address,
                                                     std::span<const std::uint16_t> words) = 0;
  [[nodiscard]] virtual Result<std::vector<std::uint8_t>> read_bits(int unit, Table table,
                                                                    int address, int count) = 0;
  /// Waits on the link thread (heartbeats keep being written); false when the link stops.
  virtual bool wait(SteadyClock::duration duration) = 0;
  /// The class of the last failure of this job's transactions, if any.
  [[nodiscard]] virtual std::optional<FailureClass> last_failure() const = 0;
  [[nodiscard]] virtual const std::string& endpoint() const = 0;
};

class Link {
 public:
  /// Starts the link thread; it connects on the first job or heartbeat.
  Link(boost::asio::io_context& io, LinkOptions options);
  ~Link();  ///< stops: queued jobs get Unavailable, the thread joins
  Link(const Link&) = delete;
  Link& operator=(const Link&) = delete;

  /// Queues `job`; `done` is posted to the io_context with its result (Unavailable at once,
  /// also posted, when the queue is full or the link stopped).
  template <typename T>
  void submit(std::function<Result<T>(Session&)> job, std::function<void(Result<T>)> done) {
    auto& io = io_;
    enqueue(
        [job = std::move(job), done, &io](Session* session) {
          Result<T> result = session != nullptr
                                 ? job(*session)
                                 : Result<T>(make_error(ErrorCode::Unavailable, "link stopped"));
          boost::asio::post(io, [done, r = std::move(result)]() mutable { done(std::move(r)); });
        },
        [done, &io](const Error& e) {
          boost::asio::post(io, [done, e] { done(tl::unexpected(e)); });
        });
  }

  /// Writes an incrementing u16 to `address` of `unit` every `period`, from the link thread
  /// (between jobs' transactions too), for the device's watchdog.
  void add_heartbeat(int unit, int address, std::chrono::milliseconds period);

  [[nodiscard]] LinkCounters counters() const;
  [[nodiscard]] const std::string& endpoint() const;
  void stop();

 private:
  using Task = std::function<void(Session*)>;
  void enqueue(Task task, std::function<void(const Error&)> refuse);
  struct Impl;
  boost::asio::io_context& io_;
  std::unique_ptr<Impl> impl_;
};

/// Runs `job` on `link` and waits for its result by running `io` (for command-line tools and
/// tests that have nothing else to do meanwhile).
template <typename T>
Result<T> run_job(boost::asio::io_context& io, Link& link, std::function<Result<T>(Session&)> job) {
  std::optional<Result<T>> out;
  link.submit<T>(std::move(job), [&out](Result<T> r) { out = std::move(r); });
  auto guard = boost::asio::make_work_guard(io);
  io.restart();
  while (!out && io.run_one() > 0) {
  }
  guard.reset();
  if (!out) return make_error(ErrorCode::Internal, "the io_context stopped before the job ended");
  return std::move(*out);
}

}  // namespace hullform::drivers
