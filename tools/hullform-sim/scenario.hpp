#pragma once
// The scenario of an offline forming run (`hullform-sim form`): the design, the plate, the
// plant's hidden truth, the scanner, the tolerance. Read from YAML; anything not given has
// the default below.

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "hullform/core/result.hpp"

namespace hullform::sim {

struct Scenario {
  std::filesystem::path file;         ///< where it was read from
  std::string name;                   ///< `name`, default the file's stem
  std::filesystem::path design_file;  ///< `design`, relative to the scenario file
  int surface_index = 0;              ///< `surface`
  double thickness_mm = 29.0;

  // `plant`: the truth as multipliers on the planner's nominal constants.
  double angle_gain = 1.0;
  double shrink_gain = 1.0;
  double scatter = 0.0;  ///< sigma of ln(multiplier) per pass
  double drift_per_pass = 0.0;
  double mesh_edge_mm = 20.0;

  // `scanner`
  double noise_mm = 0.5;
  double spacing_mm = 10.0;
  double dropout_fraction = 0.01;
  double outlier_fraction = 0.001;

  // `placement`: where the crane puts the developed plate on the bed (cell frame).
  double placement_x_mm = 0.0;
  double placement_y_mm = 0.0;
  double placement_yaw_deg = 0.0;

  int max_iterations = 5;  ///< heating iterations at most
  double tolerance_max_mm = 10.0;
  double tolerance_rms_mm = 3.0;
  int nodes_rows = 30;  ///< `nodes: [rows, cols]` of the mapping grid
  int nodes_cols = 30;
  int fit_ctrl = 10;  ///< RD's control net, fit_ctrl x fit_ctrl cubic
  std::uint64_t seed = 1;

  // `cell` (hullform-sim serve): the simulated devices.
  std::filesystem::path gantry_map;  ///< `gantry_map`, default the shipped config/registers map
  std::filesystem::path head_map;
  int watchdog_timeout_ms = 1000;  ///< the devices' comms watchdog at power-on (wall time)
  bool heater_permission = true;   ///< the PLC's hard-wired permission to the head
  double scan_speed_mm_s = 225.0;  ///< along a profile: the sample plate takes ~10 minutes
  std::filesystem::path plc_map;

  // `plc` and `crane` (hullform-sim serve --plc): the cell PLC peer and its crane.
  struct PlcStep {
    double at_s = 0;    ///< simulated seconds
    int command = 0;    ///< plc.yaml's code
    std::string plate;  ///< for start
  };
  std::vector<PlcStep> plc_script;
  int plc_host_heartbeat_timeout_ms = 1000;
  bool plc_heater_permission = true;
  double crane_turn_over_s = 120.0;
  double crane_jitter_mm = 20.0;
  double crane_jitter_deg = 1.0;
};

/// Reads a scenario; errors (InvalidConfig) name FILE:LINE:COL and the key: a wrong type, a
/// value out of range, an unknown key (so a misspelt setting never silently takes its default),
/// a second YAML document. NotFound / IoError when the file cannot be read.
[[nodiscard]] Result<Scenario> load_scenario(const std::filesystem::path& file);

/// load_scenario() on text in memory; `file` names it in errors and anchors a relative
/// `design` path (it is not read).
[[nodiscard]] Result<Scenario> parse_scenario(std::string_view text,
                                              const std::filesystem::path& file);

}  // namespace hullform::sim
