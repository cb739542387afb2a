#pragma once
/// \file
/// Fault scripts (`hullform-sim serve --faults FILE.yaml`): a list of
/// `{at: ..., device: ..., action: ..., ...}`. `at` is `{sim_s: 1200}` or an event of the
/// event log matched by its name and any of its own fields, `occurrence` (default 1)
/// counting the matches: `{event: pass_started, pass: 2}`, `{event: scan_started,
/// occurrence: 2}`. Durations (for_s, ms) are wall time, as the clients' timeouts are.

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hullform/core/result.hpp"

namespace hullform::sim_cell {

enum class FaultAction {
  drop_connection,         ///< every open connection of the device is closed
  freeze,                  ///< for_s: connect still succeeds, nothing answers
  delay_replies,           ///< ms, for_s: every reply that late
  exception,               ///< code, for_s: every request answered with that exception
  corrupt_transaction_id,  ///< count: that many replies with a wrong TCP transaction id
  alarm,                   ///< code: the device latches that alarm (its first-out code)
  estop,                   ///< for_s (default 1): the e-stop chain opens
  power_cycle,             ///< registers back to power-on values, connections dropped
  move_plate,              ///< dx_mm, dy_mm, yaw_deg: the plate moves on the bed
};

[[nodiscard]] const char* to_string(FaultAction action);

struct Fault {
  int line = 0;  ///< in the script, for messages
  std::optional<double> at_sim_s;
  std::string at_event;
  nlohmann::json match = nlohmann::json::object();  ///< the event's fields to match
  int occurrence = 1;
  std::string device;  ///< gantry | head | plc | crane | sim
  FaultAction action = FaultAction::drop_connection;
  double for_s = 0;
  double ms = 0;
  int code = 0;
  int count = 1;
  double dx_mm = 0, dy_mm = 0, yaw_deg = 0;
  // Progress.
  int matches = 0;
  bool fired = false;
};

/// Parses a script; InvalidConfig naming SOURCE:LINE:COL and the key for anything wrong
/// (unknown action, device or key, a missing parameter, a value out of range).
[[nodiscard]] Result<std::vector<Fault>> parse_faults(std::string_view text,
                                                      std::string_view source);
[[nodiscard]] Result<std::vector<Fault>> load_faults(const std::filesystem::path& file);

}  // namespace hullform::sim_cell
