#pragma once
// The smoothed least-squares fit of a B-spline surface to points at fixed parameters (private
// to geometry): the data term in banded normal equations, plus a third-order energy where data
// are missing (smoothing) and everywhere (fairing).

#include <array>
#include <functional>

#include "hullform/geometry/bspline_surface.hpp"
#include "surface_fit_common.hpp"

namespace hullform::geometry::detail {

// One direction of the tensor product: its knot spans and, per span, the Gram matrices
// G_r[a][b] = integral over the span of N_a^(r) N_b^(r) for r = 0..3 (exact: Gauss with
// p + 1 nodes integrates the degree-2p products exactly).
struct Direction {
  int degree = 3;
  int count = 0;
  std::vector<double> knots;
  std::vector<double> breaks;    // span ends: breaks[e] .. breaks[e + 1] is span e
  std::vector<int> first_basis;  // per span: index of its first non-zero basis function
  std::vector<std::array<std::vector<double>, 4>> gram;  // per span, (p+1)^2 each
  // Per span, the reciprocals of the knot differences the Cox-de Boor recursion divides by
  // (p (p + 1) / 2 of them): the fit evaluates the basis once per point and fit.
  std::vector<std::vector<double>> reciprocals;

  [[nodiscard]] int spans() const { return static_cast<int>(first_basis.size()); }
  [[nodiscard]] int width() const { return degree + 1; }

  // The span holding t (clamped into the domain; the last parameter belongs to the last span):
  // the count of interior breaks <= t, by a binary search without branches (for scattered
  // points the branches of std::upper_bound are coin flips).
  [[nodiscard]] int span_at(double t) const {
    std::size_t n = breaks.size() - 2;  // interior breaks, from breaks[1]
    if (n == 0) return 0;
    const double* base = breaks.data() + 1;
    while (n > 1) {
      const std::size_t half = n / 2;
      base = base[half] <= t ? base + half : base;
      n -= half;
    }
    return static_cast<int>(base - (breaks.data() + 1)) + (*base <= t ? 1 : 0);
  }

  // The p + 1 basis functions that are not zero on span e, at t (The NURBS Book A2.2).
  void values(int e, double t, double* n) const {
    const std::size_t p = to_index(degree);
    const std::size_t s = to_index(first_basis[to_index(e)] + degree);  // knot index of span e
    const double* reciprocal = reciprocals[to_index(e)].data();
    std::array<double, kMaxDegree + 1> left;  // entries 1..p written before they are read
    std::array<double, kMaxDegree + 1> right;
    n[0] = 1.0;
    for (std::size_t j = 1; j <= p; ++j) {
      left[j] = t - knots[s + 1 - j];
      right[j] = knots[s + j] - t;
      double saved = 0.0;
      for (std::size_t r = 0; r < j; ++r) {
        const double temp = n[r] * *reciprocal++;
        n[r] = saved + right[r + 1] * temp;
        saved = left[j - r] * temp;
      }
      n[j] = saved;
    }
  }
};

// The direction of `count` basis functions of `degree` on `knots`, with its Gram matrices.
Direction make_direction(int degree, int count, std::vector<double> knots);

// Least squares for fixed parameters, with the two energies, on one layout.
class LeastSquares {
 public:
  LeastSquares(Direction u, Direction v);

  // The energy measures derivatives in mm: s_u, s_v are mm per unit of u and v. Each term
  // is coefficient * integral of |d^(r_u + r_v) S / du^r_u dv^r_v|^2 du dv; the coefficients
  // turn parameter derivatives into mm ones and du dv into area (s_u s_v du dv). Third order
  // (|S_uuu|^2 + 3|S_uuv|^2 + 3|S_uvv|^2 + |S_vvv|^2, invariant under turns in the plane):
  // it vanishes on every quadratic surface, so where it fills a hole the plate's curvature
  // carries on across (the thin-plate energy of second order would flatten it: 0.29 against
  // 0.11 mm in a 240 mm hole of the sample plate at 10^6 points), and as a prior it costs the
  // plate's curvature nothing.
  void set_scale(double s_u, double s_v);

  [[nodiscard]] ParamDomain domain() const {
    return {u_.knots.front(), u_.knots.back(), v_.knots.front(), v_.knots.back()};
  }

  [[nodiscard]] std::size_t unknowns() const { return unknowns_; }

  [[nodiscard]] std::size_t cells() const { return to_index(u_.spans() * v_.spans()); }

  // The Bezier span (cell, row-major over the spans) that holds parameters uv.
  [[nodiscard]] std::size_t cell_at(const Vec2& uv) const;

  // The fit for fixed parameters: least squares, plus the energy where data are missing
  // (`smoothing`, relative to the data) and everywhere (`fairing_mm4`, absolute: mm^4 per unit
  // of energy, so that it weighs against the sum of squares in mm^2).
  [[nodiscard]] Result<BSplineSurface> fit(std::span<const Vec3> points,
                                           std::span<const Vec2> params, double smoothing,
                                           double fairing_mm4, int threads) const;

  // The same fit with each point's residual weighed by its own 3 x 3 matrix (symmetric,
  // positive semi-definite): sum r_i^T W_i r_i plus the energies, which weigh the net's
  // components by `energy_weight` (3 x 3, the same everywhere). With W_i = I and
  // energy_weight = I it is fit(). Solved as one system in the 3 x unknowns() coordinates
  // (the components no longer share a matrix); nothing when it is not definite. One pass
  // over the points, in order (the sums do not depend on a thread count).
  [[nodiscard]] Result<BSplineSurface> fit_weighted(std::span<const Vec3> points,
                                                    std::span<const Vec2> params,
                                                    std::span<const Eigen::Matrix3d> weights,
                                                    const Eigen::Matrix3d& energy_weight,
                                                    double smoothing, double fairing_mm4) const;

 private:
  struct NormalEquations;
  struct CellSums;
  struct EnergyTerm {
    double coefficient;
    std::size_t order_u;
    std::size_t order_v;
  };
  using Energy = std::vector<EnergyTerm>;

  [[nodiscard]] std::size_t cell_width() const { return to_index(u_.width() * v_.width()); }

  // Sums the data term over the points in fixed blocks (partial sums added in block order,
  // so the result does not depend on the thread count).
  [[nodiscard]] NormalEquations accumulate(std::span<const Vec3> points,
                                           std::span<const Vec2> params, int threads) const;

  void add_point(CellSums& sums, const Vec3& point, const Vec2& uv) const;

  // Entry (k, k') of the band for local basis (a1, c1) -> (a2, c2) of one cell, k' >= k.
  [[nodiscard]] std::size_t band_offset(std::size_t a1, std::size_t c1, std::size_t a2,
                                        std::size_t c2) const {
    return (a2 - a1 + to_index(u_.degree)) * to_index(band_v_) + to_index(v_.degree) + c2 - c1;
  }

  // The cells' sums in the global band (local order (a, c) row-major follows the global
  // order, so a local upper entry is a global upper entry).
  [[nodiscard]] NormalEquations to_band(const CellSums& sums) const;

  // The trace of the energy's matrix over the whole domain: its size against the data's.
  [[nodiscard]] double energy_trace(const Energy& energy) const;

  // Adds the sum over Bezier spans (a, b) of weight(a, b) times the energy's matrix there.
  void add_energy(NormalEquations& s, const Energy& energy,
                  const std::function<double(int, int)>& weight) const;

  // Adds lambda * sum_e h_e E_e: E_e the energy on Bezier span e, h_e = 1 on a span
  // without data fading to 0 at 4 (p+1)(q+1) points, lambda = smoothing * (trace of the data
  // term) / (trace of the energy over all spans), so `smoothing` weighs the energy against data
  // of the scan's own density. A span counts as holding as many points as four times its
  // emptiest quarter: points on one line (a single profile across a fine net) cross at most
  // three quarters, so they do not pass for a span the data fix.
  void add_smoothing(NormalEquations& s, double smoothing, double data_trace) const;

  // The trace of the data term of `s` (before any energy is added).
  [[nodiscard]] double data_trace(const NormalEquations& s) const;

  [[nodiscard]] Result<BSplineSurface> solve(const NormalEquations& s) const;

  Direction u_;
  Direction v_;
  int band_u_ = 0;
  int band_v_ = 0;
  std::size_t unknowns_ = 0;
  std::size_t band_width_ = 0;
  Energy third_order_;
};

}  // namespace hullform::geometry::detail
