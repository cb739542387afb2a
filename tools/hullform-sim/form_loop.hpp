#pragma once
// The paper's loop offline, in one process: the plant is scanned, the cycle library's step
// (hullform/cycle/step.hpp: compare, fit, align, map, calibrate, plan) answers with the next
// job, the plant heats it, and so on. This file is the driver only: the plant, the stop rules; the
// rows and the per-iteration files are hullform_cycle_report's. The controller side knows nothing
// of the plant's constants; it sees only scans.

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/cycle/stop_rules.hpp"
#include "hullform/cycle_report/iteration.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "scenario.hpp"

namespace hullform::sim {

/// One row of the paper's Table 1 per scan (hullform/cycle_report/iteration.hpp), shared with
/// hullformd.
using IterationRow = cycle_report::IterationRow;

struct LoopResult {
  std::vector<IterationRow> rows;
  bool within_tolerance = false;
  /// Why the loop stopped heating: within tolerance, the budget spent, or no progress
  /// (cycle/stop_rules.hpp: the last two scans each failed to better the best before them).
  cycle::StopReason stop_reason = cycle::StopReason::BudgetSpent;
  double plant_angle_coefficient = 0;   ///< the plant's true median C_theta
  double plant_shrink_coefficient = 0;  ///< C_T
  int turn_overs = 0;
};

struct LoopOptions {
  std::optional<int> max_iterations;  ///< overrides the scenario's
  std::filesystem::path report_dir;   ///< empty: no report
  /// plate.ply, mesh.ply and state.json (sim_cell/plant_state.hpp) at the start and after
  /// every heating job, before any turn-over it asks for; empty: none.
  std::filesystem::path state_dir;
  std::function<void(const IterationRow&)> on_row;  ///< called as each row completes
  int threads = 0;
};

/// Runs the loop. Errors: the design cannot be read or developed, the plant cannot be built,
/// or a step fails in a way that leaves nothing to heat (the message says which step).
[[nodiscard]] Result<LoopResult> run_form_loop(const Scenario& scenario,
                                               const LoopOptions& options);

/// The same on a design surface in memory (millimetres); the scenario's design file is only
/// named in reports, not read.
[[nodiscard]] Result<LoopResult> run_form_loop(const Scenario& scenario,
                                               const geometry::BSplineSurface& design,
                                               const LoopOptions& options);

}  // namespace hullform::sim
