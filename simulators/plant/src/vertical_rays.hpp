#pragma once
// Vertical lines of sight onto a triangle mesh seen from above: the heating head's path
// projection and the gantry scanner both look straight down the cell's Z.

#include <array>
#include <optional>
#include <vector>

#include "hullform/geometry/types.hpp"

namespace hullform::plant {

class VerticalRays {
 public:
  struct Hit {
    std::size_t triangle = 0;
    Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();
    double z = 0.0;
  };

  VerticalRays(const std::vector<geometry::Vec3>& vertices,
               const std::vector<std::array<int, 3>>& triangles);

  /// The highest point of the mesh on the vertical line through (x, y), if any.
  [[nodiscard]] std::optional<Hit> cast_down(double x, double y) const;

  [[nodiscard]] double x_min() const { return x_min_; }
  [[nodiscard]] double y_min() const { return y_min_; }
  [[nodiscard]] double x_max() const { return x_max_; }
  [[nodiscard]] double y_max() const { return y_max_; }

 private:
  const std::vector<geometry::Vec3>& vertices_;
  const std::vector<std::array<int, 3>>& triangles_;
  double x_min_ = 0, y_min_ = 0, x_max_ = 0, y_max_ = 0;
  double cell_mm_ = 1.0;
  int nx_ = 1;
  int ny_ = 1;
  std::vector<std::vector<std::size_t>> bins_;
};

}  // namespace hullform::plant
