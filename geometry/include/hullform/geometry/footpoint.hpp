#pragma once
/// \file
/// Footpoints CL(p, S) after Park, Shin & Ko 2007 §5.1.2: the point of a surface nearest a
/// point p over the closed parameter domain, considering interior critical points, the four
/// edges and the four corners. Always answers (no throw, no NaN for finite input), exact to
/// machine precision.

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::geometry {

/// Where on the closed domain a footpoint lies.
enum class FootpointRegion : std::uint8_t { Interior, Edge, Corner };

/// "interior", "edge" or "corner".
const char* to_string(FootpointRegion region);

/// One footpoint of a query point p.
struct Footpoint {
  double u = 0;
  double v = 0;
  Vec3 point = Vec3::Zero();      ///< S(u, v), mm
  Vec3 normal = Vec3::UnitZ();    ///< unit surface normal at (u, v) (limit normal if degenerate)
  double distance_mm = 0;         ///< |p - S(u, v)|
  double signed_distance_mm = 0;  ///< distance, negative when p lies behind the normal
  FootpointRegion region = FootpointRegion::Interior;
};

/// Tuning of the footpoint search; the defaults suit hull plates.
struct FootpointOptions {
  /// Seed samples per Bezier span along u and v (the spatial index's density).
  int samples_per_span = 4;
  /// At least this many samples along each direction, whatever the span count.
  int min_samples_per_direction = 12;
  /// Newton iterations before the search gives up improving (it still answers).
  int max_iterations = 60;
};

/// Repeated footpoint queries on one surface: builds a spatial index of surface samples once
/// (for cold seeds) and answers const queries, safe to call from many threads at once.
class FootpointSolver {
 public:
  explicit FootpointSolver(BSplineSurface surface, FootpointOptions options = {});
  ~FootpointSolver();
  FootpointSolver(FootpointSolver&&) noexcept;
  FootpointSolver& operator=(FootpointSolver&&) noexcept;
  FootpointSolver(const FootpointSolver&) = delete;
  FootpointSolver& operator=(const FootpointSolver&) = delete;

  [[nodiscard]] const BSplineSurface& surface() const;

  /// Cold query: seeds from the spatial index, then converges. A non-finite p gets the
  /// domain centre with distance NaN (only finite input is promised a finite answer).
  [[nodiscard]] Footpoint project(const Vec3& p) const;
  /// Warm query: starts from (u_hint, v_hint), e.g. the previous footpoint of an iterative
  /// caller whose point moved a little. Falls back to a cold seed when the hint is not finite.
  /// `step_tolerance_mm` > 0 stops Newton once its step is below that (an iterative caller's
  /// intermediate answers need not be exact to the last digit); 0 = machine precision.
  [[nodiscard]] Footpoint project(const Vec3& p, const Vec2& uv_hint,
                                  double step_tolerance_mm = 0.0) const;

  /// Cold batch over all cores (threads = 0: hardware concurrency). The result does not depend
  /// on the thread count: each point is answered independently.
  [[nodiscard]] std::vector<Footpoint> project_all(std::span<const Vec3> points,
                                                   int threads = 0) const;
  /// Warm batch: uv_hints[i] seeds points[i] (sizes must match); tolerance as for project.
  [[nodiscard]] std::vector<Footpoint> project_all(std::span<const Vec3> points,
                                                   std::span<const Vec2> uv_hints, int threads = 0,
                                                   double step_tolerance_mm = 0.0) const;

  /// Warm batch into the caller's buffer (out.size() == points.size()): the same answers as
  /// the warm project_all, without allocating a result (an iterative caller reuses one).
  void project_all_into(std::span<const Vec3> points, std::span<const Vec2> uv_hints,
                        std::span<Footpoint> out, int threads = 0,
                        double step_tolerance_mm = 0.0) const;

  /// Point and derivatives to second order at (u, v), by the solver's own fast evaluation
  /// (the same values as surface().derivatives, to rounding).
  [[nodiscard]] SurfaceDerivatives derivatives(double u, double v) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One-off footpoint (builds a solver; use FootpointSolver for many points).
[[nodiscard]] Footpoint closest_point(const BSplineSurface& surface, const Vec3& p);

}  // namespace hullform::geometry
