#pragma once
/// \file
/// Deviation statistics over a set of footpoints (or signed deviations): the numbers a
/// shipyard accepts a plate by.

#include <span>
#include <vector>

#include "hullform/geometry/footpoint.hpp"

namespace hullform::geometry {

/// A histogram of signed deviation with equal-width bins over [min_mm, max_mm].
struct Histogram {
  double min_mm = 0;
  double max_mm = 0;
  std::vector<std::size_t> counts;
  [[nodiscard]] double bin_width_mm() const {
    return counts.empty() ? 0.0 : (max_mm - min_mm) / static_cast<double>(counts.size());
  }
};

/// Statistics of minimum distances (unsigned) and signed deviations.
struct DeviationStats {
  std::size_t count = 0;
  double max_mm = 0;          ///< max of minimum distances
  double rms_mm = 0;          ///< root mean square of distances
  double mean_signed_mm = 0;  ///< mean of signed distances
  double mean_abs_mm = 0;     ///< mean of distances
  double min_signed_mm = 0;   ///< most negative signed distance
  double max_signed_mm = 0;   ///< most positive signed distance
  double p50_mm = 0;          ///< percentiles of distance (linear interpolation)
  double p90_mm = 0;
  double p95_mm = 0;
  double p99_mm = 0;
  Histogram histogram;  ///< of signed distance
};

/// Percentile q in [0, 100] of values (linear interpolation between order statistics);
/// 0 for an empty set.
[[nodiscard]] double percentile(std::vector<double> values, double q);

/// Statistics from signed distances (|d| is the distance). Empty input gives count = 0 and zeros.
[[nodiscard]] DeviationStats deviation_stats(std::span<const double> signed_distances_mm,
                                             int histogram_bins = 20);
/// Statistics from footpoints.
[[nodiscard]] DeviationStats deviation_stats(std::span<const Footpoint> footpoints,
                                             int histogram_bins = 20);

/// The deviation of `point` from a surface's shape rather than from its outline: the distance
/// to its footpoint, except past the surface's boundary (a footpoint on an edge or a corner),
/// where it is the distance from the tangent plane there — how far the point lies beyond the
/// outline is left out. For acceptance of a formed plate, whose outline was cut before forming
/// and which heating does not move.
[[nodiscard]] double shape_deviation_mm(const Footpoint& footpoint, const Vec3& point);

/// Tuning of local_outliers.
struct LocalOutlierOptions {
  int neighbours = 12;  ///< nearest scan points (by footpoint) a point is judged against
  double sigmas = 6.0;  ///< gate, in robust sigmas of every point's difference from its own
  /// The gate is never narrower than this: below it a deviation field's own bending across a
  /// neighbourhood (about 1 mm on a plate 50-100 mm off its design) would pass for a stray
  /// return, and a return within 2 mm of its neighbours cannot move a 10 mm acceptance.
  double min_gate_mm = 2.0;
  int threads = 0;  ///< 0 = all hardware threads
};

/// Scanner outliers by local consistency. `heights_mm[i]` is point i's height off the surface
/// along its footpoint's normal (signed; past the outline the height above the edge's tangent
/// plane, as shape_deviation_mm measures, not the distance to the edge). A point is flagged (1)
/// when its height is farther than the gate from the plane through its neighbours' heights
/// (over the tangent plane at its footpoint; fitted once, then refitted without the neighbours
/// far off it). A shape error moves neighbours together and a plane follows its slope, so a
/// plate however far off its design flags nothing; a stray return 20 mm off its neighbours is
/// flagged wherever it lies. Fewer points than neighbours + 1: nothing is flagged.
[[nodiscard]] std::vector<char> local_outliers(std::span<const Footpoint> footpoints,
                                               std::span<const double> heights_mm,
                                               const LocalOutlierOptions& options = {});

}  // namespace hullform::geometry
