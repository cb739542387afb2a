// The coarse-to-fine start of a large scan: point-to-plane fits on nested subsets, each
// handing its pose and footpoints on to the next, larger one.

#include <cmath>

#include "planar_hull.hpp"
#include "registration_steps.hpp"

namespace hullform::geometry::detail {
namespace {

// The coarsest subset of a large scan (kCoarseToFineAbove); each level after it is ten times
// the size.
constexpr std::size_t kCoarsestSubset = 10000;

// Footpoint hints for every point of `points` from the footpoints of a subset of them (in
// the same scan frame): the subset point in the same cell of a grid over the subset's principal
// plane, when it lies at about the same height. Points without one (a plate folded over itself
// there, or a cell with no subset point) get no hint: a cold start.
std::vector<Vec2> hints_from_subset(std::span<const Vec3> points, std::span<const Vec3> subset,
                                    const std::vector<Footpoint>& footpoints,
                                    const Eigen::Isometry3d& design_from_scan,
                                    const HintCorrector& corrector, int threads) {
  std::vector<Vec2> hints(points.size(), Vec2(NAN, NAN));
  if (subset.size() < 16) return hints;
  const PrincipalFrame frame = principal_frame(subset);
  const Eigen::Matrix3d to_plane = frame.axes.transpose();
  Eigen::Vector2d lo(INFINITY, INFINITY), hi(-INFINITY, -INFINITY);
  std::vector<Vec3> local(subset.size());
  for (std::size_t k = 0; k < subset.size(); ++k) {
    local[k] = to_plane * (subset[k] - frame.centroid);
    lo = lo.cwiseMin(local[k].head<2>());
    hi = hi.cwiseMax(local[k].head<2>());
  }
  const Eigen::Vector2d size = (hi - lo).cwiseMax(1e-9);
  // About four subset points a cell (one in fifty cells is then empty: a cold start there).
  const double cell = std::sqrt(4.0 * size.x() * size.y() / static_cast<double>(subset.size()));
  if (!(cell > 0)) return hints;
  const auto nx = static_cast<std::size_t>(size.x() / cell) + 1;
  const auto ny = static_cast<std::size_t>(size.y() / cell) + 1;
  // What a hint needs of a cell's subset point, packed (the lookups are in random order).
  struct Cell {
    Vec2 uv = Vec2(NAN, NAN);
    Vec3 point = Vec3::Zero();  // its footpoint's point, design frame
    double height = 0;          // its height over the principal plane
  };
  std::vector<Cell> grid(nx * ny);
  const auto cell_of = [&](const Vec3& q, std::size_t& index) {
    const double fx = (q.x() - lo.x()) / cell, fy = (q.y() - lo.y()) / cell;
    if (!(fx >= 0 && fy >= 0 && fx < static_cast<double>(nx) && fy < static_cast<double>(ny))) {
      return false;
    }
    index = static_cast<std::size_t>(fy) * nx + static_cast<std::size_t>(fx);
    return true;
  };
  for (std::size_t k = 0; k < subset.size(); ++k) {
    std::size_t index = 0;
    if (cell_of(local[k], index)) {
      grid[index] = Cell{Vec2(footpoints[k].u, footpoints[k].v), footpoints[k].point, local[k].z()};
    }
  }
  for_points(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const Vec3 q = to_plane * (points[i] - frame.centroid);
      std::size_t index = 0;
      if (!cell_of(q, index)) continue;
      const Cell& c = grid[index];
      if (c.uv.allFinite() && std::abs(q.z() - c.height) < 2.0 * cell) {
        hints[i] = corrector.correct(c.uv, design_from_scan * points[i] - c.point);
      }
    }
  });
  return hints;
}

}  // namespace

std::pair<Eigen::Isometry3d, std::vector<Vec2>> refine_on_subsets(
    const FootpointSolver& design, std::span<const Vec3> scan, const RegistrationOptions& options,
    Eigen::Isometry3d t, const HintCorrector& corrector) {
  std::vector<std::size_t> sizes;
  for (std::size_t m = kCoarsestSubset; m * 8 < scan.size(); m *= 10) sizes.push_back(m);
  std::vector<Vec3> previous;
  std::vector<Footpoint> previous_footpoints;
  for (std::size_t m : sizes) {
    const std::vector<Vec3> subset = subsample(scan, m);
    Aligner aligner(design, subset, options);
    aligner.set_footpoint_tolerance(kStartingPointTolerance_mm);
    aligner.set_hint_corrector(&corrector);
    if (!previous.empty()) {
      aligner.set_hints(
          hints_from_subset(subset, previous, previous_footpoints, t, corrector, options.threads));
    }
    t = aligner.refine_point_to_plane(t, options.max_iterations).pose;
    previous = subset;
    previous_footpoints = aligner.footpoints();
  }
  return {t, hints_from_subset(scan, previous, previous_footpoints, t, corrector, options.threads)};
}

}  // namespace hullform::geometry::detail
