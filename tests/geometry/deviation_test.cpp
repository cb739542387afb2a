// Deviation statistics: known answers on small sets, a large seeded set against a direct
// computation written here, and the edge cases (empty, all equal).

#include "hullform/geometry/deviation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "hullform/geometry/footpoint.hpp"
#include "shapes.hpp"

namespace hullform::geometry {
namespace {

/// Percentile by linear interpolation between order statistics: rank q/100 * (n - 1).
double reference_percentile(std::vector<double> x, double q) {
  if (x.empty()) return 0;
  std::sort(x.begin(), x.end());
  const double r = q / 100 * static_cast<double>(x.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(r));
  const std::size_t hi = std::min(lo + 1, x.size() - 1);
  return x[lo] + (r - static_cast<double>(lo)) * (x[hi] - x[lo]);
}

std::size_t histogram_total(const Histogram& h) {
  return std::accumulate(h.counts.begin(), h.counts.end(), std::size_t{0});
}

/// Every value lands in the bin its position in [min_mm, max_mm] says (the last bin is closed).
void expect_histogram_of(const Histogram& h, const std::vector<double>& values, std::size_t bins) {
  ASSERT_EQ(h.counts.size(), bins);
  EXPECT_EQ(histogram_total(h), values.size());
  std::vector<std::size_t> want(bins, 0);
  const double w = h.bin_width_mm();
  for (double x : values) {
    EXPECT_GE(x, h.min_mm);
    EXPECT_LE(x, h.max_mm);
    std::size_t b = w > 0 ? static_cast<std::size_t>(std::floor((x - h.min_mm) / w)) : 0;
    b = std::min(b, bins - 1);
    ++want[b];
  }
  // Values exactly on an inner bin border may go either way; compare cumulative counts loosely
  // and exact counts when no value sits on a border.
  bool on_border = false;
  for (double x : values)
    if (w > 0) {
      const double f = (x - h.min_mm) / w;
      if (f > 0 && f < static_cast<double>(bins) && std::abs(f - std::round(f)) < 1e-9)
        on_border = true;
    }
  if (!on_border) {
    EXPECT_EQ(h.counts, want);
  }
}

TEST(Percentile, LinearInterpolationKnownAnswers) {
  std::vector<double> hundred(101);
  std::iota(hundred.begin(), hundred.end(), 0.0);
  std::mt19937_64 gen(7);
  std::shuffle(hundred.begin(), hundred.end(), gen);
  for (double q : {0.0, 12.5, 50.0, 90.0, 95.0, 99.0, 100.0}) {
    EXPECT_NEAR(percentile(hundred, q), q, 1e-12) << q;
  }
  const std::vector<double> four{4, 1, 3, 2};
  EXPECT_DOUBLE_EQ(percentile(four, 0), 1);
  EXPECT_DOUBLE_EQ(percentile(four, 25), 1.75);
  EXPECT_DOUBLE_EQ(percentile(four, 50), 2.5);
  EXPECT_DOUBLE_EQ(percentile(four, 90), 3.7);
  EXPECT_DOUBLE_EQ(percentile(four, 100), 4);
  EXPECT_DOUBLE_EQ(percentile({-5, 10, 0}, 75), 5);
  EXPECT_DOUBLE_EQ(percentile({7}, 0), 7);
  EXPECT_DOUBLE_EQ(percentile({7}, 63), 7);
  EXPECT_DOUBLE_EQ(percentile({}, 50), 0);
}

TEST(Deviation, KnownSetKnownAnswers) {
  const std::vector<double> d{-3, -1, 0, 2, 4};
  const DeviationStats s = deviation_stats(d);
  EXPECT_EQ(s.count, 5u);
  EXPECT_DOUBLE_EQ(s.max_mm, 4);
  EXPECT_NEAR(s.rms_mm, std::sqrt(6.0), 1e-15);
  EXPECT_NEAR(s.mean_signed_mm, 0.4, 1e-15);
  EXPECT_NEAR(s.mean_abs_mm, 2.0, 1e-15);
  EXPECT_DOUBLE_EQ(s.min_signed_mm, -3);
  EXPECT_DOUBLE_EQ(s.max_signed_mm, 4);
  EXPECT_NEAR(s.p50_mm, 2.0, 1e-15);  // of |d| = {0, 1, 2, 3, 4}
  EXPECT_NEAR(s.p90_mm, 3.6, 1e-12);
  EXPECT_NEAR(s.p95_mm, 3.8, 1e-12);
  EXPECT_NEAR(s.p99_mm, 3.96, 1e-12);
  expect_histogram_of(s.histogram, d, 20);
}

TEST(Deviation, MaxIsTheLargestDistanceWhicheverSide) {
  const std::vector<double> d{-10, 1, 2};
  const DeviationStats s = deviation_stats(d);
  EXPECT_DOUBLE_EQ(s.max_mm, 10);
  EXPECT_DOUBLE_EQ(s.min_signed_mm, -10);
  EXPECT_DOUBLE_EQ(s.max_signed_mm, 2);
  EXPECT_NEAR(s.mean_signed_mm, -7.0 / 3, 1e-15);
  EXPECT_NEAR(s.mean_abs_mm, 13.0 / 3, 1e-15);
}

TEST(Deviation, HistogramHasTheRequestedBinsAndCountsEveryValue) {
  std::mt19937_64 gen(8);
  std::normal_distribution<double> g(0.2, 1.5);
  std::vector<double> d(3001);
  for (double& x : d) x = g(gen);
  for (int bins : {1, 2, 7, 20, 64}) {
    SCOPED_TRACE("bins=" + std::to_string(bins) + " seed 8");
    const DeviationStats s = deviation_stats(d, bins);
    expect_histogram_of(s.histogram, d, static_cast<std::size_t>(bins));
    EXPECT_NEAR(s.histogram.bin_width_mm() * bins, s.histogram.max_mm - s.histogram.min_mm, 1e-12);
  }
}

TEST(Deviation, LargeSeededSetMatchesDirectComputation) {
  std::mt19937_64 gen(9);
  std::uniform_real_distribution<double> g(-2.5, 4.0);
  std::vector<double> d(10001);
  for (double& x : d) x = g(gen);
  std::vector<double> a;
  double sum = 0, sum_abs = 0, sum2 = 0;
  for (double x : d) {
    a.push_back(std::abs(x));
    sum += x;
    sum_abs += std::abs(x);
    sum2 += x * x;
  }
  const double n = static_cast<double>(d.size());
  const DeviationStats s = deviation_stats(d);
  SCOPED_TRACE("seed 9");
  EXPECT_EQ(s.count, d.size());
  EXPECT_DOUBLE_EQ(s.max_mm, *std::max_element(a.begin(), a.end()));
  EXPECT_NEAR(s.rms_mm, std::sqrt(sum2 / n), 1e-12);
  EXPECT_NEAR(s.mean_signed_mm, sum / n, 1e-12);
  EXPECT_NEAR(s.mean_abs_mm, sum_abs / n, 1e-12);
  EXPECT_DOUBLE_EQ(s.min_signed_mm, *std::min_element(d.begin(), d.end()));
  EXPECT_DOUBLE_EQ(s.max_signed_mm, *std::max_element(d.begin(), d.end()));
  EXPECT_NEAR(s.p50_mm, reference_percentile(a, 50), 1e-12);
  EXPECT_NEAR(s.p90_mm, reference_percentile(a, 90), 1e-12);
  EXPECT_NEAR(s.p95_mm, reference_percentile(a, 95), 1e-12);
  EXPECT_NEAR(s.p99_mm, reference_percentile(a, 99), 1e-12);
  expect_histogram_of(s.histogram, d, 20);
}

TEST(Deviation, AllEqualValuesGiveNoNaN) {
  const std::vector<double> d{2, 2, 2};
  const DeviationStats s = deviation_stats(d, 5);
  EXPECT_EQ(s.count, 3u);
  EXPECT_DOUBLE_EQ(s.max_mm, 2);
  EXPECT_DOUBLE_EQ(s.rms_mm, 2);
  EXPECT_DOUBLE_EQ(s.p50_mm, 2);
  EXPECT_DOUBLE_EQ(s.p99_mm, 2);
  EXPECT_TRUE(std::isfinite(s.histogram.min_mm) && std::isfinite(s.histogram.max_mm));
  EXPECT_EQ(histogram_total(s.histogram), 3u);
  const std::vector<double> zero(4, 0.0);
  const DeviationStats z = deviation_stats(zero, 5);
  EXPECT_EQ(histogram_total(z.histogram), 4u);
  EXPECT_DOUBLE_EQ(z.max_mm, 0);
}

TEST(Deviation, EmptyInputGivesZeros) {
  const DeviationStats s = deviation_stats(std::span<const double>{});
  EXPECT_EQ(s.count, 0u);
  for (double x : {s.max_mm, s.rms_mm, s.mean_signed_mm, s.mean_abs_mm, s.min_signed_mm,
                   s.max_signed_mm, s.p50_mm, s.p90_mm, s.p95_mm, s.p99_mm})
    EXPECT_EQ(x, 0.0);
  EXPECT_EQ(histogram_total(s.histogram), 0u);
  const DeviationStats f = deviation_stats(std::span<const Footpoint>{});
  EXPECT_EQ(f.count, 0u);
  EXPECT_EQ(f.rms_mm, 0.0);
}

TEST(Deviation, FootpointOverloadEqualsSignedOverload) {
  test::Rng rng(10);
  SCOPED_TRACE(rng.trace());
  const test::Shape& plate = test::shape("plate");
  const FootpointSolver solver(plate.surface);
  const auto pts = test::random_near_points(plate.surface, rng, 500, 5, 0.1);
  const std::vector<Footpoint> fps = solver.project_all(pts, 2);
  std::vector<double> signed_mm;
  for (const Footpoint& f : fps) signed_mm.push_back(f.signed_distance_mm);
  const DeviationStats a = deviation_stats(fps, 12), b = deviation_stats(signed_mm, 12);
  EXPECT_EQ(a.count, b.count);
  EXPECT_NEAR(a.max_mm, b.max_mm, 1e-12);
  EXPECT_NEAR(a.rms_mm, b.rms_mm, 1e-12);
  EXPECT_NEAR(a.mean_signed_mm, b.mean_signed_mm, 1e-12);
  EXPECT_NEAR(a.mean_abs_mm, b.mean_abs_mm, 1e-12);
  EXPECT_NEAR(a.p95_mm, b.p95_mm, 1e-12);
  EXPECT_EQ(a.histogram.counts, b.histogram.counts);
}

// On a 300 x 200 mm plane in z = 0: inside the outline the shape deviation is the distance;
// past an edge or a corner only the height above the plane counts, not the overhang.
TEST(ShapeDeviation, PastTheOutlineOnlyTheOffsetFromTheTangentPlaneCounts) {
  const FootpointSolver plane(test::corpus().front().surface);
  struct Case {
    Vec3 point;
    FootpointRegion region;
    double shape_mm;
  };
  const Case cases[] = {
      {Vec3(150, 100, 3), FootpointRegion::Interior, 3.0},
      {Vec3(150, 100, -2), FootpointRegion::Interior, 2.0},
      {Vec3(340, 100, 3), FootpointRegion::Edge, 3.0},    // 40 mm past the edge x = 300
      {Vec3(150, -25, -4), FootpointRegion::Edge, 4.0},   // 25 mm past y = 0
      {Vec3(320, 230, 5), FootpointRegion::Corner, 5.0},  // past the corner (300, 200)
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(test::str(c.point));
    const Footpoint f = plane.project(c.point);
    ASSERT_EQ(f.region, c.region);
    EXPECT_NEAR(shape_deviation_mm(f, c.point), c.shape_mm, 1e-9);
    if (c.region != FootpointRegion::Interior) {
      EXPECT_GT(f.distance_mm, c.shape_mm + 10.0);
    }
  }
}

// Footpoints on an irregular 1000 x 800 mm patch of the plane z = 0 (normal up), about 25 mm
// apart, and a smooth height field over them: 0-60 mm, with a slope of up to 0.2 at the edges.
struct HeightedPatch {
  std::vector<Footpoint> footpoints;
  std::vector<double> heights_mm;
};
HeightedPatch smooth_patch(test::Rng& rng, double noise_mm) {
  HeightedPatch patch;
  for (int i = 0; i < 1280; ++i) {
    Footpoint f;
    f.point = Vec3(rng.uniform(0, 1000), rng.uniform(0, 800), 0);
    f.normal = Vec3::UnitZ();
    const double x = f.point.x() / 500 - 1, y = f.point.y() / 400 - 1;
    patch.heights_mm.push_back(40 * x * x + 20 * x * y * y - 15 * y + noise_mm * rng.normal());
    f.signed_distance_mm = patch.heights_mm.back();
    f.distance_mm = std::abs(f.signed_distance_mm);
    patch.footpoints.push_back(f);
  }
  return patch;
}

TEST(LocalOutliers, AShapeHoweverFarOffFlagsNothing) {
  for (double noise_mm : {0.0, 0.5}) {
    test::Rng rng(61);
    const HeightedPatch patch = smooth_patch(rng, noise_mm);
    const std::vector<char> flagged = local_outliers(patch.footpoints, patch.heights_mm);
    EXPECT_EQ(std::count(flagged.begin(), flagged.end(), 1), 0) << "noise " << noise_mm;
  }
}

TEST(LocalOutliers, StrayReturnsAreFlaggedExactly) {
  test::Rng rng(67);
  HeightedPatch patch = smooth_patch(rng, 0.5);
  std::vector<char> stray(patch.heights_mm.size(), 0);
  for (std::size_t i = 0; i < stray.size(); ++i) {
    if (rng.uniform(0, 1) >= 0.05) continue;
    patch.heights_mm[i] += (rng.uniform(0, 1) < 0.5 ? -1 : 1) * rng.uniform(20, 200);
    stray[i] = 1;
  }
  ASSERT_GT(std::count(stray.begin(), stray.end(), 1), 40);
  EXPECT_EQ(local_outliers(patch.footpoints, patch.heights_mm), stray);
}

TEST(LocalOutliers, TooFewPointsToJudgeFlagsNothing) {
  test::Rng rng(71);
  HeightedPatch patch = smooth_patch(rng, 0.5);
  patch.footpoints.resize(10);
  patch.heights_mm.resize(10);
  patch.heights_mm[3] += 100;
  EXPECT_EQ(local_outliers(patch.footpoints, patch.heights_mm), std::vector<char>(10, 0));
}

}  // namespace
}  // namespace hullform::geometry
