#pragma once
// Principal frames of point sets and the convex outline of their plan (private to geometry):
// what the pose search (corner candidates) and the surface fit (plane parameters) both stand
// on. Where the two callers' contracts differ, both are here under their own names, each
// computed as its caller always has, so that neither's results move in the last digit.

#include <array>
#include <cstddef>
#include <span>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::geometry::detail {

// === Principal frames

// Principal frame of a point set: centroid and axes (columns, largest spread first; a
// right-handed frame, so the last axis is the set's normal).
struct PrincipalFrame {
  Vec3 centroid = Vec3::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Vec3 spread_mm = Vec3::Zero();  // standard deviation along each axis
};

// The frame from the eigenvectors of the covariance (scatter / n). Any set, even a degenerate
// one (its spreads then show it). The registration's frame.
PrincipalFrame principal_frame(std::span<const Vec3> points);

// A best-fit plane: centroid, the in-plane axes (largest spread first) and normal = u x v.
struct PlaneFrame {
  Vec3 centroid = Vec3::Zero();
  Vec3 axis_u = Vec3::UnitX();  // largest spread
  Vec3 axis_v = Vec3::UnitY();
  Vec3 normal = Vec3::UnitZ();
};

// The plane from the eigenvectors of the scatter itself (not divided by n: the same axes as
// principal_frame's up to rounding). Errors (InvalidInput, message without a prefix): all
// points coincide, or all lie on one line. The surface fit's plane.
Result<PlaneFrame> best_fit_plane(std::span<const Vec3> points);

// Coordinates of p in the plane's axes.
Vec2 in_plane(const PlaneFrame& frame, const Vec3& p);

// === Convex hulls (Andrew's monotone chain, counter-clockwise, collinear points dropped)

// Indices of the hull of all the points. One point: itself; all coincident: one of them.
std::vector<std::size_t> convex_hull(const std::vector<Vec2>& pts);

// The same hull, after discarding the points strictly inside the octagon of the extreme points
// in eight directions (Akl-Toussaint), which leaves only a thin band along the outline of a
// plate to sort: for a dense scan. Differs from convex_hull only when all points coincide
// (then empty).
std::vector<std::size_t> convex_hull_of_outline(const std::vector<Vec2>& pts);

// Area of the polygon through pts[polygon[0]], pts[polygon[1]], ...
double polygon_area(const std::vector<Vec2>& pts, const std::vector<std::size_t>& polygon);

// === Largest quadrilaterals in a hull (their vertices in hull order)

// The four hull vertices spanning the largest quadrilateral, as indices into pts, found over
// every diagonal (O(h^3)) after thinning a hull of more than 160 vertices evenly (a plate's
// corners survive). A hull of fewer than 4 vertices repeats its last one. The pose search's
// corners.
std::array<std::size_t, 4> corner_quadrilateral(const std::vector<Vec2>& pts,
                                                std::vector<std::size_t> hull);

// Positions in `hull` (at least 4 vertices) of the four vertices spanning the largest
// quadrilateral: for each diagonal (i, k) the farthest vertex on either side, found by pointers
// that only move forward (O(h^2), every vertex kept). The surface fit's outline corners.
std::array<std::size_t, 4> largest_quadrilateral(const std::vector<Vec2>& pts,
                                                 const std::vector<std::size_t>& hull);

}  // namespace hullform::geometry::detail
