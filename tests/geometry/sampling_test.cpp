// Synthetic scans: deterministic for a seed, on the surface (or offset along the normal by
// the recorded noise), the placement applied, gridded profiles, noise with the requested sigma,
// random points uniform in area.

#include "hullform/geometry/sampling.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <vector>

#include "hullform/geometry/footpoint.hpp"
#include "shapes.hpp"

namespace hullform::geometry {
namespace {

using test::corpus;
using test::Shape;
using test::str;

bool same_bits(const SurfaceSample& a, const SurfaceSample& b) {
  return std::memcmp(a.point.data(), b.point.data(), 3 * sizeof(double)) == 0 &&
         std::memcmp(&a.u, &b.u, sizeof(double)) == 0 &&
         std::memcmp(&a.v, &b.v, sizeof(double)) == 0 &&
         std::memcmp(&a.noise_mm, &b.noise_mm, sizeof(double)) == 0;
}

TEST(Sampling, SameSeedGivesTheSameSamples) {
  const BSplineSurface& s = test::shape("plate").surface;
  for (bool grid : {false, true}) {
    SampleOptions o;
    o.count = 700;
    o.grid = grid;
    o.noise_sigma_mm = 0.2;
    o.seed = 42;
    const auto a = sample_surface(s, o), b = sample_surface(s, o);
    ASSERT_EQ(a.size(), b.size());
    int differing = 0;
    for (std::size_t i = 0; i < a.size(); ++i) differing += same_bits(a[i], b[i]) ? 0 : 1;
    EXPECT_EQ(differing, 0) << "grid=" << grid;
    o.seed = 43;
    const auto c = sample_surface(s, o);
    ASSERT_EQ(c.size(), a.size());
    int same = 0;
    for (std::size_t i = 0; i < a.size(); ++i) same += (a[i].point == c[i].point) ? 1 : 0;
    EXPECT_LT(same, static_cast<int>(a.size()) / 10)
        << "another seed must give other samples, grid=" << grid;
  }
}

TEST(Sampling, RandomModeGivesExactlyTheCount) {
  const BSplineSurface& s = test::shape("saddle").surface;
  for (std::size_t n : {1u, 17u, 1433u}) {
    SampleOptions o;
    o.count = n;
    o.seed = 5;
    EXPECT_EQ(sample_surface(s, o).size(), n);
  }
}

TEST(Sampling, NoiseFreeSamplesLieOnTheSurface) {
  for (const Shape& s : corpus()) {
    SCOPED_TRACE(s.name);
    for (bool grid : {false, true}) {
      SampleOptions o;
      o.count = 300;
      o.grid = grid;
      o.seed = 3;
      const auto samples = sample_surface(s.surface, o);
      ASSERT_FALSE(samples.empty());
      const FootpointSolver solver(s.surface);
      int k = 0;
      for (const SurfaceSample& x : samples) {
        ASSERT_TRUE(s.surface.domain().contains(x.u, x.v)) << str(x.u, x.v);
        EXPECT_EQ(x.noise_mm, 0.0);
        EXPECT_LE((x.point - s.surface.point(x.u, x.v)).norm(), 1e-9) << str(x.u, x.v);
        if (k++ % 10 == 0) {
          EXPECT_LE(solver.project(x.point).distance_mm, 1e-9) << str(x.point);
        }
      }
    }
  }
}

TEST(Sampling, NoisySamplesAreOffsetAlongTheNormalByTheirNoise) {
  for (const char* name : {"plate", "quarter-cylinder", "sphere-octant", "plane-cubic-tilted"}) {
    const Shape& s = test::shape(name);
    SCOPED_TRACE(s.name);
    SampleOptions o;
    o.count = 400;
    o.noise_sigma_mm = 0.5;
    o.seed = 77;
    const FootpointSolver solver(s.surface);
    int nonzero = 0;
    for (const SurfaceSample& x : sample_surface(s.surface, o)) {
      const Vec3 want = s.surface.point(x.u, x.v) + x.noise_mm * s.surface.normal(x.u, x.v);
      EXPECT_LE((x.point - want).norm(), 1e-9) << str(x.u, x.v) << " noise " << x.noise_mm;
      const Footpoint f = solver.project(x.point);
      // The footpoint of S + e n is S itself (|e| far below the radii of curvature).
      EXPECT_NEAR(f.signed_distance_mm, x.noise_mm, 1e-7) << str(x.u, x.v);
      EXPECT_NEAR(f.distance_mm, std::abs(x.noise_mm), 1e-7) << str(x.u, x.v);
      nonzero += x.noise_mm != 0 ? 1 : 0;
    }
    EXPECT_GT(nonzero, 390);
  }
}

TEST(Sampling, NoiseHasTheRequestedSigma) {
  const BSplineSurface& s = test::shape("plate").surface;
  SampleOptions o;
  o.count = 4000;
  o.noise_sigma_mm = 0.3;
  o.seed = 2024;
  SCOPED_TRACE("seed 2024");
  const auto samples = sample_surface(s, o);
  double sum = 0, sum2 = 0;
  int within = 0;
  for (const SurfaceSample& x : samples) {
    sum += x.noise_mm;
    sum2 += x.noise_mm * x.noise_mm;
    within += std::abs(x.noise_mm) <= o.noise_sigma_mm ? 1 : 0;
  }
  const double n = static_cast<double>(samples.size());
  EXPECT_NEAR(std::sqrt(sum2 / n), o.noise_sigma_mm,
              0.1 * o.noise_sigma_mm);  // ~4.5 standard errors
  EXPECT_NEAR(sum / n, 0.0, 5 * o.noise_sigma_mm / std::sqrt(n));
  EXPECT_NEAR(within / n, 0.6827, 0.04);  // Gaussian, not uniform (0.577 for the same RMS)
}

TEST(Sampling, PlacementIsApplied) {
  test::Rng rng(31);
  SCOPED_TRACE(rng.trace());
  for (const char* name : {"plate", "sphere-octant"}) {
    const Shape& s = test::shape(name);
    SCOPED_TRACE(s.name);
    const Eigen::Isometry3d scan_from_design = test::random_rigid(rng);
    for (double sigma : {0.0, 0.4}) {
      SampleOptions o;
      o.count = 300;
      o.noise_sigma_mm = sigma;
      o.seed = 9;
      const auto placed = sample_surface(s.surface, o, scan_from_design);
      const auto plain = sample_surface(s.surface, o);
      ASSERT_EQ(placed.size(), plain.size());
      const FootpointSolver moved(s.surface.transformed(scan_from_design));
      for (std::size_t i = 0; i < placed.size(); ++i) {
        const SurfaceSample& x = placed[i];
        const Vec3 design = scan_from_design.inverse() * x.point;
        const Vec3 want = s.surface.point(x.u, x.v) + x.noise_mm * s.surface.normal(x.u, x.v);
        EXPECT_LE((design - want).norm(), 1e-9) << str(x.u, x.v);
        EXPECT_LE((x.point - scan_from_design * plain[i].point).norm(), 1e-9)
            << "same seed, same sample, moved";
        if (i % 20 == 0) {
          EXPECT_NEAR(moved.project(x.point).distance_mm, std::abs(x.noise_mm), 1e-7);
        }
      }
    }
  }
}

TEST(Sampling, GridModeGivesRowsOfProfiles) {
  const BSplineSurface& s = test::shape("plate").surface;
  SampleOptions o;
  o.count = 600;
  o.grid = true;
  o.seed = 1;
  const auto samples = sample_surface(s, o);
  ASSERT_GE(samples.size(), o.count / 2);
  ASSERT_LE(samples.size(), 2 * o.count);
  // Rows: consecutive runs of equal u (a profile at a time, as a scanner sweeps).
  std::vector<std::vector<const SurfaceSample*>> rows;
  for (const SurfaceSample& x : samples) {
    if (rows.empty() || rows.back().front()->u != x.u) rows.emplace_back();
    rows.back().push_back(&x);
  }
  ASSERT_GE(rows.size(), 2u);
  const std::size_t cols = rows.front().size();
  ASSERT_GE(cols, 2u);
  EXPECT_EQ(rows.size() * cols, samples.size()) << rows.size() << " rows of " << cols;
  std::map<double, int> u_seen;
  for (const auto& r : rows) ++u_seen[r.front()->u];
  EXPECT_EQ(u_seen.size(), rows.size()) << "every row at its own u";
  const double du = rows[1].front()->u - rows[0].front()->u;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].size(), cols) << "row " << i;
    if (i > 0) {
      EXPECT_NEAR(rows[i].front()->u - rows[i - 1].front()->u, du, 1e-12)
          << "even u steps, row " << i;
    }
    const double dv = rows[i][1]->v - rows[i][0]->v;
    for (std::size_t j = 0; j < cols; ++j) {
      EXPECT_NEAR(rows[i][j]->v, rows[0][j]->v, 1e-12) << "row " << i << " col " << j;
      if (j > 0) {
        EXPECT_NEAR(rows[i][j]->v - rows[i][j - 1]->v, dv, 1e-12) << "even v steps, row " << i;
      }
    }
  }
}

TEST(Sampling, RandomSamplesAreUniformInArea) {
  // On the sphere octant the area above latitude 60 degrees is 1 - sin 60 = 13.4 % of the
  // whole; sampling uniform in the (rational) parameters would put 31.7 % there.
  const Shape& s = test::shape("sphere-octant");
  SampleOptions o;
  o.count = 8000;
  o.seed = 123;
  SCOPED_TRACE("seed 123");
  const auto samples = sample_surface(s.surface, o);
  int above = 0;
  for (const SurfaceSample& x : samples)
    above += x.point.z() > 400 * std::sin(test::kPi / 3) ? 1 : 0;
  const double frac = above / static_cast<double>(samples.size());
  EXPECT_NEAR(frac, 1 - std::sin(test::kPi / 3), 0.02);
  // And on the quarter cylinder, equal angles hold equal areas: a third below 30 degrees.
  const Shape& c = test::shape("quarter-cylinder");
  const auto cs = sample_surface(c.surface, o);
  int low = 0;
  for (const SurfaceSample& x : cs)
    low += std::atan2(x.point.z(), x.point.x()) < test::kPi / 6 ? 1 : 0;
  EXPECT_NEAR(low / static_cast<double>(cs.size()), 1.0 / 3, 0.02);
}

}  // namespace
}  // namespace hullform::geometry
