#pragma once
/// \file
/// One iteration of the forming loop (docs/architecture.md, "The loop"), whoever scans and heats:
///
///   scan C (cell frame) ──▶ compare: register C on RA from any placement ──▶ fit RD
///     ──▶ acceptance (least squares, else minimax or between) ── within? ──▶ done
///     ──▶ dual alignment of C between RA and RB (Eq. 1) ──▶ correspondences a_i b_i ∩ RD
///     ──▶ calibrate the process model on what the last job did ──▶ plan the next job
///
/// The caller owns the cell: it scans, runs the job the step returns (turning the plate over
/// when the job asks), and feeds StepResult::next back with the next scan. `hullform-sim form`
/// calls it with the plate plant, hullformd with the gantry scanner and the heating head; the
/// step itself touches no device, file or log, and reads the clock only for StepTimes.
///
/// Millimetres; the scan is in the cell frame (X along the gantry, Z up).

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/cycle/acceptance.hpp"
#include "hullform/cycle/plate.hpp"
#include "hullform/forming/calibration.hpp"
#include "hullform/forming/job.hpp"
#include "hullform/forming/planner.hpp"
#include "hullform/forming/process_model.hpp"
#include "hullform/geometry/dual_alignment.hpp"
#include "hullform/geometry/mapping_grid.hpp"
#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/surface_fit.hpp"

namespace hullform::cycle {

/// What holds for every step of one plate's cycle.
struct CycleOptions {
  Tolerance tolerance;
  /// Heating jobs at most: the scan with this index (the budget's last) is compared and
  /// judged, and no job is planned from it.
  int max_iterations = 5;
  /// The scanner's 1σ along its line of sight. A point farther than 6σ (and at least 3 mm)
  /// from the plate's own fitted surface RD is a scanner outlier, left out of the acceptance.
  double scanner_noise_mm = 0.5;
  int fit_ctrl = 10;     ///< RD's control net: fit_ctrl x fit_ctrl, cubic
  std::string plate_id;  ///< written into the jobs
  int threads = 0;       ///< 0: all cores; no result depends on it
  /// Calibrate C_T from the shape change the rescans show (forming::CalibrationOptions::
  /// shrink_from_shape); off by default: on the sample plate with only the shrinkage off, the
  /// split read -35 +- 10 and was rejected.
  bool shrink_from_shape = false;
  /// Calibrate C_T from the change of the plate's mid-surface area inside its outline between
  /// the scans (forming::CalibrationOptions::shrink_from_outline).
  bool shrink_from_outline = true;
};

/// The job a step planned, as the cell ran it, and what it was planned from: the next step
/// calibrates the process model on the change between the two scans.
struct LastJob {
  forming::HeatingJob job;
  geometry::MappingGrid grid;  ///< the mapping of the scan the job was planned from
  bool flipped = false;        ///< CycleState::flipped at that scan
  /// The plate's mid-surface area at that scan (Comparison::plate_area), when measured.
  std::optional<forming::PlateArea> plate_area = std::nullopt;
};

/// What crosses iterations. A fresh state (all defaults) is a plate as delivered: the face
/// the design describes is up, nothing heated yet, the planner's starting constants.
struct CycleState {
  int iteration = 0;  ///< index of the scan the next step takes; 0 = the plate as delivered
  /// The planner's process constants, calibrated as the cycle goes (persist them per cell).
  forming::ProcessConstants model;
  /// The plate lies turned over: the design's face is down and the scanner sees the other
  /// face, a thickness away. The cell loads a plate with the design's face up (a flat plate
  /// registers about as well either way up, so this is the cell's convention, not the
  /// compare's guess); each turn-over toggles it.
  bool flipped = false;
  /// Empty before the first job, and when the last job did not run as planned (a driver that
  /// stopped a job part way clears it: calibrating on passes the plate never got would teach
  /// the model the wrong response).
  std::optional<LastJob> last;
};

/// How a step ended.
enum class StepOutcome {
  WithinTolerance,  ///< some placement puts the plate within both tolerances: done, no job
  BudgetSpent,      ///< not within, and the scan was the budget's last: no job
  JobPlanned,       ///< not within: `plan` holds the next job (possibly only a turn-over)
};

/// The compare of the scan: always made.
struct Comparison {
  /// The least-squares placement found from wherever the plate lies (pose search over the 8
  /// corner correspondences, with the side up the state says): design_from_scan, footpoints.
  geometry::RegistrationResult registration;
  std::vector<geometry::Vec3> scan_in_design;  ///< the scan at that placement
  /// RD: the plate's own surface, fitted to scan_in_design (design frame, base-surface
  /// parameters on RA).
  geometry::SurfaceFitResult measured;
  std::vector<std::uint8_t> outlier;  ///< per scan point: 1 = off RD, a scanner outlier
  std::size_t outliers = 0;           ///< how many are set
  Acceptance acceptance;
  /// The plate's mid-surface area inside its outline (forming::plate_area), for the C_T
  /// update; empty when the scan is not a raster the outline can be read from.
  std::optional<forming::PlateArea> plate_area = std::nullopt;
};

/// The mapping data for the planner (paper §5.2), when the step plans.
struct Mapping {
  /// The paper's dual alignment of the scan between RA and RB (Eq. 1): reference_from_scan
  /// places the scan (cell frame) in the reference frame; its inverse is the plan's
  /// cell_from_plate.
  geometry::DualAlignmentResult dual;
  /// For every node pair, the point of RD nearest the line a_i b_i (reference frame).
  geometry::MappingGrid grid;
  /// The scanned face's offset from the design's face: 0, or a thickness when flipped.
  double scanned_offset_mm = 0.0;
};

/// Compute time of the step's parts (steady clock), seconds.
struct StepTimes {
  double compare_s = 0.0;  ///< registration
  double fit_s = 0.0;      ///< RD
  double map_s = 0.0;      ///< dual alignment and correspondences
  double plan_s = 0.0;
  double compute_s = 0.0;  ///< the whole step (acceptance and calibration included)
};

struct StepResult {
  int iteration = 0;  ///< the scan's index (the state's)
  StepOutcome outcome = StepOutcome::BudgetSpent;
  Comparison comparison;
  std::optional<Mapping> mapping = std::nullopt;  ///< JobPlanned only
  /// The calibration on what the last job did: empty when there was nothing to learn from (no
  /// job with passes ran since the last planned scan, or the step does not plan); an error
  /// when calibrate() refused, and then the constants are left as they were.
  std::optional<Result<forming::CalibrationResult>> calibration = std::nullopt;
  std::optional<forming::PlanResult> plan =
      std::nullopt;  ///< JobPlanned: `plan->job` is the next job
  /// The constants the job was planned with (after calibration); the state's when no job.
  forming::ProcessConstants model;
  StepTimes times;
  /// The state for the next step, once the cell has run `plan->job` as planned and turned the
  /// plate over if the job asks (`turn_over_after`). Without a job: the same plate, the next
  /// iteration index.
  CycleState next;

  [[nodiscard]] bool within_tolerance() const { return outcome == StepOutcome::WithinTolerance; }
};

/// One iteration on `scan_cell_mm`, the scan of the plate `plate` describes, with the state
/// the last step returned (a default state for the plate as delivered).
///
/// The compare registers the scan on RA with the state's side up and fits RD; a plate some
/// placement puts within options.tolerance ends the cycle (WithinTolerance), and so does the
/// budget's last scan (BudgetSpent). Otherwise the scan is placed between RA and RB by the
/// dual alignment (on at most 1500 of its points), RD is moved with it and met by every node
/// pair's line, the process model is calibrated on the last job (both scans analysed with that
/// job's up face), and the next job is planned for the face that is up.
///
/// Errors: InvalidConfig naming the option that is out of range (a tolerance that is not a
/// positive length, a negative budget or noise, fit_ctrl below 4); InvalidInput for a negative
/// state.iteration or a scan point that is not finite ("scan 2: point 17 is not finite").
/// Past those, errors name the step and the scan's index ("compare 2: ...", "fit 2: ...", "compare
/// 2 (minimax): ...", "align 2: ...", "map 2: ...", "plan 2: ...") with the geometry's or the
/// planner's code: fewer points than a registration needs, a scan that is not this plate, a
/// fit the points do not determine, a plan the machine cannot run. A failed calibration is not
/// an error (see StepResult::calibration).
[[nodiscard]] Result<StepResult> step(const PreparedPlate& plate, const CycleState& state,
                                      std::span<const geometry::Vec3> scan_cell_mm,
                                      const CycleOptions& options);

/// One line for the operator about a step: where it was accepted ("within tolerance at the
/// minimax placement: max 9.15 mm, RMS 2.51 mm"), or, when a job was planned, the minimax
/// placement's figures if it was tried, what calibration saw ("saw 0.92 of predicted
/// bending; ...") or why it was skipped, and how much of the free plate's bending the planner
/// expects ("plate shows 0.75 of free bending, job asks 1.10; "). Empty when there is nothing
/// to say (a plain least-squares miss with the budget spent).
[[nodiscard]] std::string step_note(const StepResult& result);

}  // namespace hullform::cycle
