#include "form_loop.hpp"

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "hullform/cycle/plate.hpp"
#include "hullform/cycle/step.hpp"
#include "hullform/cycle/stop_rules.hpp"
#include "hullform/cycle_report/iteration.hpp"
#include "hullform/drivers/register_map.hpp"
#include "hullform/io/surface_file.hpp"
#include "hullform/plant/plant.hpp"
#include "hullform/sim_cell/pass_buffer.hpp"
#include "hullform/sim_cell/plant_state.hpp"
#include "plant_setup.hpp"

namespace hullform::sim {
namespace {

using geometry::Vec3;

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
  cycle::CycleState state;
  std::vector<cycle::ShapeFigures> history;  // per scan, for the no-progress rule
  for (int k = 0; k <= iterations; ++k) {
    auto scan = plate.scan(scanner, s.seed * 1000 + static_cast<std::uint64_t>(k));
    if (!scan)
      return make_error(scan.error().code,
                        "scan " + std::to_string(k) + ": " + scan.error().message);
    auto stepped = cycle::step(design_side, state, scan->points_cell_mm, cycle_opts);
    if (!stepped) return tl::unexpected(stepped.error());
    IterationRow row = cycle_report::row_of(design_side, *stepped, scan->points_cell_mm.size(),
                                            s.tolerance_max_mm);
    row.scan_min = scan_minutes(*scan, s.scan_speed_mm_s);
    if (!options.report_dir.empty()) {
      const cycle_report::ArtifactNames names{s.design_file.filename().string(),
                                              s.name + " scan " + std::to_string(k),
                                              s.tolerance_max_mm};
      auto written = cycle_report::write_iteration_artifacts(
          options.report_dir, design_side, *stepped, scan->points_cell_mm, row, names);
      if (!written) return tl::unexpected(written.error());
    }
    result.rows.push_back(row);
    if (options.on_row) options.on_row(row);
    if (!stepped->plan) {
      result.within_tolerance = stepped->within_tolerance();
      result.stop_reason = result.within_tolerance ? cycle::StopReason::WithinTolerance
                                                   : cycle::StopReason::BudgetSpent;
      break;
    }
    // Heating that no longer betters the plate is not run again: the operator decides.
    history.push_back(stepped->comparison.acceptance.least_squares);
    if (cycle::no_progress(history)) {
      result.stop_reason = cycle::StopReason::NoProgress;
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
