#pragma once
// A k-d tree over positions (nanoflann), shared by the kernel's nearest-point searches.

#include <cstdint>
#include <nanoflann.hpp>
#include <vector>

#include "hullform/geometry/types.hpp"

namespace hullform::geometry {

/// nanoflann adaptor over a vector of positions, which it owns and the tree indexes in place.
struct PointCloud {
  std::vector<Vec3> points;
  [[nodiscard]] std::size_t kdtree_get_point_count() const { return points.size(); }
  [[nodiscard]] double kdtree_get_pt(std::size_t index, std::size_t dim) const {
    return points[index][static_cast<Eigen::Index>(dim)];
  }
  template <class Box>
  bool kdtree_get_bbox(Box& /*box*/) const {
    return false;
  }
};

using PointTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud>,
                                        PointCloud, 3, std::uint32_t>;

}  // namespace hullform::geometry
