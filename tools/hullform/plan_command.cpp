// hullform plan: the next heating job from a mapping CSV (hullform map), the design it was
// made from and the cell's process model; prints one JSON object with what the job holds.

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.hpp"
#include "hullform/forming/planner.hpp"
#include "hullform/geometry/registration.hpp"
#include "hullform/io/job_file.hpp"
#include "hullform/io/mapping_file.hpp"
#include "hullform/io/process_model_file.hpp"
#include "hullform/io/surface_file.hpp"
#include "output.hpp"

namespace hullform::tools {
namespace {

using geometry::Vec3;
using nlohmann::ordered_json;

// A map made from another design (or another node grid) would plan heating for a shape the
// plate is not meant to have; its design points must lie on RA up to the reference placement.
constexpr double kDesignMismatchRmsMm = 0.1;

int fail(const std::string& message) {
  std::fprintf(stderr, "hullform plan: error: %s\n", message.c_str());
  return kExitBadInput;
}

// RMS distance between the map's design points a_ij and RA at the same nodes (uniform over
// RA's parameters, as hullform map and hullform develop lay them out) after the best rigid fit.
double design_mismatch_rms_mm(const geometry::BSplineSurface& design,
                              const geometry::MappingGrid& grid) {
  const geometry::ParamDomain d = design.domain();
  std::vector<Vec3> on_design, in_map;
  for (int i = 0; i < grid.rows; ++i)
    for (int j = 0; j < grid.cols; ++j) {
      on_design.push_back(design.point(node_parameter(d.u_min, d.u_max, i, grid.rows),
                                       node_parameter(d.v_min, d.v_max, j, grid.cols)));
      in_map.push_back(grid.at(i, j).design_point);
    }
  const Eigen::Isometry3d map_from_design = geometry::horn_rigid_transform(on_design, in_map);
  double sum_squares = 0.0;
  for (std::size_t k = 0; k < on_design.size(); ++k) {
    sum_squares += (map_from_design * on_design[k] - in_map[k]).squaredNorm();
  }
  return std::sqrt(sum_squares / static_cast<double>(on_design.size()));
}

// Where the plate lies in the cell: {"cell_from_plate": 4x4} or hullform map's output
// {"reference_from_scan": 4x4, ...} (the scan is taken in the cell frame).
Result<Eigen::Isometry3d> read_placement(const std::string& file) {
  auto placement =
      read_transform_file(file, {"cell_from_plate", "reference_from_scan"}, "the placement file");
  if (!placement) return tl::unexpected(placement.error());
  return placement->key == "cell_from_plate" ? placement->transform
                                             : placement->transform.inverse();
}

ordered_json summary_json(const forming::PlanResult& plan, const PlanCommandOptions& options,
                          bool bottom_scanned, double elapsed_ms) {
  const forming::PlanSummary& s = plan.summary;
  ordered_json j;
  j["passes"] = plan.job.passes.size();
  j["bending_passes"] = s.bending_passes;
  j["shrink_passes"] = s.shrink_passes;
  j["capped_passes"] = s.capped_passes;
  j["heating_time_s"] = plan.job.heating_time_s();
  j["turn_over_after"] = plan.job.turn_over_after;
  j["deferred"] = s.deferred;
  j["other_face_passes"] = s.other_face_passes;
  j["other_face_heating_s"] = s.other_face_heating_s;
  j["rms_curvature_need_before_per_m"] = plan.job.prediction.rms_curvature_need_before_per_m;
  j["rms_curvature_need_after_per_m"] = plan.job.prediction.rms_curvature_need_after_per_m;
  j["improvement"] = plan.job.prediction.improvement;
  j["response_share"] = s.response_share;
  j["asked_share"] = s.asked_share;
  j["thickness_mm"] = plan.job.thickness_mm;
  j["scanned_face"] = bottom_scanned ? "bottom" : "top";
  j["speed_range_mm_s"] = {s.speeds.slowest_mm_s, s.speeds.fastest_mm_s};
  j["spacing_range_mm"] = {s.min_spacing_mm, s.max_spacing_mm};
  j["edge_margin_mm"] = s.edge_margin_mm;
  j["out"] = options.out_file;
  j["elapsed_ms"] = elapsed_ms;
  return j;
}

}  // namespace

int run_plan(const PlanCommandOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  if (!(options.thickness_mm > 0.0) || !std::isfinite(options.thickness_mm)) {
    std::fprintf(stderr,
                 "hullform plan: --thickness-mm must be a positive number of millimetres\n");
    return kExitUsage;
  }
  if (!(options.gain > 0.0 && options.gain <= 1.0)) {
    std::fprintf(stderr, "hullform plan: --gain must be in (0, 1]\n");
    return kExitUsage;
  }
  auto design = io::read_surface(options.design_file, options.surface_index);
  if (!design) return fail(design.error().message);
  auto grid = io::read_mapping_csv(options.map_file);
  if (!grid) return fail(grid.error().message);
  const double mismatch_mm = design_mismatch_rms_mm(design->surface, *grid);
  if (!(mismatch_mm <= kDesignMismatchRmsMm)) {
    return fail(options.map_file + ": its design points are " + exact(mismatch_mm) +
                " mm RMS off " + options.design_file + " at a " + std::to_string(grid->rows) + "x" +
                std::to_string(grid->cols) +
                " node grid: the map was made from another design or another node layout");
  }

  forming::PlanOptions plan;
  plan.plate_id = options.plate_id.empty()
                      ? std::filesystem::path(options.design_file).stem().string()
                      : options.plate_id;
  plan.thickness_mm = options.thickness_mm;
  plan.gain = options.gain;
  plan.power_kw = options.power_kw;
  if (!options.model_file.empty()) {
    auto model = io::read_process_model(options.model_file);
    if (!model) return fail(model.error().message);
    plan.model = *model;
  }
  if (!options.placement_file.empty()) {
    auto placement = read_placement(options.placement_file);
    if (!placement) return fail(placement.error().message);
    plan.cell_from_plate = *placement;
  }
  // The scanner sees the face that is up; when that is the design's bottom face, it lies a
  // thickness off the design's (the convention of hullform-sim's loop).
  const bool turned_over = (plan.cell_from_plate.linear() * Vec3::UnitZ()).z() < 0.0;
  const bool bottom_scanned =
      options.scanned_face == "bottom" || (options.scanned_face == "auto" && turned_over);
  plan.strain.measured_offset_mm = bottom_scanned ? options.thickness_mm : 0.0;
  auto planned = forming::plan_heating(*grid, plan);
  if (!planned) return fail(options.map_file + ": " + planned.error().message);
  if (auto written = io::write_job_file(planned->job, options.out_file); !written) {
    return fail(written.error().message);
  }
  const double elapsed_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::fprintf(stderr, "hullform plan: %zu passes, %.1f min of heating%s in %s\n",
               planned->job.passes.size(), planned->job.heating_time_s() / 60.0,
               planned->job.turn_over_after ? ", then turn the plate over" : "",
               options.out_file.c_str());
  std::printf("%s\n", summary_json(*planned, options, bottom_scanned, elapsed_ms).dump().c_str());
  return kExitOk;
}

}  // namespace hullform::tools
