// Registration against known ground truth: scans made from the design under random rigid
// placements on a 12 x 4 m bed, either side up, must come back to the placement.

#include "hullform/geometry/registration.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <numbers>
#include <span>
#include <utility>

#include "hullform/geometry/sampling.hpp"
#include "registration_scans.hpp"
#include "shapes.hpp"

namespace hullform::geometry {
namespace {

using hullform::testing::plate_with;
using test::add_outliers;
using test::corner_error_mm;
using test::random_placement;
using test::scan_of;

BSplineSurface sample_plate() { return test::shape("plate").surface; }
// Saddle and twist with terms that break every symmetry of the rectangle, so the placement
// is the only pose that fits.
BSplineSurface saddle_plate() {
  return plate_with(
      [](double x, double y) { return 60 * x * x - 45 * y * y + 12 * x * x * x + 6 * y * y * y; });
}
BSplineSurface twisted_plate() {
  return plate_with([](double x, double y) {
    return 70 * x * y + 15 * x * x + 25 * y * y + 12 * x * x * x + 8 * y * y * y;
  });
}

struct Case {
  const char* name;
  BSplineSurface (*make)();
  bool weak_mode_held_by_curvature;
};
const Case kShapes[] = {{"sample-plate", sample_plate, true},
                        {"saddle", saddle_plate, false},
                        {"twisted", twisted_plate, false}};

TEST(Registration, NoiseFreeScanComesBackExactlyFromAnyPlacement) {
  for (const Case& c : kShapes) {
    SCOPED_TRACE(c.name);
    const BSplineSurface s = c.make();
    const FootpointSolver solver(s);
    test::Rng rng(11);
    for (int k = 0; k < 8; ++k) {
      SCOPED_TRACE("placement " + std::to_string(k));
      const Eigen::Isometry3d placement = random_placement(rng);
      const auto scan = scan_of(s, placement, 1433, 0.0, 100 + static_cast<std::uint64_t>(k));
      const auto r = register_scan(solver, scan);
      ASSERT_TRUE(r) << r.error().message;
      EXPECT_LE(corner_error_mm(s, r->design_from_scan, placement), 1e-4);
      EXPECT_TRUE(r->converged);
      EXPECT_LT(r->stats.max_mm, 1e-5);
    }
  }
}

TEST(Registration, NoisyScansLandInTheRightBasinAndTheSigmaIsHonest) {
  for (const Case& c : kShapes) {
    SCOPED_TRACE(c.name);
    const BSplineSurface s = c.make();
    const FootpointSolver solver(s);
    test::Rng rng(23);
    double sum_squares_along_worst = 0;
    double sum_sigma_squares = 0;
    double mahalanobis = 0;
    constexpr int kPlacements = 20;
    for (int k = 0; k < kPlacements; ++k) {
      const Eigen::Isometry3d placement = random_placement(rng);
      const auto scan = scan_of(s, placement, 1433, 0.5, 200 + static_cast<std::uint64_t>(k));
      const auto r = register_scan(solver, scan);
      ASSERT_TRUE(r) << r.error().message;
      // A wrong corner correspondence is off by the plate's size; within the right basin the
      // error is what the noise allows (a twist is weakly held along its rulings).
      ASSERT_LT(corner_error_mm(s, r->design_from_scan, placement), 100.0)
          << "wrong basin, " << k << " converged " << r->converged << " after " << r->iterations
          << ", sigma " << r->pose_sigma_mm << " mm " << r->pose_sigma_deg << " deg, rms "
          << r->stats.rms_mm;
      // Translation error at the covariance centre, against the reported covariance.
      const Eigen::Isometry3d error = r->design_from_scan * placement;
      const Vec3 e = error * r->covariance_centre - r->covariance_centre;
      const Eigen::Matrix3d cov_t = r->pose_covariance.bottomRightCorner<3, 3>();
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov_t);
      const Vec3 worst_direction = eig.eigenvectors().col(2);
      sum_squares_along_worst += std::pow(e.dot(worst_direction), 2);
      sum_sigma_squares += r->pose_sigma_mm * r->pose_sigma_mm;
      mahalanobis += e.dot(cov_t.inverse() * e);
      EXPECT_NEAR(r->noise_sigma_mm, 0.5, 0.05);
    }
    const double rms_error = std::sqrt(sum_squares_along_worst / kPlacements);
    const double rms_sigma = std::sqrt(sum_sigma_squares / kPlacements);
    EXPECT_LE(rms_error, 1.3 * rms_sigma) << "error " << rms_error << " mm, sigma " << rms_sigma;
    // Where the surface's own curvature holds the weakest motion, the linearised sigma is also
    // close to the actual error (it is the Cramer-Rao floor there). The saddle and the twist are
    // nearly hyperbolic paraboloids, which are doubly ruled: their weakest motion is a screw
    // along the rulings that only the plate's outline resists. That resistance is one-sided
    // (points crossing the edge), so the normal equations do not see it and the reported sigma
    // stays conservative there (2-3x the actual error for these two).
    if (c.weak_mode_held_by_curvature) {
      EXPECT_GE(rms_error, rms_sigma / 1.6) << "sigma far above the actual error";
    }
    // Three translation components: the mean squared Mahalanobis length is about 3.
    EXPECT_LE(mahalanobis / kPlacements, 3.0 * 1.69);
  }
}

TEST(Registration, GrossOutliersAreTrimmed) {
  const BSplineSurface s = sample_plate();
  const FootpointSolver solver(s);
  test::Rng rng(37);
  double sum_squares = 0, sum_sigma = 0;
  for (int k = 0; k < 20; ++k) {
    const Eigen::Isometry3d placement = random_placement(rng);
    auto scan = scan_of(s, placement, 1433, 0.5, 300 + static_cast<std::uint64_t>(k));
    // 5% of the points 20-200 mm off, either side (spatter, clamps, the bed).
    const Vec3 up = placement.linear() * Vec3::UnitZ();
    for (std::size_t i = 0; i < scan.size(); i += 20) {
      scan[i] += (rng.uniform(0, 1) < 0.5 ? -1 : 1) * rng.uniform(20, 200) * up;
    }
    const auto r = register_scan(solver, scan);
    ASSERT_TRUE(r) << r.error().message;
    ASSERT_LT(corner_error_mm(s, r->design_from_scan, placement), 5.0) << "wrong basin, " << k;
    EXPECT_NEAR(r->inlier_fraction, 0.95, 0.001);
    const Eigen::Isometry3d error = r->design_from_scan * placement;
    const Vec3 e = error * r->covariance_centre - r->covariance_centre;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(
        r->pose_covariance.bottomRightCorner<3, 3>());
    sum_squares += std::pow(e.dot(eig.eigenvectors().col(2)), 2);
    sum_sigma += r->pose_sigma_mm * r->pose_sigma_mm;
  }
  EXPECT_LE(std::sqrt(sum_squares / 20), 1.3 * std::sqrt(sum_sigma / 20));
}

// A formed plate: the design bent further by a smooth 20-50 mm bulge.
BSplineSurface formed_plate() {
  return plate_with([](double x, double y) {
    return 70 * x * x + 50 * (x - 0.2) * y * y + 20 + 30 * (1 - x * x) * (1 - y * y);
  });
}

TEST(Registration, FormedPlateReportsItsTrueDeviationAtTheBestFit) {
  const BSplineSurface design = sample_plate();
  const BSplineSurface formed = formed_plate();
  const FootpointSolver solver(design);
  test::Rng rng(41);
  const Eigen::Isometry3d placement = random_placement(rng);
  const auto scan = scan_of(formed, placement, 3000, 0.0, 5);
  RegistrationOptions o;
  o.robust = RobustLoss::None;
  const auto r = register_scan(solver, scan, o);
  ASSERT_TRUE(r) << r.error().message;
  // The reported figures are those of the returned pose, computed independently.
  std::vector<double> signed_mm;
  double sum_squares = 0;
  for (const Vec3& p : scan) {
    const Footpoint fp = solver.project(r->design_from_scan * p);
    signed_mm.push_back(fp.signed_distance_mm);
    sum_squares += fp.distance_mm * fp.distance_mm;
  }
  const DeviationStats truth = deviation_stats(std::span<const double>(signed_mm));
  EXPECT_NEAR(r->stats.max_mm, truth.max_mm, 1e-9);
  EXPECT_NEAR(r->stats.rms_mm, truth.rms_mm, 1e-9);
  EXPECT_GT(r->stats.max_mm, 5.0) << "the bulge is there to be seen";
  // And the pose is the least-squares optimum: any small rigid nudge makes the RMS worse.
  const double rms = std::sqrt(sum_squares / static_cast<double>(scan.size()));
  for (int axis = 0; axis < 6; ++axis) {
    for (double sign : {-1.0, 1.0}) {
      Eigen::Isometry3d nudge = Eigen::Isometry3d::Identity();
      if (axis < 3) {
        nudge.translation()(axis) = sign * 0.5;
      } else {
        nudge.linear() = Eigen::AngleAxisd(sign * 1e-3, Vec3::Unit(axis - 3)).toRotationMatrix();
      }
      double nudged = 0;
      for (const Vec3& p : scan) {
        nudged += std::pow(solver.project(nudge * r->design_from_scan * p).distance_mm, 2);
      }
      EXPECT_GE(std::sqrt(nudged / static_cast<double>(scan.size())), rms - 1e-9)
          << "axis " << axis << " sign " << sign;
    }
  }
}

TEST(Registration, MinimaxNeverExceedsTheLeastSquaresMaximum) {
  const BSplineSurface design = sample_plate();
  const FootpointSolver solver(design);
  for (BSplineSurface (*make)() : {formed_plate, saddle_plate, twisted_plate}) {
    const BSplineSurface shape = make();
    test::Rng rng(43);
    const Eigen::Isometry3d placement = random_placement(rng);
    const auto scan = scan_of(shape, placement, 1433, 0.3, 7);
    RegistrationOptions ls;
    ls.robust = RobustLoss::None;
    RegistrationOptions mm = ls;
    mm.method = RegistrationMethod::Minimax;
    const auto a = register_scan(solver, scan, ls);
    const auto b = register_scan(solver, scan, mm);
    ASSERT_TRUE(a && b);
    EXPECT_LE(b->stats.max_mm, a->stats.max_mm + 1e-9);
  }
  // On the formed plate the minimax fit is clearly better in its own measure.
  test::Rng rng(47);
  const auto scan = scan_of(formed_plate(), random_placement(rng), 1433, 0.0, 8);
  RegistrationOptions ls;
  ls.robust = RobustLoss::None;
  RegistrationOptions mm = ls;
  mm.method = RegistrationMethod::Minimax;
  const auto a = register_scan(solver, scan, ls);
  const auto b = register_scan(solver, scan, mm);
  ASSERT_TRUE(a && b);
  EXPECT_LT(b->stats.max_mm, 0.95 * a->stats.max_mm);
}

// The scan registered under the default options by least squares and by the minimax fit.
std::pair<Result<RegistrationResult>, Result<RegistrationResult>> least_squares_and_minimax(
    const FootpointSolver& solver, const std::vector<Vec3>& scan) {
  RegistrationOptions minimax;
  minimax.method = RegistrationMethod::Minimax;
  return {register_scan(solver, scan, {}), register_scan(solver, scan, minimax)};
}

// Under the default robust weighting, on plates a few mm off their design (where acceptance is
// decided) and with 5 % gross outliers in every other scan: the minimax fit answers for every
// point of the plate, so its largest deviation over them is never above least squares', and
// it does not chase the outliers.
TEST(Registration, MinimaxUnderRobustWeightingNeverExceedsLeastSquaresOnThePlate) {
  const auto base = [](double x, double y) { return 70 * x * x + 50 * (x - 0.2) * y * y; };
  const FootpointSolver solver(plate_with(base));
  for (int trial = 0; trial < 12; ++trial) {
    const double twist = 2 + trial % 5 * 2, bulge = trial % 3 * 3.0, lean = trial % 7 - 3.0;
    const BSplineSurface formed = plate_with([&](double x, double y) {
      return base(x, y) + twist * x * y * y + bulge * (1 - x * x) * (1 - y * y) + lean * x * x * x;
    });
    test::Rng rng(100 + trial);
    const Eigen::Isometry3d placement = random_placement(rng);
    auto scan = scan_of(formed, placement, 1433, 0.5, 200 + trial);
    std::vector<char> outlier(scan.size(), 0);
    if (trial % 2 == 1) outlier = add_outliers(scan, placement, 0.05, rng);
    const auto [a, b] = least_squares_and_minimax(solver, scan);
    ASSERT_TRUE(a && b);
    // Over the plate's own points, computed here, not taken from the results.
    const auto plate_max_mm = [&](const Eigen::Isometry3d& design_from_scan) {
      double max_mm = 0;
      for (std::size_t i = 0; i < scan.size(); ++i) {
        if (!outlier[i])
          max_mm = std::max(max_mm, solver.project(design_from_scan * scan[i]).distance_mm);
      }
      return max_mm;
    };
    const double ls_max_mm = plate_max_mm(a->design_from_scan);
    const double mm_max_mm = plate_max_mm(b->design_from_scan);
    EXPECT_LE(mm_max_mm, ls_max_mm + 1e-9) << "trial " << trial;
    EXPECT_LT(mm_max_mm, 15.0) << "trial " << trial << ": the outliers are 20-200 mm off";
    if (trial % 2 == 0) {
      EXPECT_LE(b->stats.max_mm, a->stats.max_mm + 1e-9) << "trial " << trial;
    }
  }
}

// A large scan's minimax fit works on its largest deviations and is checked on every point:
// on 40,000 points of the formed plate it still never ends above least squares, and lowers
// the largest deviation as the small scan's does.
TEST(Registration, MinimaxOnALargeScanLowersTheLargestDeviation) {
  const FootpointSolver solver(sample_plate());
  test::Rng rng(59);
  const auto scan = scan_of(formed_plate(), random_placement(rng), 40000, 0.5, 11);
  const auto [a, b] = least_squares_and_minimax(solver, scan);
  ASSERT_TRUE(a && b);
  EXPECT_LT(b->stats.max_mm, 0.95 * a->stats.max_mm);
  // The reported largest deviation is that of the returned pose over every point.
  double max_mm = 0;
  for (const Vec3& p : scan)
    max_mm = std::max(max_mm, solver.project(b->design_from_scan * p).distance_mm);
  EXPECT_NEAR(b->stats.max_mm, max_mm, 1e-9);
}

TEST(Registration, PaperIcpConvergesToThePlacement) {
  const BSplineSurface s = sample_plate();
  const FootpointSolver solver(s);
  test::Rng rng(53);
  const Eigen::Isometry3d placement = random_placement(rng);
  const auto scan = scan_of(s, placement, 1433, 0.0, 9);
  RegistrationOptions o;
  o.method = RegistrationMethod::Paper;
  const auto r = register_scan(solver, scan, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->converged);
  EXPECT_LT(corner_error_mm(s, r->design_from_scan, placement), 0.05);
  EXPECT_EQ(r->method, RegistrationMethod::Paper);
}

TEST(Registration, HintSkipsThePoseSearch) {
  const BSplineSurface s = sample_plate();
  const FootpointSolver solver(s);
  test::Rng rng(59);
  const Eigen::Isometry3d placement = random_placement(rng);
  const auto scan = scan_of(s, placement, 500, 0.0, 10);
  RegistrationOptions o;
  Eigen::Isometry3d rough = placement.inverse();
  rough.translation() += Vec3(20, -15, 5);
  o.design_from_scan_hint = rough;
  const auto r = register_scan(solver, scan, o);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->pose_candidate, -1);
  EXPECT_LE(corner_error_mm(s, r->design_from_scan, placement), 1e-4);
}

TEST(Registration, UpsideDownIsReportedAsFlipped) {
  const BSplineSurface s = sample_plate();
  const FootpointSolver solver(s);
  Eigen::Isometry3d turned = Eigen::Isometry3d::Identity();
  turned.linear() = Eigen::AngleAxisd(std::numbers::pi, Vec3::UnitX()).toRotationMatrix();
  turned.translation() = Vec3(3000, 2000, 200);
  const auto r = register_scan(solver, scan_of(s, turned, 1433, 0.0, 12));
  ASSERT_TRUE(r);
  EXPECT_LE(corner_error_mm(s, r->design_from_scan, turned), 1e-4);
  EXPECT_TRUE(r->flipped);
  Eigen::Isometry3d upright = Eigen::Isometry3d::Identity();
  upright.linear() = Eigen::AngleAxisd(2.0, Vec3::UnitZ()).toRotationMatrix();
  const auto u = register_scan(solver, scan_of(s, upright, 1433, 0.0, 13));
  ASSERT_TRUE(u);
  EXPECT_FALSE(u->flipped);
}

TEST(Registration, AKnownSideUpRestrictsThePoseSearchToIt) {
  // A nearly flat plate fits about as well either side up; the cell knows which side it
  // turned up, and the search must then keep to that side.
  const BSplineSurface s =
      plate_with([](double x, double y) { return 4 * x * x + 3 * y * y + x * x * x; });
  const FootpointSolver solver(s);
  Eigen::Isometry3d turned = Eigen::Isometry3d::Identity();
  turned.linear() =
      (Eigen::AngleAxisd(0.7, Vec3::UnitZ()) * Eigen::AngleAxisd(std::numbers::pi, Vec3::UnitX()))
          .toRotationMatrix();
  turned.translation() = Vec3(2000, 1000, 100);
  const auto scan = scan_of(s, turned, 1433, 0.5, 14);
  for (bool side : {true, false}) {
    RegistrationOptions o;
    o.flipped = side;
    const auto r = register_scan(solver, scan, o);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->flipped, side);
    if (side) {
      EXPECT_LT(corner_error_mm(s, r->design_from_scan, turned), 5.0);
    }
  }
}

// The same scan registered on one thread and on two.
std::pair<Result<RegistrationResult>, Result<RegistrationResult>> on_one_and_two_threads(
    const FootpointSolver& solver, const std::vector<Vec3>& scan) {
  RegistrationOptions one, two;
  one.threads = 1;
  two.threads = 2;
  return {register_scan(solver, scan, one), register_scan(solver, scan, two)};
}

TEST(Registration, ResultDoesNotDependOnThreads) {
  const BSplineSurface s = sample_plate();
  const FootpointSolver solver(s);
  test::Rng rng(61);
  const auto [a, b] =
      on_one_and_two_threads(solver, scan_of(s, random_placement(rng), 6000, 0.5, 13));
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->design_from_scan.matrix(), b->design_from_scan.matrix());
}

// Scans above 30,000 points take the coarse-to-fine path (nested subsets, then the full scan
// with the outline's band apart from the interior's model): these check what it ends on.

// The Gauss-Newton step of the point-to-plane residuals at the result's own footpoints and
// weights, as the largest displacement it would cause on the scan (mm): zero at an optimum.
double remaining_step_mm(std::span<const Vec3> scan, const RegistrationResult& r) {
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  Vec3 c = Vec3::Zero();
  double total = 0;
  for (std::size_t i = 0; i < scan.size(); ++i)
    c += r.weights[i] * (r.design_from_scan * scan[i]), total += r.weights[i];
  c /= total;
  Eigen::Matrix<double, 6, 6> h = Eigen::Matrix<double, 6, 6>::Zero();
  Vec6 g = Vec6::Zero();
  double radius = 0;
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const Vec3 x = r.design_from_scan * scan[i];
    radius = std::max(radius, (x - c).norm());
    if (r.weights[i] <= 0) continue;
    const Footpoint& fp = r.footpoints[i];
    const Vec3 offset = x - fp.point;
    // Off an edge the distance grows towards the point, not along the normal.
    const Vec3 n = fp.region == FootpointRegion::Interior || fp.distance_mm < 1e-12
                       ? fp.normal
                       : Vec3(offset / fp.distance_mm);
    Vec6 j;
    j << (x - c).cross(n), n;
    h += r.weights[i] * j * j.transpose();
    g += r.weights[i] * n.dot(offset) * j;
  }
  const Vec6 step = h.ldlt().solve(-g);
  return step.tail<3>().norm() + step.head<3>().norm() * radius;
}

TEST(Registration, LargeScanStopsAtTheLeastSquaresOptimum) {
  const BSplineSurface s = sample_plate();
  const FootpointSolver solver(s);
  test::Rng rng(71);
  const Eigen::Isometry3d placement = random_placement(rng);
  const auto scan = scan_of(s, placement, 60000, 0.5, 29);
  const auto r = register_scan(solver, scan);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->converged);
  EXPECT_LE(r->iterations, 3);
  // Converged means: what is left moves the scan by well under its own uncertainty.
  EXPECT_LT(remaining_step_mm(scan, *r), 0.1 * r->pose_sigma_mm);
  EXPECT_LT(corner_error_mm(s, r->design_from_scan, placement), 5 * r->pose_sigma_mm);
  // The same optimum from the true pose as from the pose search.
  RegistrationOptions from_truth;
  from_truth.design_from_scan_hint = placement.inverse();
  const auto t = register_scan(solver, scan, from_truth);
  ASSERT_TRUE(t);
  EXPECT_LT(corner_error_mm(s, r->design_from_scan, t->design_from_scan.inverse()),
            0.2 * r->pose_sigma_mm);
}

TEST(Registration, LargeNoiseFreeScanComesBackExactly) {
  const BSplineSurface s = twisted_plate();
  const FootpointSolver solver(s);
  test::Rng rng(73);
  const Eigen::Isometry3d placement = random_placement(rng);
  const auto scan = scan_of(s, placement, 40000, 0.0, 31);
  const auto r = register_scan(solver, scan);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT(corner_error_mm(s, r->design_from_scan, placement), 1e-5);
  EXPECT_LT(r->stats.max_mm, 1e-5);
}

TEST(Registration, LargeScanResultDoesNotDependOnThreads) {
  const BSplineSurface s = saddle_plate();
  const FootpointSolver solver(s);
  test::Rng rng(79);
  const auto [a, b] =
      on_one_and_two_threads(solver, scan_of(s, random_placement(rng), 40000, 0.5, 37));
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->design_from_scan.matrix(), b->design_from_scan.matrix());
  EXPECT_EQ(a->weights, b->weights);
  EXPECT_EQ(a->pose_covariance, b->pose_covariance);
}

TEST(Registration, RejectsWhatIsNotAPlate) {
  const BSplineSurface s = sample_plate();
  const FootpointSolver solver(s);
  const std::vector<Vec3> few(5, Vec3::Zero());
  auto r = register_scan(solver, few);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(r.error().message.find("at least 6"), std::string::npos);
  std::vector<Vec3> line;
  for (int i = 0; i < 100; ++i) line.emplace_back(10.0 * i, 0, 0);
  r = register_scan(solver, line);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("line"), std::string::npos) << r.error().message;
  Eigen::Isometry3d identity = Eigen::Isometry3d::Identity();
  auto huge = scan_of(s.scaled(10.0), identity, 500, 0.0, 3);
  r = register_scan(solver, huge);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("not this plate"), std::string::npos) << r.error().message;
}

TEST(Registration, RefusesANonFinitePointAndNamesIt) {
  const BSplineSurface s = sample_plate();
  const FootpointSolver solver(s);
  auto scan = scan_of(s, Eigen::Isometry3d::Identity(), 200, 0.0, 11);
  ASSERT_TRUE(register_scan(solver, scan));
  scan[137].y() = std::numeric_limits<double>::quiet_NaN();
  auto r = register_scan(solver, scan);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(r.error().message.find("point 137"), std::string::npos) << r.error().message;
  scan[137].y() = 0.0;
  scan[3].z() = std::numeric_limits<double>::infinity();
  r = register_scan(solver, scan);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("point 3"), std::string::npos) << r.error().message;
}

TEST(Registration, RefusesATrimFractionOutsideItsRange) {
  const BSplineSurface s = sample_plate();
  const FootpointSolver solver(s);
  const auto scan = scan_of(s, Eigen::Isometry3d::Identity(), 200, 0.0, 12);
  for (double fraction : {0.0, 0.05, 1.5, -1.0, std::numeric_limits<double>::quiet_NaN()}) {
    SCOPED_TRACE(fraction);
    RegistrationOptions o;
    o.trim_fraction = fraction;
    const auto r = register_scan(solver, scan, o);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::InvalidInput);
    EXPECT_NE(r.error().message.find("trim_fraction"), std::string::npos) << r.error().message;
  }
  // The ends of the range are fractions like any other.
  for (double fraction : {0.1, 1.0}) {
    RegistrationOptions o;
    o.trim_fraction = fraction;
    EXPECT_TRUE(register_scan(solver, scan, o)) << fraction;
  }
}

TEST(Registration, RefusesOptionsThatAreNoNumberOfTheirKind) {
  const BSplineSurface s = sample_plate();
  const FootpointSolver solver(s);
  const auto scan = scan_of(s, Eigen::Isometry3d::Identity(), 200, 0.0, 13);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::pair<const char*, void (*)(RegistrationOptions&)> bad[] = {
      {"reweight_sigmas", [](RegistrationOptions& o) { o.reweight_sigmas = -1; }},
      {"robust_scale_mm", [](RegistrationOptions& o) { o.robust_scale_mm = -0.5; }},
      {"edge_weight", [](RegistrationOptions& o) { o.edge_weight = 0; }},
      {"edge_band_mm", [](RegistrationOptions& o) { o.edge_band_mm = -1; }},
      {"paper_tau_mm2", [](RegistrationOptions& o) { o.paper_tau_mm2 = -1e-9; }},
      {"noise_sigma_mm", [](RegistrationOptions& o) { o.noise_sigma_mm = -0.1; }},
      {"threads", [](RegistrationOptions& o) { o.threads = -2; }},
  };
  for (const auto& [name, spoil] : bad) {
    SCOPED_TRACE(name);
    RegistrationOptions o;
    spoil(o);
    const auto r = register_scan(solver, scan, o);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::InvalidInput);
    EXPECT_NE(r.error().message.find(name), std::string::npos) << r.error().message;
  }
  RegistrationOptions o;
  o.design_from_scan_hint = Eigen::Isometry3d::Identity();
  o.design_from_scan_hint->translation().x() = nan;
  const auto r = register_scan(solver, scan, o);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("design_from_scan_hint"), std::string::npos)
      << r.error().message;
}

TEST(Horn, RecoversAKnownTransformExactly) {
  test::Rng rng(67);
  const Eigen::Isometry3d truth = test::random_rigid(rng);
  std::vector<Vec3> from, to;
  for (int i = 0; i < 50; ++i) {
    from.emplace_back(rng.uniform(-500, 500), rng.uniform(-500, 500), rng.uniform(-100, 100));
    to.push_back(truth * from.back());
  }
  const Eigen::Isometry3d t = horn_rigid_transform(from, to);
  EXPECT_LT((t.matrix() - truth.matrix()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(CornerCandidates, OneOfTheEightIsCloseToTheTruth) {
  const BSplineSurface s = sample_plate();
  test::Rng rng(71);
  for (int k = 0; k < 10; ++k) {
    const Eigen::Isometry3d placement = random_placement(rng);
    const auto scan = scan_of(s, placement, 1433, 0.5, 400 + static_cast<std::uint64_t>(k));
    const auto candidates = corner_pose_candidates(s, scan);
    ASSERT_EQ(candidates.size(), 8U);
    double best = 1e300;
    for (const auto& c : candidates) best = std::min(best, corner_error_mm(s, c, placement));
    EXPECT_LT(best, 60.0) << "corner points of a random scan are within a sample spacing";
  }
}

}  // namespace
}  // namespace hullform::geometry
