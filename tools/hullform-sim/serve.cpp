#include "serve.hpp"

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "hullform/drivers/register_map.hpp"
#include "hullform/sim_cell/cell.hpp"
#include "plant_setup.hpp"
#include "scenario.hpp"

namespace hullform::sim {
namespace {

nlohmann::ordered_json endpoint_json(const sim_cell::Endpoint& e) {
  if (!e.serial.empty()) return {{"serial", e.serial}, {"unit", e.unit}};
  return {{"host", e.host}, {"port", e.port}, {"unit", e.unit}};
}

}  // namespace

int run_serve(const ServeOptions& options) {
  // Signals go to sigwait below, never to a server thread.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

  auto fail = [](const std::string& message) {
    std::fprintf(stderr, "hullform-sim serve: error: %s\n", message.c_str());
    return 1;
  };
  auto scenario = load_scenario(options.scenario_file);
  if (!scenario) return fail(scenario.error().message);
  if (options.seed) scenario->seed = *options.seed;
  auto gantry_map = drivers::load_register_map(scenario->gantry_map);
  if (!gantry_map) return fail(gantry_map.error().message);
  auto head_map = drivers::load_register_map(scenario->head_map);
  if (!head_map) return fail(head_map.error().message);
  std::vector<sim_cell::Fault> faults;
  if (!options.faults_file.empty()) {
    auto loaded = sim_cell::load_faults(options.faults_file);
    if (!loaded) return fail(loaded.error().message);
    faults = std::move(*loaded);
  }
  auto design = prepare_design(*scenario);
  if (!design) return fail(design.error().message);
  auto plant = make_plant(*scenario, *design);
  if (!plant) return fail(plant.error().message);

  sim_cell::CellOptions cell;
  cell.gantry_map = std::move(*gantry_map);
  cell.head_map = std::move(*head_map);
  cell.time_scale = options.time_scale;
  cell.watchdog_timeout_ms = scenario->watchdog_timeout_ms;
  cell.heater_permission = scenario->heater_permission;
  cell.scan_speed_mm_s = scenario->scan_speed_mm_s;
  cell.scanner.noise_mm = scenario->noise_mm;
  cell.scanner.dropout_fraction = scenario->dropout_fraction;
  cell.scanner.outlier_fraction = scenario->outlier_fraction;
  cell.seed = scenario->seed;
  cell.events_file = options.events_file;
  cell.state_dir = options.state_dir;
  cell.faults = std::move(faults);
  auto made = sim_cell::Cell::create(std::move(*plant), std::move(cell));
  if (!made) return fail(made.error().message);
  auto serve = [&](sim_cell::CellDevice device, const std::string& serial, int port) {
    if (serial.empty()) return (*made)->listen_tcp(device, options.host, port);
    return (*made)->open_serial(device, {serial, options.baud, options.parity, options.unit});
  };
  auto gantry = serve(sim_cell::CellDevice::gantry, options.gantry_serial, options.gantry_port);
  if (!gantry) return fail(gantry.error().message);
  auto head = serve(sim_cell::CellDevice::head, options.head_serial, options.head_port);
  if (!head) return fail(head.error().message);
  if (!options.plc.empty()) {
    const auto colon = options.plc.rfind(':');
    int port = 0;
    if (colon == std::string::npos || colon == 0 ||
        (port = std::atoi(options.plc.c_str() + colon + 1)) <= 0 || port > 65535) {
      return fail("--plc " + options.plc + ": expected HOST:PORT");
    }
    auto plc_map = drivers::load_register_map(scenario->plc_map);
    if (!plc_map) return fail(plc_map.error().message);
    sim_cell::PlcOptions plc;
    plc.map = std::move(*plc_map);
    plc.host = options.plc.substr(0, colon);
    plc.port = port;
    plc.host_heartbeat_timeout_ms = scenario->plc_host_heartbeat_timeout_ms;
    plc.heater_permission = scenario->plc_heater_permission;
    plc.turn_over_s = scenario->crane_turn_over_s;
    plc.placement_jitter_mm = scenario->crane_jitter_mm;
    plc.placement_jitter_deg = scenario->crane_jitter_deg;
    for (const auto& step : scenario->plc_script)
      plc.script.push_back({step.at_s, step.command, step.plate});
    if (auto r = (*made)->run_plc(std::move(plc)); !r) return fail(r.error().message);
  }
  (*made)->start();
  nlohmann::ordered_json line;
  line["gantry"] = endpoint_json(*gantry);
  line["head"] = endpoint_json(*head);
  std::printf("%s\n", line.dump().c_str());
  std::fflush(stdout);

  int received = 0;
  sigwait(&signals, &received);
  std::fprintf(stderr, "hullform-sim serve: signal %d: heater off, writing the state\n", received);
  (*made)->shutdown();
  return 0;
}

}  // namespace hullform::sim
