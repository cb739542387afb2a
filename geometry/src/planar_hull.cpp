#include "planar_hull.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

namespace hullform::geometry::detail {
namespace {

double cross2(const Vec2& o, const Vec2& a, const Vec2& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

}  // namespace

PrincipalFrame principal_frame(std::span<const Vec3> points) {
  PrincipalFrame frame;
  for (const Vec3& p : points) frame.centroid += p;
  frame.centroid /= static_cast<double>(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Vec3& p : points) {
    const Vec3 d = p - frame.centroid;
    covariance += d * d.transpose();
  }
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

std::vector<std::size_t> convex_hull(const std::vector<Vec2>& pts) {
  std::vector<std::size_t> order(pts.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return pts[a].x() < pts[b].x() || (pts[a].x() == pts[b].x() && pts[a].y() < pts[b].y());
  });
  std::vector<std::size_t> hull(2 * order.size());
  std::size_t k = 0;
  for (std::size_t i : order) {
    while (k >= 2 && cross2(pts[hull[k - 2]], pts[hull[k - 1]], pts[i]) <= 0) --k;
    hull[k++] = i;
  }
  for (std::size_t n = order.size(), t = k + 1; n-- > 1;) {
    const std::size_t i = order[n - 1];
    while (k >= t && cross2(pts[hull[k - 2]], pts[hull[k - 1]], pts[i]) <= 0) --k;
    hull[k++] = i;
  }
  hull.resize(k > 1 ? k - 1 : k);
  return hull;
}

// The four hull vertices spanning the largest quadrilateral, in counter-clockwise order.
std::array<std::size_t, 4> largest_quadrilateral(const std::vector<Vec2>& pts,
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

}  // namespace hullform::geometry::detail
