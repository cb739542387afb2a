#pragma once
/// \file
/// One iteration of a plate's cycle as whoever runs it (`hullform-sim form`, hullformd) shows
/// and keeps it: the row of the paper's Table 1, its line in the iteration table and its JSON,
/// and the iteration's folder of artifacts:
///
///   DIR/iteration-K/
///     scan.ply       the scan as measured, cell frame (binary PLY, x y z doubles)
///     rd.yaml        RD, the surface fitted to the scan (native surface YAML, design frame)
///     index.html ... the compare report of io/compare_report.hpp, summary.json among it
///     map.csv        the mapping grid (io/mapping_file.hpp), when the step planned
///     job.json       the next heating job (io/job_file.hpp), when the step planned
///     row.json       row_json(row), 2-space indent
///
/// The folder is written whole or not at all: into a temporary sibling, every file synced,
/// then renamed into place (an existing iteration-K is swapped out only by a complete one).

#include <cstddef>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <span>
#include <string>

#include "hullform/core/result.hpp"
#include "hullform/cycle/plate.hpp"
#include "hullform/cycle/step.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::cycle_report {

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
  /// The gantry's time for this scan, minutes. row_of() leaves it 0: only the scanner knows
  /// (its profiles at its speed over the plate's extent along X); the caller sets it.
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

/// The row of one step: figures, acceptance, job, times, model, note, where the max lies.
/// `scan_points` is the scan's size (outliers = it less the points the acceptance counted);
/// `tolerance_max_mm` sets which points count as over tolerance near the edge.
[[nodiscard]] IterationRow row_of(const cycle::PreparedPlate& plate, const cycle::StepResult& step,
                                  std::size_t scan_points, double tolerance_max_mm);

/// The table's header lines and one row, as `hullform-sim form` prints them today (same text).
/// Lines are separated by '\n' with no newline after the last.
[[nodiscard]] std::string table_header();
[[nodiscard]] std::string table_row(const IterationRow& row);

/// The row as JSON (the keys `hullform-sim form --json` prints today per iteration). The
/// minimax and accepted figures are null where they do not exist (NaN dumps as null).
[[nodiscard]] nlohmann::ordered_json row_json(const IterationRow& row);

/// What the compare report names: the design file, the scan (its title), and the largest
/// deviation's tolerance the report draws.
struct ArtifactNames {
  std::string design_name;
  std::string scan_name;
  double tolerance_mm = 10;
};

/// DIR/iteration-K/ written atomically (into a temporary sibling folder, fsynced, renamed; an
/// existing iteration-K is replaced only by a complete one): scan.ply (the scan as measured, cell
/// frame), rd.yaml (the fitted RD, surface YAML of io), the compare report (index.html + its
/// JSON, as today), map.csv and job.json when the step planned, row.json (row_json). Returns
/// the folder. IoError naming the path when it cannot write; nothing half-written stays.
/// K is step.iteration; DIR is created with its parents.
[[nodiscard]] Result<std::filesystem::path> write_iteration_artifacts(
    const std::filesystem::path& dir, const cycle::PreparedPlate& plate,
    const cycle::StepResult& step, std::span<const geometry::Vec3> scan_cell_mm,
    const IterationRow& row, const ArtifactNames& names);

}  // namespace hullform::cycle_report
