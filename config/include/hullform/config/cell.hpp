#pragma once
/// \file
/// The cell configuration: one YAML file describes a cell. The drivers read its `devices`
/// part, hullformd the rest.
///
/// \code
/// cell: {name: cell-1}
/// devices:
///   gantry:
///     transport: tcp               # tcp | rtu
///     host: 127.0.0.1              # hostname, IPv4 or IPv6
///     port: 1502
///     unit: 1
///     # rtu instead: serial: /dev/ttyUSB0, baud: 115200, parity: N, data_bits: 8, stop_bits: 1
///     map: ../registers/gantry.yaml  # relative to this file
///     response_timeout_ms: 300
///   head: { ...the same keys... }
/// plc:                             # optional: hullformd serves the PLC only when present
///   listen_host: 127.0.0.1
///   listen_port: 1503
///   map: ../registers/plc.yaml
///   heartbeat_timeout_ms: 1000
/// designs_dir: designs             # PLATE_ID.yaml: {design: FILE, thickness_mm: H}
/// store: {dir: /var/lib/hullform}
/// control: {socket: /run/hullform/control.sock, operators_group: hullform-op}
/// cycle:
///   tolerance: {max_mm: 10, rms_mm: 3}
///   max_iterations: 8
///   process_model: ""              # a process-model YAML; empty = the built-in constants
/// \endcode
///
/// Relative paths resolve against the cell file's folder. Every reader of a cell file takes
/// `--set dotted.key=value` overrides (`--set cycle.tolerance.max_mm=5`), checked like the
/// file. Errors are InvalidConfig naming FILE:LINE:COL and the key (or the --set), and an
/// unknown key lists the known ones.

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hullform/core/result.hpp"

namespace hullform::config {

enum class Transport { tcp, rtu };

/// How to reach one device.
struct DeviceConfig {
  std::string name;  ///< its key under devices: gantry, head
  Transport transport = Transport::tcp;
  std::string host;    ///< tcp: hostname, IPv4 or IPv6
  int port = 502;      ///< tcp
  int unit = 1;        ///< Modbus unit (slave) id
  std::string serial;  ///< rtu: the serial device
  int baud = 19200;
  char parity = 'N';  ///< N, E or O
  int data_bits = 8;
  int stop_bits = 1;
  /// rtu: set the RS-485 direction control (TIOCSRS485, RTS on send) on the port, for
  /// adapters that need it; auto-direction adapters do not (optional key `rs485`).
  bool rs485 = false;
  std::filesystem::path map;  ///< the register map, resolved against the cell file's folder
  int response_timeout_ms = 300;

  /// "tcp 127.0.0.1:1502 unit 1" / "rtu /dev/ttyUSB0 unit 2", for messages.
  [[nodiscard]] std::string endpoint() const;
};

/// hullformd's Modbus server for the cell PLC (key `plc`).
struct PlcServerConfig {
  std::string listen_host = "127.0.0.1";
  int listen_port = 1503;           ///< 1..65535; 0 = any free port (tests)
  std::filesystem::path map;        ///< the PLC register map, resolved; required, must exist
  int heartbeat_timeout_ms = 1000;  ///< plc_heartbeat unchanged this long holds the cycle
};

/// Where hullformd keeps its database and the artifacts of each iteration (key `store`).
struct StoreConfig {
  std::filesystem::path dir = "/var/lib/hullform";
};

/// hullformd's Unix control socket for hullformctl (key `control`).
struct ControlConfig {
  std::filesystem::path socket = "/run/hullform/control.sock";
  std::string operators_group = "hullform-op";  ///< members (and root) may command
};

/// The forming cycle's stop rules and model (key `cycle`).
struct CycleConfig {
  double tolerance_max_mm = 10.0;       ///< cycle.tolerance.max_mm, > 0
  double tolerance_rms_mm = 3.0;        ///< cycle.tolerance.rms_mm, > 0
  int max_iterations = 8;               ///< >= 1
  std::filesystem::path process_model;  ///< empty = the built-in constants; else resolved, exists
  /// Hold before heating when the compare found a second placement fitting about as well
  /// (geometry::RegistrationResult::ambiguous), for an operator to confirm: off by default,
  /// since the cycle registers with the side up it knows, and a nearly flat plate as delivered
  /// is always ambiguous.
  bool hold_on_ambiguous_compare = false;
};

/// What the gantry scans each iteration: the bed's loading zone, where the crane puts plates.
struct ScanConfig {
  std::array<double, 4> area_mm{0.0, -1500.0, 3000.0, 1500.0};  ///< x0, y0, x1, y1 (cell frame)
  double line_spacing_mm = 10.0;                                ///< between profiles
  double point_spacing_mm = 10.0;                               ///< along a profile
  double noise_mm = 0.5;  ///< the scanner's 1 sigma (the cycle's outlier rule)
};

struct CellConfig {
  std::string name;
  std::vector<DeviceConfig> devices;   ///< in file order
  std::string source;                  ///< the file, for messages
  std::optional<PlcServerConfig> plc;  ///< absent key = no PLC server
  ScanConfig scan;
  std::filesystem::path designs_dir;  ///< resolved, an existing folder; empty when absent
  StoreConfig store;
  ControlConfig control;
  CycleConfig cycle;
  std::filesystem::path base_dir;  ///< the cell file's folder (relative paths resolve here)

  /// The device called `name`, or nullptr.
  [[nodiscard]] const DeviceConfig* find(std::string_view name) const;
  /// The device called `name`; NotFound listing the configured ones otherwise.
  [[nodiscard]] Result<const DeviceConfig*> device(std::string_view name) const;
};

/// The device names a cell file knows under `devices`.
[[nodiscard]] const std::vector<std::string_view>& known_device_names();

/// Parses a cell file held in memory; relative paths resolve against `base_dir`.
/// `overrides` are "dotted.key=value" texts (the --set options), applied before the checks.
[[nodiscard]] Result<CellConfig> parse_cell_config(std::string_view text, std::string_view source,
                                                   const std::filesystem::path& base_dir,
                                                   const std::vector<std::string>& overrides = {});
/// Reads a cell file; relative paths resolve against its folder, made absolute. NotFound /
/// IoError for the file, otherwise as parse_cell_config.
[[nodiscard]] Result<CellConfig> load_cell_config(const std::filesystem::path& file,
                                                  const std::vector<std::string>& overrides = {});

/// One plate of designs_dir: designs_dir/PLATE_ID.yaml = {design: FILE, thickness_mm: H}, what
/// a Start from the PLC (which sends only the plate id) forms.
struct PlateDesign {
  std::string plate_id;
  std::filesystem::path design;        ///< resolved against the plate file's folder; exists
  std::optional<double> thickness_mm;  ///< > 0 when given
  std::string source;                  ///< the plate file, for messages
};

/// A plate id is 1..32 characters of [A-Za-z0-9._-], not starting with '.', so it can never
/// name a file outside designs_dir (32 characters fill the PLC's 16-register plate_id).
/// InvalidInput naming the id otherwise.
[[nodiscard]] Result<void> check_plate_id(std::string_view plate_id);

/// Reads designs_dir/PLATE_ID.yaml. InvalidInput naming the id when check_plate_id refuses it;
/// NotFound naming the file when it does not exist (or the design file it names does not);
/// InvalidConfig FILE:LINE:COL for bad content (and when `designs_dir` is empty).
[[nodiscard]] Result<PlateDesign> load_plate_design(const std::filesystem::path& designs_dir,
                                                    std::string_view plate_id);

}  // namespace hullform::config
