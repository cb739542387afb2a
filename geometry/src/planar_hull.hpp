#pragma once
// Planar outlines and principal frames of point sets (private to geometry).

#include <array>
#include <cstddef>
#include <span>
#include <vector>

#include "hullform/geometry/types.hpp"

namespace hullform::geometry::detail {

// Principal frame of a point set: centroid and axes (columns, largest spread first).
struct PrincipalFrame {
  Vec3 centroid = Vec3::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Vec3 spread_mm = Vec3::Zero();  // standard deviation along each axis
};

PrincipalFrame principal_frame(std::span<const Vec3> points);

// Indices of the convex hull of 2D points, counter-clockwise (Andrew's monotone chain).
std::vector<std::size_t> convex_hull(const std::vector<Vec2>& pts);

// The four hull vertices spanning the largest quadrilateral, in counter-clockwise order.
std::array<std::size_t, 4> largest_quadrilateral(const std::vector<Vec2>& pts,
                                                 std::vector<std::size_t> hull);

}  // namespace hullform::geometry::detail
