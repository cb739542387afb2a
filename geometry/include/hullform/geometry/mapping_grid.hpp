#pragma once
/// \file
/// The mapping node data of paper §5.2 that the heating-line planner consumes: for each node
/// (i, j) of the design's node grid, the design point a on RA, the developed point b on RB and
/// the current point d on the measured surface RD, all in the reference frame of §5.1.1
/// (origin at RB's mass centre, RB in the plane z = 0, RA lifted above it). Millimetres.

#include <vector>

#include "hullform/geometry/types.hpp"

namespace hullform::geometry {

/// Where the line a_i b_i met the measured surface RD (paper §5.2.2).
enum class CorrespondenceCase {
  Inside,  ///< cases 1-2: the line meets RD inside its domain
  Margin,  ///< case 1 with RD larger than RA: meets RD in the margin beyond RA's outline
  None,    ///< case 3: no intersection; d is only RD's point nearest the line (excluded)
};

inline const char* to_string(CorrespondenceCase kind) {
  switch (kind) {
    case CorrespondenceCase::Inside:
      return "inside";
    case CorrespondenceCase::Margin:
      return "margin";
    case CorrespondenceCase::None:
      return "none";
  }
  return "none";
}

struct MappingNode {
  Vec3 design_point = Vec3::Zero();     ///< a_i on RA
  Vec3 developed_point = Vec3::Zero();  ///< b_i on RB
  Vec3 measured_point = Vec3::Zero();   ///< d_i on RD
  double line_distance_mm = 0.0;        ///< distance from d_i to the line a_i b_i
  CorrespondenceCase kind = CorrespondenceCase::None;
};

/// rows x cols nodes, row-major; row i runs along the design's u direction index, col j along v.
struct MappingGrid {
  int rows = 0;
  int cols = 0;
  std::vector<MappingNode> nodes;

  [[nodiscard]] const MappingNode& at(int i, int j) const {
    return nodes[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols) +
                 static_cast<std::size_t>(j)];
  }
  [[nodiscard]] MappingNode& at(int i, int j) {
    return nodes[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols) +
                 static_cast<std::size_t>(j)];
  }
};

}  // namespace hullform::geometry
