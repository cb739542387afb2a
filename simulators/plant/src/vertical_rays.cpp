#include "vertical_rays.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace hullform::plant {

VerticalRays::VerticalRays(const std::vector<geometry::Vec3>& vertices,
                           const std::vector<std::array<int, 3>>& triangles)
    : vertices_(vertices), triangles_(triangles) {
  x_min_ = y_min_ = std::numeric_limits<double>::infinity();
  x_max_ = y_max_ = -std::numeric_limits<double>::infinity();
  for (const auto& p : vertices_) {
    x_min_ = std::min(x_min_, p.x());
    y_min_ = std::min(y_min_, p.y());
    x_max_ = std::max(x_max_, p.x());
    y_max_ = std::max(y_max_, p.y());
  }
  // Bins about two triangle sizes wide: a handful of candidates per query.
  const double area = std::max(1e-12, (x_max_ - x_min_) * (y_max_ - y_min_));
  cell_mm_ = std::max(1e-6, 2.0 * std::sqrt(area / std::max<std::size_t>(1, triangles_.size())));
  nx_ = std::clamp(static_cast<int>((x_max_ - x_min_) / cell_mm_) + 1, 1, 4096);
  ny_ = std::clamp(static_cast<int>((y_max_ - y_min_) / cell_mm_) + 1, 1, 4096);
  cell_mm_ = std::max((x_max_ - x_min_) / nx_, (y_max_ - y_min_) / ny_) * (1.0 + 1e-12) + 1e-9;
  bins_.assign(static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_), {});
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    double lo_x = std::numeric_limits<double>::infinity(), lo_y = lo_x;
    double hi_x = -lo_x, hi_y = -lo_x;
    for (int v : triangles_[t]) {
      const auto& p = vertices_[static_cast<std::size_t>(v)];
      lo_x = std::min(lo_x, p.x());
      lo_y = std::min(lo_y, p.y());
      hi_x = std::max(hi_x, p.x());
      hi_y = std::max(hi_y, p.y());
    }
    const int i0 = std::clamp(static_cast<int>((lo_x - x_min_) / cell_mm_), 0, nx_ - 1);
    const int i1 = std::clamp(static_cast<int>((hi_x - x_min_) / cell_mm_), 0, nx_ - 1);
    const int j0 = std::clamp(static_cast<int>((lo_y - y_min_) / cell_mm_), 0, ny_ - 1);
    const int j1 = std::clamp(static_cast<int>((hi_y - y_min_) / cell_mm_), 0, ny_ - 1);
    for (int i = i0; i <= i1; ++i) {
      for (int j = j0; j <= j1; ++j) {
        bins_[static_cast<std::size_t>(i) * static_cast<std::size_t>(ny_) +
              static_cast<std::size_t>(j)]
            .push_back(t);
      }
    }
  }
}

std::optional<VerticalRays::Hit> VerticalRays::cast_down(double x, double y) const {
  if (!(x >= x_min_ && x <= x_max_ && y >= y_min_ && y <= y_max_)) return std::nullopt;
  const int i = std::clamp(static_cast<int>((x - x_min_) / cell_mm_), 0, nx_ - 1);
  const int j = std::clamp(static_cast<int>((y - y_min_) / cell_mm_), 0, ny_ - 1);
  std::optional<Hit> best;
  constexpr double kInsideTolerance = 1e-10;
  for (std::size_t t : bins_[static_cast<std::size_t>(i) * static_cast<std::size_t>(ny_) +
                             static_cast<std::size_t>(j)]) {
    const auto& tri = triangles_[t];
    const auto& p0 = vertices_[static_cast<std::size_t>(tri[0])];
    const auto& p1 = vertices_[static_cast<std::size_t>(tri[1])];
    const auto& p2 = vertices_[static_cast<std::size_t>(tri[2])];
    const double det =
        (p1.y() - p2.y()) * (p0.x() - p2.x()) + (p2.x() - p1.x()) * (p0.y() - p2.y());
    if (std::abs(det) < 1e-12) continue;  // seen edge-on
    const double b0 = ((p1.y() - p2.y()) * (x - p2.x()) + (p2.x() - p1.x()) * (y - p2.y())) / det;
    const double b1 = ((p2.y() - p0.y()) * (x - p2.x()) + (p0.x() - p2.x()) * (y - p2.y())) / det;
    const double b2 = 1.0 - b0 - b1;
    if (b0 < -kInsideTolerance || b1 < -kInsideTolerance || b2 < -kInsideTolerance) continue;
    const double z = b0 * p0.z() + b1 * p1.z() + b2 * p2.z();
    if (!best || z > best->z) best = Hit{t, Eigen::Vector3d(b0, b1, b2), z};
  }
  return best;
}

}  // namespace hullform::plant
