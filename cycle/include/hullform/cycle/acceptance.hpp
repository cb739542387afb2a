#pragma once
/// \file
/// When a scanned plate is done: its shape's deviation from the design over the plate's own
/// points, at the least-squares placement and, when that misses, at the minimax placement or
/// one between the two. A plate is within tolerance when some rigid placement puts it within
/// both the largest and the RMS deviation allowed, not only the least-squares one.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include "hullform/core/result.hpp"
#include "hullform/geometry/footpoint.hpp"
#include "hullform/geometry/registration.hpp"

namespace hullform::cycle {

/// The shop's acceptance: both must hold (a shipyard accepts about 10 mm).
struct Tolerance {
  double max_mm = 10.0;  ///< largest |deviation| of the shape
  double rms_mm = 3.0;   ///< RMS of the deviations
};

/// A placement's acceptance figures over the plate's points (scanner outliers left out). The
/// deviation is geometry::shape_deviation_mm: a point past the design's outline counts its
/// height above the tangent plane at the edge, not how far the plate overhangs the outline
/// (outline is not changed by heating; counted as deviation it held a hull plate at 14 mm with
/// 5 mm of shape error there).
struct ShapeFigures {
  double max_mm = 0.0;
  double rms_mm = 0.0;
  std::size_t points = 0;  ///< the points counted (the scan's less its outliers)
};

[[nodiscard]] inline bool within(const ShapeFigures& figures, const Tolerance& tolerance) {
  return figures.max_mm <= tolerance.max_mm && figures.rms_mm <= tolerance.rms_mm;
}

/// Where a plate was found within tolerance.
enum class AcceptedAt {
  None,          ///< no placement tried puts it within
  LeastSquares,  ///< the compare's own placement (smallest RMS)
  Minimax,       ///< the smallest largest deviation
  Between,       ///< a placement on the way from least squares to minimax
};

/// "least squares", "minimax", "between"; "" for None (the loop's JSON `accepted_at`).
[[nodiscard]] const char* to_string(AcceptedAt at);

/// How far past the largest deviation allowed the least-squares placement may leave a plate
/// (with its RMS within) for the minimax placement to be tried. A bound on the cost (0.5-1 s
/// on a loop's scan, spent on a plate that will be heated anyway), not a property of plates:
/// the largest cut in 25 runs of the shipped scenarios at five seeds was 13.7 to 7.0 mm, and
/// it put that plate within.
inline constexpr double kMinimaxReach = 1.5;

struct Acceptance {
  ShapeFigures least_squares;           ///< the figures of the paper's Table 1
  std::optional<ShapeFigures> minimax;  ///< when it was tried (least squares just missed)
  AcceptedAt at = AcceptedAt::None;
  std::optional<ShapeFigures> accepted;  ///< the figures at `at`; empty when None

  [[nodiscard]] bool within_tolerance() const { return at != AcceptedAt::None; }
};

/// The figures of `scan` (scan frame) placed into the design by `design_from_scan`, skipping
/// points whose `outlier` flag is set (same size as `scan`). Projects every point on `design`.
[[nodiscard]] ShapeFigures figures_at(const geometry::FootpointSolver& design,
                                      std::span<const geometry::Vec3> scan,
                                      const Eigen::Isometry3d& design_from_scan,
                                      std::span<const std::uint8_t> outlier, int threads = 0);

/// Whether some placement puts `scan` within `tolerance`, given the compare's least-squares
/// `registration` of it on `design` (its footpoints are reused for the least-squares figures).
/// When least squares leaves the RMS within and the largest deviation over by at most
/// kMinimaxReach, the minimax placement is found (geometry::RegistrationMethod::Minimax,
/// started at least squares) and, if its RMS is over, placements between the two: both
/// figures are convex in a small rigid motion (a largest and an RMS of distances nearly
/// affine in it), so on the way from least squares (share 0) to minimax (share 1) each lies
/// below the chord between its ends; the chords say where both can hold, and the exact figures
/// there decide.
///
/// `outlier` flags the scanner's stray returns (same size as `scan`). Errors: the minimax
/// registration's, and InvalidInput when `outlier` or the registration's footpoints do not
/// match the scan's size.
[[nodiscard]] Result<Acceptance> accept_by_placement(
    const geometry::FootpointSolver& design, std::span<const geometry::Vec3> scan,
    const geometry::RegistrationResult& registration, std::span<const std::uint8_t> outlier,
    const Tolerance& tolerance, int threads = 0);

}  // namespace hullform::cycle
