#pragma once
// Parameter correction of the surface fit (private to geometry): fit, move every point's
// parameters to its footpoint on the fit, refit; large scans corrected on a subset.

#include "smoothed_least_squares.hpp"

namespace hullform::geometry::detail {

// Footpoint precision of the correction steps (see project_parameters()).
constexpr double kStepToleranceMm = 1e-5;
// The parameters have stopped moving when no point's moved by this much (mm along the plate).
constexpr double kStillMm = 1e-9;
// The largest net whose parameter correction weighs the residuals (see correct()), and the
// fewest points per control point it needs: the sliding it allows is held by the data alone,
// and a net the data hardly fix (1435 points into 30 x 30) slides into the noise.
constexpr std::size_t kMaxWeightedUnknowns = 400;
constexpr std::size_t kMinPointsPerUnknown = 16;

// Footpoints of all points on `surface`, warm from their current parameters, which they
// replace; returns the distances. Points with a pin get their footpoint on the edge that holds
// them. `step_tolerance_mm` as FootpointSolver::project: a correction step needs no last
// digit (a footpoint off by e along the surface changes the distance by about e^2 / distance);
// the reported residual takes every point free, at full precision (0).
std::vector<double> project_parameters(const BSplineSurface& surface, std::span<const Vec3> points,
                                       Parameters& params, int threads, double step_tolerance_mm);

struct Residual {
  double sum_sq_mm2 = 0;
  double max_mm = 0;
};

Residual residual_of(const std::vector<double>& distance_mm);

// What parameter correction needs besides the points.
struct Correction {
  const LeastSquares* least_squares = nullptr;
  double smoothing = 0;
  double fairing = 0;    // SurfaceFitOptions::fairing
  double area_mm2 = 0;   // of the plate, for the fairing weight
  double tolerance = 0;  // SurfaceFitOptions::correction_tolerance
  int max_fits = 1;
  bool newton_shortcut = true;  // SurfaceFitOptions::newton_shortcut
  int threads = 0;
  Vec2 mm_per_unit = Vec2::Ones();    // of u and v: how far a parameter step moves a point
  Vec3 plane_normal = Vec3::UnitZ();  // C's best-fit plane's: the energies' "height"
  // Whether the correction may reparameterise (see correct()); false keeps the plain refits,
  // for parameters that are the base surface's own (the design's: what RD is measured in).
  bool reparameterise = true;
};

struct Corrected {
  BSplineSurface surface;
  Residual residual;
  double noise_variance_mm2 = 0;  // sigma^2 as the last fit's residuals show it
  int fits = 0;
};

// Parameter correction: fit, re-project the points on the fit (warm from their last
// parameters), refit, until a fit lowers the sum of squared residuals by less than
// `tolerance` times the noise the fit itself carries (sigma^2 x control points: what is left
// is well below the fit's own noise), the parameters stop moving (less than kStillMm), or
// after max_fits fits. The fits have no fairing until the corrections settle; the residuals
// then give sigma (the noise, not the parameters' error), and the corrections go on with the
// fairing at that sigma until they settle again; where that raises the RMS residual by more
// than 5 % the fairing is cut and they start again from the unfaired fit.
//
// Refitting at the footpoints alone (each point's whole residual against the surface) stalls
// where the parameters are off by a smooth reparameterisation: the surface the fit gives for
// them fits as well as the true one, and the footpoints on it hardly move. Each point's
// residual is along the normal at its footpoint, so what pins the surface there is the
// tangential part of the residual, which the true surface does not need to be zero at the
// wrong parameters; weighing the tangential part by mu < 1 lets the surface slide along itself
// to where the normal distances vanish (mu -> 0 is Gauss-Newton on the distances, whose
// convergence is quadratic where the data fit exactly). mu goes down by 10 after a fit that
// lowers the sum of squared distances and up by 10 after one that does not, which is then
// undone (Levenberg-Marquardt); mu = 1 is the plain refit. Points held on an edge weigh the
// residual along the edge only by mu. Nets of more than kMaxWeightedUnknowns control points
// (the weighted system couples x, y and z: 27 times the factorisation; at 30 x 30 the fit of
// 10^6 points took 2.4 times as long), with fewer than kMinPointsPerUnknown points per control
// point, and corrections that may not reparameterise, refit plainly.
// Leaves `params` at the footpoints on the returned surface.
Result<Corrected> correct(const Correction& c, std::span<const Vec3> points, Parameters& params);

// A scan of more than 2 x subset_size points: corrected on a subset and fitted whole
// (correct_on_subset), worked on as a copy sorted by span (span_positions). Returns the fit
// and each point's distance to it at its exact footpoint, which `params` become (all free, in
// input order).
Result<std::pair<Corrected, std::vector<double>>> fit_large_scan(const Correction& c,
                                                                 std::span<const Vec3> points,
                                                                 Parameters& params,
                                                                 std::size_t subset_size);

}  // namespace hullform::geometry::detail
