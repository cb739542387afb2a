#pragma once
/// \file
/// Correspondence points of paper §5.2.2: each node pair (a_i on the design RA, b_i on the
/// developed plate RB) is assumed to move along the straight line a_i b_i while the plate is
/// formed, so the current position of node i is where that line meets the measured surface RD.
/// The paper writes the objective as |RD - a|^2 + |RD - b|^2, which is least at the point of
/// RD nearest the midpoint, not at the intersection (docs/architecture.md, "Contracts"); this
/// module minimises the distance from RD to the line itself, and never fails: with no intersection
/// it answers RD's point nearest the line and says so.

#include <span>

#include "hullform/core/result.hpp"
#include "hullform/geometry/footpoint.hpp"
#include "hullform/geometry/mapping_grid.hpp"

namespace hullform::geometry {

struct CorrespondenceOptions {
  /// A line closer to RD than this meets it (mm).
  double intersection_tolerance_mm = 1e-6;
  /// A node on RA's outline whose intersection lies farther than this inside RD's own
  /// boundary meets RD in its margin: the plate is larger than the design there (case 1).
  double margin_band_mm = 1.0;
  int threads = 0;  ///< 0 = all cores; results do not depend on it
};

/// RD's point nearest the line through a and b (a != b).
struct LineCorrespondence {
  double u = 0;
  double v = 0;
  Vec3 point = Vec3::Zero();
  double line_distance_mm = 0;      ///< distance from `point` to the line
  double line_parameter = 0;        ///< where along the line: a + t (b - a)
  bool intersects = false;          ///< line_distance_mm <= intersection_tolerance_mm
  double boundary_distance_mm = 0;  ///< from (u, v) to RD's nearest edge, along RD
};

/// The point of `measured` (RD) nearest the line a b: Gauss-Newton with an active set on RD's
/// closed domain, from RD's footpoint of the midpoint of a and b; the answer is never farther
/// from the line than that start.
[[nodiscard]] LineCorrespondence nearest_to_line(const FootpointSolver& measured, const Vec3& a,
                                                 const Vec3& b,
                                                 const CorrespondenceOptions& options = {});

/// The mapping grid of rows x cols node pairs (row-major a_i, b_i, all in one frame with RD):
/// d_i, the line distance and the case of each node (inside / margin / none). Each row is
/// solved on one thread, its first node as nearest_to_line does, every other from its
/// neighbour's answer (a few Gauss-Newton steps away on a grid of nodes); a line that does not
/// meet RD from there gets nearest_to_line's answer exactly. (On an RD that a line meets
/// twice, the warm start follows the row's intersection.) Errors: sizes that do not match
/// rows x cols, a grid smaller than 2 x 2, or a node with a_i = b_i.
[[nodiscard]] Result<MappingGrid> map_correspondences(const FootpointSolver& measured, int rows,
                                                      int cols, std::span<const Vec3> design_points,
                                                      std::span<const Vec3> developed_points,
                                                      const CorrespondenceOptions& options = {});

}  // namespace hullform::geometry
