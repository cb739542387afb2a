// The plate plant (simulators/plant): the discrete shell's energy and its exact states, the
// per-pass formula against line-heating.md §2.2's table, and the model's acceptance tests of
// §5(b)7 (fold angle and width loss of one pass, cylinder from parallel passes, bowl from a
// ring, saddle from a centre band, mesh convergence), then the scanner, turn-over, the
// bottom face, scatter/drift, and bad input. Figures are printed so a reader sees how close.

#include "hullform/plant/plant.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <numbers>
#include <random>

#include "hullform/core/units.hpp"

namespace hullform::plant {
namespace {

using forming::PlateSide;
using geometry::BSplineSurface;
constexpr double kPi = std::numbers::pi;

// === Shapes and jobs

// A flat W x L rectangle in the plate frame's XY plane, u along X, v along Y.
BSplineSurface flat_plate(double width_mm, double length_mm) {
  return BSplineSurface(
      1, 1, {0, 0, 1, 1}, {0, 0, 1, 1}, 2, 2,
      {Vec3(0, 0, 0), Vec3(0, length_mm, 0), Vec3(width_mm, 0, 0), Vec3(width_mm, length_mm, 0)});
}

// A plate rolled about the Y axis into a trough: a 90-degree rational quadratic arc of radius R
// (u, lowest at the middle) times a straight line of length L (v).
BSplineSurface rolled_plate(double radius_mm, double length_mm) {
  const double half = kPi / 4;
  const Vec3 centre(0, 0, radius_mm);
  const Vec3 a = centre + radius_mm * Vec3(-std::sin(half), 0, -std::cos(half));
  const Vec3 apex = centre + (radius_mm / std::cos(half)) * Vec3(0, 0, -1);
  const Vec3 b = centre + radius_mm * Vec3(std::sin(half), 0, -std::cos(half));
  std::vector<Vec3> points;
  for (const Vec3& p : {a, apex, b}) {
    points.push_back(p);
    points.push_back(p + Vec3(0, length_mm, 0));
  }
  return BSplineSurface(2, 1, {0, 0, 0, 1, 1, 1}, {0, 0, 1, 1}, 3, 2, points,
                        {1, 1, std::cos(half), std::cos(half), 1, 1});
}

forming::HeatingPass straight_pass(const Vec3& from, const Vec3& to, double speed_mm_s,
                                   PlateSide side = PlateSide::Top, double power_kw = 90.0) {
  forming::HeatingPass pass;
  pass.side = side;
  pass.path_cell_mm = {from, to};
  pass.path_plate_mm = pass.path_cell_mm;
  pass.speed_mm_s = {speed_mm_s};
  pass.power_kw = power_kw;
  return pass;
}

forming::HeatingPass ring_pass(const Vec3& centre, double radius_mm, double speed_mm_s) {
  forming::HeatingPass pass;
  constexpr int kSegments = 48;
  for (int k = 0; k <= kSegments; ++k) {
    const double a = 2 * kPi * k / kSegments;
    pass.path_cell_mm.push_back(centre + radius_mm * Vec3(std::cos(a), std::sin(a), 0));
  }
  pass.path_plate_mm = pass.path_cell_mm;
  pass.speed_mm_s.assign(kSegments, speed_mm_s);
  pass.power_kw = 90.0;
  return pass;
}

forming::HeatingJob job_of(std::vector<forming::HeatingPass> passes) {
  forming::HeatingJob job;
  job.plate_id = "test";
  for (std::size_t i = 0; i < passes.size(); ++i) passes[i].index = static_cast<int>(i);
  job.passes = std::move(passes);
  return job;
}

PlantOptions test_options(double thickness_mm, double edge_mm) {
  PlantOptions o;
  o.thickness_mm = thickness_mm;
  o.target_edge_mm = edge_mm;
  o.end_ramp_mm = 0.0;  // tests of the constants look at mid-path; the ramp has its own test
  return o;
}

Plant make_plant(const BSplineSurface& s, const PlantOptions& o,
                 const Eigen::Isometry3d& cell_from_plate = Eigen::Isometry3d::Identity()) {
  auto plant = Plant::create(s, cell_from_plate, o);
  if (!plant) throw std::runtime_error(plant.error().message);
  return std::move(*plant);
}

void heat_or_fail(Plant& plant, const forming::HeatingJob& job) {
  const auto report = plant.heat(job);
  ASSERT_TRUE(report) << report.error().message;
}

// === Measurements

Vec3 centroid(const Plant& plant, std::size_t t) {
  const auto& v = plant.vertices_cell();
  const auto& tri = plant.triangles()[t];
  return (v[static_cast<std::size_t>(tri[0])] + v[static_cast<std::size_t>(tri[1])] +
          v[static_cast<std::size_t>(tri[2])]) /
         3.0;
}

// Area-weighted unit normal, toward the face that is up, of the triangles whose centroid lies
// in [x0, x1] x [y0, y1] (cell frame).
Vec3 mean_up_normal(const Plant& plant, double x0, double x1, double y0, double y1) {
  Vec3 sum = Vec3::Zero();
  for (std::size_t t = 0; t < plant.triangles().size(); ++t) {
    const Vec3 c = centroid(plant, t);
    if (c.x() < x0 || c.x() > x1 || c.y() < y0 || c.y() > y1) continue;
    sum += plant.shell().triangle_area(t) * plant.shell().triangle_normal(t);
  }
  const double up = sum.z() >= 0 ? 1.0 : -1.0;
  return up * sum.normalized();
}

// Signed angle (rad) about +Y from normal a to normal b, in the XZ plane.
double angle_about_y(const Vec3& a, const Vec3& b) {
  return std::atan2(a.z() * b.x() - a.x() * b.z(), a.x() * b.x() + a.z() * b.z());
}

// Fold angle at x = x_mid (rad): > 0 when both sides rise away from the fold, i.e. the plate
// is concave seen from above. Normals from strips gap..gap+depth either side.
double fold_angle(const Plant& plant, double x_mid, double y0, double y1, double gap_mm = 50,
                  double depth_mm = 40) {
  const Vec3 left = mean_up_normal(plant, x_mid - gap_mm - depth_mm, x_mid - gap_mm, y0, y1);
  const Vec3 right = mean_up_normal(plant, x_mid + gap_mm, x_mid + gap_mm + depth_mm, y0, y1);
  return -angle_about_y(left, right);
}

// Length of grid line j (constant v) of the mid-surface, along u.
double grid_line_length(const Plant& plant, int j) {
  double length = 0;
  for (int i = 0; i + 1 < plant.rows(); ++i) {
    length += (plant.vertices_cell()[static_cast<std::size_t>((i + 1) * plant.columns() + j)] -
               plant.vertices_cell()[static_cast<std::size_t>(i * plant.columns() + j)])
                  .norm();
  }
  return length;
}

// Least-squares z = a x^2 + b xy + c y^2 + d x + e y + f over the top face within radius_mm
// (XY) of centre; returns the principal curvatures (k1 >= k2) of the fit at the centre.
Eigen::Vector2d quadric_curvatures(const std::vector<Vec3>& points, const Vec3& centre,
                                   double radius_mm) {
  Eigen::MatrixXd a(0, 6);
  Eigen::VectorXd z(0);
  std::vector<Eigen::Matrix<double, 6, 1>> rows;
  std::vector<double> values;
  for (const Vec3& p : points) {
    const double x = p.x() - centre.x();
    const double y = p.y() - centre.y();
    if (x * x + y * y > radius_mm * radius_mm) continue;
    Eigen::Matrix<double, 6, 1> row;
    row << x * x, x * y, y * y, x, y, 1.0;
    rows.push_back(row);
    values.push_back(p.z());
  }
  a.resize(static_cast<Eigen::Index>(rows.size()), 6);
  z.resize(static_cast<Eigen::Index>(rows.size()));
  for (std::size_t i = 0; i < rows.size(); ++i) {
    a.row(static_cast<Eigen::Index>(i)) = rows[i].transpose();
    z(static_cast<Eigen::Index>(i)) = values[i];
  }
  const Eigen::VectorXd q = a.colPivHouseholderQr().solve(z);
  const double slope_sq = q(3) * q(3) + q(4) * q(4);
  Eigen::Matrix2d hessian;
  hessian << 2 * q(0), q(1), q(1), 2 * q(2);
  const Eigen::Vector2d k = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(hessian).eigenvalues() /
                            std::pow(1 + slope_sq, 1.5);
  return {k(1), k(0)};
}

// === The discrete shell

TEST(DiscreteShell, GradientMatchesFiniteDifferences) {
  SurfaceMesh mesh = mesh_surface(flat_plate(100, 80), 20);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> jitter(-1.0, 1.0);
  DiscreteShell shell(mesh.mesh, ShellMaterial{10.0, 206000.0, 0.3});
  for (std::size_t t = 0; t < shell.triangle_count(); ++t) {
    Eigen::Matrix3d strain = Eigen::Matrix3d::Zero();
    Eigen::Matrix3d curvature = Eigen::Matrix3d::Zero();
    strain(0, 0) = 1e-3 * jitter(rng);
    strain(0, 1) = strain(1, 0) = 1e-3 * jitter(rng);
    curvature(1, 1) = 1e-3 * jitter(rng);
    curvature(0, 1) = curvature(1, 0) = 1e-3 * jitter(rng);
    shell.add_inherent_deformation(t, strain, curvature);
  }
  std::vector<Vec3> x = shell.positions();
  for (Vec3& p : x) p += Vec3(0.3 * jitter(rng), 0.3 * jitter(rng), 2.0 * jitter(rng));
  const Eigen::VectorXd g = shell.gradient(x);
  double worst = 0;
  for (std::size_t i = 0; i < 3 * x.size(); ++i) {
    constexpr double kStep = 1e-5;
    std::vector<Vec3> plus = x, minus = x;
    plus[i / 3](static_cast<Eigen::Index>(i % 3)) += kStep;
    minus[i / 3](static_cast<Eigen::Index>(i % 3)) -= kStep;
    const double fd = (shell.energy(plus) - shell.energy(minus)) / (2 * kStep);
    worst = std::max(worst, std::abs(fd - g(static_cast<Eigen::Index>(i))));
  }
  EXPECT_LT(worst, 1e-5 * g.cwiseAbs().maxCoeff()) << "largest |FD - gradient| " << worst;
}

TEST(DiscreteShell, RestStateHasNoEnergyAndEnergyIsRigidInvariant) {
  for (const BSplineSurface& s : {flat_plate(300, 200), rolled_plate(800, 300)}) {
    DiscreteShell shell(mesh_surface(s, 25).mesh, ShellMaterial{20.0, 206000.0, 0.3});
    EXPECT_EQ(shell.energy(), 0.0);
    EXPECT_EQ(shell.gradient(shell.positions()).norm(), 0.0);
    for (std::size_t t = 0; t < shell.triangle_count(); t += 3) {
      shell.add_inherent_deformation(t, -1e-3 * Eigen::Matrix3d::Identity(),
                                     2e-4 * Eigen::Matrix3d::Identity());
    }
    const double before = shell.energy();
    ASSERT_GT(before, 0.0);
    const Eigen::Isometry3d move =
        Eigen::Translation3d(120, -40, 300) * Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized());
    shell.transform(move);
    EXPECT_NEAR(shell.energy(), before, 1e-9 * before);
  }
}

// Uniform rest curvature on a free flat plate must bend it into the exact cylinder of that
// radius, whatever its direction on the mesh (the mid-edge operator is exact for quadratic
// surfaces on a regular grid, and free edges carry no moment).
TEST(DiscreteShell, UniformRestCurvatureGivesTheExactCylinder) {
  constexpr double kRadius = 1500.0;
  for (double direction_deg : {0.0, 90.0, 45.0, 30.0}) {
    DiscreteShell shell(mesh_surface(flat_plate(400, 300), 20).mesh,
                        ShellMaterial{20.0, 206000.0, 0.3});
    const Vec3 d(std::cos(deg_to_rad(direction_deg)), std::sin(deg_to_rad(direction_deg)), 0);
    for (std::size_t t = 0; t < shell.triangle_count(); ++t) {
      shell.add_inherent_deformation(t, Eigen::Matrix3d::Zero(), d * d.transpose() / kRadius);
    }
    const double loaded = shell.energy();
    const ShellSolveReport report = shell.solve();
    ASSERT_TRUE(report.converged);
    // The axis is the direction every normal is perpendicular to; then a circle through the
    // vertices seen along it (Kasa fit).
    Eigen::Matrix3d normal_scatter = Eigen::Matrix3d::Zero();
    for (std::size_t t = 0; t < shell.triangle_count(); ++t) {
      const Vec3 n = shell.triangle_normal(t);
      normal_scatter += n * n.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> axes(normal_scatter);
    const Vec3 axis = axes.eigenvectors().col(0);
    const Vec3 e1 = axis.unitOrthogonal();
    const Vec3 e2 = axis.cross(e1);
    Eigen::MatrixXd a(static_cast<Eigen::Index>(shell.vertex_count()), 3);
    Eigen::VectorXd b(a.rows());
    for (std::size_t i = 0; i < shell.vertex_count(); ++i) {
      const Eigen::Vector2d q(shell.positions()[i].dot(e1), shell.positions()[i].dot(e2));
      a.row(static_cast<Eigen::Index>(i)) << q.x(), q.y(), 1.0;
      b(static_cast<Eigen::Index>(i)) = -q.squaredNorm();
    }
    const Eigen::Vector3d fit = a.colPivHouseholderQr().solve(b);
    const Eigen::Vector2d centre(-fit(0) / 2, -fit(1) / 2);
    const double radius = std::sqrt(centre.squaredNorm() - fit(2));
    double worst_mm = 0;
    for (std::size_t i = 0; i < shell.vertex_count(); ++i) {
      const Eigen::Vector2d q(shell.positions()[i].dot(e1), shell.positions()[i].dot(e2));
      worst_mm = std::max(worst_mm, std::abs((q - centre).norm() - radius));
    }
    std::printf(
        "[ figures  ] uniform rest curvature at %2.0f deg: radius %.3f mm (%+.4f %%), "
        "largest distance off it %.5f mm, energy left %.1e of %.1e N mm, %d Newton its\n",
        direction_deg, radius, 100 * (radius / kRadius - 1), worst_mm, shell.energy(), loaded,
        report.iterations);
    EXPECT_NEAR(radius / kRadius, 1.0, 1e-3) << "direction " << direction_deg << " deg";
    EXPECT_LT(worst_mm, 0.03) << "direction " << direction_deg << " deg";
    EXPECT_LT(shell.energy(), 1e-8 * loaded) << "a compatible rest state is reached exactly";
  }
}

// === Per-pass formula

TEST(ProcessModel, ReproducesTheTableOfSection22) {
  // line-heating.md §2.2, P = 90 kW, eta = 0.6, C_T = C_theta = 0.3. The table was computed
  // with alpha / (rho c) = 1.4e-5 / 5.1e-3 = 2.745e-3 mm^3/J (the note rounds it to 2.7e-3).
  struct Row {
    double h, v, q, q_over_h2, d, shrink, angle_deg;
  };
  const std::vector<Row> table{
      {20, 5, 10800, 27, 18, 0.44, 0.81},   {20, 10, 5400, 13.5, 13, 0.22, 1.40},
      {20, 20, 2700, 6.8, 9, 0.11, 1.06},   {20, 30, 1800, 4.5, 7, 0.07, 0.81},
      {25, 5, 10800, 17, 18, 0.36, 1.39},   {25, 10, 5400, 8.6, 13, 0.18, 1.21},
      {25, 20, 2700, 4.3, 9, 0.09, 0.79},   {25, 30, 1800, 2.9, 7, 0.06, 0.58},
      {29, 5, 10800, 12.8, 18, 0.31, 1.39}, {29, 10, 5400, 6.4, 13, 0.15, 1.02},
      {29, 20, 2700, 3.2, 9, 0.08, 0.63},   {29, 30, 1800, 2.1, 7, 0.05, 0.45}};
  ProcessConstants c;
  c.expansion_per_heat_mm3_j = 1.4e-5 / 5.1e-3;
  for (const Row& r : table) {
    const InherentDeformation d = inherent_deformation(c, r.h, r.v, 90.0);
    SCOPED_TRACE("h = " + std::to_string(r.h) + " mm, v = " + std::to_string(r.v) + " mm/s");
    EXPECT_NEAR(d.heat_input_j_mm, r.q, 1e-9);
    EXPECT_NEAR(d.heat_input_j_mm / (r.h * r.h) / r.q_over_h2, 1.0, 0.02);  // 2 digits
    EXPECT_NEAR(d.heated_depth_mm, r.d, 0.5);
    EXPECT_NEAR(d.transverse_shrink_mm, r.shrink, 0.0051);
    EXPECT_NEAR(rad_to_deg(d.angle_rad), r.angle_deg, 0.0051);
    EXPECT_DOUBLE_EQ(d.band_width_mm, 50.0);  // 2d < w_c at every speed of the table
    // The defaults (2.7e-3) are 1.7 % below the table.
    const InherentDeformation nominal = inherent_deformation(ProcessConstants{}, r.h, r.v, 90.0);
    EXPECT_NEAR(nominal.angle_rad / d.angle_rad, 2.7e-3 / c.expansion_per_heat_mm3_j, 1e-12);
  }
  // Heated through: no angle, shrinkage only.
  const InherentDeformation through = inherent_deformation(ProcessConstants{}, 10.0, 2.0, 90.0);
  EXPECT_EQ(through.angle_rad, 0.0);
  EXPECT_GT(through.transverse_shrink_mm, 0.0);
}

// === Acceptance tests of the model (§5(b)7)

// One straight full-width pass on a free rectangle: the fold angle is theta and the width
// loss delta_T. The width is averaged over the length: the band's longitudinal shrinkage
// bends the two halves in their plane, which narrows the plate near its ends and widens it at
// mid-length, but the mean stress of a free body is zero, so the mean width loss is delta_T.
TEST(PlantAcceptance, OnePassGivesTheFoldAngleAndWidthLossOfItsConstants) {
  const PlantOptions options = test_options(20.0, 20.0);
  Plant plant = make_plant(flat_plate(600, 400), options);
  const double width_before = grid_line_length(plant, plant.columns() / 2);
  std::vector<double> before;
  for (int j = 0; j < plant.columns(); ++j) before.push_back(grid_line_length(plant, j));
  heat_or_fail(plant, job_of({straight_pass(Vec3(300, -20, 20), Vec3(300, 420, 20), 10.0)}));
  const InherentDeformation expected = inherent_deformation(options.constants, 20.0, 10.0, 90.0);
  const double fold = fold_angle(plant, 300, 120, 280);
  double mean_loss = 0;
  for (int j = 0; j < plant.columns(); ++j)
    mean_loss += before[static_cast<std::size_t>(j)] - grid_line_length(plant, j);
  mean_loss /= plant.columns();
  const double mid_loss = width_before - grid_line_length(plant, plant.columns() / 2);
  std::printf(
      "[ figures  ] one pass (h 20, v 10, 90 kW): fold %.4f deg vs theta %.4f (%+.2f %%); "
      "width loss mean %.4f mm, mid-length %.4f, vs delta_T %.4f (%+.2f %%)\n",
      rad_to_deg(fold), rad_to_deg(expected.angle_rad), 100 * (fold / expected.angle_rad - 1),
      mean_loss, mid_loss, expected.transverse_shrink_mm,
      100 * (mean_loss / expected.transverse_shrink_mm - 1));
  EXPECT_NEAR(fold / expected.angle_rad, 1.0, 0.02);
  EXPECT_NEAR(mean_loss / expected.transverse_shrink_mm, 1.0, 0.05);
}

// N parallel passes at spacing s: a cylinder of curvature theta / s across the passes and
// none along them. Exactly so for the bending alone; the full model's along-line terms
// (kappa*_par = 0.1 kappa*_perp and the longitudinal shrinkage) also bend the heated region a
// little along the passes (about 5 % of the curvature across), which takes 2-3 % off it.
TEST(PlantAcceptance, ParallelPassesGiveACylinderOfCurvatureThetaOverSpacing) {
  struct Case {
    const char* name;
    double spacing_mm;
    bool along_line_terms;
    double tolerance;
  };
  for (const Case& c :
       {Case{"bending only", 120, false, 0.015}, Case{"bending only", 200, false, 0.015},
        Case{"full model", 120, true, 0.04}}) {
    PlantOptions options = test_options(20.0, 20.0);
    if (!c.along_line_terms) {
      options.longitudinal_curvature_ratio = 0.0;
      options.constants.longitudinal_force_kn_per_j_mm = 0.0;
    }
    const double width = 4 * c.spacing_mm + 220;
    Plant plant = make_plant(flat_plate(width, 400), options);
    constexpr int kPasses = 5;
    std::vector<forming::HeatingPass> passes;
    for (int k = 0; k < kPasses; ++k) {
      const double x = width / 2 + (k - 2) * c.spacing_mm;
      passes.push_back(straight_pass(Vec3(x, -20, 20), Vec3(x, 420, 20), 10.0));
    }
    heat_or_fail(plant, job_of(passes));
    const double theta = inherent_deformation(options.constants, 20.0, 10.0, 90.0).angle_rad;
    // Normals of the strips midway between passes: the outer two span N - 2 spacings.
    const double x_first = width / 2 - 1.5 * c.spacing_mm;
    const double x_last = width / 2 + 1.5 * c.spacing_mm;
    const Vec3 n_first = mean_up_normal(plant, x_first - 20, x_first + 20, 120, 280);
    const Vec3 n_last = mean_up_normal(plant, x_last - 20, x_last + 20, 120, 280);
    const double across = -angle_about_y(n_first, n_last) / (x_last - x_first);
    // Along the passes: the heated region's normal near both ends of the middle section.
    const Vec3 n_low = mean_up_normal(plant, x_first - 20, x_last + 20, 60, 140);
    const Vec3 n_high = mean_up_normal(plant, x_first - 20, x_last + 20, 260, 340);
    const double along =
        std::atan2(n_low.y() * n_high.z() - n_low.z() * n_high.y(), n_low.dot(n_high)) / 200.0;
    std::printf(
        "[ figures  ] %d passes at %.0f mm (%s): curvature across %.4e /mm vs theta/s %.4e "
        "(%+.2f %%), along %.2e /mm (%.1f %% of across)\n",
        kPasses, c.spacing_mm, c.name, across, theta / c.spacing_mm,
        100 * (across * c.spacing_mm / theta - 1), along, 100 * along / across);
    EXPECT_NEAR(across * c.spacing_mm / theta, 1.0, c.tolerance)
        << c.name << ", s " << c.spacing_mm;
    EXPECT_LT(std::abs(along), (c.along_line_terms ? 0.06 : 0.005) * across) << c.name;
  }
}

TEST(PlantAcceptance, ARingOfPassesGivesABowl) {
  const PlantOptions options = test_options(20.0, 20.0);
  Plant plant = make_plant(flat_plate(600, 600), options);
  heat_or_fail(plant, job_of({ring_pass(Vec3(300, 300, 20), 150, 8.0)}));
  const Eigen::Vector2d k = quadric_curvatures(plant.top_face_cell(), Vec3(300, 300, 0), 200);
  std::printf("[ figures  ] ring r 150: centre curvatures %.3e, %.3e /mm, K %.3e /mm^2\n", k(0),
              k(1), k(0) * k(1));
  EXPECT_GT(k(1), 0.0) << "both principal curvatures up: a bowl";
  EXPECT_GT(k(0) * k(1), 0.0);
}

TEST(PlantAcceptance, ACentreBandOfShrinkPassesGivesASaddle) {
  const PlantOptions options = test_options(20.0, 20.0);
  Plant plant = make_plant(flat_plate(700, 500), options);
  std::vector<forming::HeatingPass> passes;
  for (double y : {250.0, 180.0, 320.0}) {
    forming::HeatingPass pass = straight_pass(Vec3(-20, y, 20), Vec3(720, y, 20), 5.0);
    pass.kind = forming::PassKind::Shrink;
    passes.push_back(pass);
  }
  heat_or_fail(plant, job_of(passes));
  const Eigen::Vector2d k = quadric_curvatures(plant.top_face_cell(), Vec3(350, 250, 0), 220);
  std::printf("[ figures  ] centre band: curvatures %.3e, %.3e /mm, K %.3e /mm^2\n", k(0), k(1),
              k(0) * k(1));
  EXPECT_LT(k(0) * k(1), 0.0) << "curvatures of opposite sign: a saddle";
}

TEST(PlantAcceptance, ResultsConvergeAsTheMeshIsRefined) {
  auto bowl = [](double edge) {
    Plant plant = make_plant(flat_plate(600, 600), test_options(20.0, edge));
    EXPECT_TRUE(plant.heat(job_of({ring_pass(Vec3(300, 300, 20), 150, 8.0),
                                   straight_pass(Vec3(-20, 300, 20), Vec3(620, 300, 20), 12.0)})));
    const Eigen::Vector2d k = quadric_curvatures(plant.top_face_cell(), Vec3(300, 300, 0), 250);
    double lowest = 1e300, highest = -1e300;
    for (const Vec3& p : plant.top_face_cell()) {
      lowest = std::min(lowest, p.z());
      highest = std::max(highest, p.z());
    }
    return Eigen::Vector3d(k(0), k(1), highest - lowest);
  };
  const Eigen::Vector3d coarse = bowl(24.0);
  const Eigen::Vector3d fine = bowl(12.0);
  std::printf(
      "[ figures  ] mesh 24 -> 12 mm: k1 %.4e -> %.4e (%+.2f %%), k2 %.4e -> %.4e (%+.2f %%), "
      "rise %.3f -> %.3f mm (%+.2f %%)\n",
      coarse(0), fine(0), 100 * (coarse(0) / fine(0) - 1), coarse(1), fine(1),
      100 * (coarse(1) / fine(1) - 1), coarse(2), fine(2), 100 * (coarse(2) / fine(2) - 1));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(coarse(i) / fine(i), 1.0, 0.03) << "quantity " << i;
}

// === Second-order effects of the recipe

TEST(PlantPhysics, EdgeEffectWeakensThePassNearItsEnds) {
  PlantOptions options = test_options(20.0, 20.0);
  Plant steady = make_plant(flat_plate(600, 500), options);
  options.end_ramp_mm = 75.0;
  Plant ramped = make_plant(flat_plate(600, 500), options);
  const auto job = job_of({straight_pass(Vec3(300, -20, 20), Vec3(300, 520, 20), 10.0)});
  heat_or_fail(steady, job);
  heat_or_fail(ramped, job);
  const double end_steady = fold_angle(steady, 300, 0, 40);
  const double end_ramped = fold_angle(ramped, 300, 0, 40);
  const double mid_steady = fold_angle(steady, 300, 200, 300);
  const double mid_ramped = fold_angle(ramped, 300, 200, 300);
  std::printf(
      "[ figures  ] edge ramp 75 mm: fold at the ends %.4f deg (steady %.4f), mid-length %.4f "
      "(steady %.4f)\n",
      rad_to_deg(end_ramped), rad_to_deg(end_steady), rad_to_deg(mid_ramped),
      rad_to_deg(mid_steady));
  // The stiff halves spread the weaker ends along the line, so the whole fold drops a little
  // and the ends drop most.
  EXPECT_LT(end_ramped / end_steady, mid_ramped / mid_steady);
  EXPECT_LT(mid_ramped, mid_steady);
  EXPECT_GT(mid_ramped, 0.85 * mid_steady);
}

TEST(PlantPhysics, ASecondPassOverAHeatedBandInTheSameJobGivesSeventyPercent) {
  const PlantOptions options = test_options(20.0, 20.0);
  const auto pass = straight_pass(Vec3(300, -20, 20), Vec3(300, 420, 20), 10.0);
  Plant same_job = make_plant(flat_plate(600, 400), options);
  heat_or_fail(same_job, job_of({pass, pass}));
  Plant two_jobs = make_plant(flat_plate(600, 400), options);
  heat_or_fail(two_jobs, job_of({pass}));
  heat_or_fail(two_jobs, job_of({pass}));
  const double theta = inherent_deformation(options.constants, 20.0, 10.0, 90.0).angle_rad;
  const double repeated = fold_angle(same_job, 300, 120, 280);
  const double separate = fold_angle(two_jobs, 300, 120, 280);
  std::printf("[ figures  ] same track twice: in one job %.3f theta, in two jobs %.3f theta\n",
              repeated / theta, separate / theta);
  EXPECT_NEAR(repeated / theta, 1.7, 0.04);
  EXPECT_NEAR(separate / theta, 2.0, 0.04);
}

TEST(PlantPhysics, ABottomPassBendsTheOtherWay) {
  const PlantOptions options = test_options(20.0, 20.0);
  Plant plant = make_plant(flat_plate(600, 400), options);
  heat_or_fail(
      plant,
      job_of({straight_pass(Vec3(300, -20, 20), Vec3(300, 420, 20), 10.0, PlateSide::Bottom)}));
  const double theta = inherent_deformation(options.constants, 20.0, 10.0, 90.0).angle_rad;
  EXPECT_NEAR(fold_angle(plant, 300, 120, 280) / theta, -1.0, 0.02);
}

TEST(PlantPhysics, TurnOverKeepsThePlateOnTheBedAndFlipsWhatTheHeadSees) {
  const PlantOptions options = test_options(20.0, 20.0);
  Plant plant = make_plant(flat_plate(600, 400), options);
  const auto pass = straight_pass(Vec3(300, -20, 20), Vec3(300, 420, 20), 10.0);
  heat_or_fail(plant, job_of({pass}));
  const double theta = inherent_deformation(options.constants, 20.0, 10.0, 90.0).angle_rad;
  const double before = fold_angle(plant, 300, 120, 280);
  const std::vector<Vec3> shape_before = plant.vertices_plate();
  auto lowest_bottom = [&] {
    double z = 1e300;
    const auto normals = plant.up_normals_cell();
    for (std::size_t i = 0; i < normals.size(); ++i) {
      z = std::min(z, (plant.vertices_cell()[i] - 10.0 * normals[i]).z());
    }
    return z;
  };
  const double bed = lowest_bottom();
  Eigen::AlignedBox3d box_before;
  for (const Vec3& p : plant.vertices_cell()) box_before.extend(p);
  plant.turn_over();
  Eigen::AlignedBox3d box_after;
  for (const Vec3& p : plant.vertices_cell()) box_after.extend(p);
  EXPECT_FALSE(plant.initial_face_up());
  EXPECT_NEAR(lowest_bottom(), bed, 1e-9) << "still on the bed";
  EXPECT_NEAR(box_after.min().x(), box_before.min().x(), 0.5);
  EXPECT_NEAR(box_after.max().y(), box_before.max().y(), 0.5);
  // The plate itself has not changed shape: only where it lies.
  double moved = 0;
  const std::vector<Vec3> shape_after = plant.vertices_plate();
  for (std::size_t i = 0; i < shape_after.size(); ++i)
    moved = std::max(moved, (shape_after[i] - shape_before[i]).norm());
  EXPECT_LT(moved, 1e-9);
  // Seen from above, the valley is now a ridge; a top pass now heats the other face and
  // takes the fold back out.
  EXPECT_NEAR(fold_angle(plant, 300, 120, 280) / before, -1.0, 1e-6);
  heat_or_fail(plant, job_of({pass}));
  EXPECT_NEAR(fold_angle(plant, 300, 120, 280) / theta, 0.0, 0.03);
}

TEST(PlantPhysics, PassesFollowThePlateWhereverItLies) {
  // The plate turned 90 degrees on the bed: its length (plate Y) runs along the cell's X.
  const Eigen::Isometry3d cell_from_plate =
      Eigen::Translation3d(1000, 200, 50) * Eigen::AngleAxisd(kPi / 2, Vec3::UnitZ());
  const PlantOptions options = test_options(20.0, 20.0);
  Plant plant = make_plant(flat_plate(400, 600), options, cell_from_plate);
  // Plate x = 200 is the line along plate Y through the middle; in the cell it runs along X.
  const Vec3 a = cell_from_plate * Vec3(200, -20, 10);
  const Vec3 b = cell_from_plate * Vec3(200, 620, 10);
  heat_or_fail(plant, job_of({straight_pass(a, b, 10.0)}));
  const double theta = inherent_deformation(options.constants, 20.0, 10.0, 90.0).angle_rad;
  // In the plate frame the fold is about plate Y at x = 200.
  const std::vector<Vec3> v = plant.vertices_plate();
  Vec3 left = Vec3::Zero(), right = Vec3::Zero();
  for (std::size_t t = 0; t < plant.triangles().size(); ++t) {
    const auto& tri = plant.triangles()[t];
    const Vec3 c = (v[static_cast<std::size_t>(tri[0])] + v[static_cast<std::size_t>(tri[1])] +
                    v[static_cast<std::size_t>(tri[2])]) /
                   3;
    const Vec3 n =
        (v[static_cast<std::size_t>(tri[1])] - v[static_cast<std::size_t>(tri[0])])
            .cross(v[static_cast<std::size_t>(tri[2])] - v[static_cast<std::size_t>(tri[0])]);
    if (c.y() < 200 || c.y() > 400) continue;
    if (c.x() > 110 && c.x() < 150) left += n;
    if (c.x() > 250 && c.x() < 290) right += n;
  }
  EXPECT_NEAR(-angle_about_y(left.normalized(), right.normalized()) / theta, 1.0, 0.02);
}

TEST(PlantPhysics, ACurvedStartingPlateIsStressFreeAndBendsFurther) {
  const PlantOptions options = test_options(20.0, 20.0);
  Plant plant = make_plant(rolled_plate(800, 400), options);
  EXPECT_EQ(plant.shell().energy(), 0.0);
  auto rim_angle = [&] {
    // Angle between the normals of the two long rims (strips along Y at the arc's ends).
    Eigen::AlignedBox3d box;
    for (const Vec3& p : plant.vertices_cell()) box.extend(p);
    const Vec3 a = mean_up_normal(plant, box.min().x(), box.min().x() + 30, 100, 300);
    const Vec3 b = mean_up_normal(plant, box.max().x() - 30, box.max().x(), 100, 300);
    return -angle_about_y(a, b);
  };
  const double before = rim_angle();
  Eigen::AlignedBox3d box;
  for (const Vec3& p : plant.vertices_cell()) box.extend(p);
  const double x_mid = box.center().x();
  heat_or_fail(plant, job_of({straight_pass(Vec3(x_mid, -20, 500), Vec3(x_mid, 420, 500), 10.0)}));
  const double theta = inherent_deformation(options.constants, 20.0, 10.0, 90.0).angle_rad;
  std::printf("[ figures  ] rolled plate R 800: rim angle %.3f -> %.3f deg, change %.4f theta\n",
              rad_to_deg(before), rad_to_deg(rim_angle()), (rim_angle() - before) / theta);
  EXPECT_NEAR((rim_angle() - before) / theta, 1.0, 0.03);
}

TEST(PlantPhysics, AJobEndsInFullEquilibriumEvenWhenItsLastPassMissesThePlate) {
  Plant plant = make_plant(flat_plate(500, 400), test_options(20.0, 25.0));
  const auto report =
      plant.heat(job_of({straight_pass(Vec3(250, -20, 20), Vec3(250, 420, 20), 10.0),
                         straight_pass(Vec3(-300, 0, 0), Vec3(-200, 0, 0), 10.0)}));
  ASSERT_TRUE(report) << report.error().message;
  EXPECT_FALSE(report->passes[1].on_plate);
  EXPECT_TRUE(report->job_solve.converged);
  EXPECT_LE(report->job_solve.final_residual_n, 1e-8 * report->passes[0].solve.initial_residual_n);
}

// === The truth: gains, scatter, drift

TEST(PlantTruthModel, GainsScaleTheResponse) {
  PlantOptions options = test_options(20.0, 20.0);
  options.truth.angle_gain = 1.25;
  options.truth.shrink_gain = 0.8;
  Plant plant = make_plant(flat_plate(600, 400), options);
  std::vector<double> before;
  for (int j = 0; j < plant.columns(); ++j) before.push_back(grid_line_length(plant, j));
  const auto report =
      plant.heat(job_of({straight_pass(Vec3(300, -20, 20), Vec3(300, 420, 20), 10.0)}));
  ASSERT_TRUE(report);
  const InherentDeformation nominal = inherent_deformation(options.constants, 20.0, 10.0, 90.0);
  double loss = 0;
  for (int j = 0; j < plant.columns(); ++j)
    loss += before[static_cast<std::size_t>(j)] - grid_line_length(plant, j);
  loss /= plant.columns();
  EXPECT_NEAR(fold_angle(plant, 300, 120, 280) / nominal.angle_rad, 1.25, 0.025);
  EXPECT_NEAR(loss / nominal.transverse_shrink_mm, 0.8, 0.04);
  EXPECT_NEAR(report->passes[0].angle_deg, rad_to_deg(1.25 * nominal.angle_rad), 1e-9);
  EXPECT_NEAR(report->passes[0].transverse_shrink_mm, 0.8 * nominal.transverse_shrink_mm, 1e-12);
}

TEST(PlantTruthModel, ScatterIsSeededLognormalPerPassAndDriftCompounds) {
  // Passes beside the plate: nothing to heat, but each one draws its truth.
  std::vector<forming::HeatingPass> passes(300,
                                           straight_pass(Vec3(-500, 0, 0), Vec3(-400, 0, 0), 10.0));
  PlantOptions options = test_options(20.0, 40.0);
  options.truth.scatter = 0.08;
  Plant a = make_plant(flat_plate(200, 200), options);
  Plant b = make_plant(flat_plate(200, 200), options);
  options.truth.seed = 2;
  Plant c = make_plant(flat_plate(200, 200), options);
  const auto ra = a.heat(job_of(passes)), rb = b.heat(job_of(passes)), rc = c.heat(job_of(passes));
  ASSERT_TRUE(ra && rb && rc);
  double sum = 0, sum_sq = 0, cross = 0;
  int same_as_b = 0, same_as_c = 0;
  for (std::size_t i = 0; i < passes.size(); ++i) {
    const double la = std::log(ra->passes[i].angle_multiplier);
    const double ls = std::log(ra->passes[i].shrink_multiplier);
    sum += la;
    sum_sq += la * la;
    cross += la * ls;
    same_as_b += ra->passes[i].angle_multiplier == rb->passes[i].angle_multiplier ? 1 : 0;
    same_as_c += ra->passes[i].angle_multiplier == rc->passes[i].angle_multiplier ? 1 : 0;
  }
  const double n = static_cast<double>(passes.size());
  const double mean = sum / n;
  const double sigma = std::sqrt(sum_sq / n - mean * mean);
  std::printf(
      "[ figures  ] scatter 0.08 over %zu passes: ln-multiplier mean %+.4f, sigma %.4f, "
      "angle/shrink correlation %+.3f\n",
      passes.size(), mean, sigma, cross / n / (sigma * sigma));
  EXPECT_NEAR(sigma, 0.08, 3 * 0.08 / std::sqrt(2 * n));
  EXPECT_LT(std::abs(mean), 3 * 0.08 / std::sqrt(n));
  EXPECT_LT(std::abs(cross / n) / (sigma * sigma), 3 / std::sqrt(n))
      << "angle and shrink scatter apart";
  EXPECT_EQ(same_as_b, static_cast<int>(passes.size())) << "same seed, same truth";
  EXPECT_LT(same_as_c, 3) << "another seed, another truth";

  PlantOptions drifting = test_options(20.0, 40.0);
  drifting.truth.drift_per_pass = -0.01;
  drifting.truth.angle_gain = 1.1;
  Plant d = make_plant(flat_plate(200, 200), drifting);
  const auto first = d.heat(job_of({passes[0], passes[1], passes[2]}));
  const auto second = d.heat(job_of({passes[0], passes[1]}));
  ASSERT_TRUE(first && second);
  EXPECT_NEAR(first->passes[0].angle_multiplier, 1.1, 1e-12);
  EXPECT_NEAR(first->passes[2].angle_multiplier, 1.1 * 0.99 * 0.99, 1e-12);
  EXPECT_NEAR(second->passes[1].angle_multiplier, 1.1 * std::pow(0.99, 4), 1e-12)
      << "drift runs across jobs";
  EXPECT_NEAR(second->passes[1].shrink_multiplier, std::pow(0.99, 4), 1e-12);
  EXPECT_EQ(d.passes_run(), 5);
}

TEST(PlantTruthModel, TheSameJobOnTheSamePlantGivesTheSameShape) {
  PlantOptions options = test_options(20.0, 25.0);
  options.truth.scatter = 0.1;
  Plant a = make_plant(flat_plate(500, 400), options);
  Plant b = make_plant(flat_plate(500, 400), options);
  const auto job = job_of({straight_pass(Vec3(200, -20, 20), Vec3(260, 420, 20), 10.0),
                           straight_pass(Vec3(-20, 150, 20), Vec3(520, 250, 20), 14.0)});
  heat_or_fail(a, job);
  heat_or_fail(b, job);
  EXPECT_EQ(a.vertices_cell(), b.vertices_cell());
}

// === The scanner

TEST(PlantScanner, NoiseDropoutsAndOutliersMatchTheOptions) {
  Plant plant = make_plant(flat_plate(600, 400), test_options(20.0, 25.0));
  ScannerOptions noisy;
  noisy.spacing_mm = 2.0;
  noisy.noise_mm = 0.5;
  noisy.dropout_fraction = 0.01;
  noisy.outlier_fraction = 0.001;
  ScannerOptions no_noise = noisy;
  no_noise.noise_mm = 0.0;
  ScannerOptions clean = no_noise;
  clean.outlier_fraction = 0.0;
  const auto a = plant.scan(noisy, 11), b = plant.scan(no_noise, 11), c = plant.scan(clean, 11);
  ASSERT_TRUE(a && b && c);
  ASSERT_EQ(a->points_cell_mm.size(), c->points_cell_mm.size())
      << "the same seed drops the same points";
  const double on_plate = static_cast<double>(c->points_cell_mm.size() + c->dropouts);
  double sum = 0, sum_sq = 0;
  std::size_t inliers = 0, lifted = 0;
  for (std::size_t i = 0; i < a->points_cell_mm.size(); ++i) {
    ASSERT_EQ(a->columns[i], c->columns[i]);
    EXPECT_NEAR(c->points_cell_mm[i].z(), 10.0, 1e-9) << "the top face of a 20 mm plate at z = 0";
    const double lift = b->points_cell_mm[i].z() - c->points_cell_mm[i].z();
    if (lift > 0) {
      ++lifted;
      EXPECT_GE(lift, 5.0);
      EXPECT_LE(lift, 50.0);
      continue;
    }
    const double noise = a->points_cell_mm[i].z() - c->points_cell_mm[i].z();
    sum += noise;
    sum_sq += noise * noise;
    ++inliers;
  }
  const double n = static_cast<double>(inliers);
  const double mean = sum / n;
  const double sigma = std::sqrt(sum_sq / n - mean * mean);
  const double dropout_rate = static_cast<double>(a->dropouts) / on_plate;
  const double outlier_rate =
      static_cast<double>(lifted) / static_cast<double>(a->points_cell_mm.size());
  std::printf(
      "[ figures  ] scan of %.0f points: noise sigma %.4f mm (asked 0.5), mean %+.4f; dropouts "
      "%.3f %%, "
      "outliers %.3f %%\n",
      on_plate, sigma, mean, 100 * dropout_rate, 100 * outlier_rate);
  EXPECT_NEAR(sigma, 0.5, 0.5 * 4 / std::sqrt(2 * n));
  EXPECT_LT(std::abs(mean), 4 * 0.5 / std::sqrt(n));
  EXPECT_NEAR(dropout_rate, 0.01, 4 * std::sqrt(0.01 * 0.99 / on_plate));
  EXPECT_NEAR(outlier_rate, 0.001, 4 * std::sqrt(0.001 * 0.999 / on_plate));
  EXPECT_EQ(lifted, a->outliers);
}

TEST(PlantScanner, ProfilesRunAlongTheBedsXRowByRow) {
  // A curved plate turned 30 degrees on the bed: profiles still follow the bed, not the plate.
  const Eigen::Isometry3d cell_from_plate =
      Eigen::Translation3d(300, 100, 0) * Eigen::AngleAxisd(kPi / 6, Vec3::UnitZ());
  Plant plant = make_plant(rolled_plate(900, 400), test_options(20.0, 25.0), cell_from_plate);
  ScannerOptions options;
  options.spacing_mm = 12.0;
  options.point_spacing_mm = 4.0;
  const auto scan = plant.scan(options, 3);
  ASSERT_TRUE(scan);
  ASSERT_GT(scan->profile_count(), 10u);
  double previous_y = -1e300;
  for (std::size_t r = 0; r < scan->profile_count(); ++r) {
    int previous_column = -1;
    for (std::size_t i = scan->profile_offsets[r]; i < scan->profile_offsets[r + 1]; ++i) {
      const Vec3& p = scan->points_cell_mm[i];
      EXPECT_NEAR(p.y(), scan->y0_mm + static_cast<double>(r) * 12.0, 1e-9);
      EXPECT_NEAR(p.x(), scan->x0_mm + scan->columns[i] * 4.0, 1e-9);
      EXPECT_GT(scan->columns[i], previous_column);
      previous_column = scan->columns[i];
    }
    const double y = scan->y0_mm + static_cast<double>(r) * 12.0;
    EXPECT_GT(y, previous_y);
    previous_y = y;
  }
  const auto again = plant.scan(options, 3);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->points_cell_mm, scan->points_cell_mm);
}

// === Bad input

TEST(PlantInput, BadJobsAreRejectedBeforeAnythingIsHeated) {
  Plant plant = make_plant(flat_plate(300, 300), test_options(20.0, 30.0));
  const std::vector<Vec3> before = plant.vertices_cell();
  const auto good = straight_pass(Vec3(150, -10, 20), Vec3(150, 310, 20), 10.0);
  struct Case {
    forming::HeatingPass pass;
    std::string says;
  };
  std::vector<Case> cases;
  cases.push_back({good, "path_cell_mm has 1 vertices"});
  cases.back().pass.path_cell_mm.resize(1);
  cases.push_back({good, "speed_mm_s has 2 entries"});
  cases.back().pass.speed_mm_s = {10, 10};
  cases.push_back({good, "speed_mm_s[0]"});
  cases.back().pass.speed_mm_s = {-1};
  cases.push_back({good, "path_cell_mm[1] is not finite"});
  cases.back().pass.path_cell_mm[1].x() = std::nan("");
  cases.push_back({good, "power_kw"});
  cases.back().pass.power_kw = -5;
  for (const Case& c : cases) {
    const auto report = plant.heat(job_of({good, c.pass}));
    ASSERT_FALSE(report) << c.says;
    EXPECT_EQ(report.error().code, ErrorCode::InvalidInput);
    EXPECT_NE(report.error().message.find("pass 1"), std::string::npos) << report.error().message;
    EXPECT_NE(report.error().message.find(c.says), std::string::npos) << report.error().message;
  }
  EXPECT_EQ(plant.vertices_cell(), before) << "the good first pass was not run either";
  EXPECT_EQ(plant.passes_run(), 0);

  PlantOptions bad = test_options(-3.0, 20.0);
  bad.truth.scatter = 2.0;
  const auto created = Plant::create(flat_plate(300, 300), Eigen::Isometry3d::Identity(), bad);
  ASSERT_FALSE(created);
  EXPECT_EQ(created.error().code, ErrorCode::InvalidConfig);
  EXPECT_NE(created.error().message.find("thickness_mm"), std::string::npos);
  EXPECT_NE(created.error().message.find("truth.scatter"), std::string::npos);

  // A patch with one edge collapsed to a point meshes into zero-area triangles.
  const BSplineSurface fan(1, 1, {0, 0, 1, 1}, {0, 0, 1, 1}, 2, 2,
                           {Vec3(0, 0, 0), Vec3(0, 0, 0), Vec3(300, 0, 0), Vec3(300, 300, 0)});
  const auto degenerate =
      Plant::create(fan, Eigen::Isometry3d::Identity(), test_options(20.0, 30.0));
  ASSERT_FALSE(degenerate);
  EXPECT_EQ(degenerate.error().code, ErrorCode::Unsupported);
  EXPECT_NE(degenerate.error().message.find("degenerate"), std::string::npos);

  ScannerOptions scanner;
  scanner.spacing_mm = 0.0;
  const auto scan = plant.scan(scanner, 1);
  ASSERT_FALSE(scan);
  EXPECT_NE(scan.error().message.find("spacing_mm"), std::string::npos);
  scanner.spacing_mm = 1e-3;
  EXPECT_FALSE(plant.scan(scanner, 1)) << "too many points";
}

// === The sample plate: speed, and solving once per job against after every pass

TEST(PlantSpeed, TenPassesOnTheSamplePlate) {
  auto run = [](SolveSchedule schedule, double edge, double* cpu_s) {
    PlantOptions options;  // 29 mm, the recipe's constants, edge effect on
    options.target_edge_mm = edge;
    options.schedule = schedule;
    Plant plant = make_plant(flat_plate(949, 799), options);
    std::vector<forming::HeatingPass> passes;
    for (int k = 0; k < 10; ++k) {  // middle-out, alternating sides, 90 mm apart
      const double x = 474.5 + ((k % 2) ? 1 : -1) * (45.0 + 90.0 * (k / 2));
      passes.push_back(straight_pass(Vec3(x, 30, 29), Vec3(x, 769, 29), 12.0));
    }
    const std::clock_t start = std::clock();
    const auto report = plant.heat(job_of(passes));
    *cpu_s = static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
    EXPECT_TRUE(report) << report.error().message;
    std::printf(
        "[ figures  ] sample plate 949 x 799 x 29, %zu vertices, 10 passes, %s: %.2f s CPU, "
        "%d Newton iterations, %d factorisations\n",
        plant.vertices_cell().size(),
        schedule == SolveSchedule::AfterEachPass ? "after each pass" : "once per job", *cpu_s,
        report ? report->newton_iterations : -1, report ? report->factorizations : -1);
    return plant;
  };
  double each_s = 0, once_s = 0;
  const Plant each = run(SolveSchedule::AfterEachPass, 20.0, &each_s);
  const Plant once = run(SolveSchedule::OncePerJob, 20.0, &once_s);
  // Solving between passes moves where later passes land by a fraction of a millimetre; the
  // shapes agree to a small part of the plate's rise.
  double rise = 0, apart = 0;
  double lowest = 1e300;
  for (const Vec3& p : each.vertices_cell()) lowest = std::min(lowest, p.z());
  for (std::size_t i = 0; i < each.vertices_cell().size(); ++i) {
    rise = std::max(rise, each.vertices_cell()[i].z() - lowest);
    apart = std::max(apart, (each.vertices_cell()[i] - once.vertices_cell()[i]).norm());
  }
  std::printf("[ figures  ] after each pass vs once per job: %.3f mm apart at most, rise %.2f mm\n",
              apart, rise);
  EXPECT_LT(apart, 0.02 * rise);
  EXPECT_GT(rise, 5.0);
}

}  // namespace
}  // namespace hullform::plant
