#pragma once
// `hullform-sim serve`: the plant of a scenario behind the simulated gantry and heating head
// (simulators/cell), on Modbus TCP, until SIGTERM or SIGINT.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

namespace hullform::sim {

struct ServeOptions {
  std::filesystem::path scenario_file;
  std::string host = "127.0.0.1";
  int gantry_port = 0;
  int head_port = 0;
  std::string gantry_serial;  ///< RTU instead of TCP for the gantry
  std::string head_serial;
  int baud = 19200;
  char parity = 'N';
  int unit = 1;
  double time_scale = 1.0;
  std::filesystem::path events_file;
  std::filesystem::path state_dir;
  std::string plc;                    ///< HOST:PORT of hullformd's PLC server; empty: no PLC peer
  std::filesystem::path faults_file;  ///< empty: no faults
  std::optional<std::uint64_t> seed;  ///< overrides the scenario's
};

/// Runs the servers; returns the process exit status (0 after a signal, 1 when the scenario,
/// the maps or the ports fail, the message on stderr).
int run_serve(const ServeOptions& options);

}  // namespace hullform::sim
