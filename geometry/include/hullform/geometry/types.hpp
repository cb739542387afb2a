#pragma once
/// \file
/// Small value types of the geometry kernel. Lengths are millimetres, angles radians.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>

namespace hullform::geometry {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

/// The closed parameter rectangle [u_min, u_max] x [v_min, v_max] of a surface.
struct ParamDomain {
  double u_min = 0.0;
  double u_max = 1.0;
  double v_min = 0.0;
  double v_max = 1.0;

  [[nodiscard]] bool contains(double u, double v) const {
    return u >= u_min && u <= u_max && v >= v_min && v <= v_max;
  }
};

/// Axis-aligned box in millimetres.
struct Box3 {
  Vec3 min = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 max = Vec3::Constant(-std::numeric_limits<double>::infinity());

  void extend(const Vec3& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  [[nodiscard]] Vec3 size() const { return max - min; }
};

}  // namespace hullform::geometry
