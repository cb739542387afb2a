#include "form_loop.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "hullform/forming/calibration.hpp"
#include "hullform/forming/planner.hpp"
#include "hullform/geometry/correspondence.hpp"
#include "hullform/geometry/development.hpp"
#include "hullform/geometry/deviation.hpp"
#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/surface_fit.hpp"
#include "hullform/io/compare_report.hpp"
#include "hullform/io/job_file.hpp"
#include "hullform/io/mapping_file.hpp"
#include "hullform/io/surface_file.hpp"
#include "hullform/plant/plant.hpp"

namespace hullform::sim {
namespace {

using geometry::BSplineSurface;
using geometry::FootpointSolver;
using geometry::Vec3;

// A scan point further than this many noise sigmas (and 3 mm) from the plate's own fitted
// surface is a scanner outlier, not the plate: it is left out of the acceptance figures.
constexpr double kOutlierSigmas = 6.0;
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

std::vector<Vec3> every_kth(const std::vector<Vec3>& points, std::size_t at_most) {
  const std::size_t stride = std::max<std::size_t>(1, points.size() / at_most);
  std::vector<Vec3> out;
  for (std::size_t i = 0; i < points.size(); i += stride) out.push_back(points[i]);
  return out;
}

// How far past the largest deviation allowed the least-squares placement may leave a plate
// for the minimax placement to be tried. A bound on the cost (0.5-1 s on a loop's scan, spent
// on a plate that will be heated anyway), not a property of plates: the largest cut in the 25
// runs of the shipped scenarios at five seeds was 13.7 to 7.0 mm, and it put that plate within.
constexpr double kMinimaxReach = 1.5;

// A placement's acceptance figures over the plate's points (scanner outliers left out).
struct ShapeFigures {
  double max_mm = 0;
  double rms_mm = 0;
  std::size_t points = 0;
};

// The shape's deviation at the footpoints of points placed in the design frame: a corner
// overhanging the design's outline (the best fit slides the plate by a few mm) is outline,
// which heating does not change; counted as deviation it held a hull plate at 14 mm with 5 mm
// of shape error there.
ShapeFigures shape_figures(const std::vector<geometry::Footpoint>& footpoints,
                           const std::vector<Vec3>& in_design, const std::vector<char>& outlier) {
  ShapeFigures figures;
  double sum_squares = 0;
  for (std::size_t i = 0; i < in_design.size(); ++i) {
    if (outlier[i]) continue;
    const double deviation = geometry::shape_deviation_mm(footpoints[i], in_design[i]);
    figures.max_mm = std::max(figures.max_mm, deviation);
    sum_squares += deviation * deviation;
    ++figures.points;
  }
  if (figures.points > 0) figures.rms_mm = std::sqrt(sum_squares / static_cast<double>(figures.points));
  return figures;
}

bool within(const ShapeFigures& figures, const Scenario& s) {
  return figures.max_mm <= s.tolerance_max_mm && figures.rms_mm <= s.tolerance_rms_mm;
}

// The figures of the scan's points at a placement in the design.
ShapeFigures figures_at(const FootpointSolver& design, const std::vector<Vec3>& points,
                        const Eigen::Isometry3d& design_from_scan, const std::vector<char>& outlier,
                        int threads) {
  std::vector<Vec3> in_design;
  in_design.reserve(points.size());
  for (const Vec3& p : points) in_design.push_back(design_from_scan * p);
  return shape_figures(design.project_all(in_design, threads), in_design, outlier);
}

// The placement `share` of the way from `from` to `to` (a rotation about one axis and a
// translation, each by that share).
Eigen::Isometry3d between(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to, double share) {
  const Eigen::Isometry3d step = to * from.inverse();
  const Eigen::AngleAxisd rotation(step.linear());
  Eigen::Isometry3d partial = Eigen::Isometry3d::Identity();
  partial.linear() = Eigen::AngleAxisd(share * rotation.angle(), rotation.axis()).toRotationMatrix();
  partial.translation() = share * step.translation();
  return partial * from;
}

struct Acceptance {
  ShapeFigures minimax;
  std::optional<ShapeFigures> accepted;
  std::string at;
};

// Whether a placement puts the plate within both tolerances, when least squares (smallest RMS)
// misses the largest deviation: the minimax placement (smallest largest deviation) and, if its
// RMS is over, placements between the two. Both figures are convex in a small rigid motion
// (a largest and an RMS of distances nearly affine in it), so on the way from least squares
// (share 0) to minimax (share 1) each lies below the chord between its ends: the chords say
// where both can hold, and the exact figures there decide.
Result<Acceptance> accept_by_placement(const FootpointSolver& design, const std::vector<Vec3>& points,
                                       const geometry::RegistrationResult& least_squares,
                                       const ShapeFigures& at_least_squares,
                                       const std::vector<char>& outlier, const Scenario& s,
                                       int threads) {
  geometry::RegistrationOptions options;
  options.method = geometry::RegistrationMethod::Minimax;
  options.design_from_scan_hint = least_squares.design_from_scan;
  options.threads = threads;
  const auto placed = geometry::register_scan(design, points, options);
  if (!placed) return tl::unexpected(placed.error());
  Acceptance out;
  out.minimax = figures_at(design, points, placed->design_from_scan, outlier, threads);
  if (within(out.minimax, s)) {
    out.accepted = out.minimax;
    out.at = "minimax";
    return out;
  }
  const ShapeFigures& a = at_least_squares;
  const ShapeFigures& b = out.minimax;
  if (!(b.max_mm < a.max_mm && b.rms_mm > a.rms_mm)) return out;
  const double first = (a.max_mm - s.tolerance_max_mm) / (a.max_mm - b.max_mm);
  const double last = (s.tolerance_rms_mm - a.rms_mm) / (b.rms_mm - a.rms_mm);
  for (double share : {0.5 * (first + last), first, last}) {
    if (!(share > 0.0 && share < 1.0)) continue;
    const ShapeFigures there = figures_at(
        design, points, between(least_squares.design_from_scan, placed->design_from_scan, share),
        outlier, threads);
    if (within(there, s)) {
      out.accepted = there;
      out.at = "between";
      return out;
    }
  }
  return out;
}

// What the controller knows between iterations.
struct ControllerState {
  forming::ProcessConstants model;  // the planner's constants, calibrated as it goes
  std::optional<forming::HeatingJob> last_job;
  std::optional<geometry::MappingGrid> last_grid;
  bool turned_since_last_scan = false;
  double last_offset_mm = 0.0;  // the measured face's offset at the last scan
  // The side up: the cell loads a plate with the face the design describes up (the developed
  // plate is flat, so either face could become that one, but the plan's frame and the
  // scanned face's offset must agree from the first iteration on); the turn-overs toggle it.
  bool flipped = false;
};

// The design side, prepared once per plate: RA, its development RB, the node pairs.
struct DesignSide {
  BSplineSurface design;
  geometry::Development development;
  BSplineSurface design_reference;  // RA in the reference frame
  std::vector<Vec3> a_reference, b_reference;
};

// The plate is cut from flat stock so that its middle, which bending does not stretch,
// develops onto the mid-surface of the design (the design describes the face that is up when
// the plate is delivered): developing the face itself would leave h κ / 2 of membrane strain
// for line heating to make (3e-3 on a 20 mm plate bent to a 3 m radius).
Result<DesignSide> prepare_design(const Scenario& s) {
  auto loaded = io::read_surface(s.design_file, s.surface_index);
  if (!loaded) return tl::unexpected(loaded.error());
  geometry::DevelopmentOptions o;
  o.rows = s.nodes_rows;
  o.cols = s.nodes_cols;
  const auto failed = [&](const Error& e, const char* what) {
    return make_error(e.code, std::string(what) + s.design_file.string() + ": " + e.message);
  };
  auto of_face = geometry::develop(loaded->surface, o);
  if (!of_face) return failed(of_face.error(), "developing ");
  const Vec3 up_design = of_face->reference_from_design.linear().transpose() * Vec3::UnitZ();
  geometry::SurfaceFitOptions layout;
  layout.ctrl_u = std::max(loaded->surface.count_u(), 12);
  layout.ctrl_v = std::max(loaded->surface.count_v(), 12);
  auto mid = geometry::mid_surface(loaded->surface, up_design, s.thickness_mm, layout);
  if (!mid) return failed(mid.error(), "mid-surface of ");
  auto developed = geometry::develop(*mid, o);
  if (!developed) return failed(developed.error(), "developing the mid-surface of ");
  DesignSide side{loaded->surface, *developed, loaded->surface.transformed(developed->reference_from_design), {}, {}};
  const Eigen::Matrix3d rotation = developed->reference_from_design.linear();
  for (const auto& node : developed->nodes) {
    // a on the design's face: half a thickness up from the mid-surface node.
    Vec3 n = rotation * mid->normal(node.u, node.v);
    if (n.z() < 0.0) n = -n;
    side.a_reference.push_back(node.design_point_reference + 0.5 * s.thickness_mm * n);
    side.b_reference.push_back(node.developed_point);
  }
  return side;
}

plant::PlantOptions plant_options(const Scenario& s) {
  plant::PlantOptions o;
  o.thickness_mm = s.thickness_mm;
  o.target_edge_mm = s.mesh_edge_mm;
  o.truth.angle_gain = s.angle_gain;
  o.truth.shrink_gain = s.shrink_gain;
  o.truth.scatter = s.scatter;
  o.truth.drift_per_pass = s.drift_per_pass;
  o.truth.seed = s.seed * 7919 + 17;
  return o;
}

Eigen::Isometry3d bed_placement(const Scenario& s) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(s.placement_yaw_deg * std::numbers::pi / 180.0, Vec3::UnitZ()).toRotationMatrix();
  t.translation() = Vec3(s.placement_x_mm, s.placement_y_mm, 0.0);
  return t;
}

}  // namespace

Result<LoopResult> run_form_loop(const Scenario& s, const LoopOptions& options) {
  auto side = prepare_design(s);
  if (!side) return tl::unexpected(side.error());
  const FootpointSolver design_solver(side->design);
  const FootpointSolver design_reference_solver(side->design_reference);
  const FootpointSolver developed_solver(side->development.developed_surface);

  // The plate as delivered: the developed plate RB, flat and stress-free, on the bed.
  auto made = plant::Plant::create(side->development.developed_surface, bed_placement(s), plant_options(s));
  if (!made) return make_error(made.error().code, "building the plant: " + made.error().message);
  plant::Plant plate = std::move(*made);

  LoopResult result;
  result.plant_angle_coefficient = plate.options().constants.angle_coeff * s.angle_gain;
  result.plant_shrink_coefficient = plate.options().constants.transverse_shrink_coeff * s.shrink_gain;
  ControllerState controller;
  plant::ScannerOptions scanner;
  scanner.spacing_mm = s.spacing_mm;
  scanner.noise_mm = s.noise_mm;
  scanner.dropout_fraction = s.dropout_fraction;
  scanner.outlier_fraction = s.outlier_fraction;
  const int iterations = options.max_iterations.value_or(s.max_iterations);

  for (int k = 0; k <= iterations; ++k) {
    IterationRow row;
    row.iteration = k;
    auto scan = plate.scan(scanner, s.seed * 1000 + static_cast<std::uint64_t>(k));
    if (!scan) return make_error(scan.error().code, "scan " + std::to_string(k) + ": " + scan.error().message);
    const std::vector<Vec3>& points = scan->points_cell_mm;
    row.scan_points = static_cast<double>(points.size());
    const auto start = std::chrono::steady_clock::now();

    // Compare: register on the design from wherever the plate lies.
    geometry::RegistrationOptions registration;
    registration.threads = options.threads;
    // The cell knows which side it turned up (a nearly flat plate fits about as well either
    // way up, and the first scans are of a nearly flat plate).
    registration.flipped = controller.flipped;
    const auto registered = geometry::register_scan(design_solver, points, registration);
    if (!registered) return make_error(registered.error().code, "compare " + std::to_string(k) + ": " + registered.error().message);
    row.compare_s = seconds_since(start);
    std::vector<Vec3> in_design;
    in_design.reserve(points.size());
    for (const Vec3& p : points) in_design.push_back(registered->design_from_scan * p);

    // The plate's own surface RD (design frame): outliers are what lies off it.
    geometry::SurfaceFitOptions fit;
    fit.ctrl_u = fit.ctrl_v = s.fit_ctrl;
    fit.base_surface = &side->design;
    fit.threads = options.threads;
    const auto fitted = geometry::fit_surface(in_design, fit);
    if (!fitted) return make_error(fitted.error().code, "fit " + std::to_string(k) + ": " + fitted.error().message);
    row.fit_s = seconds_since(start) - row.compare_s;
    const FootpointSolver measured_solver(fitted->surface);
    const std::vector<geometry::Footpoint> on_rd = measured_solver.project_all(in_design, options.threads);
    const double outlier_mm = std::max(3.0, kOutlierSigmas * std::max(s.noise_mm, 1e-3));
    std::vector<char> outlier(points.size(), 0);
    for (std::size_t i = 0; i < points.size(); ++i) outlier[i] = on_rd[i].distance_mm > outlier_mm ? 1 : 0;
    const ShapeFigures best_fit = shape_figures(registered->footpoints, in_design, outlier);
    row.outliers = static_cast<double>(points.size() - best_fit.points);
    row.max_mm = best_fit.max_mm;
    row.rms_mm = best_fit.rms_mm;
    std::optional<ShapeFigures> accepted;
    if (within(best_fit, s)) {
      accepted = best_fit;
      row.accepted_at = "least squares";
    } else if (best_fit.rms_mm <= s.tolerance_rms_mm &&
               best_fit.max_mm <= kMinimaxReach * s.tolerance_max_mm) {
      // A plate that can be placed within tolerance is done, not heated again.
      const auto placed = accept_by_placement(design_solver, points, *registered, best_fit, outlier, s,
                                              options.threads);
      if (!placed) return make_error(placed.error().code, "compare " + std::to_string(k) + " (minimax): " + placed.error().message);
      row.minimax_max_mm = placed->minimax.max_mm;
      row.minimax_rms_mm = placed->minimax.rms_mm;
      accepted = placed->accepted;
      row.accepted_at = placed->at;
    }
    row.within_tolerance = accepted.has_value();
    if (accepted) {
      row.accepted_max_mm = accepted->max_mm;
      row.accepted_rms_mm = accepted->rms_mm;
    }

    if (!options.report_dir.empty()) {
      io::CompareReportInput report;
      report.design = &side->design;
      report.scan_in_design = in_design;
      report.result = &*registered;
      report.tolerance_mm = s.tolerance_max_mm;
      report.design_name = s.design_file.filename().string();
      report.scan_name = s.name + " scan " + std::to_string(k);
      report.summary = {{"iteration", k}, {"max_mm", row.max_mm}, {"rms_mm", row.rms_mm}};
      const auto dir = options.report_dir / ("iteration-" + std::to_string(k));
      if (auto written = io::write_compare_report(dir, report); !written) return tl::unexpected(written.error());
    }
    row.model_angle_coefficient = controller.model.angle_coefficient;
    row.model_shrink_coefficient = controller.model.shrink_coefficient;
    if (row.within_tolerance || k == iterations) {
      row.compute_s = seconds_since(start);
      if (row.within_tolerance) row.note = "within tolerance";
      if (row.within_tolerance && row.accepted_at != "least squares") {
        char placed[160];
        std::snprintf(placed, sizeof placed, "within tolerance at %s placement: max %.2f mm, RMS %.2f mm",
                      row.accepted_at == "minimax" ? "the minimax" : "a least-squares/minimax",
                      row.accepted_max_mm, row.accepted_rms_mm);
        row.note = placed;
      }
      result.rows.push_back(row);
      if (options.on_row) options.on_row(row);
      result.within_tolerance = row.within_tolerance;
      break;
    }

    const double map_start_s = seconds_since(start);
    // Map: the paper's dual alignment between RA and RB, RD moved with it, correspondences.
    geometry::DualAlignmentOptions dual;
    dual.threads = options.threads;
    dual.relative_tau = kDualRelativeTau;
    const auto aligned = geometry::align_dual(design_reference_solver, developed_solver,
                                              every_kth(points, kDualAlignmentPoints),
                                              side->development.reference_from_design * registered->design_from_scan, dual);
    if (aligned) row.dual_iterations = aligned->iterations;
    if (!aligned) return make_error(aligned.error().code, "align " + std::to_string(k) + ": " + aligned.error().message);
    const Eigen::Isometry3d reference_from_design_rd = aligned->reference_from_scan * registered->design_from_scan.inverse();
    const FootpointSolver rd_reference(fitted->surface.transformed(reference_from_design_rd));
    geometry::CorrespondenceOptions correspondence;
    correspondence.threads = options.threads;
    auto grid = geometry::map_correspondences(rd_reference, side->development.rows, side->development.cols,
                                              side->a_reference, side->b_reference, correspondence);
    if (!grid) return make_error(grid.error().code, "map " + std::to_string(k) + ": " + grid.error().message);

    row.map_s = seconds_since(start) - map_start_s;
    // Which face the scanner sees: the design describes the face that was up at the start;
    // after an odd number of turn-overs the scanner sees the other one, a thickness away.
    const double offset_mm = result.turn_overs % 2 == 1 ? s.thickness_mm : 0.0;

    // Calibrate on what the last job did; both scans analysed with the job's up face (after a
    // turn-over the face now scanned lies a thickness below the job's top face).
    if (controller.last_job && controller.last_grid && !controller.last_job->passes.empty()) {
      forming::CalibrationOptions calibration;
      calibration.before.measured_offset_mm = controller.last_offset_mm;
      calibration.after.measured_offset_mm = controller.turned_since_last_scan ? -offset_mm : offset_mm;
      calibration.before.thickness_mm = calibration.after.thickness_mm = s.thickness_mm;
      // Both scans are analysed with the job's up face: the design's face when the scan the job
      // was planned from saw it.
      calibration.before.design_face_up = calibration.after.design_face_up = controller.last_offset_mm == 0.0;
      const auto calibrated = forming::calibrate(*controller.last_job, *controller.last_grid, *grid,
                                                 controller.model, calibration);
      if (calibrated) {
        controller.model = calibrated->constants;
        // The ratio the update used: the operator sees why the constant moved.
        char seen[64];
        std::snprintf(seen, sizeof seen, "saw %.2f of predicted bending; ", calibrated->angle_ratio);
        row.note = seen + calibrated->note;
      } else {
        row.note = "calibration skipped: " + calibrated.error().message;
      }
    }
    row.model_angle_coefficient = controller.model.angle_coefficient;
    row.model_shrink_coefficient = controller.model.shrink_coefficient;

    // Plan the next job for the face that is up.
    forming::PlanOptions plan;
    plan.plate_id = s.name;
    plan.thickness_mm = s.thickness_mm;
    plan.model = controller.model;
    plan.cell_from_plate = aligned->reference_from_scan.inverse();
    plan.strain.measured_offset_mm = offset_mm;
    const double plan_start_s = seconds_since(start);
    auto planned = forming::plan_heating(*grid, plan);
    row.plan_s = seconds_since(start) - plan_start_s;
    if (planned && planned->summary.response_share < 1.0) {
      char asked[96];
      std::snprintf(asked, sizeof asked, "plate shows %.2f of free bending, job asks %.2f; ",
                    planned->summary.response_share, planned->summary.asked_share);
      row.note += asked;
    }
    if (!std::isnan(row.minimax_max_mm)) {
      char placed[96];
      std::snprintf(placed, sizeof placed, "minimax placement: max %.2f mm, RMS %.2f mm; ",
                    row.minimax_max_mm, row.minimax_rms_mm);
      row.note = placed + row.note;
    }
    if (!planned) return make_error(planned.error().code, "plan " + std::to_string(k) + ": " + planned.error().message);
    row.compute_s = seconds_since(start);
    row.passes = static_cast<int>(planned->job.passes.size());
    row.heating_min = planned->job.heating_time_s() / 60.0;
    row.turn_over = planned->job.turn_over_after;
    if (!options.report_dir.empty()) {
      const auto dir = options.report_dir / ("iteration-" + std::to_string(k));
      if (auto written = io::write_mapping_csv(*grid, dir / "map.csv"); !written) return tl::unexpected(written.error());
      if (auto written = io::write_job_file(planned->job, dir / "job.json"); !written) return tl::unexpected(written.error());
    }
    result.rows.push_back(row);
    if (options.on_row) options.on_row(row);

    // The cell runs the job; the crane turns the plate when asked.
    if (!planned->job.passes.empty()) {
      auto heated = plate.heat(planned->job);
      if (!heated) return make_error(heated.error().code, "heating job " + std::to_string(k) + ": " + heated.error().message);
    }
    controller.turned_since_last_scan = planned->job.turn_over_after;
    if (planned->job.turn_over_after) {
      plate.turn_over();
      ++result.turn_overs;
      controller.flipped = !controller.flipped;
    }
    controller.last_job = planned->job;
    controller.last_offset_mm = offset_mm;
    controller.last_grid = std::move(*grid);
  }
  return result;
}

}  // namespace hullform::sim
