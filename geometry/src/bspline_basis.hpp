#pragma once
// B-spline basis functions (Piegl & Tiller, The NURBS Book, A2.1–A2.3), private to geometry.

#include <array>
#include <string>
#include <vector>

#include "hullform/geometry/bspline_surface.hpp"

namespace hullform::geometry::detail {

/// Basis values and derivatives up to order 3 for one parameter: ders[k][r] is the k-th
/// derivative of N_{span-degree+r, degree}.
struct BasisDerivatives {
  int span = 0;
  std::array<std::array<double, kMaxDegree + 1>, 4> ders{};
};

/// Index of the knot span holding t (clamped knots): knots[span] <= t < knots[span+1], with the
/// last parameter value assigned to the last non-empty span.
int find_span(const std::vector<double>& knots, int degree, int count, double t);

/// Basis function values (order 0 only) into ders[0].
void basis_values(const std::vector<double>& knots, int degree, int span, double t,
                  BasisDerivatives& out);

/// Basis values and derivatives up to `order` (<= 3; orders above it are zero).
void basis_derivatives(const std::vector<double>& knots, int degree, int span, double t, int order,
                       BasisDerivatives& out);

/// Appends to `problems` what is wrong with a knot vector `name` for `count` control points of
/// degree `degree` (length, order, finiteness, clamping, interior multiplicity).
void check_knots(const char* name, int degree, int count, const std::vector<double>& knots,
                 std::vector<std::string>& problems);

/// Clamps t into [lo, hi]; NaN becomes lo so evaluation never reads outside the net.
inline double clamp_param(double t, double lo, double hi) {
  if (!(t >= lo)) return lo;  // also catches NaN
  if (t > hi) return hi;
  return t;
}

}  // namespace hullform::geometry::detail
