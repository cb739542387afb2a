#pragma once
/// \file
/// Synthetic mapping grids for the forming tests: node (i, j) of a rows x cols grid over a
/// plate of width x length millimetres has the material coordinates
///   x = (i / (rows − 1) − ½) · width,  y = (j / (cols − 1) − ½) · length,
/// and design point a = design(x, y), measured point d = current(x, y), developed point
/// b = (x, y, 0). Shapes are exact closed forms.

#include <cmath>
#include <functional>

#include "hullform/geometry/mapping_grid.hpp"

namespace hullform::forming::test {

using geometry::Vec3;
using Shape = std::function<Vec3(double x, double y)>;

inline geometry::MappingGrid make_grid(int rows, int cols, double width, double length,
                                       const Shape& design, const Shape& current) {
  geometry::MappingGrid grid;
  grid.rows = rows;
  grid.cols = cols;
  grid.nodes.resize(static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols));
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const double x = (static_cast<double>(i) / (rows - 1) - 0.5) * width;
      const double y = (static_cast<double>(j) / (cols - 1) - 0.5) * length;
      geometry::MappingNode& node = grid.at(i, j);
      node.design_point = design(x, y);
      node.measured_point = current(x, y);
      node.developed_point = Vec3(x, y, 0.0);
      node.kind = geometry::CorrespondenceCase::Inside;
    }
  }
  return grid;
}

/// The material coordinates of node (i, j), as make_grid places it.
inline Eigen::Vector2d material(int i, int j, int rows, int cols, double width, double length) {
  return {(static_cast<double>(i) / (rows - 1) - 0.5) * width,
          (static_cast<double>(j) / (cols - 1) - 0.5) * length};
}

inline Shape flat() {
  return [](double x, double y) { return Vec3(x, y, 0.0); };
}

/// A cylinder of radius R (mm), axis along y, rolled without stretching from the flat plate:
/// concave toward +z when R > 0, toward −z when R < 0.
inline Shape cylinder_across_x(double radius) {
  return [radius](double x, double y) {
    const double a = x / radius;
    return Vec3(radius * std::sin(a), y, radius * (1.0 - std::cos(a)));
  };
}

/// The same with the axis along x (bending across y).
inline Shape cylinder_across_y(double radius) {
  return [radius](double x, double y) {
    const double a = y / radius;
    return Vec3(x, radius * std::sin(a), radius * (1.0 - std::cos(a)));
  };
}

/// A sphere of radius R touching z = 0 at the origin, as the graph z(x, y) (vertical map).
inline Shape sphere_graph(double radius) {
  return [radius](double x, double y) {
    return Vec3(x, y, radius - std::sqrt(radius * radius - x * x - y * y));
  };
}

/// A sphere of radius R mapped from the flat plate keeping distances from the centre
/// (azimuthal equidistant): no radial strain, circumferential shrinkage toward the edge.
inline Shape sphere_equidistant(double radius) {
  return [radius](double x, double y) {
    const double r = std::hypot(x, y);
    if (r == 0.0) return Vec3(0.0, 0.0, 0.0);
    const double a = r / radius;
    const double s = radius * std::sin(a) / r;
    return Vec3(s * x, s * y, radius * (1.0 - std::cos(a)));
  };
}

/// z = x² / (2 Rx) − y² / (2 Ry): a saddle, concave toward +z across x, toward −z across y.
inline Shape saddle(double rx, double ry) {
  return
      [rx, ry](double x, double y) { return Vec3(x, y, x * x / (2.0 * rx) - y * y / (2.0 * ry)); };
}

/// A gently wavy doubly curved plate (for "current equals design").
inline Shape wavy() {
  return [](double x, double y) {
    return Vec3(x + 0.01 * y, y, 15.0 * std::sin(x / 300.0) * std::cos(y / 250.0) + x * x / 1e4);
  };
}

/// Scales a shape by `factor` about the origin.
inline Shape scaled(const Shape& shape, double factor) {
  return [shape, factor](double x, double y) { return Vec3(factor * shape(x, y)); };
}

}  // namespace hullform::forming::test
