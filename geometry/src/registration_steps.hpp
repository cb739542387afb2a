#pragma once
// The stages of register_scan besides the aligner's own refinements (private to geometry): the
// pose search, the coarse-to-fine start of a large scan and the minimax fit's point sets.

#include <cstddef>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "aligner.hpp"

namespace hullform::geometry::detail {

// === Pose search (pose_search.cpp)

// Every k-th scan point, at most `count` of them: the pose search works on these.
std::vector<Vec3> subsample(std::span<const Vec3> scan, std::size_t count);

// Turned over: the design's normal at its middle points down (-Z) in the scan's frame.
bool is_flipped(const BSplineSurface& design, const Eigen::Isometry3d& design_from_scan);

// The pose the search picked, which of the corner candidates it grew from, and its margin over
// the best other basin (RegistrationResult::basin_margin).
// A basin margin (RegistrationResult::basin_margin) and its standard error over the points it
// was measured on (0 when it was not measured against another basin's points).
struct Margin {
  double value = 0;
  double standard_error = 0;
};

struct PoseSearch {
  Eigen::Isometry3d design_from_scan = Eigen::Isometry3d::Identity();
  int candidate = -1;  // index into corner_pose_candidates
  std::optional<Margin> margin;
  // The least sure of the margins the search measured, in its standard errors.
  double margin_standard_errors = 0;
};

// The pose search: the corner candidates (paper §5.1.4), each settled on a small subset, grouped
// into basins (candidates that settle on the same pose are one) and judged by a capped misfit
// that stray returns cannot buy; when the runner-up could compete, the best few are settled
// again on a larger set and judged there. The margin is the runner-up's misfit less the chosen
// one's. The search only has to pick the basin: the final refinement on all points does the rest.
PoseSearch search_pose(const FootpointSolver& design, std::span<const Vec3> scan,
                       const RegistrationOptions& options);

// === Coarse to fine (coarse_to_fine.cpp)

// Point-to-plane refinement on nested subsets of a large scan, coarse to fine, each level
// warm-started from the one before (pose and footpoints): the full scan then starts within its
// own noise of the answer and needs only a step or two. Returns the pose and footpoint hints
// for every scan point.
std::pair<Eigen::Isometry3d, std::vector<Vec2>> refine_on_subsets(
    const FootpointSolver& design, std::span<const Vec3> scan, const RegistrationOptions& options,
    Eigen::Isometry3d t, const HintCorrector& corrector);

// === Minimax (minimax_fit.cpp)

// The points a minimax fit answers for (1 counted, 0 not), at the aligner's footpoints.
std::vector<double> minimax_points(const Aligner& aligner, const RegistrationOptions& options);

// The minimax fit of a large scan from the least-squares pose t, where the aligner's footpoints
// are, on the points that can reach its largest deviation; leaves the aligner's footpoints at
// the pose returned.
Refinement refine_minimax_active(const FootpointSolver& design, std::span<const Vec3> scan,
                                 Aligner& aligner, const Eigen::Isometry3d& t,
                                 const std::vector<double>& counted,
                                 const RegistrationOptions& options);

}  // namespace hullform::geometry::detail
