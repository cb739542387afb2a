// hullform-sim: the cell without hardware. `form` runs the paper's whole loop offline against
// the plate plant.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "form_loop.hpp"
#include "hullform/cycle/stop_rules.hpp"
#include "hullform/cycle_report/iteration.hpp"
#include "scenario.hpp"
#include "serve.hpp"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitFailed = 1;  // the scenario could not be run (message on stderr)
constexpr int kExitUsage = 2;
constexpr int kExitNotWithin = 3;  // ran, but the plate did not reach the tolerance

void print_header(const hullform::sim::LoopResult&, const hullform::sim::Scenario& s) {
  std::printf(
      "# %s: design %s, %.1f mm plate; plant angle x%.2f, shrink x%.2f, scatter %.0f %%; "
      "scanner sigma %.2f mm every %.0f mm\n",
      s.name.c_str(), s.design_file.filename().c_str(), s.thickness_mm, s.angle_gain, s.shrink_gain,
      100 * s.scatter, s.noise_mm, s.spacing_mm);
  std::printf("%s\n", hullform::cycle_report::table_header().c_str());
  std::fflush(stdout);
}

void print_row(const hullform::sim::IterationRow& r) {
  std::printf("%s\n", hullform::cycle_report::table_row(r).c_str());
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hullform-sim: the line-heating cell without hardware"};
  app.require_subcommand(1);
  std::string scenario_file, report_dir;
  std::optional<int> iterations;
  bool json = false;
  int threads = 0;
  auto* form = app.add_subcommand(
      "form", "Run the whole forming loop offline: plant, scan, compare, map, plan, heat, ...");
  form->add_option("SCENARIO", scenario_file,
                   "scenario YAML (design, plant truth, scanner, tolerance)")
      ->required();
  form->add_option("--iterations", iterations,
                   "heating iterations at most (default: the scenario's max_iterations)")
      ->check(CLI::Range(0, 100));
  form->add_option("--report", report_dir,
                   "write per-iteration deviation maps, maps and the table here");
  form->add_flag("--json", json, "print one JSON object instead of the table");
  std::string form_state_dir;
  form->add_option("--state-dir", form_state_dir,
                   "write plate.ply, mesh.ply and state.json here at the start and after every "
                   "heating job");
  form->add_option("--threads", threads, "worker threads (0: all cores)")
      ->check(CLI::NonNegativeNumber);
  hullform::sim::ServeOptions serve_options;
  std::uint64_t serve_seed = 0;
  auto* serve = app.add_subcommand("serve",
                                   "Serve the scenario's plant behind the simulated gantry and "
                                   "heating head (Modbus TCP) until SIGTERM/SIGINT");
  serve
      ->add_option("SCENARIO", serve_options.scenario_file,
                   "scenario YAML (design, plant truth, scanner, placement, cell)")
      ->required();
  serve->add_option("--host", serve_options.host, "address to listen on (default 127.0.0.1)");
  serve->add_option("--gantry-port", serve_options.gantry_port, "gantry's TCP port (0: a free one)")
      ->check(CLI::Range(0, 65535));
  serve
      ->add_option("--head-port", serve_options.head_port,
                   "heating head's TCP port (0: a free one)")
      ->check(CLI::Range(0, 65535));
  serve
      ->add_option("--time-scale", serve_options.time_scale,
                   "simulated seconds per wall second (default 1)")
      ->check(CLI::Range(0.001, 1e6));
  serve->add_option("--events", serve_options.events_file, "write the event log here (JSON Lines)");
  serve->add_option(
      "--state-dir", serve_options.state_dir,
      "write plate.ply, mesh.ply and state.json here at start, after every job and on exit");
  serve->add_option("--gantry-serial", serve_options.gantry_serial,
                    "serve the gantry as Modbus RTU on this serial device instead of TCP");
  serve->add_option("--head-serial", serve_options.head_serial,
                    "serve the heating head as Modbus RTU on this serial device instead of TCP");
  serve->add_option("--baud", serve_options.baud, "RTU baud rate (default 19200)")
      ->check(CLI::Range(300, 4000000));
  serve->add_option("--parity", serve_options.parity, "RTU parity: N, E or O (default N)")
      ->check(CLI::IsMember({'N', 'E', 'O'}));
  serve->add_option("--unit", serve_options.unit, "RTU unit id (default 1)")
      ->check(CLI::Range(1, 247));
  serve->add_option(
      "--plc", serve_options.plc,
      "also run the cell PLC and crane as a client of hullformd's PLC server at HOST:PORT");
  serve->add_option(
      "--faults", serve_options.faults_file,
      "fault script YAML: [{at: {sim_s: S} | {event: NAME, ...}, device: D, action: A, ...}]");
  auto* seed_option = serve->add_option("--seed", serve_seed, "seed (default: the scenario's)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int status = app.exit(e);
    return status == 0 ? kExitOk : kExitUsage;
  }

  if (serve->parsed()) {
    if (seed_option->count() > 0) serve_options.seed = serve_seed;
    return hullform::sim::run_serve(serve_options);
  }
  const auto scenario = hullform::sim::load_scenario(scenario_file);
  if (!scenario) {
    std::fprintf(stderr, "hullform-sim form: error: %s\n", scenario.error().message.c_str());
    return kExitFailed;
  }
  hullform::sim::LoopOptions options;
  options.max_iterations = iterations;
  options.report_dir = report_dir;
  options.state_dir = form_state_dir;
  options.threads = threads;
  if (!json) {
    print_header({}, *scenario);
    options.on_row = print_row;
  }
  const auto result = hullform::sim::run_form_loop(*scenario, options);
  if (!result) {
    std::fprintf(stderr, "hullform-sim form: error: %s\n", result.error().message.c_str());
    return kExitFailed;
  }
  nlohmann::ordered_json out;
  out["scenario"] = scenario->name;
  out["iterations"] = nlohmann::ordered_json::array();
  // The minimax placement's figures are null where it was not tried (NaN dumps as null).
  for (const auto& r : result->rows)
    out["iterations"].push_back(hullform::cycle_report::row_json(r));
  out["within_tolerance"] = result->within_tolerance;
  const std::string stop_reason(hullform::cycle::to_string(result->stop_reason));
  out["stop_reason"] = stop_reason;
  out["turn_overs"] = result->turn_overs;
  out["plant_angle_coefficient"] = result->plant_angle_coefficient;
  out["plant_shrink_coefficient"] = result->plant_shrink_coefficient;
  if (json) {
    std::printf("%s\n", out.dump().c_str());
  } else {
    // Within tolerance says why it stopped; otherwise the stop rule that ended it is named.
    const std::string why = result->within_tolerance ? "" : ", stopped: " + stop_reason;
    std::printf("# %s after %zu scans%s; plant's true C_theta %.4f, C_T %.4f\n",
                result->within_tolerance ? "within tolerance" : "NOT within tolerance",
                result->rows.size(), why.c_str(), result->plant_angle_coefficient,
                result->plant_shrink_coefficient);
  }
  if (!report_dir.empty()) {
    std::FILE* f = std::fopen((report_dir + "/summary.json").c_str(), "wb");
    if (f != nullptr) {
      std::fputs(out.dump(2).c_str(), f);
      std::fclose(f);
    }
    std::fprintf(stderr,
                 "hullform-sim form: report in %s/ (iteration-N/index.html, summary.json)\n",
                 report_dir.c_str());
  }
  return result->within_tolerance ? kExitOk : kExitNotWithin;
}
