// hullformctl: the operator's command line to hullformd, over its control socket. Every command
// is one request; the daemon's state machine decides whether it is accepted, and a refusal
// prints why (the state, or the permission) and exits 1.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "hullform/daemon/control_server.hpp"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitRefused = 1;  // the daemon refused or did not answer (message on stderr)
constexpr int kExitUsage = 2;

constexpr const char* kDefaultSocket = "/run/hullform/control.sock";

// `key: value` lines, nested objects indented: what an operator reads at a terminal.
void print_text(const nlohmann::json& value, int indent = 0) {
  if (!value.is_object()) {
    std::printf("%s\n",
                value.is_string() ? value.get<std::string>().c_str() : value.dump().c_str());
    return;
  }
  for (const auto& [key, item] : value.items()) {
    std::printf("%*s%s:", indent, "", key.c_str());
    if (item.is_object() && !item.empty()) {
      std::printf("\n");
      print_text(item, indent + 2);
    } else if (item.is_string()) {
      std::printf(" %s\n", item.get<std::string>().c_str());
    } else {
      std::printf(" %s\n", item.dump().c_str());
    }
  }
}

struct Request {
  std::string command;
  nlohmann::json args = nlohmann::json::object();
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hullformctl: command and read hullformd, the line-heating cell's daemon"};
  app.require_subcommand(1);
  // `hullformctl status --json` as well as `hullformctl --json status`.
  app.fallthrough();
  std::string socket = kDefaultSocket;
  bool json = false;
  int timeout_ms = 5000;
  app.add_option("--socket", socket, "hullformd's control socket")->capture_default_str();
  app.add_flag("--json", json, "print the daemon's answer as one JSON object");
  app.add_option("--timeout-ms", timeout_ms, "how long to wait for the answer")
      ->check(CLI::Range(1, 600000))
      ->capture_default_str();

  Request request;
  std::string plate, design;
  std::optional<double> thickness_mm;
  std::string cycle;
  int history_limit = 20;

  const auto simple = [&](const char* name, const char* help) {
    app.add_subcommand(name, help)->callback([&request, name] { request.command = name; });
  };
  simple("status", "the cycle's state, phase, plate, pass, last figures, alarms and links");
  auto* start = app.add_subcommand("start", "start a cycle on the plate on the bed (from Idle)");
  start->add_option("--plate", plate, "the plate's id")->required();
  start->add_option("--design", design, "its design surface (IGES, STEP or YAML)")->required();
  start->add_option("--thickness-mm", thickness_mm, "plate thickness (default: the design's)")
      ->check(CLI::PositiveNumber);
  start->callback([&] {
    request.command = "start";
    request.args = {{"plate_id", plate}, {"design", design}};
    if (thickness_mm) request.args["thickness_mm"] = *thickness_mm;
  });
  simple("hold", "hold the cycle after the pass that runs (Execute -> Held)");
  simple("unhold", "go on after a hold (Held -> Execute)");
  simple("stop", "stop the cycle: heater off, gantry parked (-> Stopped)");
  simple("abort", "abort at once: heater off (-> Aborted)");
  simple("clear", "clear an abort once its cause is gone (Aborted -> Stopped)");
  simple("reset", "make the cell ready for a cycle (Stopped or Complete -> Idle)");
  simple("resume",
         "continue the interrupted cycle from the store: passes the head confirmed stay done, "
         "the interrupted one is not reheated, the cycle goes on with a rescan");
  auto* history = app.add_subcommand("history", "the last cycles with their stop reasons");
  history->add_option("--limit", history_limit, "how many")->check(CLI::Range(1, 10000));
  history->callback([&] {
    request.command = "history";
    request.args = {{"limit", history_limit}};
  });
  auto* report = app.add_subcommand("report", "where a cycle's report is, and its summary");
  report->add_option("CYCLE", cycle, "the cycle's id")->required();
  report->callback([&] {
    request.command = "report";
    request.args = {{"cycle", cycle}};
  });

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    return app.exit(error) == 0 ? kExitOk : kExitUsage;
  }

  const auto answer =
      hullform::daemon::control_request(socket, request.command, request.args, timeout_ms);
  if (!answer) {
    std::fprintf(stderr, "hullformctl %s: %s\n", request.command.c_str(),
                 answer.error().message.c_str());
    return kExitRefused;
  }
  if (json) {
    std::printf("%s\n",
                answer->dump(2, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
  } else {
    print_text(*answer);
  }
  return kExitOk;
}
