// RobustLoss::Trim's reweighting (Rousseeuw & Leroy's reweighted least trimmed squares): the
// trimmed fit finds the inliers, a gate at 3 noise sigmas keeps nearly all of them and none of
// the gross outliers, and the fit that ends on them is as accurate as least squares on the
// inliers and reports a covariance its errors follow.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/sampling.hpp"
#include "registration_scans.hpp"
#include "shapes.hpp"

namespace hullform::geometry {
namespace {

using test::add_outliers;
using test::corner_error_mm;
using test::random_placement;

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

constexpr double kNoiseMm = 0.5;

// The pose error of a result in the terms of a covariance about `centre`: the rotation vector,
// then the shift of the centre.
Vec6 pose_error(const RegistrationResult& r, const Eigen::Isometry3d& scan_from_design,
                const Vec3& centre) {
  const Eigen::Isometry3d error = r.design_from_scan * scan_from_design;
  const Eigen::AngleAxisd rotation(error.linear());
  Vec6 e;
  e.head<3>() = rotation.angle() * rotation.axis();
  e.tail<3>() = error * centre - centre;
  return e;
}

// The squared Mahalanobis length of a pose error under a result's covariance.
double chi2(const RegistrationResult& of, const Eigen::Isometry3d& scan_from_design,
            const RegistrationResult& covariance_of) {
  const Vec6 e = pose_error(of, scan_from_design, covariance_of.covariance_centre);
  return e.dot(covariance_of.pose_covariance.ldlt().solve(e));
}

RegistrationOptions least_squares() {
  RegistrationOptions o;
  o.robust = RobustLoss::None;
  return o;
}

// Over n draws the mean of chi^2(6) has a standard deviation of sqrt(12 / n): 0.55 for 40.
// The bounds below are about 2.7 of those either side of 6. Least trimmed squares alone (the
// trim without its reweighting) loses a quarter of least squares' information at 95 % kept
// (its errors' variance is 1.39x least squares', asymptotically) while its covariance counts
// only the 5 % it dropped: on these scans its mean chi^2 is 8.3 and its efficiency ratio 1.3.
constexpr double kMeanChi2Low = 4.5;
constexpr double kMeanChi2High = 7.5;
// The reweighted fit's errors under least squares' covariance, over least squares' own: 1.03
// asymptotically at a 3-sigma gate.
constexpr double kMaxEfficiencyRatio = 1.12;

TEST(Reweighting, CleanScanKeepsNearlyEveryPointAndItsCovarianceIsHonest) {
  const BSplineSurface s = test::shape("plate").surface;
  const FootpointSolver solver(s);
  test::Rng rng(101);
  constexpr int kScans = 40;
  double chi2_sum = 0, reweighted_under_ls = 0, ls_under_ls = 0;
  for (int k = 0; k < kScans; ++k) {
    SCOPED_TRACE("scan " + std::to_string(k));
    const Eigen::Isometry3d placement = random_placement(rng);
    const auto scan =
        test::scan_of(s, placement, 5000, kNoiseMm, 500 + static_cast<std::uint64_t>(k));
    const auto r = register_scan(solver, scan);
    const auto ls = register_scan(solver, scan, least_squares());
    ASSERT_TRUE(r && ls);
    ASSERT_LT(corner_error_mm(s, r->design_from_scan, placement), 20.0) << "wrong basin";
    EXPECT_TRUE(r->converged);
    // A 3-sigma gate keeps 99.73 % of normal noise.
    EXPECT_GE(r->inlier_fraction, 0.99);
    EXPECT_NEAR(r->noise_sigma_mm, kNoiseMm, 0.03);
    chi2_sum += chi2(*r, placement, *r);
    reweighted_under_ls += chi2(*r, placement, *ls);
    ls_under_ls += chi2(*ls, placement, *ls);
  }
  const double mean_chi2 = chi2_sum / kScans;
  EXPECT_GE(mean_chi2, kMeanChi2Low) << "the reported covariance is too large";
  EXPECT_LE(mean_chi2, kMeanChi2High) << "the reported covariance is too small";
  EXPECT_LE(reweighted_under_ls / ls_under_ls, kMaxEfficiencyRatio)
      << "less accurate than least squares";
}

TEST(Reweighting, GrossOutliersAreAllExcludedAndTheFitIsLeastSquaresOnTheInliers) {
  const BSplineSurface s = test::shape("plate").surface;
  const FootpointSolver solver(s);
  test::Rng rng(103);
  constexpr int kScans = 20;
  double chi2_sum = 0, reweighted_under_oracle = 0, oracle_under_oracle = 0;
  for (int k = 0; k < kScans; ++k) {
    SCOPED_TRACE("scan " + std::to_string(k));
    const Eigen::Isometry3d placement = random_placement(rng);
    auto scan = test::scan_of(s, placement, 5000, kNoiseMm, 600 + static_cast<std::uint64_t>(k));
    const std::vector<char> outlier = add_outliers(scan, placement, 0.05, rng);
    const auto r = register_scan(solver, scan);
    ASSERT_TRUE(r) << r.error().message;
    ASSERT_LT(corner_error_mm(s, r->design_from_scan, placement), 5.0) << "wrong basin";
    std::size_t outliers = 0, outliers_kept = 0, inliers_kept = 0;
    std::vector<Vec3> inliers;
    for (std::size_t i = 0; i < scan.size(); ++i) {
      const bool kept = r->weights[i] > 0;
      outliers += outlier[i] ? 1 : 0;
      outliers_kept += outlier[i] && kept ? 1 : 0;
      inliers_kept += !outlier[i] && kept ? 1 : 0;
      if (!outlier[i]) inliers.push_back(scan[i]);
    }
    ASSERT_GT(outliers, 150u);
    EXPECT_EQ(outliers_kept, 0u);
    EXPECT_GE(static_cast<double>(inliers_kept), 0.99 * static_cast<double>(inliers.size()));
    // The oracle: least squares on the inliers alone, from the truth.
    RegistrationOptions oracle_options = least_squares();
    oracle_options.design_from_scan_hint = placement.inverse();
    const auto oracle = register_scan(solver, inliers, oracle_options);
    ASSERT_TRUE(oracle);
    // The trim's share is mostly outliers here, so the trimmed noise estimate (corrected as if
    // it had cut normal tails) runs high and the gate is wider than 3 sigmas; the reported
    // uncertainty is still least squares' on the inliers.
    EXPECT_NEAR(r->pose_sigma_mm / oracle->pose_sigma_mm, 1.0, 0.05);
    chi2_sum += chi2(*r, placement, *r);
    reweighted_under_oracle += chi2(*r, placement, *oracle);
    oracle_under_oracle += chi2(*oracle, placement, *oracle);
  }
  // 20 draws: the mean's standard deviation is 0.77, the band about 3 of those either side of 6.
  const double mean_chi2 = chi2_sum / kScans;
  EXPECT_GE(mean_chi2, 3.5);
  EXPECT_LE(mean_chi2, 8.5);
  EXPECT_LE(reweighted_under_oracle / oracle_under_oracle, kMaxEfficiencyRatio);
}

TEST(Reweighting, LargeScanExcludesEveryOutlierOnAnyThreadCount) {
  // Above 30,000 points the fit runs on nested subsets first and then on the full scan with the
  // interior as one linear model: there the trimmed step and the gated step share that model.
  const BSplineSurface s = test::shape("plate").surface;
  const FootpointSolver solver(s);
  test::Rng rng(107);
  const Eigen::Isometry3d placement = random_placement(rng);
  auto scan = test::scan_of(s, placement, 40000, kNoiseMm, 700);
  const std::vector<char> outlier = add_outliers(scan, placement, 0.05, rng);
  RegistrationOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const auto r = register_scan(solver, scan, one);
  const auto r2 = register_scan(solver, scan, two);
  ASSERT_TRUE(r && r2);
  EXPECT_EQ(r->design_from_scan.matrix(), r2->design_from_scan.matrix());
  EXPECT_EQ(r->weights, r2->weights);
  EXPECT_EQ(r->pose_covariance, r2->pose_covariance);
  EXPECT_TRUE(r->converged);
  std::size_t inliers = 0, outliers_kept = 0, inliers_kept = 0;
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const bool kept = r->weights[i] > 0;
    inliers += outlier[i] ? 0 : 1;
    outliers_kept += outlier[i] && kept ? 1 : 0;
    inliers_kept += !outlier[i] && kept ? 1 : 0;
  }
  EXPECT_EQ(outliers_kept, 0u);
  EXPECT_GE(static_cast<double>(inliers_kept), 0.99 * static_cast<double>(inliers));
  EXPECT_LT(corner_error_mm(s, r->design_from_scan, placement), 5 * r->pose_sigma_mm);
}

TEST(Reweighting, ZeroTurnsItOffAndTheTrimmedFitIsTheAnswer) {
  const BSplineSurface s = test::shape("plate").surface;
  const FootpointSolver solver(s);
  test::Rng rng(109);
  const Eigen::Isometry3d placement = random_placement(rng);
  const auto scan = test::scan_of(s, placement, 5000, kNoiseMm, 800);
  RegistrationOptions off;
  off.reweight_sigmas = 0;
  const auto r = register_scan(solver, scan, off);
  ASSERT_TRUE(r);
  // Exactly the trim's share is kept, and it is the points nearest the plate (by height) at the
  // returned pose.
  const std::size_t n = scan.size();
  const auto kept_count = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(n)));
  std::vector<double> heights(n), residuals(n);
  std::vector<Vec3> gradient(n);
  double largest_kept = 0, smallest_dropped = INFINITY;
  std::size_t kept = 0;
  Vec3 centre = Vec3::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Footpoint& fp = r->footpoints[i];
    const Vec3 x = r->design_from_scan * scan[i];
    const Vec3 offset = x - fp.point;
    heights[i] = fp.normal.dot(offset);
    gradient[i] = fp.region == FootpointRegion::Interior || fp.distance_mm <= 1e-12
                      ? fp.normal
                      : Vec3(offset / fp.distance_mm);
    residuals[i] = gradient[i].dot(offset);
    if (r->weights[i] > 0) {
      ++kept;
      centre += x;
      largest_kept = std::max(largest_kept, std::abs(heights[i]));
    } else {
      smallest_dropped = std::min(smallest_dropped, std::abs(heights[i]));
    }
  }
  EXPECT_EQ(kept, kept_count);
  EXPECT_DOUBLE_EQ(r->inlier_fraction, static_cast<double>(kept_count) / static_cast<double>(n));
  EXPECT_LE(largest_kept, smallest_dropped);
  // The covariance is sigma^2 H^-1 over the kept points, sigma from their residuals corrected
  // for a normal distribution cut at its 95 % quantile (z = 1.959964).
  centre /= static_cast<double>(kept);
  Mat6 h = Mat6::Zero();
  double squares = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (r->weights[i] <= 0) continue;
    const Vec3 x = r->design_from_scan * scan[i];
    Vec6 j;
    j << (x - centre).cross(gradient[i]), gradient[i];
    h += j * j.transpose();
    squares += residuals[i] * residuals[i];
  }
  constexpr double z = 1.959963984540054;
  const double density = std::exp(-0.5 * z * z) / std::sqrt(2 * std::numbers::pi);
  const double cut_variance = 1.0 - 2.0 * z * density / 0.95;
  const double variance = squares / (static_cast<double>(kept) - 6) / cut_variance;
  EXPECT_NEAR(r->noise_sigma_mm, std::sqrt(variance), 1e-9);
  const Mat6 expected = variance * h.inverse();
  EXPECT_LT((r->pose_covariance - expected).norm(), 1e-8 * expected.norm());
  // With the reweighting the same scan keeps nearly all its points.
  const auto reweighted = register_scan(solver, scan);
  ASSERT_TRUE(reweighted);
  EXPECT_GE(reweighted->inlier_fraction, 0.99);
}

}  // namespace
}  // namespace hullform::geometry
