#include "hullform/geometry/deviation.hpp"

#include <algorithm>
#include <cmath>

namespace hullform::geometry {

double percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  q = std::clamp(q, 0.0, 100.0);
  // Linear interpolation between closest ranks (NumPy's default "linear" method).
  const double rank = q / 100.0 * static_cast<double>(values.size() - 1);
  const auto lower = static_cast<std::size_t>(std::floor(rank));
  const std::size_t upper = std::min(lower + 1, values.size() - 1);
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(lower),
                   values.end());
  const double low = values[lower];
  if (upper == lower) return low;
  const double high = *std::min_element(values.begin() + static_cast<std::ptrdiff_t>(upper),
                                        values.end());
  return low + (rank - static_cast<double>(lower)) * (high - low);
}

DeviationStats deviation_stats(std::span<const double> signed_distances_mm, int histogram_bins) {
  DeviationStats stats;
  stats.count = signed_distances_mm.size();
  if (stats.count == 0) return stats;
  std::vector<double> distances;
  distances.reserve(stats.count);
  double sum_squares = 0;
  double sum_signed = 0;
  double sum_abs = 0;
  stats.min_signed_mm = signed_distances_mm.front();
  stats.max_signed_mm = signed_distances_mm.front();
  for (double d : signed_distances_mm) {
    const double a = std::abs(d);
    distances.push_back(a);
    sum_squares += a * a;
    sum_signed += d;
    sum_abs += a;
    stats.max_mm = std::max(stats.max_mm, a);
    stats.min_signed_mm = std::min(stats.min_signed_mm, d);
    stats.max_signed_mm = std::max(stats.max_signed_mm, d);
  }
  const auto n = static_cast<double>(stats.count);
  stats.rms_mm = std::sqrt(sum_squares / n);
  stats.mean_signed_mm = sum_signed / n;
  stats.mean_abs_mm = sum_abs / n;
  stats.p50_mm = percentile(distances, 50);
  stats.p90_mm = percentile(distances, 90);
  stats.p95_mm = percentile(distances, 95);
  stats.p99_mm = percentile(distances, 99);

  Histogram& h = stats.histogram;
  const int bins = std::max(1, histogram_bins);
  h.min_mm = stats.min_signed_mm;
  h.max_mm = stats.max_signed_mm;
  if (h.max_mm <= h.min_mm) h.max_mm = h.min_mm + 1e-9;  // all equal: one populated bin
  h.counts.assign(static_cast<std::size_t>(bins), 0);
  const double width = h.bin_width_mm();
  for (double d : signed_distances_mm) {
    auto bin = static_cast<std::ptrdiff_t>(std::floor((d - h.min_mm) / width));
    bin = std::clamp<std::ptrdiff_t>(bin, 0, bins - 1);
    ++h.counts[static_cast<std::size_t>(bin)];
  }
  return stats;
}

DeviationStats deviation_stats(std::span<const Footpoint> footpoints, int histogram_bins) {
  std::vector<double> signed_distances;
  signed_distances.reserve(footpoints.size());
  for (const Footpoint& fp : footpoints) signed_distances.push_back(fp.signed_distance_mm);
  return deviation_stats(std::span<const double>(signed_distances), histogram_bins);
}

double shape_deviation_mm(const Footpoint& footpoint, const Vec3& point) {
  if (footpoint.region == FootpointRegion::Interior) return footpoint.distance_mm;
  return std::abs(footpoint.normal.dot(point - footpoint.point));
}

}  // namespace hullform::geometry
