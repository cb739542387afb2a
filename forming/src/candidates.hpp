#pragma once
/// \file
/// Private to the planner: passes under construction (a pass plus where it came from), how a
/// streamline becomes passes, and how planned passes act on the node grid.

#include <Eigen/Core>
#include <vector>

#include "hullform/forming/job.hpp"
#include "hullform/forming/planner.hpp"
#include "hullform/forming/process_model.hpp"
#include "streamlines.hpp"

namespace hullform::forming {

/// A planned pass before it is ordered and emitted.
struct Candidate {
  HeatingPass pass;  ///< path_plate_mm, speeds, power, predictions, spacing, kind, capped
  int face = 1;      ///< +1: the face that is up; -1: the other
  int family = 0;    ///< lines traced together share an id
  int priority = 0;  ///< lower wins a same-track clash: shrink, bending primary, secondary
  std::vector<GridPoint> vertex_uv;  ///< where each path vertex lies on the node grid
  std::vector<LineSample> samples;   ///< the part of its streamline the pass covers
  /// The angle the pass gives at each sample, at the speed of the segment it lies on.
  std::vector<double> sample_angle_rad;
  double heating_s = 0.0;
};

/// The resolved line parameters of one plan.
struct LineParams {
  LineOptions lines;              ///< with every "0 = derived" field filled in
  double end_allowance_mm = 0.0;  ///< how far past its ends a pass still acts (edge strips)
};

/// Splits a streamline into passes: straight when within tolerance of its chord, else a
/// polyline with segments ≥ min_segment_mm, split where it turns by more than max_turn_deg;
/// then sets speeds so each segment gives need × served (an angle for bending, a shrinkage
/// for shrink passes), in at most max_speed_runs runs.
[[nodiscard]] std::vector<Candidate> build_candidates(const Streamline& line,
                                                      const FieldSampler& sampler,
                                                      const ProcessModel& model,
                                                      const LineParams& params, PassKind kind,
                                                      int face, int family, int priority);

/// The curvature change a set of passes makes, per node in the plate frame (1/mm, toward
/// the up face): each analysed node takes, from each family, the pass whose served strip
/// holds it (across the pass within its served widths, along it within its length plus
/// end_allowance_mm), and gets face · θ / served · f fᵀ from it.
[[nodiscard]] std::vector<Eigen::Matrix3d> bending_effect(
    const std::vector<const Candidate*>& passes, const StrainField& field,
    const LineParams& params);

/// Least distance between two polylines.
[[nodiscard]] double polyline_distance(const std::vector<Eigen::Vector3d>& a,
                                       const std::vector<Eigen::Vector3d>& b);

/// Distance from a point to a polyline, and the unit direction of the nearest segment.
[[nodiscard]] double point_polyline_distance(const Eigen::Vector3d& p,
                                             const std::vector<Eigen::Vector3d>& line,
                                             Eigen::Vector3d* direction = nullptr,
                                             std::size_t* segment = nullptr,
                                             double* along = nullptr);

}  // namespace hullform::forming
