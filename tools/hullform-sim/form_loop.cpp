#include "form_loop.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "hullform/cycle/plate.hpp"
#include "hullform/cycle/step.hpp"
#include "hullform/drivers/register_map.hpp"
#include "hullform/geometry/deviation.hpp"
#include "hullform/io/compare_report.hpp"
#include "hullform/io/job_file.hpp"
#include "hullform/io/mapping_file.hpp"
#include "hullform/io/surface_file.hpp"
#include "hullform/plant/plant.hpp"
#include "hullform/sim_cell/pass_buffer.hpp"
#include "hullform/sim_cell/plant_state.hpp"
#include "plant_setup.hpp"

namespace hullform::sim {
namespace {

using geometry::Vec3;

// The outline of the design, sampled: where on the plate the deviation is.
std::vector<Vec3> outline_of(const geometry::BSplineSurface& design) {
  const geometry::ParamDomain d = design.domain();
  std::vector<Vec3> out;
  constexpr int kSamples = 200;
  for (int i = 0; i <= kSamples; ++i) {
    const double t = static_cast<double>(i) / kSamples;
    const double u = d.u_min + t * (d.u_max - d.u_min), v = d.v_min + t * (d.v_max - d.v_min);
    out.push_back(design.point(u, d.v_min));
    out.push_back(design.point(u, d.v_max));
    out.push_back(design.point(d.u_min, v));
    out.push_back(design.point(d.u_max, v));
  }
  return out;
}

double from_outline_mm(const std::vector<Vec3>& outline, const Vec3& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const Vec3& q : outline) best = std::min(best, (q - p).squaredNorm());
  return std::sqrt(best);
}

void locate_deviation(const cycle::StepResult& step, const std::vector<Vec3>& outline,
                      double tolerance_mm, IterationRow& row) {
  const auto& footpoints = step.comparison.registration.footpoints;
  const auto& points = step.comparison.scan_in_design;
  if (footpoints.size() != points.size()) return;
  double worst = -1.0;
  std::size_t over = 0, over_near = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (i < step.comparison.outlier.size() && step.comparison.outlier[i]) continue;
    const double deviation = geometry::shape_deviation_mm(footpoints[i], points[i]);
    if (deviation <= tolerance_mm && deviation <= worst) continue;
    const double edge_mm = from_outline_mm(outline, footpoints[i].point);
    if (deviation > worst) {
      worst = deviation;
      row.max_from_edge_mm = edge_mm;
    }
    if (deviation > tolerance_mm) {
      ++over;
      over_near += edge_mm <= 100.0 ? 1 : 0;
    }
  }
  row.over_tolerance_near_edge = over > 0 ? static_cast<double>(over_near) / over : 0.0;
}

IterationRow row_of(const cycle::StepResult& step, std::size_t scan_points) {
  const cycle::Acceptance& acceptance = step.comparison.acceptance;
  IterationRow row;
  row.iteration = step.iteration;
  row.scan_points = static_cast<double>(scan_points);
  row.outliers = static_cast<double>(scan_points - acceptance.least_squares.points);
  row.max_mm = acceptance.least_squares.max_mm;
  row.rms_mm = acceptance.least_squares.rms_mm;
  if (acceptance.minimax) {
    row.minimax_max_mm = acceptance.minimax->max_mm;
    row.minimax_rms_mm = acceptance.minimax->rms_mm;
  }
  row.within_tolerance = acceptance.within_tolerance();
  if (acceptance.accepted) {
    row.accepted_max_mm = acceptance.accepted->max_mm;
    row.accepted_rms_mm = acceptance.accepted->rms_mm;
  }
  row.accepted_at = cycle::to_string(acceptance.at);
  if (step.plan) {
    row.passes = static_cast<int>(step.plan->job.passes.size());
    row.heating_min = step.plan->job.heating_time_s() / 60.0;
    row.turn_over = step.plan->job.turn_over_after;
  }
  if (step.mapping) row.dual_iterations = step.mapping->dual.iterations;
  row.compute_s = step.times.compute_s;
  row.compare_s = step.times.compare_s;
  row.fit_s = step.times.fit_s;
  row.map_s = step.times.map_s;
  row.plan_s = step.times.plan_s;
  row.model_angle_coefficient = step.model.angle_coefficient;
  row.model_shrink_coefficient = step.model.shrink_coefficient;
  row.note = cycle::step_note(step);
  return row;
}

// DIR/iteration-K/: the compare report of the scan, and the map and the job planned from it.
Result<void> write_iteration_report(const std::filesystem::path& report_dir, const Scenario& s,
                                    const cycle::PreparedPlate& plate,
                                    const cycle::StepResult& step, const IterationRow& row) {
  const int k = step.iteration;
  io::CompareReportInput report;
  report.design = &plate.design();
  report.scan_in_design = step.comparison.scan_in_design;
  report.result = &step.comparison.registration;
  report.tolerance_mm = s.tolerance_max_mm;
  report.design_name = s.design_file.filename().string();
  report.scan_name = s.name + " scan " + std::to_string(k);
  report.summary = {{"iteration", k}, {"max_mm", row.max_mm}, {"rms_mm", row.rms_mm}};
  const auto dir = report_dir / ("iteration-" + std::to_string(k));
  if (auto written = io::write_compare_report(dir, report); !written) return written;
  if (step.mapping) {
    if (auto written = io::write_mapping_csv(step.mapping->grid, dir / "map.csv"); !written)
      return written;
  }
  if (step.plan) {
    if (auto written = io::write_job_file(step.plan->job, dir / "job.json"); !written)
      return written;
  }
  return {};
}

// The gantry runs every profile across the plate's extent along X at the scan speed.
double scan_minutes(const plant::PlantScan& scan, double scan_speed_mm_s) {
  if (scan.points_cell_mm.empty()) return 0.0;
  double x_min = scan.points_cell_mm.front().x(), x_max = x_min;
  for (const Vec3& p : scan.points_cell_mm) {
    x_min = std::min(x_min, p.x());
    x_max = std::max(x_max, p.x());
  }
  return static_cast<double>(scan.profile_count()) * (x_max - x_min) / scan_speed_mm_s / 60.0;
}

}  // namespace

Result<LoopResult> run_form_loop(const Scenario& s, const LoopOptions& options) {
  auto loaded = io::read_surface(s.design_file, s.surface_index);
  if (!loaded) return tl::unexpected(loaded.error());
  return run_form_loop(s, loaded->surface, options);
}

Result<LoopResult> run_form_loop(const Scenario& s, const geometry::BSplineSurface& design,
                                 const LoopOptions& options) {
  auto prepared = prepare_design(s, design);
  if (!prepared) return tl::unexpected(prepared.error());
  const cycle::PreparedPlate& design_side = *prepared;
  auto made = make_plant(s, design_side);
  if (!made) return tl::unexpected(made.error());
  plant::Plant plate = std::move(*made);
  // Jobs reach the plant as the heating head would run them: through its pass buffer (f32).
  auto head_map = drivers::load_register_map(s.head_map);
  if (!head_map) return tl::unexpected(head_map.error());

  LoopResult result;
  result.plant_angle_coefficient = plate.options().constants.angle_coeff * s.angle_gain;
  result.plant_shrink_coefficient =
      plate.options().constants.transverse_shrink_coeff * s.shrink_gain;
  plant::ScannerOptions scanner;
  scanner.spacing_mm = s.spacing_mm;
  scanner.noise_mm = s.noise_mm;
  scanner.dropout_fraction = s.dropout_fraction;
  scanner.outlier_fraction = s.outlier_fraction;
  const int iterations = options.max_iterations.value_or(s.max_iterations);
  const cycle::CycleOptions cycle_opts = cycle_options(s, iterations, options.threads);

  const auto write_state = [&](int iteration) -> Result<void> {
    if (options.state_dir.empty()) return {};
    return sim_cell::write_plant_state(
        options.state_dir, plate, {{"iteration", iteration}, {"turn_overs", result.turn_overs}});
  };
  if (auto written = write_state(0); !written) return tl::unexpected(written.error());
  const std::vector<Vec3> outline = outline_of(design_side.design());
  cycle::CycleState state;
  for (int k = 0; k <= iterations; ++k) {
    auto scan = plate.scan(scanner, s.seed * 1000 + static_cast<std::uint64_t>(k));
    if (!scan)
      return make_error(scan.error().code,
                        "scan " + std::to_string(k) + ": " + scan.error().message);
    auto stepped = cycle::step(design_side, state, scan->points_cell_mm, cycle_opts);
    if (!stepped) return tl::unexpected(stepped.error());
    IterationRow row = row_of(*stepped, scan->points_cell_mm.size());
    locate_deviation(*stepped, outline, s.tolerance_max_mm, row);
    row.scan_min = scan_minutes(*scan, s.scan_speed_mm_s);
    if (!options.report_dir.empty()) {
      if (auto written = write_iteration_report(options.report_dir, s, design_side, *stepped, row);
          !written) {
        return tl::unexpected(written.error());
      }
    }
    result.rows.push_back(row);
    if (options.on_row) options.on_row(row);
    if (!stepped->plan) {
      result.within_tolerance = stepped->within_tolerance();
      break;
    }

    // The cell runs the job; the crane turns the plate when asked.
    const forming::HeatingJob& job = stepped->plan->job;
    if (!job.passes.empty()) {
      auto uploaded = sim_cell::job_as_uploaded(*head_map, job);
      if (!uploaded)
        return make_error(uploaded.error().code,
                          "heating job " + std::to_string(k) + ": " + uploaded.error().message);
      auto heated = plate.heat(*uploaded);
      if (!heated)
        return make_error(heated.error().code,
                          "heating job " + std::to_string(k) + ": " + heated.error().message);
      if (auto written = write_state(k + 1); !written) return tl::unexpected(written.error());
    }
    if (job.turn_over_after) {
      plate.turn_over();
      ++result.turn_overs;
    }
    state = std::move(stepped->next);
  }
  return result;
}

}  // namespace hullform::sim
