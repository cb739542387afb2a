#pragma once
/// \file
/// The heating-line planner (research note §5(a)): from the mapping node grid to a heating
/// job for the face that is up.
///
/// 1. Strain analysis (strain.hpp); the required curvature change and membrane strain are
///    both scaled by the gain (0.9 < 1, so a pass sequence never overshoots by design).
/// 2. Bending lines (after step 4's shrink lines), per face: the top face takes the positive
/// principal curvature changes,
///    the bottom face the negative ones. Each face has a primary family (its largest need)
///    and, where the other principal value needs the same face by at least k_min, a
///    secondary one. Lines run perpendicular to the direction that must bend and are traced
///    as evenly spaced streamlines at s = clamp(θ_ref / k, s_min, s_max) (θ_ref the angle at
///    the reference speed), clipped to the analysed nodes, to where the need falls below
///    k_min = θ(v_max) / s_max, and to the edge margin max(30 mm, 1.5 h); bending lines under
///    80 mm (shrink lines under 150 mm) are dropped. A line within 20 mm of its chord becomes
///    straight; others become polylines with segments of at least 100 mm and turns of at most 15°
///    (split where sharper).
/// 3. Speeds: each segment must give θ = k · s_loc (s_loc the width it serves), inverted on
///    the rising branch and clamped to the machine's speeds; at most five speed runs per
///    pass. A request beyond the slowest speed is capped (the rest is left for the next
///    iteration) and the pass is marked `capped`.
/// 4. Membrane correction (§5(a)6), planned before the bending lines: the required strain
///    less its affine part (uniform and linearly varying strain is compatible: it changes the
///    outline, which is trimmed, not the shape), shifted so that nothing needs stretching.
///    Where a principal value still asks for more than 2e-4 of shrinkage, shrink lines run
///    perpendicular to it at s = δ(v_min) / ε, on the face whose curvature need their own
///    bending helps. On a pillow plate (K > 0) that is the periphery, lines reaching in from
///    the edge (triangle heating); on a saddle (K < 0) the middle. The bending the shrink
///    lines cause is taken off the curvature need (never past zero) before the bending lines
///    are planned. The bending lines' own shrinkage is not subtracted from the strain need
///    (§5(a)6a): along parallel lines it is compatible, and subtracting it made spurious
///    shrink lines on a plain cylinder (the slower outer lines shrink more); whatever it does
///    to the shape shows in the next scan.
/// 5. Sides and order: the job carries only passes for the face that is up (all `top`); when
///    the other face has work (at least min_turn_over_heating_s of it), `turn_over_after` is
///    set. The face with more work goes first:
///    when the up face's heating time is below defer_ratio (0.5) times the other face's, the
///    job has no passes and only asks for the turn-over. Right after that turn-over the face
///    now up has at least twice the other's work, so a job is never deferred twice in a
///    row, provided the up face in the plate frame is right after the turn-over: on a still
///    flat plate the registration cannot tell the faces apart, so the loop must give
///    cell_from_plate the face its own turn count says is up. Passes run bending before shrink,
///    each group from the middle outward, each pass at least 2 s from the one before when the plate
///    allows. No track is heated twice in one job: of two passes of a face on one track (within a
///    coil length, parallel, for over 30% of the length), the bending pass is dropped, since the
///    bending lines were planned counting on the shrink pass's bending.
/// 6. Compensation for the plate's own answer (structural_compensation): a plate answers a
///    band of heating with less than the free plate's θ/s where the job changes its Gaussian
///    curvature, near a line's ends and where lines stop short of the edge. The first plan's
///    job is loaded into the plate model (calibration.hpp, predicted_bending_share) and, when
///    the model shows less than the free plate, the job is planned again asking for gain /
///    share of the curvature change (at most max_compensated_gain).
/// 7. Every pass is checked against the machine limits and the bed envelope (cell frame)
///    before it is emitted; a violation is an error naming the pass, never a clipped job.

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/forming/job.hpp"
#include "hullform/forming/process_model.hpp"
#include "hullform/forming/strain.hpp"
#include "hullform/geometry/mapping_grid.hpp"

namespace hullform::forming {

/// Heating-line geometry. Zero means "derive from the process model and the plate".
struct LineOptions {
  double min_spacing_mm = 0.0;  ///< 0: max(2.5 coil lengths, 100 mm)
  double max_spacing_mm = 400.0;
  double reference_speed_mm_s = 15.0;  ///< θ_ref is the angle at this speed
  double edge_margin_mm = 0.0;         ///< 0: max(30 mm, 1.5 h)
  double min_length_mm = 150.0;        ///< shrink lines (the research note's recipe, §5(a)3d)
  /// Bending lines may be shorter: at 150 mm the corners of a twisted plate, where the lines
  /// across a diagonal are short, stayed unformed (12-15 mm off after five jobs, the rest
  /// of the plate within 2 mm RMS, nothing left to plan). Shrink lines keep 150 mm: shorter
  /// ones answered the scanner's noise on a plate already at its design.
  double min_bending_length_mm = 80.0;
  double straight_tolerance_mm = 20.0;
  double min_segment_mm = 100.0;
  double max_straight_segment_mm = 200.0;  ///< vertices of a straight pass, on the surface
  double max_turn_deg = 15.0;
  int max_speed_runs = 5;
  double speed_resolution_mm_s = 0.1;
  double min_shrink_strain = 2e-4;  ///< membrane need below this is left alone
  double separation_factor = 2.0;   ///< consecutive passes at least this many spacings apart
  double step_mm = 0.0;             ///< streamline step; 0: 0.4 node spacings in [4, 15] mm
};

struct PlanOptions {
  std::string plate_id;
  double thickness_mm = 0.0;
  ProcessConstants model;
  MachineLimits limits;
  double power_kw = 0.0;  ///< 0: limits.max_power_kw
  /// Share of the required change one job asks for, in (0, 1]. The research note starts
  /// from 0.7; 0.9 here because a curved plate already answers a band of heating with less
  /// curvature than the flat-plate model predicts (calibration sees 0.6-0.8 of it in the
  /// offline loop), so 0.7 on top of that damped twice: over the five scenarios and three
  /// seeds each, 0.7 left 8 of 15 runs within tolerance after five heatings, 0.9 14 of 15,
  /// every RMS falling from the second iteration on (1.0 overshoots nothing yet, but leaves
  /// no margin for a plant that answers more than its model).
  double gain = 0.9;
  /// Plan against the plate model's answer (step 6 of the file comment).
  bool structural_compensation = true;
  /// The most of the required change a compensated job asks the free-plate model for (gain /
  /// share is capped here). With 1.1 and 80 mm bending lines, 25 of 25 offline runs (five
  /// scenarios, five seeds each) ended within tolerance; without the compensation and with
  /// 150 mm lines, 22 of 25.
  double max_compensated_gain = 1.1;
  /// Maps the plate (reference) frame into the cell frame; its inverse's Z is the up face.
  Eigen::Isometry3d cell_from_plate = Eigen::Isometry3d::Identity();
  StrainOptions strain;
  LineOptions lines;
  bool membrane_correction = true;
  /// Membrane strain on the mid-surface (strain.thickness_mm = thickness_mm), where heating
  /// shrinks; false: on the design's face (StrainOptions::thickness_mm as given).
  bool mid_surface_membrane = true;
  double defer_ratio = 0.5;  ///< see step 5 of the file comment; 0 never defers
  /// The other face asks for a turn-over only when its passes would heat at least this long
  /// (about one pass): a remnant (overshoot, scan noise) is not worth a turn-over and a
  /// rescan, and is left to later iterations.
  double min_turn_over_heating_s = 60.0;
};

/// Figures of one plan, for the loop's table and for reports.
struct PlanSummary {
  int up_face_passes = 0;     ///< planned for the face that is up (emitted unless deferred)
  int other_face_passes = 0;  ///< planned for the other face (after the turn-over)
  double up_face_heating_s = 0.0;
  double other_face_heating_s = 0.0;
  bool deferred = false;      ///< the job asks for the turn-over before any heating
  int bending_passes = 0;     ///< in the job
  int shrink_passes = 0;      ///< in the job
  int capped_passes = 0;      ///< in the job
  int close_successions = 0;  ///< consecutive passes closer than separation_factor spacings
  int dropped_same_track = 0;
  /// The plate model's share of the free plate's bending for the first plan's job (1: not
  /// computed), and the share of the required curvature change the job asked for.
  double response_share = 1.0;
  double asked_share = 0.0;
  // The derived parameters the plan used.
  double min_spacing_mm = 0.0;
  double max_spacing_mm = 0.0;
  double edge_margin_mm = 0.0;
  double min_curvature_per_m = 0.0;  ///< k_min
  double reference_angle_deg = 0.0;  ///< θ_ref
  SpeedRange speeds;                 ///< the rising branch within the machine's speeds
};

struct PlanResult {
  HeatingJob job;
  StrainField strain;
  /// Passes planned but not in the job: the other face's (side bottom, path on the bottom
  /// face), and the up face's when the job is deferred. Informative only: after the
  /// turn-over the plate is rescanned and planned afresh.
  std::vector<HeatingPass> deferred_passes;
  /// Per node (row-major like the grid; 0 where not analysed): the Frobenius norm of the
  /// curvature change still required before the job and as predicted after it, 1/mm.
  std::vector<double> curvature_need_before_per_mm;
  std::vector<double> curvature_need_after_per_mm;
  PlanSummary summary;
};

/// Plans one heating job. Errors: InvalidInput (a malformed grid), InvalidConfig (options or
/// limits out of range), Unsupported (no rising branch for this thickness; a pass outside the
/// bed envelope or the machine's limits, naming the pass).
[[nodiscard]] Result<PlanResult> plan_heating(const geometry::MappingGrid& grid,
                                              const PlanOptions& options);

/// Checks a pass against the machine: at least two vertices in both frames, one speed per
/// segment, speeds and power within limits, every cell-frame vertex inside the bed
/// envelope, finite numbers. Unsupported with the reason (the caller names the pass).
[[nodiscard]] Result<void> check_pass(const HeatingPass& pass, const MachineLimits& limits);

/// check_pass for every pass of a job; the error names the pass ("pass 3 (bending): ...").
[[nodiscard]] Result<void> check_job(const HeatingJob& job, const MachineLimits& limits);

}  // namespace hullform::forming
