#pragma once
// The paper's loop offline, in one process: the plant is scanned, the cycle library's step
// (hullform/cycle/step.hpp: compare, fit, align, map, calibrate, plan) answers with the next
// job, the plant heats it, and so on. This file is the driver only: the plant, the rows, the
// report files. The controller side knows nothing of the plant's constants; it sees only scans.

#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "scenario.hpp"

namespace hullform::sim {

/// One row of the paper's Table 1, per scan: the state of the plate before heating job
/// `iteration` (iteration 0 is the plate as delivered).
struct IterationRow {
  int iteration = 0;
  double max_mm = 0;  ///< largest |deviation| from the design over the plate's points
  double rms_mm = 0;
  double scan_points = 0;
  double outliers = 0;  ///< points rejected as scanner outliers (off the fitted plate)
  /// The same at the minimax placement (the smallest largest deviation), tried when the
  /// least-squares placement leaves the plate just outside tolerance; NaN when not tried.
  double minimax_max_mm = std::numeric_limits<double>::quiet_NaN();
  double minimax_rms_mm = std::numeric_limits<double>::quiet_NaN();
  /// Some placement puts the plate within both tolerances: the least-squares one, the minimax
  /// one, or one between them.
  bool within_tolerance = false;
  /// The figures at that placement; NaN when not within.
  double accepted_max_mm = std::numeric_limits<double>::quiet_NaN();
  double accepted_rms_mm = std::numeric_limits<double>::quiet_NaN();
  std::string accepted_at;  ///< "least squares", "minimax" or "between"; empty when not within
  /// The gantry's time for this scan: its profiles at the scenario's scan_speed_mm_s over the
  /// plate's extent along X (the simulated cell's gantry takes as long).
  double scan_min = 0;
  /// Where the shape is off (least-squares placement): the largest deviation's distance from
  /// the design's outline, and the share of the points off by more than the tolerance that
  /// lie within 100 mm of it.
  double max_from_edge_mm = 0;
  double over_tolerance_near_edge = 0;
  int passes = 0;          ///< of the job planned from this scan (0 when done)
  double heating_min = 0;  ///< at the planned speeds
  bool turn_over = false;  ///< the job asks for a turn-over after its passes
  double compute_s = 0;    ///< compare + fit + align + map + calibrate + plan
  double compare_s = 0, fit_s = 0, map_s = 0, plan_s = 0;  ///< the main steps of compute_s
  int dual_iterations = 0;              ///< of the paper's dual alignment (Eq. 1)
  double model_angle_coefficient = 0;   ///< C_theta the planner used for this job
  double model_shrink_coefficient = 0;  ///< C_T
  std::string note;
};

struct LoopResult {
  std::vector<IterationRow> rows;
  bool within_tolerance = false;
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
