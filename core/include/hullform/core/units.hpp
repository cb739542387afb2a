#pragma once
/// \file
/// Angle units. Degrees cross every boundary (files, CLI, registers, reports); radians live only
/// inside functions. One spelling of each conversion, evaluated in the same order at every site,
/// so that a result does not change in its last digit with the call site that computed it.

#include <numbers>

namespace hullform {

/// deg · π / 180, in that order.
constexpr double deg_to_rad(double degrees) { return degrees * std::numbers::pi / 180.0; }

/// rad · 180 / π, in that order.
constexpr double rad_to_deg(double radians) { return radians * 180.0 / std::numbers::pi; }

}  // namespace hullform
