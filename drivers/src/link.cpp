#include "hullform/drivers/link.hpp"

#include <linux/serial.h>
#include <modbus/modbus.h>
#include <sys/ioctl.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <random>
#include <thread>

namespace hullform::drivers {

const char* to_string(Quality quality) {
  switch (quality) {
    case Quality::good:
      return "good";
    case Quality::stale:
      return "stale";
    case Quality::bad:
      return "bad";
  }
  return "?";
}

const char* to_string(FailureClass failure) {
  switch (failure) {
    case FailureClass::transport:
      return "transport";
    case FailureClass::timeout:
      return "timeout";
    case FailureClass::protocol:
      return "protocol";
    case FailureClass::device:
      return "device";
    case FailureClass::local:
      return "local";
  }
  return "?";
}

LinkOptions link_options(const config::DeviceConfig& device) {
  LinkOptions o;
  o.transport = device.transport;
  o.host = device.host;
  o.port = device.port;
  o.serial = device.serial;
  o.baud = device.baud;
  o.parity = device.parity;
  o.data_bits = device.data_bits;
  o.stop_bits = device.stop_bits;
  o.rs485 = device.rs485;
  o.response_timeout = std::chrono::milliseconds(device.response_timeout_ms);
  return o;
}

namespace {

// strerror is not thread-safe (libmodbus #468); the exception codes get their own names.
std::string errno_text(int err) {
  static const char* const kExceptions[] = {"",
                                            "illegal function",
                                            "illegal data address",
                                            "illegal data value",
                                            "slave device failure",
                                            "acknowledge",
                                            "slave device busy",
                                            "negative acknowledge",
                                            "memory parity error",
                                            "",
                                            "gateway path unavailable",
                                            "gateway target failed to respond"};
  if (err > MODBUS_ENOBASE && err <= MODBUS_ENOBASE + 11) {
    const int code = err - MODBUS_ENOBASE;
    char buffer[64];
    std::snprintf(buffer, sizeof buffer, "exception %02d (%s)", code, kExceptions[code]);
    return buffer;
  }
  switch (err) {
    case EMBBADCRC:
      return "bad CRC";
    case EMBBADDATA:
      return "invalid data (a stale or foreign reply)";
    case EMBBADEXC:
      return "invalid exception code";
    case EMBMDATA:
      return "too many data";
    case EMBBADSLAVE:
      return "reply from another unit";
    case ETIMEDOUT:
      return "no reply in time";
    case ECONNRESET:
      return "connection reset";
    case ECONNREFUSED:
      return "connection refused";
    case EPIPE:
      return "broken pipe";
    case EBADF:
      return "not connected";
    default:
      break;
  }
  char buffer[128];
  return strerror_r(err, buffer, sizeof buffer);  // GNU strerror_r: thread-safe
}

FailureClass classify(int err) {
  if (err > MODBUS_ENOBASE && err <= MODBUS_ENOBASE + 11) return FailureClass::device;
  if (err == EMBBADDATA || err == EMBBADCRC || err == EMBBADEXC || err == EMBUNKEXC ||
      err == EMBBADSLAVE)
    return FailureClass::protocol;
  if (err == EMBMDATA) return FailureClass::local;
  if (err == ETIMEDOUT) return FailureClass::timeout;
  return FailureClass::transport;
}

const char* table_text(Table table) { return to_string(table); }

}  // namespace

struct Link::Impl final : Session {
  explicit Impl(LinkOptions o) : options(std::move(o)), random(std::random_device{}()) {
    if (options.transport == config::Transport::tcp) {
      const bool v6 = options.host.find(':') != std::string::npos;
      endpoint_text =
          (v6 ? "[" + options.host + "]" : options.host) + ":" + std::to_string(options.port);
      // The t3.5 gap of the serial line does not apply to TCP.
    } else {
      endpoint_text = options.serial;
      // 3.5 character times of 11 bits, fixed at 1.75 ms above 19200 baud (Modbus serial
      // line spec); libmodbus 3.1.6 does not enforce it.
      frame_gap = options.baud > 19200
                      ? std::chrono::microseconds(1750)
                      : std::chrono::microseconds(38500000 / std::max(options.baud, 1));
    }
  }
  ~Impl() override { close_context(); }

  // === Session (link thread)

  Result<std::vector<std::uint16_t>> read_registers(int unit, Table table, int address,
                                                    int count) override {
    if (table != Table::holding && table != Table::input)
      return make_error(ErrorCode::Internal, "read_registers of a bit table");
    auto blocks = split_transfer(table, Transfer::read, address, count);
    if (!blocks) return tl::unexpected(blocks.error());
    std::vector<std::uint16_t> words(static_cast<std::size_t>(count));
    for (const Block& b : *blocks) {
      std::uint16_t* out = words.data() + (b.address - address);
      auto r = transact(
          unit,
          [&](modbus_t* c) {
            return table == Table::holding
                       ? modbus_read_registers(c, b.address, b.count, out)
                       : modbus_read_input_registers(c, b.address, b.count, out);
          },
          b.count, describe("read", table, b));
      if (!r) return tl::unexpected(r.error());
    }
    return words;
  }

  Result<void> write_registers(int unit, int address,
                               std::span<const std::uint16_t> words) override {
    auto blocks =
        split_transfer(Table::holding, Transfer::write, address, static_cast<int>(words.size()));
    if (!blocks) return tl::unexpected(blocks.error());
    for (const Block& b : *blocks) {
      const std::uint16_t* in = words.data() + (b.address - address);
      auto r = transact(
          unit, [&](modbus_t* c) { return modbus_write_registers(c, b.address, b.count, in); },
          b.count, describe("write", Table::holding, b));
      if (!r) return tl::unexpected(r.error());
    }
    return {};
  }

  Result<std::vector<std::uint8_t>> read_bits(int unit, Table table, int address,
                                              int count) override {
    auto blocks = split_transfer(table, Transfer::read, address, count);
    if (!blocks) return tl::unexpected(blocks.error());
    std::vector<std::uint8_t> bits(static_cast<std::size_t>(count));
    for (const Block& b : *blocks) {
      std::uint8_t* out = bits.data() + (b.address - address);
      auto r = transact(
          unit,
          [&](modbus_t* c) {
            return table == Table::coil ? modbus_read_bits(c, b.address, b.count, out)
                                        : modbus_read_input_bits(c, b.address, b.count, out);
          },
          b.count, describe("read", table, b));
      if (!r) return tl::unexpected(r.error());
    }
    return bits;
  }

  bool wait(SteadyClock::duration duration) override {
    const auto until = SteadyClock::now() + duration;
    while (SteadyClock::now() < until) {
      if (stopping_requested()) return false;
      service_heartbeats();
      const auto next = std::min(until, next_heartbeat_due());
      if (next <= SteadyClock::now()) continue;
      std::unique_lock lock(mutex);
      wake.wait_until(lock, next, [&] { return stopping; });
    }
    return !stopping_requested();
  }

  std::optional<FailureClass> last_failure() const override { return last_failure_; }
  const std::string& endpoint() const override { return endpoint_text; }

  // === Connection

  std::string describe(const char* what, Table table, const Block& b) const {
    return std::string(what) + " " + table_text(table) + " " + std::to_string(b.address) + ".." +
           std::to_string(b.address + b.count - 1);
  }

  void close_context() {
    if (ctx != nullptr) {
      modbus_close(ctx);
      modbus_free(ctx);
      ctx = nullptr;
    }
    connected = false;
  }

  // Drops the connection; the next attempt waits the backoff when `backoff` is set.
  void disconnect(bool backoff) {
    close_context();
    if (!backoff) {
      next_attempt = SteadyClock::now();
      return;
    }
    const double base = options.backoff_min_s * std::pow(2.0, std::min(failures_in_row, 30));
    std::uniform_real_distribution<double> jitter(0.8, 1.2);
    const double delay_s = std::min(options.backoff_max_s, base * jitter(random));
    ++failures_in_row;
    next_attempt = SteadyClock::now() + std::chrono::duration_cast<SteadyClock::duration>(
                                            std::chrono::duration<double>(delay_s));
    set_up(false);
  }

  Result<void> ensure_connected() {
    if (connected) return {};
    const auto now = SteadyClock::now();
    if (now < next_attempt) {
      const double in_s = std::chrono::duration<double>(next_attempt - now).count();
      char buffer[32];
      std::snprintf(buffer, sizeof buffer, "%.2f", in_s);
      return make_error(ErrorCode::Unavailable, endpoint_text + ": link down (" + last_error +
                                                    "); next connect attempt in " + buffer + " s");
    }
    ctx = options.transport == config::Transport::tcp
              ? modbus_new_tcp_pi(options.host.c_str(), std::to_string(options.port).c_str())
              : modbus_new_rtu(options.serial.c_str(), options.baud, options.parity,
                               options.data_bits, options.stop_bits);
    if (ctx == nullptr) {
      last_error = "cannot create the context: " + errno_text(errno);
      disconnect(true);
      return make_error(ErrorCode::InvalidConfig, endpoint_text + ": " + last_error);
    }
    // Timeouts before connect: libmodbus 3.1.6 connects under the response timeout. Byte
    // timeout 0 lets the response timeout cover the whole frame.
    const auto ms = options.response_timeout.count();
    modbus_set_response_timeout(ctx, static_cast<std::uint32_t>(ms / 1000),
                                static_cast<std::uint32_t>((ms % 1000) * 1000));
    modbus_set_byte_timeout(ctx, 0, 0);
    modbus_set_error_recovery(ctx, MODBUS_ERROR_RECOVERY_NONE);
    count(counters.connect_attempts);
    if (modbus_connect(ctx) != 0) {
      // 3.1.6 may leave errno stale on a connect timeout (#736): any failure is transport.
      last_error = "connect: " + errno_text(errno);
      count(counters.transport_errors);
      disconnect(true);
      return make_error(ErrorCode::Unavailable, endpoint_text + ": " + last_error);
    }
    if (options.transport == config::Transport::rtu && options.rs485) {
      // libmodbus 3.1.6's modbus_rtu_set_serial_mode sets only SER_RS485_ENABLED, which
      // drivers needing RTS on send refuse: set the flags here. ENOTTY (an auto-direction
      // adapter, a pty) is harmless.
      serial_rs485 rs{};
      rs.flags = SER_RS485_ENABLED | SER_RS485_RTS_ON_SEND;
      if (ioctl(modbus_get_socket(ctx), TIOCSRS485, &rs) != 0 && errno != ENOTTY) {
        last_error = "RS-485 direction control (TIOCSRS485): " + errno_text(errno);
        disconnect(true);
        return make_error(ErrorCode::InvalidConfig, endpoint_text + ": " + last_error);
      }
    }
    if (ever_connected) count(counters.reconnects);
    ever_connected = true;
    connected = true;
    return {};
  }

  void set_up(bool up) {
    std::lock_guard lock(mutex);
    counters.up = up;
  }

  struct UnitState {
    int timeouts_in_row = 0;
    SteadyClock::time_point next_probe{};
  };

  template <typename Op>
  Result<void> transact(int unit, Op op, int expected, const std::string& what) {
    const bool rtu = options.transport == config::Transport::rtu;
    for (int attempt = 0;; ++attempt) {
      if (stopping_requested()) return make_error(ErrorCode::Unavailable, "link stopped");
      if (!in_heartbeat) service_heartbeats();
      auto connected_now = ensure_connected();
      if (!connected_now) return tl::unexpected(connected_now.error());
      UnitState& u = units[unit];
      const auto now = SteadyClock::now();
      if (rtu && u.timeouts_in_row >= options.timeouts_before_down && now < u.next_probe) {
        return make_error(ErrorCode::Unavailable, endpoint_text + " unit " + std::to_string(unit) +
                                                      ": not answering (" + what + ")");
      }
      if (rtu) std::this_thread::sleep_until(last_frame_end + frame_gap);
      modbus_set_slave(ctx, unit);
      const auto start = SteadyClock::now();
      errno = 0;
      const int rc = op(ctx);
      const int err = errno;
      const auto end = SteadyClock::now();
      last_frame_end = end;
      record_latency(std::chrono::duration<double, std::milli>(end - start).count());
      if (rc == expected) {
        std::lock_guard lock(mutex);
        ++counters.good;
        counters.up = true;
        failures_in_row = 0;
        u.timeouts_in_row = 0;
        return {};
      }
      const FailureClass kind = rc < 0 ? classify(err) : FailureClass::protocol;
      last_failure_ = kind;
      const std::string where =
          endpoint_text + " unit " + std::to_string(unit) + ": " + what + ": ";
      const std::string text = rc < 0 ? errno_text(err) : "short reply";
      last_error = text;
      switch (kind) {
        case FailureClass::device: {
          count(counters.device_errors);
          const int code = err - MODBUS_ENOBASE;
          const bool retry =
              code == MODBUS_EXCEPTION_SLAVE_OR_SERVER_BUSY || code == MODBUS_EXCEPTION_ACKNOWLEDGE;
          if (retry && attempt < options.busy_retries) {
            if (!wait(options.busy_retry_delay * (attempt + 1)))
              return make_error(ErrorCode::Unavailable, "link stopped");
            continue;
          }
          // The device answered: the link is alive.
          set_up(true);
          return make_error(retry ? ErrorCode::Unavailable : ErrorCode::DeviceFault,
                            where + "refused: " + text);
        }
        case FailureClass::timeout: {
          count(counters.timeouts);
          ++u.timeouts_in_row;
          const bool down = u.timeouts_in_row >= options.timeouts_before_down;
          if (rtu) {
            modbus_flush(ctx);
            if (down) {
              u.next_probe =
                  SteadyClock::now() + std::chrono::duration_cast<SteadyClock::duration>(
                                           std::chrono::duration<double>(options.backoff_min_s));
            }
          } else {
            // Only a reconnect reliably drops the late reply on TCP.
            disconnect(down);
          }
          return make_error(ErrorCode::Timeout, where + text);
        }
        case FailureClass::protocol:
          count(counters.protocol_errors);
          modbus_flush(ctx);
          if (!rtu) disconnect(false);
          return make_error(ErrorCode::Unavailable, where + "protocol error: " + text);
        case FailureClass::local:
          return make_error(ErrorCode::Internal, where + text);
        case FailureClass::transport:
          count(counters.transport_errors);
          disconnect(true);
          return make_error(ErrorCode::Unavailable, where + text);
      }
    }
  }

  void count(std::uint64_t& counter) {
    std::lock_guard lock(mutex);
    ++counter;
  }

  void record_latency(double ms) {
    std::lock_guard lock(mutex);
    ++counters.requests;
    latencies_ms[latency_next % latencies_ms.size()] = ms;
    ++latency_next;
  }

  // === Heartbeats

  struct Heartbeat {
    int unit = 1;
    int address = 0;
    SteadyClock::duration period{};
    SteadyClock::time_point due{};
    std::uint16_t value = 0;
  };

  SteadyClock::time_point next_heartbeat_due() {
    std::lock_guard lock(mutex);
    auto next = SteadyClock::time_point::max();
    for (const Heartbeat& h : heartbeats) next = std::min(next, h.due);
    return next;
  }

  void service_heartbeats() {
    std::vector<Heartbeat*> due;
    {
      std::lock_guard lock(mutex);
      const auto now = SteadyClock::now();
      for (Heartbeat& h : heartbeats)
        if (now >= h.due) due.push_back(&h);
    }
    in_heartbeat = true;
    for (Heartbeat* h : due) {
      const std::uint16_t next = static_cast<std::uint16_t>(h->value + 1);
      const auto written = transact(
          h->unit, [&](modbus_t* c) { return modbus_write_register(c, h->address, next); }, 1,
          "heartbeat " + std::to_string(h->address));
      if (written) h->value = next;
      // Fixed rate: the next beat is due a period after this one was due, not after it ended.
      h->due = std::max(h->due + h->period, SteadyClock::now());
    }
    in_heartbeat = false;
  }

  bool stopping_requested() {
    std::lock_guard lock(mutex);
    return stopping;
  }

  // === Thread

  void run() {
    while (true) {
      Task task;
      {
        std::unique_lock lock(mutex);
        const auto ready = [&] { return stopping || !queue.empty(); };
        if (heartbeats.empty()) {
          // Until a job, a stop or a first heartbeat arrives.
          wake.wait(lock, [&] { return ready() || !heartbeats.empty(); });
          if (!ready()) continue;
        } else {
          auto next = heartbeats.front().due;
          for (const Heartbeat& h : heartbeats) next = std::min(next, h.due);
          wake.wait_until(lock, next, ready);
        }
        if (stopping) break;
        if (!queue.empty()) {
          task = std::move(queue.front());
          queue.pop_front();
        }
      }
      if (task) {
        last_failure_.reset();
        task(this);
      } else {
        service_heartbeats();
      }
    }
    std::deque<Task> left;
    {
      std::lock_guard lock(mutex);
      left.swap(queue);
    }
    for (Task& t : left) t(nullptr);
    close_context();
  }

  LinkOptions options;
  std::string endpoint_text;
  std::chrono::microseconds frame_gap{0};
  SteadyClock::time_point last_frame_end{};

  // Link thread only.
  modbus_t* ctx = nullptr;
  bool connected = false;
  bool ever_connected = false;
  bool in_heartbeat = false;
  int failures_in_row = 0;
  SteadyClock::time_point next_attempt{};
  std::string last_error = "not connected yet";
  std::optional<FailureClass> last_failure_;
  std::map<int, UnitState> units;
  std::mt19937 random;

  // Shared, under `mutex`.
  mutable std::mutex mutex;
  std::condition_variable wake;
  std::deque<Task> queue;
  std::deque<Heartbeat> heartbeats;  // a deque: add_heartbeat keeps references valid
  bool stopping = false;
  LinkCounters counters;
  std::vector<double> latencies_ms = std::vector<double>(4096, 0.0);
  std::size_t latency_next = 0;
  std::thread thread;
};

Link::Link(boost::asio::io_context& io, LinkOptions options)
    : io_(io), impl_(std::make_unique<Impl>(std::move(options))) {
  impl_->thread = std::thread([this] { impl_->run(); });
}

Link::~Link() { stop(); }

void Link::stop() {
  {
    std::lock_guard lock(impl_->mutex);
    impl_->stopping = true;
  }
  impl_->wake.notify_all();
  if (impl_->thread.joinable()) impl_->thread.join();
}

void Link::enqueue(Task task, std::function<void(const Error&)> refuse) {
  {
    std::lock_guard lock(impl_->mutex);
    if (impl_->stopping) {
      refuse(Error{ErrorCode::Unavailable, impl_->endpoint_text + ": link stopped"});
      return;
    }
    if (impl_->queue.size() >= impl_->options.queue_capacity) {
      ++impl_->counters.rejected;
      refuse(Error{ErrorCode::Unavailable, impl_->endpoint_text + ": request queue full (" +
                                               std::to_string(impl_->options.queue_capacity) +
                                               " waiting)"});
      return;
    }
    impl_->queue.push_back(std::move(task));
  }
  impl_->wake.notify_one();
}

void Link::add_heartbeat(int unit, int address, std::chrono::milliseconds period) {
  {
    std::lock_guard lock(impl_->mutex);
    Impl::Heartbeat h;
    h.unit = unit;
    h.address = address;
    h.period = period;
    h.due = SteadyClock::now();
    impl_->heartbeats.push_back(h);
  }
  impl_->wake.notify_one();
}

LinkCounters Link::counters() const {
  std::lock_guard lock(impl_->mutex);
  LinkCounters c = impl_->counters;
  const std::size_t n = std::min(impl_->latency_next, impl_->latencies_ms.size());
  if (n > 0) {
    std::vector<double> v(impl_->latencies_ms.begin(),
                          impl_->latencies_ms.begin() + static_cast<std::ptrdiff_t>(n));
    std::sort(v.begin(), v.end());
    auto at = [&](double q) { return v[std::min(n - 1, static_cast<std::size_t>(q * n))]; };
    c.latency_p50_ms = at(0.50);
    c.latency_p90_ms = at(0.90);
    c.latency_p99_ms = at(0.99);
    c.latency_max_ms = v.back();
  }
  return c;
}

const std::string& Link::endpoint() const { return impl_->endpoint_text; }

}  // namespace hullform::drivers
