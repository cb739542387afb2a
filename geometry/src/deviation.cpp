#include "hullform/geometry/deviation.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

#include "hullform/core/expects.hpp"
#include "parallel.hpp"
#include "point_index.hpp"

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
  const double high =
      *std::min_element(values.begin() + static_cast<std::ptrdiff_t>(upper), values.end());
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

namespace {

// What local_outliers needs of a point besides its position: the normal at its footpoint and
// its height along it.
struct Sample {
  Vec3 normal;
  double height_mm;
};

// The median of values (reordered in place).
double median_in_place(std::vector<double>& values) {
  if (values.empty()) return 0.0;
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

// The plane through a point's neighbours' heights; buffers kept between points.
class NeighbourPlane {
 public:
  // The height at point `at`'s footpoint of the plane through the neighbours' heights over that
  // footpoint's tangent plane, fitted so that stray neighbours do not tilt it: from the level
  // plane at their median height (a third of them may be stray), least squares on the
  // neighbours within three median distances of the last plane.
  double height_at(const std::vector<Vec3>& points, const std::vector<Sample>& samples,
                   std::size_t at, std::span<const std::uint32_t> neighbours) {
    const Sample& centre = samples[at];
    const Vec3 a = centre.normal.unitOrthogonal();
    const Vec3 b = centre.normal.cross(a);
    rows_.clear();
    values_.clear();
    for (std::uint32_t j : neighbours) {
      if (j == at) continue;
      const Vec3 offset = points[j] - points[at];
      rows_.emplace_back(1.0, offset.dot(a), offset.dot(b));
      values_.push_back(samples[j].height_mm);
    }
    scratch_ = values_;
    Eigen::Vector3d plane(median_in_place(scratch_), 0.0, 0.0);
    off_.resize(rows_.size());
    for (int round = 0; round < 3; ++round) {
      for (std::size_t k = 0; k < rows_.size(); ++k)
        off_[k] = std::abs(values_[k] - rows_[k].dot(plane));
      scratch_ = off_;
      const double cut = std::max(3.0 * median_in_place(scratch_), 1e-6);
      Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
      Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
      for (std::size_t k = 0; k < rows_.size(); ++k) {
        if (off_[k] > cut) continue;
        normal += rows_[k] * rows_[k].transpose();
        rhs += values_[k] * rows_[k];
      }
      const Eigen::LDLT<Eigen::Matrix3d> solve(normal);
      // Neighbours in a line (a single scan row) fix no plane: keep the last one.
      if (solve.info() != Eigen::Success || !(solve.rcond() > 1e-9)) break;
      plane = solve.solve(rhs);
    }
    return plane(0);
  }

 private:
  std::vector<Eigen::Vector3d> rows_;  // (1, x, y) over the tangent plane, mm
  std::vector<double> values_, off_, scratch_;
};

// The footpoints' indices in row order of a grid over their two widest axes, about 16 a
// cell (a million scattered points in scan order took 14 times as long as a hundred
// thousand: every query and its neighbours missed the cache).
std::vector<std::uint32_t> grid_order(std::span<const Footpoint> footpoints) {
  Vec3 low = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 high = -low;
  for (const Footpoint& f : footpoints) low = low.cwiseMin(f.point), high = high.cwiseMax(f.point);
  const Vec3 extent = (high - low).cwiseMax(1e-9);
  int wide = 0, next = 1;
  for (int axis = 0; axis < 3; ++axis) {
    if (extent[axis] > extent[wide]) wide = axis;
  }
  for (int axis = 0; axis < 3; ++axis) {
    if (axis != wide && (next == wide || extent[axis] > extent[next])) next = axis;
  }
  const double cell_mm =
      std::sqrt(extent[wide] * extent[next] * 16.0 / static_cast<double>(footpoints.size()));
  // A cell count along an axis; a point off the grid (not finite) goes to cell 0.
  const auto cells = [cell_mm](double along_mm) -> std::uint64_t {
    const double cell = along_mm / cell_mm;
    return cell >= 0.0 && cell < 1e9 ? static_cast<std::uint64_t>(cell) : 0;
  };
  const std::uint64_t across = cells(extent[wide]) + 1;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(footpoints.size());
  for (std::size_t i = 0; i < footpoints.size(); ++i) {
    const Vec3 from = footpoints[i].point - low;
    keyed[i] = {cells(from[next]) * across + cells(from[wide]), static_cast<std::uint32_t>(i)};
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<std::uint32_t> order(keyed.size());
  for (std::size_t k = 0; k < keyed.size(); ++k) order[k] = keyed[k].second;
  return order;
}

}  // namespace

std::vector<char> local_outliers(std::span<const Footpoint> footpoints,
                                 std::span<const double> heights_mm,
                                 const LocalOutlierOptions& options) {
  HF_EXPECTS(heights_mm.size() == footpoints.size());
  std::vector<char> flagged(footpoints.size(), 0);
  const auto wanted = static_cast<std::size_t>(std::max(options.neighbours, 3)) + 1;
  if (footpoints.size() < wanted) return flagged;
  // In grid order, compact: neighbouring queries touch neighbouring memory.
  const std::vector<std::uint32_t> order = grid_order(footpoints);
  PointCloud cloud;
  cloud.points.resize(order.size());
  std::vector<Sample> samples(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) {
    const Footpoint& f = footpoints[order[k]];
    cloud.points[k] = f.point;
    samples[k] = {f.normal, heights_mm[order[k]]};
  }
  PointTree tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  tree.buildIndex();
  std::vector<double> magnitude(samples.size());  // in grid order
  detail::parallel_for_chunks(
      samples.size(), options.threads, [&](std::size_t begin, std::size_t end) {
        NeighbourPlane plane;
        std::vector<std::uint32_t> index(wanted);
        std::vector<double> squared_mm2(wanted);
        for (std::size_t k = begin; k < end; ++k) {
          const std::size_t found =
              tree.knnSearch(cloud.points[k].data(), wanted, index.data(), squared_mm2.data());
          const std::span<const std::uint32_t> neighbours(index.data(), found);
          magnitude[k] = std::abs(samples[k].height_mm -
                                  plane.height_at(cloud.points, samples, k, neighbours));
        }
      });
  std::vector<double> scratch = magnitude;
  const double gate_mm =
      std::max(options.sigmas * 1.4826 * median_in_place(scratch), options.min_gate_mm);
  for (std::size_t k = 0; k < magnitude.size(); ++k)
    flagged[order[k]] = magnitude[k] > gate_mm ? 1 : 0;
  return flagged;
}

}  // namespace hullform::geometry
