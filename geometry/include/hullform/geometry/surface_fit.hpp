#pragma once
/// \file
/// The measured surface RD (Park, Shin & Ko 2007 §5.2.1): scan points C approximated by a
/// clamped B-spline surface in the least-squares sense. Parameters come from the chordal
/// method for organised scans (profiles) or from the base-surface method of Ma & Kruth (the
/// points' footpoints on a base surface such as the design RA, or on C's best-fit plane) for
/// unorganised ones; a smoothing energy holds the surface where data are missing and, weighed
/// by the scan's noise, keeps the noise out of the coefficients the data fix worst; parameter
/// correction re-projects the points on the fit and refits, letting the surface slide along
/// itself (Levenberg-Marquardt towards Gauss-Newton on the distances) where the starting
/// parameters are a guess, until the fit stops improving or the parameters stop moving: data
/// from a surface of the fit's own spline space come back exact. Lengths in mm.

#include <cstddef>
#include <optional>
#include <span>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::geometry {

/// How the scan points get their first (u, v).
enum class Parameterization {
  Automatic,    ///< Chordal when the points are organised as profiles, else BaseSurface
  Chordal,      ///< profiles as rows: u across profiles, v along them, by chord length
  BaseSurface,  ///< footpoints on SurfaceFitOptions::base_surface, or on C's best-fit plane
};

/// "automatic", "chordal", "base-surface" (the command line's spelling).
const char* to_string(Parameterization parameterization);

/// Everything the fit needs besides the points.
///
/// Both smoothing terms use one energy, E = integral of |S_uuu|^2 + 3 |S_uuv|^2 + 3 |S_uvv|^2 +
/// |S_vvv|^2 over the plate (derivatives in mm, so it is the same for any turn in the plane).
/// It is of third order so that it costs a curved plate nothing: it vanishes on every
/// quadratic surface, where the thin-plate energy of second order would flatten a bowl.
struct SurfaceFitOptions {
  int ctrl_u = 0;  ///< control points along u (at least degree_u + 1)
  int ctrl_v = 0;  ///< control points along v (at least degree_v + 1)
  int degree_u = 3;
  int degree_v = 3;
  Parameterization parameterization = Parameterization::Automatic;
  /// Clamped knot vectors (ctrl + degree + 1 values); unset = uniform on [0, 1].
  std::optional<std::vector<double>> knots_u;
  std::optional<std::vector<double>> knots_v;
  /// Base surface for the base-surface method (e.g. the design RA, in the scan's frame after
  /// registration; it should cover the scan). Null = C's best-fit plane. Not owned.
  const BSplineSurface* base_surface = nullptr;
  /// Weight of E in a Bezier span that holds no data, relative to the data of the scan's own
  /// density (dimensionless: the same for any size or density of scan). It fades to zero as
  /// a span's point count reaches 4 (p+1)(q+1), so where the data fix the surface it is not
  /// there; across holes and dropouts the surface is the one of least E that joins the data
  /// around them. 0 = off (a net with spans the data leave empty is then an error).
  double smoothing = 0.1;
  /// Weight of E over the whole plate as a prior that plates are smooth: the fit minimises
  /// sum |residual|^2 + fairing * sigma^2 * area * E, sigma being the scan's noise as the
  /// residuals show it once the corrections have settled without the prior (so exact data get
  /// none, a parameterisation still off does not pass for noise, and the weight against the
  /// data falls as the scan grows denser); then the corrections go on with it. Where it raises
  /// the RMS residual by more than 5 % the plate has shape it would take away: it is cut by 4
  /// (as often as max_corrections allows; none at last). With a base surface, whose footpoints
  /// are within the noise of the plate's own parameters, it comes in from the second fit, at the
  /// sigma of the fit before. It takes the noise out of the coefficients
  /// the data fix worst, at the corners. Chosen on 100 scans of the sample plate (1433 points,
  /// sigma 0.5 mm, its own 6 x 6 layout): the fit is within 0.7 mm max and 0.1 mm RMS of the true
  /// plate in 83 of them with 50, in 37 with 0 (25: 78, 100: 84). 0 = off.
  double fairing = 50.0;
  /// Fits (each followed by a re-projection of the points; undone steps count) at most.
  int max_corrections = 60;
  /// Stop correcting when a fit lowers the sum of squared residuals by less than this share of
  /// sigma^2 x (control points), the noise the fit itself carries: the parameters' remaining
  /// error is then well below the fit's own. (A relative change of the RMS cannot see that on
  /// a dense scan: at 10^6 points a 0.01 mm bias moves the RMS of 0.5 mm noise by 2e-4.)
  /// The corrections also stop when a Gauss-Newton step moves no point's parameters by 1e-9
  /// mm, or the RMS residual is below 1e-9 mm.
  double correction_tolerance = 0.1;
  /// Large scans (see fit_surface): the points outside the corrections' subset move to their
  /// footpoints on the subset's fit, for the fit of all points, by one Newton step where its
  /// error bound is below 1e-5 mm (one surface evaluation), else by the footpoint search to
  /// 1e-5 mm (two or more). false = the search for every point: slower, and on scans of the
  /// sample plate the same net to ~1e-8 mm (it is there to show that).
  bool newton_shortcut = true;
  int threads = 0;  ///< 0 = all cores; results do not depend on it

  /// Options that fit into `layout`'s net: its control counts, degrees and knots (--knots-like).
  [[nodiscard]] static SurfaceFitOptions like(const BSplineSurface& layout);
};

/// The fitted surface and how well it fits.
struct SurfaceFitResult {
  BSplineSurface surface;
  double max_mm = 0;   ///< largest distance from a point to `surface` (exact footpoints)
  double rms_mm = 0;   ///< RMS of those distances
  int iterations = 0;  ///< fits made (the first fit plus the parameter corrections)
  Parameterization used = Parameterization::BaseSurface;  ///< Chordal or BaseSurface
  std::size_t profiles = 0;      ///< profiles found in the scan (0: not organised)
  std::vector<Vec2> parameters;  ///< each point's footpoint (u, v) on `surface`, in input order
};

/// Where each profile of an ordered scan starts (index of its first point), or nullopt when
/// the points are not organised as profiles.
///
/// The rule, on the points projected into C's best-fit plane: a new profile starts where a
/// step does not clearly continue the profile (its component along the direction from the
/// profile's first point to the current one is less than half the step: a raster scan's jump
/// back, or a zigzag scan's turn), while a step forward, however long, stays in the profile
/// (a dropout or a hole). The scan counts as organised when it has at least 3 profiles, the
/// median profile holds at least 4 points, at least 90 % of the profiles hold between half
/// and twice the median count, and the profiles follow each other across the plate (their
/// centroids advance monotonically across the profile direction). A shuffled scan fails the
/// counts at once: its steps point anywhere, so its "profiles" hold one or two points.
[[nodiscard]] std::optional<std::vector<std::size_t>> find_profiles(std::span<const Vec3> points);

/// Fits a B-spline surface with the layout in `options` to `points` (C).
///
/// Chordal parameters hold the ends of every profile and the first and last profiles on the
/// domain's edges while the parameters are corrected, so RD ends where the scan does.
/// Base-surface parameters on the best-fit plane map the largest quadrilateral of the scan's
/// outline onto the domain: a sparse scan's outline is known only to its point spacing, and
/// RD's edges and corners are as uncertain (several mm at 1433 points on 949 x 799 mm).
/// Scans of more than 2 x max(20 000, 64 x control points) points run the corrections on an
/// evenly spread subset of that size, then fit all points once with the parameters that fit
/// gives them (and project them once more for the residual); they are worked on grouped by
/// Bezier span (sorted copies), and the parameters come back in input order.
///
/// Errors (InvalidInput): a point that is not finite, fewer points than control points, a
/// layout that is not valid (counts, degrees, knots), all points on one line, chordal asked
/// for points that are not profiles, or points that do not determine the net.
[[nodiscard]] Result<SurfaceFitResult> fit_surface(std::span<const Vec3> points,
                                                   const SurfaceFitOptions& options);

}  // namespace hullform::geometry
