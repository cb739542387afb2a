// Correspondence points (paper §5.2.2) and the dual alignment (§5.1.1, Eq. 1) against exact
// answers: the line a_i b_i meets RD = RA at a_i and RD = RB at b_i; lines beyond a smaller RD
// are flagged; a larger RD shows its margin; the dual alignment recovers known placements.

#include "hullform/geometry/correspondence.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "hullform/core/units.hpp"
#include "hullform/geometry/dual_alignment.hpp"
#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/sampling.hpp"
#include "shapes.hpp"

namespace hullform::geometry {
namespace {

// Nodes a_i on RA at a uniform parameter grid, and b_i straight below on a flat plate at
// z = -150 (the lines are vertical; RA is a height field over its plan).
struct NodePairs {
  int rows = 0;
  int cols = 0;
  std::vector<Vec3> a;
  std::vector<Vec3> b;
};

NodePairs vertical_pairs(const BSplineSurface& design, int rows, int cols) {
  NodePairs n{rows, cols, {}, {}};
  const ParamDomain d = design.domain();
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const double u = d.u_min + (d.u_max - d.u_min) * i / (rows - 1);
      const double v = d.v_min + (d.v_max - d.v_min) * j / (cols - 1);
      const Vec3 a = design.point(u, v);
      n.a.push_back(a);
      n.b.emplace_back(a.x(), a.y(), -150.0);
    }
  return n;
}

// A flat plate through z = -150 spanning the plan of `design` with room to spare.
BSplineSurface flat_below(double x0, double x1, double y0, double y1) {
  const std::vector<double> k{0, 0, 1, 1};
  return BSplineSurface(
      1, 1, k, k, 2, 2,
      {Vec3(x0, y0, -150), Vec3(x0, y1, -150), Vec3(x1, y0, -150), Vec3(x1, y1, -150)});
}

// An intermediate plate: the design's shape lowered by 60 mm and flattened by half.
BSplineSurface lowered_and_flattened(const BSplineSurface& ra) {
  std::vector<Vec3> net;
  for (int i = 0; i < ra.count_u(); ++i)
    for (int j = 0; j < ra.count_v(); ++j) {
      const Vec3 p = ra.control_point(i, j);
      net.emplace_back(p.x(), p.y(), 0.5 * p.z() - 60);
    }
  return BSplineSurface(3, 3, ra.knots_u(), ra.knots_v(), ra.count_u(), ra.count_v(), net);
}

TEST(Correspondence, OnTheDesignItselfEveryNodeMapsToItsDesignPoint) {
  const BSplineSurface ra = test::shape("plate").surface;
  const FootpointSolver rd(ra);
  const NodePairs n = vertical_pairs(ra, 15, 12);
  const auto grid = map_correspondences(rd, n.rows, n.cols, n.a, n.b);
  ASSERT_TRUE(grid) << grid.error().message;
  for (int i = 0; i < n.rows; ++i)
    for (int j = 0; j < n.cols; ++j) {
      const MappingNode& node = grid->at(i, j);
      EXPECT_LT((node.measured_point - node.design_point).norm(), 1e-7) << i << ", " << j;
      EXPECT_EQ(node.kind, CorrespondenceCase::Inside) << i << ", " << j;
      EXPECT_LT(node.line_distance_mm, 1e-6);
    }
}

TEST(Correspondence, OnTheDevelopedPlateEveryNodeMapsToItsDevelopedPoint) {
  const BSplineSurface ra = test::shape("plate").surface;
  const FootpointSolver rd(flat_below(-10, 960, -10, 810));
  const NodePairs n = vertical_pairs(ra, 9, 9);
  const auto grid = map_correspondences(rd, n.rows, n.cols, n.a, n.b);
  ASSERT_TRUE(grid) << grid.error().message;
  for (const MappingNode& node : grid->nodes) {
    EXPECT_LT((node.measured_point - node.developed_point).norm(), 1e-7);
    EXPECT_NE(node.kind, CorrespondenceCase::None);
  }
}

TEST(Correspondence, IntermediatePlateIsMetWhereTheLineCrossesIt) {
  // RD between RA and RB: the design shape lowered by 60 mm and flattened by half.
  const BSplineSurface ra = test::shape("plate").surface;
  const FootpointSolver rd(lowered_and_flattened(ra));
  const NodePairs n = vertical_pairs(ra, 11, 11);
  const auto grid = map_correspondences(rd, n.rows, n.cols, n.a, n.b);
  ASSERT_TRUE(grid);
  for (const MappingNode& node : grid->nodes) {
    // The vertical line through a meets RD at the same (x, y): RD keeps RA's plan.
    EXPECT_NEAR(node.measured_point.x(), node.design_point.x(), 1e-6);
    EXPECT_NEAR(node.measured_point.y(), node.design_point.y(), 1e-6);
    const Footpoint fp = rd.project(node.measured_point);
    EXPECT_LT(fp.distance_mm, 1e-7) << "d must lie on RD";
  }
}

TEST(Correspondence, LinesBeyondASmallerPlateAreCaseThree) {
  const BSplineSurface ra = test::shape("plate").surface;
  const ParamDomain d = ra.domain();
  const auto at = [](double lo, double hi, double t) { return lo + (hi - lo) * t; };
  const BSplineSurface smaller =
      ra.sub_patch(at(d.u_min, d.u_max, 0.08), at(d.u_min, d.u_max, 0.92),
                   at(d.v_min, d.v_max, 0.08), at(d.v_min, d.v_max, 0.92));
  const FootpointSolver rd(smaller);
  const NodePairs n = vertical_pairs(ra, 13, 13);
  const auto grid = map_correspondences(rd, n.rows, n.cols, n.a, n.b);
  ASSERT_TRUE(grid);
  for (int i = 0; i < n.rows; ++i)
    for (int j = 0; j < n.cols; ++j) {
      const MappingNode& node = grid->at(i, j);
      const bool outline = i == 0 || j == 0 || i == n.rows - 1 || j == n.cols - 1;
      if (outline) {
        EXPECT_EQ(node.kind, CorrespondenceCase::None) << i << ", " << j;
        EXPECT_GT(node.line_distance_mm, 1.0) << "RD's nearest point is off the line";
        const LineCorrespondence c =
            nearest_to_line(rd, n.a[static_cast<std::size_t>(i * n.cols + j)],
                            n.b[static_cast<std::size_t>(i * n.cols + j)]);
        EXPECT_LT(c.boundary_distance_mm, 1e-9) << "nearest to the line: on RD's edge";
        EXPECT_EQ(c.point, node.measured_point);
      } else {
        EXPECT_EQ(node.kind, CorrespondenceCase::Inside) << i << ", " << j;
        EXPECT_LT((node.measured_point - node.design_point).norm(), 1e-7);
      }
    }
}

TEST(Correspondence, ALargerPlateShowsItsMarginOnTheOutline) {
  // RA is the middle of a larger plate RD: lines from RA's outline meet RD well inside it.
  const BSplineSurface rd_surface = test::shape("plate").surface;
  const ParamDomain d = rd_surface.domain();
  const auto at = [](double lo, double hi, double t) { return lo + (hi - lo) * t; };
  const BSplineSurface ra =
      rd_surface.sub_patch(at(d.u_min, d.u_max, 0.1), at(d.u_min, d.u_max, 0.9),
                           at(d.v_min, d.v_max, 0.1), at(d.v_min, d.v_max, 0.9));
  const FootpointSolver rd(rd_surface);
  const NodePairs n = vertical_pairs(ra, 10, 8);
  const auto grid = map_correspondences(rd, n.rows, n.cols, n.a, n.b);
  ASSERT_TRUE(grid);
  for (int i = 0; i < n.rows; ++i)
    for (int j = 0; j < n.cols; ++j) {
      const bool outline = i == 0 || j == 0 || i == n.rows - 1 || j == n.cols - 1;
      EXPECT_EQ(grid->at(i, j).kind,
                outline ? CorrespondenceCase::Margin : CorrespondenceCase::Inside)
          << i << ", " << j;
      EXPECT_LT((grid->at(i, j).measured_point - grid->at(i, j).design_point).norm(), 1e-7);
    }
}

TEST(Correspondence, NeverFartherFromTheLineThanTheStartAndOnTheLineWhenItCrosses) {
  const BSplineSurface s = test::shape("rational-plate").surface;
  const FootpointSolver rd(s);
  test::Rng rng(5);
  for (int k = 0; k < 300; ++k) {
    SCOPED_TRACE(k);
    const Vec2 uv = test::random_uv(s.domain(), rng);
    const Vec3 p = s.point(uv.x(), uv.y());
    const Vec3 n = s.normal(uv.x(), uv.y());
    const Vec3 tilt(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5));
    const Vec3 a = p + rng.uniform(5, 200) * (n + tilt).normalized();
    const Vec3 b =
        p - rng.uniform(5, 200) * (n + tilt).normalized() + Vec3(rng.uniform(-30, 30), 0, 0);
    const LineCorrespondence c = nearest_to_line(rd, a, b);
    const Vec3 dir = (b - a).normalized();
    const Vec3 start = rd.project(0.5 * (a + b)).point;
    const double start_distance = ((start - a) - dir * dir.dot(start - a)).norm();
    EXPECT_LE(c.line_distance_mm, start_distance + 1e-12);
    const Vec3 on_line = a + c.line_parameter * (b - a);
    if (c.intersects) {
      EXPECT_LT((c.point - on_line).norm(), 1e-6);
    }
    EXPECT_LT(rd.project(c.point).distance_mm, 1e-7);
  }
}

TEST(Correspondence, ResultDoesNotDependOnThreads) {
  const BSplineSurface ra = test::shape("plate").surface;
  const FootpointSolver rd(ra.sub_patch(0.05, 0.95, 0.05, 0.95));
  const NodePairs n = vertical_pairs(ra, 40, 40);
  CorrespondenceOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const auto g1 = map_correspondences(rd, n.rows, n.cols, n.a, n.b, one);
  const auto g2 = map_correspondences(rd, n.rows, n.cols, n.a, n.b, two);
  ASSERT_TRUE(g1 && g2);
  for (std::size_t k = 0; k < g1->nodes.size(); ++k) {
    EXPECT_EQ(g1->nodes[k].measured_point, g2->nodes[k].measured_point);
    EXPECT_EQ(g1->nodes[k].kind, g2->nodes[k].kind);
  }
}

TEST(Correspondence, GridAnswersEachNodeAsNearestToLineDoes) {
  // The grid starts each node from its neighbour's answer; it must find what the cold search
  // finds node by node: RD lower, flatter and smaller than RA, the lines slanting outward (as
  // from RA to its larger development), so the outline's lines miss RD.
  const BSplineSurface ra = test::shape("plate").surface;
  const FootpointSolver rd(lowered_and_flattened(ra).sub_patch(0.04, 0.96, 0.03, 0.97));
  NodePairs n = vertical_pairs(ra, 37, 31);
  for (Vec3& b : n.b) b = Vec3(475 + 1.05 * (b.x() - 475), 400 + 1.05 * (b.y() - 400), -150);
  for (int threads : {1, 2}) {
    CorrespondenceOptions o;
    o.threads = threads;
    const auto grid = map_correspondences(rd, n.rows, n.cols, n.a, n.b, o);
    ASSERT_TRUE(grid) << grid.error().message;
    int none = 0;
    for (std::size_t k = 0; k < grid->nodes.size(); ++k) {
      SCOPED_TRACE(k);
      const MappingNode& node = grid->nodes[k];
      const LineCorrespondence c = nearest_to_line(rd, n.a[k], n.b[k], o);
      ASSERT_EQ(node.kind == CorrespondenceCase::None, !c.intersects);
      const double u = static_cast<double>(k / static_cast<std::size_t>(n.cols)) / (n.rows - 1);
      const double v = static_cast<double>(k % static_cast<std::size_t>(n.cols)) / (n.cols - 1);
      const bool well_inside = u > 0.1 && u < 0.9 && v > 0.1 && v < 0.9;
      if (well_inside) {
        EXPECT_TRUE(c.intersects) << "lines well inside RD's outline meet it";
      }
      if (c.intersects) {
        EXPECT_LT((node.measured_point - c.point).norm(), 1e-6);
        EXPECT_LE(node.line_distance_mm, o.intersection_tolerance_mm);
      } else {
        EXPECT_EQ(node.measured_point, c.point) << "a line that misses RD: the cold answer";
        ++none;
      }
    }
    EXPECT_GT(none, 0) << "the outline's lines must miss RD";
  }
}

TEST(Correspondence, RejectsGridsThatDoNotAddUp) {
  const BSplineSurface ra = test::shape("plate").surface;
  const FootpointSolver rd(ra);
  const NodePairs n = vertical_pairs(ra, 4, 4);
  const auto wrong_size = map_correspondences(rd, 4, 5, n.a, n.b);
  ASSERT_FALSE(wrong_size);
  EXPECT_NE(wrong_size.error().message.find("4 x 5"), std::string::npos)
      << wrong_size.error().message;
  EXPECT_FALSE(map_correspondences(rd, 1, 16, n.a, n.b));
  std::vector<Vec3> same = n.a;
  const auto no_line = map_correspondences(rd, 4, 4, n.a, same);
  ASSERT_FALSE(no_line);
  EXPECT_NE(no_line.error().message.find("node (0, 0)"), std::string::npos)
      << no_line.error().message;
}

// === Dual alignment (Eq. 1)

std::vector<Vec3> scan_points(const BSplineSurface& s, std::size_t count, std::uint64_t seed,
                              const Eigen::Isometry3d& scan_from_surface) {
  SampleOptions o;
  o.count = count;
  o.seed = seed;
  std::vector<Vec3> out;
  for (const auto& p : sample_surface(s, o, scan_from_surface)) out.push_back(p.point);
  return out;
}

double largest_corner_error_mm(const BSplineSurface& s, const Eigen::Isometry3d& a,
                               const Eigen::Isometry3d& b) {
  const ParamDomain d = s.domain();
  double worst = 0;
  for (double u : {d.u_min, d.u_max})
    for (double v : {d.v_min, d.v_max}) {
      const Vec3 c = s.point(u, v);
      worst = std::max(worst, (a * c - b * c).norm());
    }
  return worst;
}

Eigen::Isometry3d nudge(const Eigen::Isometry3d& t, double mm, double deg) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() =
      Eigen::AngleAxisd(deg_to_rad(deg), Vec3(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  m.translation() = Vec3(0.6, 0.3, -0.74).normalized() * mm;
  return m * t;
}

TEST(DualAlignment, WithRbEqualToRaItIsIcpAndRecoversThePlacementExactly) {
  const BSplineSurface ra = test::shape("plate").surface;
  const FootpointSolver design(ra), developed(ra);
  test::Rng rng(8);
  const Eigen::Isometry3d scan_from_reference = test::random_rigid(rng);
  const auto scan = scan_points(ra, 600, 3, scan_from_reference);
  const Eigen::Isometry3d truth = scan_from_reference.inverse();
  DualAlignmentOptions o;
  o.tau_mm2 = 1e-14;
  o.max_iterations = 3000;
  const auto r = align_dual(design, developed, scan, nudge(truth, 3.0, 0.3), o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->converged);
  EXPECT_LT(largest_corner_error_mm(ra, r->reference_from_scan * scan_from_reference,
                                    Eigen::Isometry3d::Identity()),
            1e-3);
}

TEST(DualAlignment, PlacesAnIntermediatePlateBetweenTheTwoAndIsEquivariant) {
  // RB is RA lowered by 40 mm; the plate lies halfway (RA lowered by 20 mm), placed anywhere.
  const BSplineSurface ra = test::shape("plate").surface;
  Eigen::Isometry3d down = Eigen::Isometry3d::Identity();
  down.translation() = Vec3(0, 0, -40);
  Eigen::Isometry3d halfway = Eigen::Isometry3d::Identity();
  halfway.translation() = Vec3(0, 0, -20);
  const FootpointSolver design(ra), developed(ra.transformed(down));
  test::Rng rng(9);
  const Eigen::Isometry3d scan_from_reference = test::random_rigid(rng) * halfway;
  const auto scan = scan_points(ra, 800, 4, scan_from_reference);
  const Eigen::Isometry3d truth = scan_from_reference.inverse() * halfway;  // reference_from_scan
  DualAlignmentOptions o;
  o.tau_mm2 = 1e-12;
  o.max_iterations = 3000;
  const auto r = align_dual(design, developed, scan, nudge(truth, 2.0, 0.2), o);
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->converged);
  // Halfway in the mean: each point's distances to RA and RB are near 20 mm each, and the
  // objective at the answer is no worse than at the construction.
  const auto at_truth = align_dual(design, developed, scan, truth, [] {
    DualAlignmentOptions zero;
    zero.max_iterations = 0;
    return zero;
  }());
  ASSERT_TRUE(at_truth);
  EXPECT_LE(r->mean_squares_mm2, at_truth->mean_squares_mm2 * (1 + 1e-9));
  EXPECT_NEAR(r->mean_squares_mm2, 2 * 20.0 * 20.0, 2 * 20.0 * 20.0 * 0.05);
  // A vertically lowered copy is not an offset surface of RA, so the optimum is not exactly
  // the construction; it stays within a few millimetres of it (not another basin).
  EXPECT_LT(largest_corner_error_mm(ra, r->reference_from_scan * scan_from_reference, halfway),
            10.0);
  // Moving the scan by M moves the answer by M^-1: the same alignment from the same start.
  const Eigen::Isometry3d m = test::random_rigid(rng);
  std::vector<Vec3> moved;
  for (const Vec3& p : scan) moved.push_back(m * p);
  const auto r2 = align_dual(design, developed, moved, nudge(truth, 2.0, 0.2) * m.inverse(), o);
  ASSERT_TRUE(r2);
  EXPECT_LT(largest_corner_error_mm(ra, r2->reference_from_scan * m, r->reference_from_scan), 1e-4);
}

TEST(DualAlignment, RejectsTooFewPoints) {
  const BSplineSurface ra = test::shape("plate").surface;
  const FootpointSolver design(ra);
  const std::vector<Vec3> two{Vec3(0, 0, 0), Vec3(1, 0, 0)};
  EXPECT_FALSE(align_dual(design, design, two, Eigen::Isometry3d::Identity()));
}

}  // namespace
}  // namespace hullform::geometry
