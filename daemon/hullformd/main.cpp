// hullformd: the line-heating cell's daemon. It runs the overnight forming cycle on the cell's
// gantry/scanner and heating head, serves the PLC's registers and the operators' control
// socket, and keeps every cycle, iteration and pass in its store.
//
// Under systemd (Type=notify): READY=1 once open() succeeded, STATUS= on every change,
// WATCHDOG=1 from the control loop's tick after its health checks, RELOADING=1 / READY=1
// around a SIGHUP reload, STOPPING=1 on SIGTERM; logs go to journald when systemd started it.

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/systemd_sink.h>
#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include <CLI/CLI.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "hullform/config/cell.hpp"
#include "service.hpp"

namespace {

using Clock = std::chrono::steady_clock;

constexpr int kExitOk = 0;
constexpr int kExitFailed = 1;
constexpr int kExitUsage = 2;
constexpr int kExitConfig = 78;  // EX_CONFIG: systemd's RestartPreventExitStatus, no restart loop
// SIGTERM must end the daemon within 10 s whatever the devices do (the unit's TimeoutStopSec
// is 15 s): past this, it exits anyway (the head's watchdog has turned the heater off by then).
constexpr auto kShutdownLimit = std::chrono::seconds(8);

// systemd's stream to journald, or a unit's invocation: log with journald's fields.
bool under_systemd() {
  return std::getenv("JOURNAL_STREAM") != nullptr || std::getenv("INVOCATION_ID") != nullptr;
}

void set_up_logging(const std::string& level) {
  if (under_systemd()) {
    // PRIORITY from the level, SYSLOG_IDENTIFIER=hullformd; journald stamps the time.
    spdlog::set_default_logger(spdlog::systemd_logger_mt("hullformd", "hullformd"));
    spdlog::set_pattern("%v");
  } else {
    spdlog::set_default_logger(spdlog::stderr_color_mt("hullformd"));
    spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  }
  spdlog::set_level(spdlog::level::from_str(level));
}

// A start that fails: journald gets it at its priority, a terminal the plain line.
void report_failure(const std::string& message) {
  if (under_systemd())
    spdlog::critical("{}", message);
  else
    std::fprintf(stderr, "hullformd: error: %s\n", message.c_str());
}

// The service manager's side: status lines on change, the watchdog kept only while the control
// loop's health checks pass. sd_notify is a no-op without $NOTIFY_SOCKET.
class Notifier {
 public:
  explicit Notifier(const hullform::daemon::Service& service) : service_(service) {
    std::uint64_t usec = 0;
    if (sd_watchdog_enabled(0, &usec) > 0 && usec > 0)
      watchdog_every_ = std::chrono::microseconds(usec / 2);
  }

  void ready() { send("READY=1\nSTATUS=" + service_.status_line()); }
  void reloading() { send("RELOADING=1\nSTATUS=reloading"); }
  void stopping() { send("STOPPING=1\nSTATUS=safe stop: heater off, gantry parked"); }

  void after_tick(const hullform::daemon::Health& health) {
    std::string line = service_.status_line();
    if (!health.ok) line += " unhealthy: " + health.why;
    if (line != last_status_) {
      send("STATUS=" + line);
      last_status_ = line;
    }
    if (health.ok != healthy_) {
      // Logged on the change only: a stuck thread writes two lines, not one a tick.
      if (health.ok)
        spdlog::info("health checks pass again; the watchdog is kept");
      else
        spdlog::error("health check failed: {}; the watchdog is withheld", health.why);
      healthy_ = health.ok;
    }
    if (!watchdog_every_ || !health.ok) return;
    const auto now = Clock::now();
    if (now - last_watchdog_ >= *watchdog_every_) {
      send("WATCHDOG=1");
      last_watchdog_ = now;
    }
  }

 private:
  static void send(const std::string& state) { sd_notify(0, state.c_str()); }

  const hullform::daemon::Service& service_;
  std::optional<std::chrono::microseconds> watchdog_every_;
  Clock::time_point last_watchdog_{};
  std::string last_status_;
  bool healthy_ = true;
};

// Test hook: with HULLFORMD_STALL_S=N, SIGUSR1 stalls the control loop for N s and SIGUSR2 the
// head's link thread, so that a test sees the watchdog withheld for the right reason.
void arm_stall_hook(boost::asio::signal_set& stall, hullform::daemon::Service& service,
                    std::chrono::milliseconds how_long) {
  stall.async_wait([&stall, &service, how_long](const boost::system::error_code& ec, int signal) {
    if (ec) return;
    if (signal == SIGUSR1) {
      spdlog::warn("test hook: the control loop stalls for {} ms", how_long.count());
      std::this_thread::sleep_for(how_long);
    } else {
      service.stall_link("head", how_long);
    }
    arm_stall_hook(stall, service, how_long);
  });
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hullformd: the line-heating cell's daemon (overnight forming cycle)"};
  std::string config_file;
  std::vector<std::string> overrides;
  std::string log_level = "info";
  app.add_option("--config", config_file, "the cell file (YAML)")->required();
  app.add_option("--set", overrides, "override a key of the cell file: dotted.key=value")
      ->take_all();
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}))
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int status = app.exit(e);
    return status == 0 ? kExitOk : kExitUsage;
  }
  set_up_logging(log_level);
  std::signal(SIGPIPE, SIG_IGN);

  auto cell = hullform::config::load_cell_config(config_file, overrides);
  if (!cell) {
    report_failure(cell.error().message);
    return kExitConfig;
  }
  boost::asio::io_context io;
  hullform::daemon::ServiceOptions options;
  options.config_file = config_file;
  hullform::daemon::Service service(io, std::move(*cell), options);
  Notifier notifier(service);
  service.on_tick(
      [&notifier](const hullform::daemon::Health& health) { notifier.after_tick(health); });
  if (auto opened = service.open(); !opened) {
    report_failure(opened.error().message);
    return opened.error().code == hullform::ErrorCode::InvalidConfig ? kExitConfig : kExitFailed;
  }
  // Config loaded, store open, reconcile under way, control socket listening.
  notifier.ready();

  boost::asio::signal_set signals(io, SIGTERM, SIGINT);
  boost::asio::steady_timer limit(io);
  signals.async_wait([&](const boost::system::error_code& ec, int signal) {
    if (ec) return;
    spdlog::info("signal {}", signal);
    notifier.stopping();
    limit.expires_after(kShutdownLimit);
    limit.async_wait([&io](const boost::system::error_code& timer_ec) {
      if (timer_ec) return;
      spdlog::error("the devices did not answer the shut-down in time; exiting");
      io.stop();
    });
    service.shut_down([&] {
      limit.cancel();
      io.stop();
    });
  });

  boost::asio::signal_set hangup(io, SIGHUP);
  std::function<void()> arm_reload = [&] {
    hangup.async_wait([&](const boost::system::error_code& ec, int) {
      if (ec) return;
      notifier.reloading();
      auto next = hullform::config::load_cell_config(config_file, overrides);
      if (!next)
        spdlog::error("reload: {}; the running configuration stays", next.error().message);
      else
        service.reload(std::move(*next));
      notifier.ready();
      arm_reload();
    });
  };
  arm_reload();

  boost::asio::signal_set stall(io);
  if (const char* stall_s = std::getenv("HULLFORMD_STALL_S"); stall_s != nullptr) {
    stall.add(SIGUSR1);
    stall.add(SIGUSR2);
    arm_stall_hook(stall, service,
                   std::chrono::milliseconds(static_cast<int>(std::atof(stall_s) * 1000)));
  }
  io.run();
  spdlog::info("stopped");
  return kExitOk;
}
