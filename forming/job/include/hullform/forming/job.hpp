#pragma once
/// \file
/// The heating job: what the planner emits and the heating head (or the plant simulator) runs.
/// Plain types only, in a target of their own (hullform::job): simulators/ link it and not the
/// planner, so no planner header resolves there (docs/architecture.md, "Layout").
/// Millimetres, seconds, kilowatts.

#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace hullform::forming {

/// Which face of the plate a pass heats, as the plate lies on the bed when the job is made.
/// The head heats from above, so a job's passes are all `Top`; when the other face needs work
/// the job says `turn_over_after` and those passes are planned after the rescan.
enum class PlateSide { Top, Bottom };

/// Why a pass is there.
enum class PassKind {
  Bending,  ///< a line across the direction that must bend (angular distortion)
  Shrink,   ///< a membrane-correction line (in-plane shrinkage)
};

inline const char* to_string(PlateSide side) { return side == PlateSide::Top ? "top" : "bottom"; }
inline const char* to_string(PassKind kind) {
  return kind == PassKind::Bending ? "bending" : "shrink";
}

struct HeatingPass {
  int index = 0;  ///< order of execution, 0-based
  PassKind kind = PassKind::Bending;
  PlateSide side = PlateSide::Top;
  /// The path on the plate's top face, in the plate (reference) frame and in the cell frame;
  /// the same vertices. At least two.
  std::vector<Eigen::Vector3d> path_plate_mm;
  std::vector<Eigen::Vector3d> path_cell_mm;
  /// Travel speed per segment: speed_mm_s[k] applies from vertex k to k+1.
  std::vector<double> speed_mm_s;
  double power_kw = 0.0;
  /// What the planner's process model expects the pass to give (at the pass's mean speed).
  double predicted_angle_deg = 0.0;
  double predicted_shrink_mm = 0.0;
  /// Width of the strip of plate the pass serves (half the gap to each neighbouring line of
  /// its family, or to where the need ends): its predicted curvature change is
  /// predicted_angle / spacing across the path. 0 when unknown (a hand-made job).
  double spacing_mm = 0.0;
  /// The pass asks for more than the slowest speed on the rising branch gives; the rest is
  /// left for the next iteration.
  bool capped = false;

  [[nodiscard]] double length_mm() const {
    double length = 0.0;
    for (std::size_t k = 1; k < path_cell_mm.size(); ++k)
      length += (path_cell_mm[k] - path_cell_mm[k - 1]).norm();
    return length;
  }
  /// Time under the heater at the planned speeds.
  [[nodiscard]] double heating_time_s() const {
    double time_s = 0.0;
    for (std::size_t k = 1; k < path_cell_mm.size() && k - 1 < speed_mm_s.size(); ++k)
      time_s += (path_cell_mm[k] - path_cell_mm[k - 1]).norm() / speed_mm_s[k - 1];
    return time_s;
  }
};

/// What the planner expects the job to do to the shape, for the loop to print and to decide
/// when to stop. Curvature need is the Frobenius norm of the curvature change still required
/// (design minus current, per node), root-mean-square over the analysed nodes.
struct JobPrediction {
  double rms_curvature_need_before_per_m = 0.0;
  double rms_curvature_need_after_per_m = 0.0;  ///< after this job's passes, as predicted
  /// 1 - after / before: the share of the curvature need this job is expected to remove.
  double improvement = 0.0;
  int other_face_passes = 0;          ///< planned for the other face (after the turn-over)
  double other_face_heating_s = 0.0;  ///< their heating time at the planned speeds
};

struct HeatingJob {
  std::string plate_id;
  double thickness_mm = 0.0;
  /// Maps the plate (reference) frame of path_plate_mm into the cell frame of path_cell_mm.
  Eigen::Isometry3d cell_from_plate = Eigen::Isometry3d::Identity();
  std::vector<HeatingPass> passes;
  /// The other face needs work too: turn the plate over after these passes, then rescan.
  /// A job may have no passes and this set: the other face has clearly more work and goes
  /// first (forming/planner.hpp, step 5).
  bool turn_over_after = false;
  JobPrediction prediction;

  [[nodiscard]] double heating_time_s() const {
    double time_s = 0.0;
    for (const auto& pass : passes) time_s += pass.heating_time_s();
    return time_s;
  }
};

}  // namespace hullform::forming
