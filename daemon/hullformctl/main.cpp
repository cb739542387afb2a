// hullformctl: the operator's command line to hullformd, over its control socket. Every command
// is one request; the daemon's state machine decides whether it is accepted, and a refusal
// prints why (the state, or the permission) and exits 1.

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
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

bool is_active(const std::string& state) {
  return state == "Starting" || state == "Execute" || state == "Completing" || state == "Holding" ||
         state == "Held" || state == "Unholding" || state == "Resetting";
}

std::string number_text(const nlohmann::json& value, const char* format) {
  if (!value.is_number()) return "-";
  char text[32];
  std::snprintf(text, sizeof text, format, value.get<double>());
  return text;
}

// One line an iteration, from the daemon's report of the cycle (its row.json per iteration).
void print_iteration(const nlohmann::json& it) {
  const nlohmann::json& row = it.contains("row") ? it["row"] : it;
  std::printf("  %4d  %9s  %8s  %7s  %6s  %8s  %s\n", it.value("iteration", 0),
              number_text(it["max_mm"], "%.2f").c_str(), number_text(it["rms_mm"], "%.2f").c_str(),
              row.value("within_tolerance", false) ? "yes" : "no",
              number_text(row.value("passes", nlohmann::json()), "%.0f").c_str(),
              number_text(row.value("heating_min", nlohmann::json()), "%.1f").c_str(),
              row.value("turn_over", false) ? "turn over" : "");
  std::fflush(stdout);
}

// `hullformctl report CYCLE` at a terminal: where the morning report is, the cycle in a few
// lines, then its iteration table.
void print_report(const nlohmann::json& report) {
  const auto text_of = [](const nlohmann::json& v) {
    return v.is_string() ? v.get<std::string>() : v.is_null() ? std::string("-") : v.dump();
  };
  const std::string page = text_of(report.value("report_page", nlohmann::json()));
  std::printf("report_page: %s\n", page.empty() ? "(not written yet)" : page.c_str());
  for (const char* key : {"cycle_id", "plate_id", "design", "thickness_mm", "stop_reason",
                          "started_unix_s", "ended_unix_s", "artifacts"})
    std::printf("%s: %s\n", key, text_of(report.value(key, nlohmann::json())).c_str());
  const auto rows = report.value("iterations", nlohmann::json::array());
  std::printf("iterations: %zu\n  iter     max_mm    rms_mm   within  passes  heat_min\n",
              rows.size());
  for (const auto& it : rows) print_iteration(it);
}

// `hullformctl watch`: polls the daemon twice a second and prints what changed.
int watch_cycle(const std::string& socket, bool until_end, double timeout_s, int timeout_ms) {
  using Clock = std::chrono::steady_clock;
  const auto started = Clock::now();
  std::string last_line;
  std::size_t iterations_shown = 0;
  std::optional<long long> shown_cycle;
  bool seen_active = false;
  for (;;) {
    auto status = hullform::daemon::control_request(socket, "status", {}, timeout_ms);
    if (!status) {
      std::fprintf(stderr, "hullformctl watch: %s\n", status.error().message.c_str());
      return kExitRefused;
    }
    const std::string state = status->value("state", "");
    const std::string phase = status->value("phase", "");
    const std::string line = state + (phase.empty() ? "" : " / " + phase);
    if (line != last_line) {
      std::printf("%s\n", line.c_str());
      last_line = line;
    }
    seen_active = seen_active || is_active(state);
    const auto& cycle = (*status)["cycle_id"];
    if (cycle.is_number_integer()) {
      if (shown_cycle != cycle.get<long long>()) {
        shown_cycle = cycle.get<long long>();
        iterations_shown = 0;
        std::printf(
            "cycle %lld, plate %s\n  iter     max_mm    rms_mm   within  passes  heat_min\n",
            *shown_cycle, status->value("plate_id", "").c_str());
      }
      // An iteration's row is written beside the store's record a moment later: wait for it,
      // a few seconds at most once the cycle has ended.
      const bool ending = seen_active && !is_active(state);
      for (int attempt = 0; attempt < (ending ? 20 : 1); ++attempt) {
        auto report = hullform::daemon::control_request(
            socket, "report", {{"cycle", std::to_string(*shown_cycle)}}, timeout_ms);
        if (!report || !(*report)["iterations"].is_array()) break;
        const auto& rows = (*report)["iterations"];
        for (; iterations_shown < rows.size() && rows[iterations_shown].contains("row");
             ++iterations_shown)
          print_iteration(rows[iterations_shown]);
        if (iterations_shown == rows.size()) break;
        if (ending && attempt == 19) {
          for (; iterations_shown < rows.size(); ++iterations_shown)
            print_iteration(rows[iterations_shown]);
        }
        if (ending) std::this_thread::sleep_for(std::chrono::milliseconds(250));
      }
    }
    const bool ended = seen_active && !is_active(state);
    if (until_end && (ended || state == "Held")) {
      const auto reason = (*status)["stop_reason"];
      std::printf("%s%s%s\n", state.c_str(), reason.is_string() ? ": " : "",
                  reason.is_string() ? reason.get<std::string>().c_str() : "");
      for (const auto& alarm : (*status)["alarms"])
        std::printf("alarm: %s\n", alarm.get<std::string>().c_str());
      return state == "Complete" && status->value("within_tolerance", false) ? kExitOk
                                                                             : kExitRefused;
    }
    if (!until_end && !is_active(state) && seen_active) return kExitOk;
    if (timeout_s > 0 &&
        std::chrono::duration<double>(Clock::now() - started).count() > timeout_s) {
      std::fprintf(stderr, "hullformctl watch: no end after %.0f s\n", timeout_s);
      return kExitRefused;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
}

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

  bool until_end = false;
  double watch_timeout_s = 0;
  auto* watch = app.add_subcommand(
      "watch", "follow the cycle: its states and phases, and each iteration's figures as it comes");
  watch->add_flag("--until-end", until_end,
                  "wait for a cycle to run and end (exit 0 when it ends within tolerance)");
  watch->add_option("--timeout-s", watch_timeout_s, "give up after this long (0: never)")
      ->check(CLI::NonNegativeNumber);
  watch->callback([&] { request.command = "watch"; });

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    return app.exit(error) == 0 ? kExitOk : kExitUsage;
  }
  if (request.command == "watch")
    return watch_cycle(socket, until_end, watch_timeout_s, timeout_ms);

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
  } else if (request.command == "report") {
    print_report(*answer);
  } else {
    print_text(*answer);
  }
  return kExitOk;
}
