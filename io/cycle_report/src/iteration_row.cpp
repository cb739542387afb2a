#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "hullform/cycle/acceptance.hpp"
#include "hullform/cycle_report/iteration.hpp"
#include "hullform/geometry/deviation.hpp"

namespace hullform::cycle_report {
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

// printf into a std::string of the size the text needs.
template <typename... Args>
std::string formatted(const char* format, Args... args) {
  const int size = std::snprintf(nullptr, 0, format, args...);
  if (size <= 0) return {};
  std::string out(static_cast<std::size_t>(size) + 1, '\0');
  std::snprintf(out.data(), out.size(), format, args...);
  out.resize(static_cast<std::size_t>(size));
  return out;
}

}  // namespace

IterationRow row_of(const cycle::PreparedPlate& plate, const cycle::StepResult& step,
                    std::size_t scan_points, double tolerance_max_mm) {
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
  locate_deviation(step, outline_of(plate.design()), tolerance_max_mm, row);
  return row;
}

std::string table_header() {
  return formatted("%4s %9s %9s %7s %8s %6s %9s %9s %9s  %s", "iter", "rms_mm", "max_mm", "passes",
                   "heat_min", "turn", "compute_s", "C_theta", "C_T", "note");
}

std::string table_row(const IterationRow& r) {
  return formatted("%4d %9.2f %9.2f %7d %8.1f %6s %9.2f %9.4f %9.4f  %s", r.iteration, r.rms_mm,
                   r.max_mm, r.passes, r.heating_min, r.turn_over ? "yes" : "-", r.compute_s,
                   r.model_angle_coefficient, r.model_shrink_coefficient, r.note.c_str());
}

nlohmann::ordered_json row_json(const IterationRow& r) {
  return {{"iteration", r.iteration},
          {"max_mm", r.max_mm},
          {"rms_mm", r.rms_mm},
          {"minimax_max_mm", r.minimax_max_mm},
          {"minimax_rms_mm", r.minimax_rms_mm},
          {"within_tolerance", r.within_tolerance},
          {"accepted_max_mm", r.accepted_max_mm},
          {"accepted_rms_mm", r.accepted_rms_mm},
          {"accepted_at", r.accepted_at},
          {"scan_min", r.scan_min},
          {"passes", r.passes},
          {"heating_min", r.heating_min},
          {"turn_over", r.turn_over},
          {"compute_s", r.compute_s},
          {"compare_s", r.compare_s},
          {"fit_s", r.fit_s},
          {"map_s", r.map_s},
          {"plan_s", r.plan_s},
          {"dual_iterations", r.dual_iterations},
          {"model_angle_coefficient", r.model_angle_coefficient},
          {"model_shrink_coefficient", r.model_shrink_coefficient}};
}

}  // namespace hullform::cycle_report
