#pragma once
/// \file
/// Clamped tensor-product B-spline and NURBS surfaces of any degree: evaluation with
/// derivatives to second order, differential geometry, boundary curves, knot insertion and
/// exact sub-patches. Lengths in millimetres (whatever unit the control points carry).

#include <optional>
#include <string>
#include <vector>

#include "hullform/geometry/bspline_curve.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::geometry {

/// S and its partial derivatives at one (u, v).
struct SurfaceDerivatives {
  Vec3 point = Vec3::Zero();
  Vec3 du = Vec3::Zero();
  Vec3 dv = Vec3::Zero();
  Vec3 duu = Vec3::Zero();
  Vec3 duv = Vec3::Zero();
  Vec3 dvv = Vec3::Zero();
};

/// First (E, F, G) and second (L, M, N) fundamental forms; II is taken with the unit normal
/// n = (S_u x S_v) / |S_u x S_v|.
struct FundamentalForms {
  double E = 0, F = 0, G = 0;
  double L = 0, M = 0, N = 0;
};

/// Curvatures at one point, in 1/mm (Gaussian in 1/mm^2). Positive where the surface bends
/// towards its normal. k1 >= k2; dir1/dir2 are unit tangent vectors of the principal directions.
struct Curvatures {
  double gaussian_per_mm2 = 0;
  double mean_per_mm = 0;
  double k1_per_mm = 0;
  double k2_per_mm = 0;
  Vec3 dir1 = Vec3::Zero();
  Vec3 dir2 = Vec3::Zero();
};

/// Which boundary curve of the domain.
enum class SurfaceEdge { UMin, UMax, VMin, VMax };

/// A clamped B-spline surface, optionally rational.
///
/// Control net: n_u x n_v points stored row-major, index i * n_v + j for u-index i and
/// v-index j (the native YAML file's layout: row i holds the n_v points of u-index i).
class BSplineSurface {
 public:
  /// Everything that is wrong with a definition, as one message, or nullopt when it is valid.
  /// io/ uses this to turn bad files into errors before constructing.
  [[nodiscard]] static std::optional<std::string> check_definition(
      int degree_u, int degree_v, const std::vector<double>& knots_u,
      const std::vector<double>& knots_v, int n_u, int n_v, const std::vector<Vec3>& points,
      const std::vector<double>& weights);

  /// Throws std::logic_error when check_definition() finds a problem.
  /// weights: empty (polynomial) or n_u * n_v positive weights in the same layout as points.
  BSplineSurface(int degree_u, int degree_v, std::vector<double> knots_u,
                 std::vector<double> knots_v, int n_u, int n_v, std::vector<Vec3> points,
                 std::vector<double> weights = {});

  // === Definition
  [[nodiscard]] int degree_u() const { return degree_u_; }
  [[nodiscard]] int degree_v() const { return degree_v_; }
  [[nodiscard]] int count_u() const { return n_u_; }
  [[nodiscard]] int count_v() const { return n_v_; }
  [[nodiscard]] const std::vector<double>& knots_u() const { return knots_u_; }
  [[nodiscard]] const std::vector<double>& knots_v() const { return knots_v_; }
  [[nodiscard]] const std::vector<Vec3>& control_points() const { return points_; }
  [[nodiscard]] const Vec3& control_point(int i, int j) const { return points_[index(i, j)]; }
  [[nodiscard]] const std::vector<double>& weights() const { return weights_; }
  [[nodiscard]] double weight(int i, int j) const {
    return weights_.empty() ? 1.0 : weights_[index(i, j)];
  }
  [[nodiscard]] bool is_rational() const { return !weights_.empty(); }
  [[nodiscard]] ParamDomain domain() const;
  /// Distinct interior knots + ends: the Bezier span boundaries in u and v.
  [[nodiscard]] std::vector<double> breakpoints_u() const;
  [[nodiscard]] std::vector<double> breakpoints_v() const;

  // === Evaluation ((u, v) is clamped into the domain)
  [[nodiscard]] Vec3 point(double u, double v) const;
  [[nodiscard]] SurfaceDerivatives derivatives(double u, double v) const;
  /// Unit normal (S_u x S_v normalised). At a degenerate point (collapsed row, |S_u x S_v| ~ 0)
  /// it returns the limit normal from just inside the domain, never NaN.
  [[nodiscard]] Vec3 normal(double u, double v) const;
  /// The same from derivatives already evaluated at (u, v) (no second evaluation when defined).
  [[nodiscard]] Vec3 normal(const SurfaceDerivatives& d, double u, double v) const;
  [[nodiscard]] FundamentalForms fundamental_forms(double u, double v) const;
  [[nodiscard]] Curvatures curvatures(double u, double v) const;

  // === Whole-surface quantities
  /// Surface area in mm^2 by Gauss-Legendre quadrature on every Bezier span.
  [[nodiscard]] double area_mm2() const;
  /// Bounding box of the control net (contains the surface).
  [[nodiscard]] Box3 control_box() const;

  // === Editing (all exact: the surface's shape is unchanged)
  [[nodiscard]] BSplineCurve boundary(SurfaceEdge edge) const;
  /// Inserts knot u (resp. v) `times` times (Boehm); multiplicity is capped at the degree.
  [[nodiscard]] BSplineSurface with_knot_u(double u, int times = 1) const;
  [[nodiscard]] BSplineSurface with_knot_v(double v, int times = 1) const;
  /// The exact sub-patch over [u0, u1] x [v0, v1] (inside the domain, u0 < u1, v0 < v1).
  [[nodiscard]] BSplineSurface sub_patch(double u0, double u1, double v0, double v1) const;
  /// The same surface moved rigidly (NURBS are invariant under affine maps of the net).
  [[nodiscard]] BSplineSurface transformed(const Eigen::Isometry3d& to_from_from) const;
  /// The same surface with every coordinate multiplied by `factor` (unit change).
  [[nodiscard]] BSplineSurface scaled(double factor) const;

 private:
  [[nodiscard]] std::size_t index(int i, int j) const {
    return static_cast<std::size_t>(i) * static_cast<std::size_t>(n_v_) +
           static_cast<std::size_t>(j);
  }

  int degree_u_;
  int degree_v_;
  int n_u_;
  int n_v_;
  std::vector<double> knots_u_;
  std::vector<double> knots_v_;
  std::vector<Vec3> points_;
  std::vector<double> weights_;
};

/// The largest supported degree (OpenCASCADE's limit too).
inline constexpr int kMaxDegree = 25;

}  // namespace hullform::geometry
