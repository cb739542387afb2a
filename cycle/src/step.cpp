#include "hullform/cycle/step.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "hullform/geometry/correspondence.hpp"
#include "hullform/geometry/footpoint.hpp"

namespace hullform::cycle {
namespace {

using geometry::FootpointSolver;
using geometry::Vec3;

// A scan point further than this many noise sigmas (and 3 mm) from the plate's own fitted
// surface is a scanner outlier, not the plate: it is left out of the acceptance figures.
constexpr double kOutlierSigmas = 6.0;
constexpr double kMinOutlierMm = 3.0;
// The dual alignment is point-to-point ICP: a few thousand points place the plate as well as
// all of them (its error is far below the strains the planner reads).
constexpr std::size_t kDualAlignmentPoints = 1500;
// ... and stops when an iteration gains less than this share of the mean square: on a plate
// still far from its design, point-to-point ICP would otherwise creep for hundreds of
// iterations by amounts no strain shows.
constexpr double kDualRelativeTau = 1e-5;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::vector<Vec3> every_kth(std::span<const Vec3> points, std::size_t at_most) {
  const std::size_t stride = std::max<std::size_t>(1, points.size() / at_most);
  std::vector<Vec3> out;
  for (std::size_t i = 0; i < points.size(); i += stride) out.push_back(points[i]);
  return out;
}

tl::unexpected<Error> failed(const Error& e, const char* what, int iteration) {
  return make_error(e.code, std::string(what) + " " + std::to_string(iteration) + ": " + e.message);
}

// Compare: the least-squares placement, RD, the outliers and the acceptance.
Result<Comparison> compare(const PreparedPlate& plate, const CycleState& state,
                           std::span<const Vec3> scan, const CycleOptions& options,
                           StepTimes& times, std::chrono::steady_clock::time_point start) {
  const int k = state.iteration;
  geometry::RegistrationOptions registration;
  registration.threads = options.threads;
  // The cell knows which side it turned up (a nearly flat plate fits about as well either
  // way up, and the first scans are of a nearly flat plate).
  registration.flipped = state.flipped;
  auto registered = geometry::register_scan(plate.design_solver(), scan, registration);
  if (!registered) return failed(registered.error(), "compare", k);
  times.compare_s = seconds_since(start);
  std::vector<Vec3> in_design;
  in_design.reserve(scan.size());
  for (const Vec3& p : scan) in_design.push_back(registered->design_from_scan * p);

  // The plate's own surface RD (design frame): outliers are what lies off it.
  geometry::SurfaceFitOptions fit;
  fit.ctrl_u = fit.ctrl_v = options.fit_ctrl;
  fit.base_surface = &plate.design();
  fit.threads = options.threads;
  auto fitted = geometry::fit_surface(in_design, fit);
  if (!fitted) return failed(fitted.error(), "fit", k);
  times.fit_s = seconds_since(start) - times.compare_s;
  const FootpointSolver measured_solver(fitted->surface);
  const std::vector<geometry::Footpoint> on_rd =
      measured_solver.project_all(in_design, options.threads);
  const double outlier_mm =
      std::max(kMinOutlierMm, kOutlierSigmas * std::max(options.scanner_noise_mm, 1e-3));
  std::vector<std::uint8_t> outlier(scan.size(), 0);
  std::size_t outliers = 0;
  for (std::size_t i = 0; i < scan.size(); ++i) {
    outlier[i] = on_rd[i].distance_mm > outlier_mm ? 1 : 0;
    outliers += outlier[i];
  }
  auto accepted = accept_by_placement(plate.design_solver(), scan, *registered, outlier,
                                      options.tolerance, options.threads);
  if (!accepted) {
    return make_error(accepted.error().code,
                      "compare " + std::to_string(k) + " (minimax): " + accepted.error().message);
  }
  auto area = forming::plate_area(scan, on_rd, fitted->surface, registered->design_from_scan,
                                  plate.thickness_mm());
  return Comparison{std::move(*registered),
                    std::move(in_design),
                    std::move(*fitted),
                    std::move(outlier),
                    outliers,
                    std::move(*accepted),
                    area ? std::optional<forming::PlateArea>(*area) : std::nullopt};
}

// Map: the paper's dual alignment between RA and RB, RD moved with it, correspondences.
Result<Mapping> map(const PreparedPlate& plate, const CycleState& state, std::span<const Vec3> scan,
                    const Comparison& comparison, const CycleOptions& options) {
  const int k = state.iteration;
  const Eigen::Isometry3d& design_from_scan = comparison.registration.design_from_scan;
  geometry::DualAlignmentOptions dual;
  dual.threads = options.threads;
  dual.relative_tau = kDualRelativeTau;
  auto aligned =
      geometry::align_dual(plate.design_reference_solver(), plate.developed_solver(),
                           every_kth(scan, kDualAlignmentPoints),
                           plate.development().reference_from_design * design_from_scan, dual);
  if (!aligned) return failed(aligned.error(), "align", k);
  const Eigen::Isometry3d reference_from_design_rd =
      aligned->reference_from_scan * design_from_scan.inverse();
  const FootpointSolver rd_reference(
      comparison.measured.surface.transformed(reference_from_design_rd));
  geometry::CorrespondenceOptions correspondence;
  correspondence.threads = options.threads;
  auto grid = geometry::map_correspondences(rd_reference, plate.development().rows,
                                            plate.development().cols, plate.design_nodes(),
                                            plate.developed_nodes(), correspondence);
  if (!grid) return failed(grid.error(), "map", k);
  Mapping out;
  out.dual = *aligned;
  out.grid = std::move(*grid);
  // Which face the scanner sees: the design describes the face that was up at delivery;
  // turned over, the scanner sees the other one, a thickness away.
  out.scanned_offset_mm = state.flipped ? plate.thickness_mm() : 0.0;
  return out;
}

// Calibrate on what the last job did; both scans analysed with the job's up face (after a
// turn-over the face now scanned lies a thickness below the job's top face).
std::optional<Result<forming::CalibrationResult>> calibrate(const PreparedPlate& plate,
                                                            const CycleState& state,
                                                            const Comparison& comparison,
                                                            const Mapping& mapping,
                                                            const CycleOptions& options) {
  if (!state.last || state.last->job.passes.empty()) return std::nullopt;
  const LastJob& last = *state.last;
  const double last_offset_mm = last.flipped ? plate.thickness_mm() : 0.0;
  const bool turned_since = last.flipped != state.flipped;
  forming::CalibrationOptions calibration;
  calibration.shrink_from_shape = options.shrink_from_shape;
  calibration.shrink_from_outline = options.shrink_from_outline;
  if (last.plate_area && comparison.plate_area) {
    calibration.outline =
        forming::OutlineChange{*last.plate_area, *comparison.plate_area, !turned_since};
  }
  calibration.before.measured_offset_mm = last_offset_mm;
  calibration.after.measured_offset_mm =
      turned_since ? -mapping.scanned_offset_mm : mapping.scanned_offset_mm;
  calibration.before.thickness_mm = calibration.after.thickness_mm = plate.thickness_mm();
  // Both scans are analysed with the job's up face: the design's face when the scan the job
  // was planned from saw it.
  calibration.before.design_face_up = calibration.after.design_face_up = last_offset_mm == 0.0;
  return forming::calibrate(last.job, last.grid, mapping.grid, state.model, calibration);
}

// The options come from a cell's configuration: InvalidConfig naming the field.
Result<void> check_options(const CycleOptions& o) {
  const auto bad = [](const std::string& what) {
    return make_error(ErrorCode::InvalidConfig, "cycle options: " + what);
  };
  const auto positive = [](double x) { return std::isfinite(x) && x > 0.0; };
  if (!positive(o.tolerance.max_mm)) return bad("tolerance.max_mm must be a positive length");
  if (!positive(o.tolerance.rms_mm)) return bad("tolerance.rms_mm must be a positive length");
  if (o.max_iterations < 0) return bad("max_iterations must be >= 0");
  if (!(std::isfinite(o.scanner_noise_mm) && o.scanner_noise_mm >= 0.0)) {
    return bad("scanner_noise_mm must be a length >= 0");
  }
  if (o.fit_ctrl < 4) return bad("fit_ctrl must be >= 4 (a cubic net)");
  if (o.threads < 0) return bad("threads must be >= 0");
  return {};
}

Result<void> check_scan(std::span<const Vec3> scan, int iteration) {
  for (std::size_t i = 0; i < scan.size(); ++i) {
    if (!scan[i].allFinite()) {
      return make_error(ErrorCode::InvalidInput, "scan " + std::to_string(iteration) + ": point " +
                                                     std::to_string(i) + " is not finite");
    }
  }
  return {};
}

}  // namespace

Result<StepResult> step(const PreparedPlate& plate, const CycleState& state,
                        std::span<const Vec3> scan_cell_mm, const CycleOptions& options) {
  if (auto checked = check_options(options); !checked) return tl::unexpected(checked.error());
  if (state.iteration < 0) {
    return make_error(ErrorCode::InvalidInput,
                      "cycle state: iteration " + std::to_string(state.iteration) + " is negative");
  }
  if (auto checked = check_scan(scan_cell_mm, state.iteration); !checked) {
    return tl::unexpected(checked.error());
  }
  const auto start = std::chrono::steady_clock::now();
  StepTimes times;
  auto compared = compare(plate, state, scan_cell_mm, options, times, start);
  if (!compared) return tl::unexpected(compared.error());
  StepResult out{.iteration = state.iteration,
                 .comparison = std::move(*compared),
                 .model = state.model,
                 .times = times,
                 .next = state};
  ++out.next.iteration;
  if (out.comparison.acceptance.within_tolerance() || state.iteration >= options.max_iterations) {
    out.outcome = out.comparison.acceptance.within_tolerance() ? StepOutcome::WithinTolerance
                                                               : StepOutcome::BudgetSpent;
    out.times.compute_s = seconds_since(start);
    return out;
  }

  const double map_start_s = seconds_since(start);
  auto mapped = map(plate, state, scan_cell_mm, out.comparison, options);
  if (!mapped) return tl::unexpected(mapped.error());
  out.times.map_s = seconds_since(start) - map_start_s;

  out.calibration = calibrate(plate, state, out.comparison, *mapped, options);
  if (out.calibration && *out.calibration) out.model = (*out.calibration)->constants;

  // Plan the next job for the face that is up.
  forming::PlanOptions plan;
  plan.plate_id = options.plate_id;
  plan.thickness_mm = plate.thickness_mm();
  plan.model = out.model;
  plan.cell_from_plate = mapped->dual.reference_from_scan.inverse();
  plan.strain.measured_offset_mm = mapped->scanned_offset_mm;
  const double plan_start_s = seconds_since(start);
  auto planned = forming::plan_heating(mapped->grid, plan);
  out.times.plan_s = seconds_since(start) - plan_start_s;
  if (!planned) return failed(planned.error(), "plan", state.iteration);
  out.times.compute_s = seconds_since(start);
  out.outcome = StepOutcome::JobPlanned;

  // The state once the cell has run the job and turned the plate if asked.
  out.next.model = out.model;
  out.next.last = LastJob{planned->job, mapped->grid, state.flipped, out.comparison.plate_area};
  if (planned->job.turn_over_after) out.next.flipped = !state.flipped;
  out.mapping = std::move(*mapped);
  out.plan = std::move(*planned);
  return out;
}

std::string step_note(const StepResult& result) {
  const Acceptance& acceptance = result.comparison.acceptance;
  if (!result.plan) {
    if (!acceptance.within_tolerance() || !acceptance.accepted) return "";
    if (acceptance.at == AcceptedAt::LeastSquares) return "within tolerance";
    char placed[160];
    std::snprintf(placed, sizeof placed,
                  "within tolerance at %s placement: max %.2f mm, RMS %.2f mm",
                  acceptance.at == AcceptedAt::Minimax ? "the minimax" : "a least-squares/minimax",
                  acceptance.accepted->max_mm, acceptance.accepted->rms_mm);
    return placed;
  }
  std::string note;
  if (result.calibration) {
    if (*result.calibration) {
      // The ratio the update used: the operator sees why the constant moved.
      char seen[64];
      std::snprintf(seen, sizeof seen, "saw %.2f of predicted bending; ",
                    (*result.calibration)->angle_ratio);
      note = seen + (*result.calibration)->note;
    } else {
      note = "calibration skipped: " + result.calibration->error().message;
    }
  }
  const forming::PlanSummary& summary = result.plan->summary;
  if (summary.response_share < 1.0) {
    char asked[96];
    std::snprintf(asked, sizeof asked, "plate shows %.2f of free bending, job asks %.2f; ",
                  summary.response_share, summary.asked_share);
    note += asked;
  }
  if (acceptance.minimax) {
    char placed[96];
    std::snprintf(placed, sizeof placed, "minimax placement: max %.2f mm, RMS %.2f mm; ",
                  acceptance.minimax->max_mm, acceptance.minimax->rms_mm);
    note = placed + note;
  }
  return note;
}

}  // namespace hullform::cycle
