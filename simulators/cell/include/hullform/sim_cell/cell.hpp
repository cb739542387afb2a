#pragma once
/// \file
/// The simulated cell: the scanner gantry and the heating head as Modbus devices over the
/// plate plant, laid out by their register maps (config/registers/gantry.yaml, head.yaml) and
/// behaving as their firmware would on the wire: commands act once per change of their
/// sequence number and are echoed, the scan comes back through the paged buffer with point
/// count and CRC-32, a job is uploaded pass by pass and verified before start is accepted,
/// the head stops heating on its comms watchdog (wall time), on e-stop and on an alarm, and
/// latches alarms until a reset.
///
/// Time: motion, scanning and heating run in simulated seconds, time_scale of them a wall
/// second; the watchdogs run in wall time at any scale. Every client connection is served
/// by its own thread and libmodbus context; one mutex guards the devices' state.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "hullform/core/result.hpp"
#include "hullform/drivers/register_map.hpp"
#include "hullform/plant/plant.hpp"
#include "hullform/sim_cell/faults.hpp"

namespace hullform::sim_cell {

struct CellOptions {
  drivers::RegisterMap gantry_map;
  drivers::RegisterMap head_map;
  double time_scale = 1.0;         ///< simulated seconds per wall second
  int watchdog_timeout_ms = 1000;  ///< power-on value of both devices' comms watchdogs
  bool heater_permission = true;   ///< the PLC's hard-wired permission, as wired at start
  /// Scanner travel along a profile: the sample plate's bed area at 10 mm takes ~10 minutes.
  double scan_speed_mm_s = 225.0;
  double rapid_speed_mm_s = 500.0;    ///< gantry travel when a move gives no speed
  plant::ScannerOptions scanner;      ///< noise, dropouts, outliers (spacings come per scan)
  std::uint64_t seed = 1;             ///< scan k (from 0) uses seed * 1000 + k, as `form` does
  std::filesystem::path events_file;  ///< JSON Lines; empty: none
  std::filesystem::path state_dir;    ///< plate.ply and state.json; empty: none
  std::vector<Fault> faults;          ///< the fault script, each fired fault an event
};

/// One step of the PLC's script: at sim_s, send a PackML command (with the plate id for Start).
struct PlcStep {
  double at_sim_s = 0;
  int command =
      0;  ///< plc.yaml's codes: 1 Reset, 2 Start, 3 Stop, 4 Hold, 5 Unhold, 8 Abort, 9 Clear
  std::string plate_id;
};

/// The cell PLC and its crane as a Modbus client of hullformd's PLC server.
struct PlcOptions {
  drivers::RegisterMap map;
  std::string host;
  int port = 0;
  int host_heartbeat_timeout_ms = 1000;  ///< stale host_heartbeat: heater permission dropped
  bool heater_permission = true;         ///< what the PLC's own checks allow
  std::vector<PlcStep> script;
  double turn_over_s = 120;         ///< simulated crane time for a turn-over
  double placement_jitter_mm = 20;  ///< the crane puts the plate down this far off (sigma)
  double placement_jitter_deg = 1;
};

/// Where a device listens.
struct Endpoint {
  std::string host;  ///< TCP
  int port = 0;
  std::string serial;  ///< RTU: the serial device instead of host and port
  int unit = 1;
};

enum class CellDevice { gantry, head };

/// An RTU line: 8 data bits, 1 stop bit.
struct SerialLine {
  std::string path;
  int baud = 19200;
  char parity = 'N';  ///< N, E or O
  int unit = 1;
};

class Cell {
 public:
  /// Checks that both maps hold every register the devices use (NotFound naming the map and
  /// the register) and opens the events file (IoError).
  [[nodiscard]] static Result<std::unique_ptr<Cell>> create(plant::Plant plant,
                                                            CellOptions options);
  ~Cell();
  Cell(const Cell&) = delete;
  Cell& operator=(const Cell&) = delete;

  /// Listens on host:port for one device (port 0 = a free port). Unavailable when the
  /// port cannot be bound. Returns the endpoint as bound. Call before start().
  [[nodiscard]] Result<Endpoint> listen_tcp(CellDevice device, const std::string& host, int port);
  /// Serves one device as RTU unit `line.unit` on a serial line. Unavailable when the device
  /// cannot be opened. Call before start().
  [[nodiscard]] Result<Endpoint> open_serial(CellDevice device, const SerialLine& line);
  /// Also runs the PLC and crane peer, reconnecting until hullformd's PLC server answers.
  /// Call before start(). NotFound when the PLC map lacks a register the peer uses.
  [[nodiscard]] Result<void> run_plc(PlcOptions plc);
  /// Starts the clock and the servers; writes the state of the plate as delivered.
  void start();
  /// Stops serving: heater off (a running pass is interrupted and heated as far as it got),
  /// the state written, every thread joined.
  void shutdown();

 private:
  struct Impl;
  explicit Cell(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace hullform::sim_cell
