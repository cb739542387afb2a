// The planner's plate-response model on shapes with known answers: a plate that may bend
// freely (one direction on a flat plate, across the generators of a cylinder) takes the
// inherent curvature; a thin plate asked for a bowl, or a cylinder asked to bend along its
// generators, answers with less; a thick one with all of it; no load, no change; the answer
// settles as the grid is refined.

#include "hullform/forming/response.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "grids.hpp"

namespace hullform::forming {
namespace {

using geometry::Vec3;
using test::make_grid;

constexpr double kWidth = 949.0;
constexpr double kLength = 799.0;

StrainField field_of(const test::Shape& current, int rows = 25, int cols = 21) {
  auto field =
      analyse_strain(make_grid(rows, cols, kWidth, kLength, current, current), Vec3::UnitZ());
  EXPECT_TRUE(field) << field.error().message;
  return *field;
}

// The same inherent curvature tensor k_x e_x e_xᵀ + k_y e_y e_yᵀ at every node.
InherentLoad uniform_load(const StrainField& f, double k_x, double k_y) {
  InherentLoad load;
  Eigen::Matrix3d k = Eigen::Matrix3d::Zero();
  k(0, 0) = k_x;
  k(1, 1) = k_y;
  load.curvature_per_mm.assign(f.nodes.size(), k);
  load.strain.assign(f.nodes.size(), Eigen::Matrix3d::Zero());
  return load;
}

struct Mean {
  double xx = 0.0;
  double yy = 0.0;
};

// Mean of the response's normal curvature along x and y over the nodes away from the border
// (a quarter of the plate's width and length in from it), where a free edge does not reach.
Mean interior_mean(const StrainField& f, const PlateResponse& r) {
  Mean m;
  int n = 0;
  for (int i = f.rows / 4; i < f.rows - f.rows / 4; ++i) {
    for (int j = f.cols / 4; j < f.cols - f.cols / 4; ++j) {
      const std::size_t k = static_cast<std::size_t>(i * f.cols + j);
      m.xx += r.curvature_change_per_mm[k](0, 0);
      m.yy += r.curvature_change_per_mm[k](1, 1);
      ++n;
    }
  }
  m.xx /= n;
  m.yy /= n;
  return m;
}

constexpr double kBend = 1.0 / 5000.0;  // 1/mm: a 5 m radius, 22 mm of sag over the width

TEST(PlateResponse, NoLoadNoChange) {
  const StrainField f = field_of(test::saddle(4000.0, 6000.0));
  auto r = predict_response(f, 25.0, uniform_load(f, 0.0, 0.0));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->converged);
  for (std::size_t k = 0; k < f.nodes.size(); ++k) {
    EXPECT_LT((r->position_mm[k] - f.nodes[k].position_mm).norm(), 1e-9);
    EXPECT_LT(r->curvature_change_per_mm[k].norm(), 1e-12);
  }
}

TEST(PlateResponse, AFlatPlateBendsFreelyInOneDirection) {
  const StrainField f = field_of(test::flat());
  auto r = predict_response(f, 25.0, uniform_load(f, kBend, 0.0));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->converged);
  const Mean m = interior_mean(f, *r);
  EXPECT_NEAR(m.xx, kBend, 0.03 * kBend);
  EXPECT_LT(std::abs(m.yy), 0.05 * kBend);
}

TEST(PlateResponse, AThinPlateAskedForABowlAnswersWithLess) {
  const StrainField f = field_of(test::flat());
  auto thin = predict_response(f, 10.0, uniform_load(f, kBend, kBend));
  ASSERT_TRUE(thin) << thin.error().message;
  EXPECT_TRUE(thin->converged);
  const Mean m = interior_mean(f, *thin);
  // A bowl needs the middle stretched against the border; a 10 mm plate with 22 mm of sag
  // cannot afford it.
  EXPECT_LT(m.xx + m.yy, 0.8 * 2.0 * kBend);
  EXPECT_GT(m.xx + m.yy, 0.2 * 2.0 * kBend);
  // A plate much thicker than its sag takes the bowl as asked (small deflection: bending and
  // stretching do not couple).
  auto thick = predict_response(f, 400.0, uniform_load(f, kBend, kBend));
  ASSERT_TRUE(thick) << thick.error().message;
  const Mean t = interior_mean(f, *thick);
  EXPECT_NEAR(t.xx, kBend, 0.05 * kBend);
  EXPECT_NEAR(t.yy, kBend, 0.05 * kBend);
}

TEST(PlateResponse, ACylinderBendsFreelyAcrossItsGeneratorsButNotAlongThem) {
  // Generators along y: bending across x keeps it developable; bending along y makes it
  // doubly curved.
  const StrainField f = field_of(test::cylinder_across_x(3000.0));
  auto across = predict_response(f, 25.0, uniform_load(f, kBend, 0.0));
  ASSERT_TRUE(across) << across.error().message;
  EXPECT_NEAR(interior_mean(f, *across).xx, kBend, 0.05 * kBend);
  auto along = predict_response(f, 25.0, uniform_load(f, 0.0, kBend));
  ASSERT_TRUE(along) << along.error().message;
  EXPECT_LT(interior_mean(f, *along).yy, 0.9 * kBend);
}

TEST(PlateResponse, SettlesAsTheGridIsRefined) {
  double previous = 0.0;
  double change = 1.0;
  for (const auto& [rows, cols] : {std::pair{13, 11}, {19, 16}, {28, 24}}) {
    const StrainField f = field_of(test::flat(), rows, cols);
    auto r = predict_response(f, 10.0, uniform_load(f, kBend, kBend));
    ASSERT_TRUE(r) << r.error().message;
    const Mean m = interior_mean(f, *r);
    const double mean = 0.5 * (m.xx + m.yy);
    std::printf("%d x %d: mean response %.4f of the load, %d iterations\n", rows, cols,
                mean / kBend, r->iterations);
    if (previous != 0.0) {
      const double next_change = std::abs(mean - previous) / kBend;
      EXPECT_LT(next_change, 0.1);
      if (rows == 28) {
        EXPECT_LT(next_change, change);
      }
      change = next_change;
    }
    previous = mean;
  }
}

TEST(PlateResponse, RejectsALoadOfAnotherGrid) {
  const StrainField f = field_of(test::flat());
  InherentLoad load = uniform_load(f, kBend, 0.0);
  load.strain.pop_back();
  EXPECT_FALSE(predict_response(f, 25.0, load));
  EXPECT_FALSE(predict_response(f, 0.0, uniform_load(f, kBend, 0.0)));
}

}  // namespace
}  // namespace hullform::forming

namespace hullform::forming {
namespace {

// A load concentrated in a band two node spacings wide across the middle: the plate folds
// there by the band's integral of the curvature, and stays flat either side.
TEST(PlateResponse, ANarrowBandFoldsThePlateByItsAngle) {
  const int rows = 29, cols = 25;
  const StrainField f = field_of(test::flat(), rows, cols);
  const double angle_rad = 0.01;
  const double spacing_mm = kWidth / (rows - 1);
  const double band_mm = 2.0 * spacing_mm;
  InherentLoad load = uniform_load(f, 0.0, 0.0);
  for (int i = 0; i < rows; ++i) {
    const double x = f.at(i, 0).position_mm.x();
    const double share = std::clamp((std::min(x + 0.5 * spacing_mm, 0.5 * band_mm) -
                                     std::max(x - 0.5 * spacing_mm, -0.5 * band_mm)) /
                                        spacing_mm,
                                    0.0, 1.0);
    for (int j = 0; j < cols; ++j) {
      load.curvature_per_mm[static_cast<std::size_t>(i * cols + j)](0, 0) =
          share * angle_rad / band_mm;
    }
  }
  auto r = predict_response(f, 25.0, load);
  ASSERT_TRUE(r) << r.error().message;
  const int j = cols / 2;
  const auto slope = [&](int a, int b) {
    const Vec3 d = r->position_mm[static_cast<std::size_t>(b * cols + j)] -
                   r->position_mm[static_cast<std::size_t>(a * cols + j)];
    return std::atan2(d.z(), d.x());
  };
  EXPECT_NEAR(slope(rows - 6, rows - 1) - slope(0, 5), angle_rad, 0.02 * angle_rad);
  std::printf("fold %.5f of %.5f rad\n", slope(rows - 6, rows - 1) - slope(0, 5), angle_rad);
}

}  // namespace
}  // namespace hullform::forming
