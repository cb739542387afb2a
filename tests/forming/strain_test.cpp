// Strain analysis on exact shapes: curvature change of cylinders and spheres against a flat
// plate, membrane strain of scaled grids, zero for equal shapes, excluded nodes, and
// invariance under rigid motion.

#include "hullform/forming/strain.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "grids.hpp"

namespace hullform::forming {
namespace {

using geometry::CorrespondenceCase;
using geometry::Vec3;
using test::make_grid;

constexpr int kRows = 33;
constexpr int kCols = 28;
constexpr double kWidth = 949.0;
constexpr double kLength = 799.0;

StrainField analyse(const geometry::MappingGrid& grid, const Vec3& up = Vec3::UnitZ(),
                    const StrainOptions& options = {}) {
  auto field = analyse_strain(grid, up, options);
  EXPECT_TRUE(field) << (field ? "" : field.error().message);
  return field ? *field : StrainField{};
}

// The tensor's value along a unit direction of the plate frame.
double along(const NodeStrain& n, const Eigen::Matrix2d& m, const Vec3& dir) {
  return dir.dot(n.to_plate(m) * dir);
}

TEST(Strain, FlatPlateToCylinderNeedsOneOverRAcrossTheAxisAndNothingAlong) {
  for (const double radius : {5000.0, -8000.0}) {
    SCOPED_TRACE(radius);
    const StrainField field = analyse(
        make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(radius), test::flat()));
    ASSERT_EQ(field.valid_count, kRows * kCols);
    for (const NodeStrain& n : field.nodes) {
      const double across = along(n, n.curvature_change_per_mm, Vec3::UnitX());
      EXPECT_NEAR(across * radius, 1.0, 2e-3);
      EXPECT_NEAR(along(n, n.curvature_change_per_mm, Vec3::UnitY()), 0.0, 1e-9);
      EXPECT_NEAR(n.curvature.major * radius, 1.0, 2e-3);
      EXPECT_NEAR(std::abs(n.curvature.major_dir.x()), 1.0, 1e-6);
      EXPECT_NEAR(n.curvature.minor, 0.0, 1e-9);
      // Rolled without stretching: no membrane strain.
      EXPECT_LT(n.membrane_strain.norm(), 1e-6);
    }
  }
}

TEST(Strain, FlatPlateToSphereNeedsBothCurvatures) {
  const double R = 6000.0;
  const StrainField field =
      analyse(make_grid(kRows, kCols, kWidth, kLength, test::sphere_graph(R), test::flat()));
  for (int i = 0; i < kRows; ++i) {
    for (int j = 0; j < kCols; ++j) {
      const NodeStrain& n = field.at(i, j);
      const Eigen::Vector2d p = test::material(i, j, kRows, kCols, kWidth, kLength);
      // B of the graph z = R − √(R² − r²) in the flat plate's frame.
      const double w = R * R - p.squaredNorm();
      const double scale = 1.0 / (R * w);
      const double xx = (R * R - p.y() * p.y()) * scale;
      const double yy = (R * R - p.x() * p.x()) * scale;
      const double xy = p.x() * p.y() * scale;
      // Within the discretisation error of the smoothing window, of order (σ h / R)².
      EXPECT_NEAR(along(n, n.curvature_change_per_mm, Vec3::UnitX()), xx, 2e-3 / R);
      EXPECT_NEAR(along(n, n.curvature_change_per_mm, Vec3::UnitY()), yy, 2e-3 / R);
      const Vec3 diagonal = Vec3(1, 1, 0).normalized();
      EXPECT_NEAR(along(n, n.curvature_change_per_mm, diagonal), 0.5 * (xx + yy) + xy, 2e-3 / R);
      EXPECT_GT(n.curvature.minor * R, 0.99);  // both principal values ≈ 1/R
    }
  }
}

TEST(Strain, EquidistantSphereNeedsCircumferentialShrinkTowardTheEdge) {
  const double R = 5000.0;
  const StrainField field =
      analyse(make_grid(kRows, kCols, kWidth, kLength, test::sphere_equidistant(R), test::flat()));
  for (int i = 0; i < kRows; ++i) {
    for (int j = 0; j < kCols; ++j) {
      const Eigen::Vector2d p = test::material(i, j, kRows, kCols, kWidth, kLength);
      const double r = p.norm();
      if (r < 100.0) continue;
      const NodeStrain& n = field.at(i, j);
      const Vec3 radial = Vec3(p.x(), p.y(), 0).normalized();
      const Vec3 hoop = Vec3(-p.y(), p.x(), 0).normalized();
      const double ratio = R * std::sin(r / R) / r;
      EXPECT_NEAR(along(n, n.membrane_strain, radial), 0.0, 1e-5);
      EXPECT_NEAR(along(n, n.membrane_strain, hoop), 0.5 * (ratio * ratio - 1.0), 1e-5);
      // In the flat plate's frame: the design's hoop lengths are `ratio` times the plate's.
      EXPECT_NEAR(along(n, n.curvature_change_per_mm, radial) * R, 1.0, 2e-3);
      EXPECT_NEAR(along(n, n.curvature_change_per_mm, hoop) * R, ratio * ratio, 2e-3);
    }
  }
}

TEST(Strain, UniformlyScaledGridHasIsotropicMembraneStrain) {
  const double factor = 1.002;
  for (const auto& shape : {test::flat(), test::cylinder_across_y(4000.0)}) {
    const StrainField field =
        analyse(make_grid(kRows, kCols, kWidth, kLength, shape, test::scaled(shape, factor)));
    const double expected = 0.5 * (1.0 / (factor * factor) - 1.0);  // current larger: shrink
    for (const NodeStrain& n : field.nodes) {
      EXPECT_NEAR(n.membrane_strain(0, 0), expected, 1e-9);
      EXPECT_NEAR(n.membrane_strain(1, 1), expected, 1e-9);
      EXPECT_NEAR(n.membrane_strain(0, 1), 0.0, 1e-9);
      EXPECT_NEAR(n.membrane.major, expected, 1e-9);
    }
  }
}

TEST(Strain, CurrentEqualToDesignGivesExactlyZero) {
  const StrainField field =
      analyse(make_grid(kRows, kCols, kWidth, kLength, test::wavy(), test::wavy()));
  ASSERT_EQ(field.valid_count, kRows * kCols);
  for (const NodeStrain& n : field.nodes) {
    EXPECT_EQ(n.curvature_change_per_mm.norm(), 0.0);
    EXPECT_EQ(n.membrane_strain.norm(), 0.0);
  }
}

TEST(Strain, ExcludedNodesAreNeverUsed) {
  auto grid = make_grid(kRows, kCols, kWidth, kLength, test::sphere_graph(5000.0), test::flat());
  // A corner block and an interior hole of case `none`.
  const auto excluded = [](int i, int j) {
    return (i < 5 && j < 6) || (i >= 15 && i <= 17 && j >= 12 && j <= 13);
  };
  for (int i = 0; i < kRows; ++i) {
    for (int j = 0; j < kCols; ++j) {
      if (excluded(i, j)) grid.at(i, j).kind = CorrespondenceCase::None;
    }
  }
  const StrainField clean = analyse(grid);
  // The same grid with nonsense at the excluded nodes must give the same field.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> junk(-500.0, 500.0);
  for (int i = 0; i < kRows; ++i) {
    for (int j = 0; j < kCols; ++j) {
      if (!excluded(i, j)) continue;
      grid.at(i, j).measured_point = Vec3(junk(rng), junk(rng), junk(rng));
      grid.at(i, j).design_point = Vec3(junk(rng), junk(rng), junk(rng));
    }
  }
  const StrainField dirty = analyse(grid);
  ASSERT_EQ(clean.valid_count, dirty.valid_count);
  EXPECT_EQ(clean.valid_count, kRows * kCols - 30 - 6);
  for (int i = 0; i < kRows; ++i) {
    for (int j = 0; j < kCols; ++j) {
      const NodeStrain& a = clean.at(i, j);
      const NodeStrain& b = dirty.at(i, j);
      EXPECT_EQ(a.valid, !excluded(i, j)) << i << "," << j;
      if (!a.valid) continue;
      EXPECT_EQ(a.curvature_change_per_mm, b.curvature_change_per_mm) << i << "," << j;
      EXPECT_EQ(a.membrane_strain, b.membrane_strain) << i << "," << j;
      // Next to the hole the one-sided differences are still accurate on a sphere.
      EXPECT_NEAR(a.curvature.minor * 5000.0, 1.0, 0.02) << i << "," << j;
    }
  }
}

TEST(Strain, UpFaceSetsTheSign) {
  const auto grid =
      make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(5000.0), test::flat());
  const StrainField up = analyse(grid, Vec3::UnitZ());
  const StrainField down = analyse(grid, -Vec3::UnitZ());
  for (std::size_t k = 0; k < up.nodes.size(); ++k) {
    EXPECT_NEAR(up.nodes[k].curvature.major, -down.nodes[k].curvature.major, 1e-15);
    EXPECT_NEAR(up.nodes[k].membrane.major, down.nodes[k].membrane.major, 1e-15);
    EXPECT_LT(down.nodes[k].normal.z(), 0.0);
  }
}

TEST(Strain, PrincipalValuesAreInvariantUnderRigidMotion) {
  auto grid = make_grid(kRows, kCols, kWidth, kLength, test::sphere_equidistant(4000.0),
                        test::cylinder_across_x(9000.0));
  const StrainField before = analyse(grid);
  const Eigen::Isometry3d motion = Eigen::Translation3d(120.0, -40.0, 300.0) *
                                   Eigen::AngleAxisd(0.4, Vec3(0.3, -0.5, 1.0).normalized());
  for (auto& node : grid.nodes) {
    node.design_point = motion * node.design_point;
    node.measured_point = motion * node.measured_point;
  }
  const StrainField after = analyse(grid, motion.linear() * Vec3::UnitZ());
  for (std::size_t k = 0; k < before.nodes.size(); ++k) {
    const NodeStrain& a = before.nodes[k];
    const NodeStrain& b = after.nodes[k];
    EXPECT_NEAR(a.curvature.major, b.curvature.major, 1e-10);
    EXPECT_NEAR(a.curvature.minor, b.curvature.minor, 1e-10);
    EXPECT_NEAR(a.membrane.major, b.membrane.major, 1e-10);
    EXPECT_NEAR(a.membrane.minor, b.membrane.minor, 1e-10);
    EXPECT_NEAR(std::abs((motion.linear() * a.curvature.major_dir).dot(b.curvature.major_dir)), 1.0,
                1e-6);
  }
}

TEST(Strain, MeasuredOffsetBringsTheOtherFaceBackToTheDesignFace) {
  // The scanner sees the bottom face of a plate 29 mm thick lying as the design.
  const double h = 29.0;
  const double R = 5000.0;
  const auto design = test::cylinder_across_x(R);
  const auto bottom = [&](double x, double y) {
    const double a = x / R;
    return Vec3(design(x, y) - h * Vec3(-std::sin(a), 0.0, std::cos(a)));
  };
  const auto grid = make_grid(kRows, kCols, kWidth, kLength, design, bottom);
  const StrainField naive = analyse(grid);
  StrainOptions options;
  options.measured_offset_mm = -h;
  const StrainField corrected = analyse(grid, Vec3::UnitZ(), options);
  double worst_naive = 0.0;
  double worst_corrected = 0.0;
  for (std::size_t k = 0; k < naive.nodes.size(); ++k) {
    worst_naive = std::max(worst_naive, naive.nodes[k].membrane_strain.norm());
    worst_corrected = std::max(worst_corrected, corrected.nodes[k].membrane_strain.norm());
  }
  EXPECT_GT(worst_naive, 5e-3);  // ≈ h / R: large against a 2e-4 shrink threshold
  EXPECT_LT(worst_corrected, 1e-6);
}

TEST(Strain, MembraneOnTheMidSurfaceSeesNoStrainInPureBending) {
  // A flat 29 mm plate whose middle rolls onto the middle of a cylinder (design face concave
  // up, R = 5 m): the face the design describes shortens by h / 2R, the middle does not.
  const double h = 29.0;
  const double R = 5000.0;
  const double mid_stretch = 1.0 + 0.5 * h / R;
  const auto flat_plate = [&](double x, double y) { return Vec3(x * mid_stretch, y, 0.0); };
  const auto grid =
      make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(R), flat_plate);
  const StrainField on_face = analyse(grid);
  StrainOptions options;
  options.thickness_mm = h;
  const StrainField on_middle = analyse(grid, Vec3::UnitZ(), options);
  ASSERT_EQ(on_middle.valid_count, kRows * kCols);
  for (std::size_t k = 0; k < grid.nodes.size(); ++k) {
    const NodeStrain& face = on_face.nodes[k];
    const NodeStrain& middle = on_middle.nodes[k];
    EXPECT_NEAR(along(face, face.membrane_strain, Vec3::UnitX()), -0.5 * h / R, 2e-5);
    EXPECT_LT(middle.membrane_strain.norm(), 2e-6);
    // The curvature change is the face's either way.
    EXPECT_LT((middle.curvature_change_per_mm - face.curvature_change_per_mm).norm(), 1e-12);
  }
  // With the design's face down the middle lies above it (radius R - h/2, this plate's middle
  // R + h/2): Green strain 1/2 ((1 - e)^2 - (1 + e)^2) / (1 + e)^2 with e = h / 2R, in the
  // current frame.
  options.design_face_up = false;
  const StrainField face_down = analyse(grid, Vec3::UnitZ(), options);
  const double e = 0.5 * h / R;
  for (const NodeStrain& n : face_down.nodes) {
    EXPECT_NEAR(along(n, n.membrane_strain, Vec3::UnitX()), -2.0 * e / ((1 + e) * (1 + e)), 2e-6);
  }
}

TEST(Strain, RejectsMalformedGrids) {
  auto grid = make_grid(5, 5, 100, 100, test::flat(), test::flat());
  grid.nodes.pop_back();
  auto field = analyse_strain(grid, Vec3::UnitZ());
  ASSERT_FALSE(field);
  EXPECT_EQ(field.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(field.error().message.find("25"), std::string::npos) << field.error().message;

  grid = make_grid(5, 5, 100, 100, test::flat(), test::flat());
  for (auto& n : grid.nodes) n.kind = CorrespondenceCase::None;
  field = analyse_strain(grid, Vec3::UnitZ());
  ASSERT_FALSE(field);
  EXPECT_NE(field.error().message.find("none"), std::string::npos);

  grid = make_grid(5, 5, 100, 100, test::flat(), test::flat());
  grid.at(2, 2).measured_point.x() = std::nan("");
  field = analyse_strain(grid, Vec3::UnitZ());
  ASSERT_FALSE(field);
  EXPECT_NE(field.error().message.find("(2, 2)"), std::string::npos);

  EXPECT_FALSE(
      analyse_strain(make_grid(2, 5, 100, 100, test::flat(), test::flat()), Vec3::UnitZ()));
  EXPECT_FALSE(analyse_strain(make_grid(5, 5, 100, 100, test::flat(), test::flat()), Vec3::Zero()));
}

}  // namespace
}  // namespace hullform::forming
