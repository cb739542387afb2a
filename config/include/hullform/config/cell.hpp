#pragma once
/// \file
/// The cell configuration: one YAML file describes a cell. The drivers read its `devices`
/// part, the daemon the rest.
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
/// \endcode
///
/// Every reader of a cell file takes `--set dotted.key=value` overrides, checked like the
/// file. Errors are InvalidConfig naming FILE:LINE:COL and the key (or the --set), and an
/// unknown key lists the known ones.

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

struct CellConfig {
  std::string name;
  std::vector<DeviceConfig> devices;  ///< in file order
  std::string source;                 ///< the file, for messages

  /// The device called `name`, or nullptr.
  [[nodiscard]] const DeviceConfig* find(std::string_view name) const;
  /// The device called `name`; NotFound listing the configured ones otherwise.
  [[nodiscard]] Result<const DeviceConfig*> device(std::string_view name) const;
};

/// The device names a cell file knows under `devices`.
[[nodiscard]] const std::vector<std::string_view>& known_device_names();

/// Parses a cell file held in memory; relative map paths resolve against `base_dir`.
/// `overrides` are "dotted.key=value" texts (the --set options), applied before the checks.
[[nodiscard]] Result<CellConfig> parse_cell_config(std::string_view text, std::string_view source,
                                                   const std::filesystem::path& base_dir,
                                                   const std::vector<std::string>& overrides = {});
/// Reads a cell file. NotFound / IoError for the file, otherwise as parse_cell_config.
[[nodiscard]] Result<CellConfig> load_cell_config(const std::filesystem::path& file,
                                                  const std::vector<std::string>& overrides = {});

}  // namespace hullform::config
