// hullformd: the line-heating cell's daemon. It runs the overnight forming cycle on the cell's
// gantry/scanner and heating head, serves the PLC's registers and the operators' control
// socket, and keeps every cycle, iteration and pass in its store.

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <csignal>
#include <cstdio>
#include <string>
#include <vector>

#include "hullform/config/cell.hpp"
#include "service.hpp"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitFailed = 1;
constexpr int kExitUsage = 2;
// SIGTERM must end the daemon within 10 s whatever the devices do: past this, it exits anyway
// (the head's watchdog has turned the heater off by then).
constexpr auto kShutdownLimit = std::chrono::seconds(8);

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
  auto logger = spdlog::stderr_color_mt("hullformd");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(log_level));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  std::signal(SIGPIPE, SIG_IGN);

  auto cell = hullform::config::load_cell_config(config_file, overrides);
  if (!cell) {
    std::fprintf(stderr, "hullformd: error: %s\n", cell.error().message.c_str());
    return kExitFailed;
  }
  boost::asio::io_context io;
  hullform::daemon::ServiceOptions options;
  options.config_file = config_file;
  hullform::daemon::Service service(io, std::move(*cell), options);
  if (auto opened = service.open(); !opened) {
    std::fprintf(stderr, "hullformd: error: %s\n", opened.error().message.c_str());
    return kExitFailed;
  }
  boost::asio::signal_set signals(io, SIGTERM, SIGINT);
  boost::asio::steady_timer limit(io);
  signals.async_wait([&](const boost::system::error_code& ec, int signal) {
    if (ec) return;
    spdlog::info("signal {}", signal);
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
  io.run();
  spdlog::info("stopped");
  return kExitOk;
}
