#pragma once
/// \file
/// Private helpers of hullform_forming: node indexing, continuous access to a StrainField
/// (bilinear in the node indices, over cells whose four nodes were analysed), and a spatial
/// hash for neighbour queries on points near a plate.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <unordered_map>
#include <vector>

#include "hullform/forming/strain.hpp"

namespace hullform::forming {

inline std::size_t index(int i, int j, int cols) {
  return static_cast<std::size_t>(i) * static_cast<std::size_t>(cols) + static_cast<std::size_t>(j);
}

/// A point of the node grid in continuous index coordinates: uv.x() along rows (i),
/// uv.y() along columns (j).
using GridPoint = Eigen::Vector2d;

/// The current surface's local frame at a grid point.
struct LocalFrame {
  geometry::Vec3 position;  ///< on the measured face (bilinear in the measured points)
  geometry::Vec3 normal;    ///< unit, toward the up face
  geometry::Vec3 t1;        ///< unit, along the rows
  geometry::Vec3 t2;        ///< normal × t1
  geometry::Vec3 du;        ///< ∂x/∂i, mm per node step
  geometry::Vec3 dv;        ///< ∂x/∂j
};

/// Reads a StrainField between its nodes.
class FieldSampler {
 public:
  explicit FieldSampler(const StrainField& field) : field_(field) {}

  [[nodiscard]] const StrainField& field() const { return field_; }
  [[nodiscard]] int rows() const { return field_.rows; }
  [[nodiscard]] int cols() const { return field_.cols; }

  /// Inside the grid's index rectangle.
  [[nodiscard]] bool inside(const GridPoint& uv) const {
    return uv.x() >= 0.0 && uv.y() >= 0.0 && uv.x() <= rows() - 1 && uv.y() <= cols() - 1;
  }

  /// Inside, and the four nodes of its cell were analysed.
  [[nodiscard]] bool usable(const GridPoint& uv) const {
    if (!inside(uv)) return false;
    const Cell c = cell(uv);
    return node(c.i, c.j).valid && node(c.i + 1, c.j).valid && node(c.i, c.j + 1).valid &&
           node(c.i + 1, c.j + 1).valid;
  }

  /// Bilinear interpolation of a per-node quantity (call only where usable()).
  template <typename T>
  [[nodiscard]] T interpolate(const std::vector<T>& values, const GridPoint& uv) const {
    const Cell c = cell(uv);
    const std::size_t k00 = index(c.i, c.j, cols());
    const std::size_t k10 = index(c.i + 1, c.j, cols());
    const std::size_t k01 = index(c.i, c.j + 1, cols());
    const std::size_t k11 = index(c.i + 1, c.j + 1, cols());
    return ((1.0 - c.fu) * (1.0 - c.fv)) * values[k00] + (c.fu * (1.0 - c.fv)) * values[k10] +
           ((1.0 - c.fu) * c.fv) * values[k01] + (c.fu * c.fv) * values[k11];
  }

  /// The local frame, or nothing where not usable().
  [[nodiscard]] std::optional<LocalFrame> frame(const GridPoint& uv) const {
    if (!usable(uv)) return std::nullopt;
    const Cell c = cell(uv);
    const auto mix = [&](auto member) {
      return geometry::Vec3(((1.0 - c.fu) * (1.0 - c.fv)) * member(node(c.i, c.j)) +
                            (c.fu * (1.0 - c.fv)) * member(node(c.i + 1, c.j)) +
                            ((1.0 - c.fu) * c.fv) * member(node(c.i, c.j + 1)) +
                            (c.fu * c.fv) * member(node(c.i + 1, c.j + 1)));
    };
    LocalFrame out;
    out.position = mix([](const NodeStrain& n) { return n.position_mm; });
    out.du = mix([](const NodeStrain& n) { return n.du_mm; });
    out.dv = mix([](const NodeStrain& n) { return n.dv_mm; });
    out.normal = mix([](const NodeStrain& n) { return n.normal; }).normalized();
    out.t1 = (out.du - out.du.dot(out.normal) * out.normal).normalized();
    out.t2 = out.normal.cross(out.t1);
    return out;
  }

  /// The grid point reached by moving `displacement` (mm, in the tangent plane) from `uv`,
  /// in `substeps` linear steps; nothing when a step leaves the usable cells.
  [[nodiscard]] std::optional<GridPoint> move(const GridPoint& uv,
                                              const geometry::Vec3& displacement,
                                              int substeps = 1) const {
    GridPoint at = uv;
    const geometry::Vec3 step = displacement / substeps;
    for (int k = 0; k < substeps; ++k) {
      const auto f = frame(at);
      if (!f) return std::nullopt;
      Eigen::Matrix<double, 3, 2> jacobian;
      jacobian.col(0) = f->du;
      jacobian.col(1) = f->dv;
      const Eigen::Matrix2d normal_eq = jacobian.transpose() * jacobian;
      at += normal_eq.ldlt().solve(jacobian.transpose() * step);
    }
    return at;
  }

  /// Distance in mm from `uv` to the grid's border (the plate edge), measured with the local
  /// spacing of the node rows and columns.
  [[nodiscard]] double edge_distance_mm(const GridPoint& uv, const LocalFrame& f) const {
    const double su = f.du.norm();
    const double sv = f.dv.norm();
    return std::min(
        {uv.x() * su, (rows() - 1 - uv.x()) * su, uv.y() * sv, (cols() - 1 - uv.y()) * sv});
  }

 private:
  struct Cell {
    int i;
    int j;
    double fu;
    double fv;
  };
  [[nodiscard]] Cell cell(const GridPoint& uv) const {
    const int i = std::clamp(static_cast<int>(std::floor(uv.x())), 0, rows() - 2);
    const int j = std::clamp(static_cast<int>(std::floor(uv.y())), 0, cols() - 2);
    return Cell{i, j, uv.x() - i, uv.y() - j};
  }
  [[nodiscard]] const NodeStrain& node(int i, int j) const { return field_.at(i, j); }

  const StrainField& field_;
};

/// Buckets of points by their position projected on a plane, for radius queries.
class SpatialHash {
 public:
  SpatialHash(double cell_mm, const geometry::Vec3& up) : cell_(cell_mm) {
    const geometry::Vec3 n = up.normalized();
    a_ = n.unitOrthogonal();
    b_ = n.cross(a_);
  }

  void insert(const geometry::Vec3& p, int id) { buckets_[key(cx(p), cy(p))].push_back(id); }

  /// Calls visit(id) for every point whose bucket lies within `radius` of p (a superset of
  /// the points within radius).
  template <typename Visit>
  void near(const geometry::Vec3& p, double radius, Visit&& visit) const {
    const long x0 = cx(p);
    const long y0 = cy(p);
    const long r = static_cast<long>(std::ceil(radius / cell_));
    for (long x = x0 - r; x <= x0 + r; ++x) {
      for (long y = y0 - r; y <= y0 + r; ++y) {
        const auto it = buckets_.find(key(x, y));
        if (it == buckets_.end()) continue;
        for (int id : it->second) visit(id);
      }
    }
  }

 private:
  [[nodiscard]] long cx(const geometry::Vec3& p) const {
    return static_cast<long>(std::floor(p.dot(a_) / cell_));
  }
  [[nodiscard]] long cy(const geometry::Vec3& p) const {
    return static_cast<long>(std::floor(p.dot(b_) / cell_));
  }
  static std::uint64_t key(long x, long y) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(x)) << 32) |
           static_cast<std::uint32_t>(y);
  }

  double cell_;
  geometry::Vec3 a_;
  geometry::Vec3 b_;
  std::unordered_map<std::uint64_t, std::vector<int>> buckets_;
};

}  // namespace hullform::forming
