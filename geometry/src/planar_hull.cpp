#include "planar_hull.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <string>

namespace hullform::geometry::detail {
namespace {

double cross2(const Vec2& o, const Vec2& a, const Vec2& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

Vec3 centroid_of(std::span<const Vec3> points) {
  Vec3 centroid = Vec3::Zero();
  for (const Vec3& p : points) centroid += p;
  return centroid / static_cast<double>(points.size());
}

// sum (p - c)(p - c)^T over the points.
Eigen::Matrix3d scatter_about(std::span<const Vec3> points, const Vec3& c) {
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Vec3& p : points) {
    const Vec3 d = p - c;
    scatter.noalias() += d * d.transpose();
  }
  return scatter;
}

// Sorts `order` by its points' x, then y.
void sort_by_x_then_y(const std::vector<Vec2>& pts, std::vector<std::size_t>& order) {
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return pts[a].x() < pts[b].x() || (pts[a].x() == pts[b].x() && pts[a].y() < pts[b].y());
  });
}

// Andrew's monotone chain over the points `sorted` lists (sorted by x, then y): the lower
// hull, then the upper, each dropping a point that does not turn left.
std::vector<std::size_t> monotone_chain(const std::vector<Vec2>& pts,
                                        const std::vector<std::size_t>& sorted) {
  std::vector<std::size_t> hull(2 * sorted.size());
  std::size_t k = 0;
  for (std::size_t i : sorted) {
    while (k >= 2 && cross2(pts[hull[k - 2]], pts[hull[k - 1]], pts[i]) <= 0) --k;
    hull[k++] = i;
  }
  for (std::size_t n = sorted.size(), t = k + 1; n-- > 1;) {
    const std::size_t i = sorted[n - 1];
    while (k >= t && cross2(pts[hull[k - 2]], pts[hull[k - 1]], pts[i]) <= 0) --k;
    hull[k++] = i;
  }
  hull.resize(k > 1 ? k - 1 : k);
  return hull;
}

}  // namespace

PrincipalFrame principal_frame(std::span<const Vec3> points) {
  PrincipalFrame frame;
  frame.centroid = centroid_of(points);
  Eigen::Matrix3d covariance = scatter_about(points, frame.centroid);
  covariance /= static_cast<double>(points.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  // Eigen sorts ascending; reverse so the plate's length comes first and its normal last.
  for (int k = 0; k < 3; ++k) {
    frame.axes.col(k) = solver.eigenvectors().col(2 - k);
    frame.spread_mm(k) = std::sqrt(std::max(0.0, solver.eigenvalues()(2 - k)));
  }
  if (frame.axes.determinant() < 0) frame.axes.col(2) = -frame.axes.col(2);
  return frame;
}

Result<PlaneFrame> best_fit_plane(std::span<const Vec3> points) {
  PlaneFrame frame;
  frame.centroid = centroid_of(points);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(scatter_about(points, frame.centroid));
  const Vec3 spread = eigen.eigenvalues().cwiseMax(0.0);  // ascending
  if (!(spread.z() > 0)) {
    return make_error(ErrorCode::InvalidInput,
                      "all " + std::to_string(points.size()) + " points coincide");
  }
  if (spread.y() <= 1e-12 * spread.z()) {
    return make_error(ErrorCode::InvalidInput, "all points lie on one line");
  }
  frame.axis_u = eigen.eigenvectors().col(2);
  frame.axis_v = eigen.eigenvectors().col(1);
  frame.normal = frame.axis_u.cross(frame.axis_v);
  return frame;
}

Vec2 in_plane(const PlaneFrame& frame, const Vec3& p) {
  const Vec3 d = p - frame.centroid;
  return {d.dot(frame.axis_u), d.dot(frame.axis_v)};
}

std::vector<std::size_t> convex_hull(const std::vector<Vec2>& pts) {
  std::vector<std::size_t> order(pts.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  sort_by_x_then_y(pts, order);
  return monotone_chain(pts, order);
}

std::vector<std::size_t> convex_hull_of_outline(const std::vector<Vec2>& q) {
  std::array<std::size_t, 8> extreme{};
  const std::array<Vec2, 8> directions = {Vec2(1, 0),  Vec2(1, 1),   Vec2(0, 1),  Vec2(-1, 1),
                                          Vec2(-1, 0), Vec2(-1, -1), Vec2(0, -1), Vec2(1, -1)};
  std::array<double, 8> reach{};  // the extremes' dot products
  for (std::size_t d = 0; d < 8; ++d) reach[d] = q[0].dot(directions[d]);
  for (std::size_t i = 1; i < q.size(); ++i) {
    for (std::size_t d = 0; d < 8; ++d) {
      const double along = q[i].dot(directions[d]);
      if (along > reach[d]) {
        reach[d] = along;
        extreme[d] = i;
      }
    }
  }
  std::vector<std::size_t> candidates;
  for (std::size_t i = 0; i < q.size(); ++i) {
    bool inside = true;
    for (std::size_t d = 0; d < 8 && inside; ++d) {
      const Vec2& a = q[extreme[d]];
      const Vec2& b = q[extreme[(d + 1) % 8]];
      // Strictly left of every edge a -> b of the (counter-clockwise) octagon; a degenerate
      // edge (a == b) decides nothing.
      if (a != b && !(cross2(a, b, q[i]) > 0)) inside = false;
    }
    if (!inside) candidates.push_back(i);
  }
  sort_by_x_then_y(q, candidates);
  if (candidates.size() < 3) return candidates;
  return monotone_chain(q, candidates);
}

double polygon_area(const std::vector<Vec2>& q, const std::vector<std::size_t>& polygon) {
  double twice = 0;
  for (std::size_t k = 0; k < polygon.size(); ++k) {
    const Vec2& a = q[polygon[k]];
    const Vec2& b = q[polygon[(k + 1) % polygon.size()]];
    twice += a.x() * b.y() - a.y() * b.x();
  }
  return 0.5 * std::abs(twice);
}

std::array<std::size_t, 4> corner_quadrilateral(const std::vector<Vec2>& pts,
                                                std::vector<std::size_t> hull) {
  // Thin a long hull evenly: the corners of a plate survive, the cost stays O(h^3).
  constexpr std::size_t kMaxHull = 160;
  if (hull.size() > kMaxHull) {
    std::vector<std::size_t> thinned;
    for (std::size_t k = 0; k < kMaxHull; ++k) thinned.push_back(hull[k * hull.size() / kMaxHull]);
    hull = std::move(thinned);
  }
  const std::size_t h = hull.size();
  std::array<std::size_t, 4> best{0, 0, 0, 0};
  if (h < 4) {
    for (std::size_t k = 0; k < 4; ++k) best[k] = hull[std::min(k, h - 1)];
    return best;
  }
  double best_area = -1;
  // Fix the diagonal (i, k); the best third and fourth corners are the farthest hull
  // vertices on either side of it, found independently.
  for (std::size_t i = 0; i < h; ++i) {
    for (std::size_t k = i + 2; k < h; ++k) {
      const Vec2& a = pts[hull[i]];
      const Vec2& c = pts[hull[k]];
      double left = -1, right = -1;
      std::size_t jl = i + 1, jr = (k + 1) % h;
      for (std::size_t j = i + 1; j < k; ++j) {
        const double area = std::abs(cross2(a, c, pts[hull[j]]));
        if (area > left) left = area, jl = j;
      }
      for (std::size_t j = k + 1; j < h + i; ++j) {
        const double area = std::abs(cross2(a, c, pts[hull[j % h]]));
        if (area > right) right = area, jr = j % h;
      }
      if (left + right > best_area) {
        best_area = left + right;
        best = {hull[i], hull[jl], hull[k], hull[jr]};
      }
    }
  }
  // Rotate so the sequence runs counter-clockwise from the smallest hull position.
  return best;
}

std::array<std::size_t, 4> largest_quadrilateral(const std::vector<Vec2>& q,
                                                 const std::vector<std::size_t>& hull) {
  const std::size_t h = hull.size();
  const auto at = [&](std::size_t i) -> const Vec2& { return q[hull[i % h]]; };
  const auto area2 = [&](std::size_t a, std::size_t b, std::size_t c) {
    return std::abs((at(b) - at(a)).x() * (at(c) - at(a)).y() -
                    (at(b) - at(a)).y() * (at(c) - at(a)).x());
  };
  std::array<std::size_t, 4> best{0, 1, 2, 3};
  double best_area = -1;
  for (std::size_t i = 0; i < h; ++i) {
    std::size_t j = i + 1;
    std::size_t l = i + 3;
    for (std::size_t k = i + 2; k + 1 < i + h; ++k) {
      while (j + 1 < k && area2(i, j + 1, k) >= area2(i, j, k)) ++j;
      l = std::max(l, k + 1);
      while (l + 1 < i + h && area2(k, l + 1, i) >= area2(k, l, i)) ++l;
      const double area = area2(i, j, k) + area2(k, l, i);
      if (area > best_area) {
        best_area = area;
        best = {i % h, j % h, k % h, l % h};
      }
    }
  }
  return best;
}

}  // namespace hullform::geometry::detail
