// The heating-line planner on shapes with known answers: a cylinder from a flat plate, the
// other face, a saddle, equal shapes, excluded nodes, a pillow's membrane correction, curved
// lines, the machine envelope and limits. Every emitted pass is also checked against what
// the head can run.

#include "hullform/forming/planner.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "grids.hpp"
#include "hullform/core/units.hpp"

namespace hullform::forming {
namespace {

using geometry::Vec3;
using test::make_grid;

constexpr int kRows = 33;
constexpr int kCols = 28;
constexpr double kWidth = 949.0;   // along x
constexpr double kLength = 799.0;  // along y
constexpr double kThickness = 29.0;
constexpr double kMargin = 43.5;  // max(30, 1.5 h)

// The free plate's plan, whose spacing and speeds have exact answers; the compensation for
// the plate's own answer is tested on its own.
PlanOptions options() {
  PlanOptions o;
  o.plate_id = "test-plate";
  o.thickness_mm = kThickness;
  o.structural_compensation = false;
  return o;
}

PlanResult plan(const geometry::MappingGrid& grid, const PlanOptions& o = options()) {
  auto result = plan_heating(grid, o);
  EXPECT_TRUE(result) << (result ? "" : result.error().message);
  return result ? std::move(*result) : PlanResult{};
}

Vec3 direction(const HeatingPass& p) {
  return (p.path_plate_mm.back() - p.path_plate_mm.front()).normalized();
}

double chord_deviation(const HeatingPass& p) {
  const Vec3 a = p.path_plate_mm.front();
  const Vec3 d = direction(p);
  double worst = 0.0;
  for (const Vec3& v : p.path_plate_mm)
    worst = std::max(worst, ((v - a) - (v - a).dot(d) * d).norm());
  return worst;
}

// What the head needs of every pass, whatever the shape.
void expect_runnable(const HeatingJob& job, const PlanOptions& o) {
  EXPECT_TRUE(check_job(job, o.limits));
  for (const HeatingPass& p : job.passes) {
    SCOPED_TRACE(testing::Message() << "pass " << p.index);
    EXPECT_EQ(p.side, PlateSide::Top);
    ASSERT_GE(p.path_plate_mm.size(), 2u);
    ASSERT_EQ(p.speed_mm_s.size() + 1, p.path_plate_mm.size());
    EXPECT_GE(p.length_mm(), (p.kind == PassKind::Bending ? o.lines.min_bending_length_mm
                                                          : o.lines.min_length_mm) -
                                 1e-6);
    int runs = 1;
    for (std::size_t k = 1; k < p.speed_mm_s.size(); ++k)
      runs += p.speed_mm_s[k] != p.speed_mm_s[k - 1];
    EXPECT_LE(runs, 5);
    for (std::size_t k = 0; k + 1 < p.path_plate_mm.size(); ++k) {
      // A straight pass shorter than a segment is one segment.
      EXPECT_GE((p.path_plate_mm[k + 1] - p.path_plate_mm[k]).norm(),
                std::min(100.0, p.length_mm()) - 1e-6);
      EXPECT_NEAR((o.cell_from_plate * p.path_plate_mm[k] - p.path_cell_mm[k]).norm(), 0.0, 1e-9);
    }
    for (std::size_t k = 1; k + 1 < p.path_plate_mm.size(); ++k) {
      const Vec3 u = (p.path_plate_mm[k] - p.path_plate_mm[k - 1]).normalized();
      const Vec3 v = (p.path_plate_mm[k + 1] - p.path_plate_mm[k]).normalized();
      EXPECT_LE(rad_to_deg(std::acos(std::clamp(u.dot(v), -1.0, 1.0))), 15.0 + 1e-9);
    }
    EXPECT_GT(p.spacing_mm, 0.0);
    EXPECT_EQ(p.power_kw, o.limits.max_power_kw);
  }
  for (std::size_t k = 0; k < job.passes.size(); ++k)
    EXPECT_EQ(job.passes[k].index, static_cast<int>(k));
}

std::vector<const HeatingPass*> sorted_by_x(const HeatingJob& job) {
  std::vector<const HeatingPass*> out;
  for (const HeatingPass& p : job.passes) out.push_back(&p);
  std::sort(out.begin(), out.end(), [](const HeatingPass* a, const HeatingPass* b) {
    return a->path_plate_mm.front().x() < b->path_plate_mm.front().x();
  });
  return out;
}

TEST(Planner, CylinderFromFlatGivesParallelLinesAcrossTheBendAtTheRightSpacingAndSpeed) {
  const double R = 5000.0;
  // At the research note's gain, 0.7, every line's need is within the slowest speed's angle
  // (at 0.9 the outer lines, which also serve the strip to the edge, are capped).
  PlanOptions o = options();
  o.gain = 0.7;
  const PlanResult r =
      plan(make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(R), test::flat()), o);
  const HeatingJob& job = r.job;
  expect_runnable(job, o);
  EXPECT_FALSE(job.turn_over_after);
  EXPECT_EQ(job.plate_id, "test-plate");
  auto model = ProcessModel::create(o.model, kThickness, 90.0, o.limits);
  ASSERT_TRUE(model);
  // s = clamp(θ_ref / (g / R), s_min, s_max): θ(15 mm/s) / (0.7 / 5 m) = 97 mm → s_min = 125.
  const double need = o.gain / R;
  const double spacing = std::clamp(model->angle_rad(15.0) / need, 125.0, 400.0);
  ASSERT_DOUBLE_EQ(spacing, 125.0);
  const double half_width = 0.5 * kWidth - kMargin;
  const int expected = 2 * static_cast<int>(std::floor(half_width / spacing)) + 1;
  ASSERT_EQ(static_cast<int>(job.passes.size()), expected);  // 7
  const auto lines = sorted_by_x(job);
  for (std::size_t k = 0; k < lines.size(); ++k) {
    const HeatingPass& p = *lines[k];
    SCOPED_TRACE(testing::Message() << "line at x = " << p.path_plate_mm.front().x());
    EXPECT_EQ(p.kind, PassKind::Bending);
    EXPECT_GT(std::abs(direction(p).y()), std::cos(deg_to_rad(0.2)));
    EXPECT_LT(chord_deviation(p), 0.01);
    EXPECT_NEAR(p.length_mm(), kLength - 2 * kMargin, 0.5);
    const double x = p.path_plate_mm.front().x();
    EXPECT_NEAR(x, (static_cast<double>(k) - 3.0) * spacing, 0.05);
    // Inner lines serve one spacing; the outer ones also the strip out to the plate edge.
    const bool outer = k == 0 || k + 1 == lines.size();
    const double served = outer ? 0.5 * spacing + (0.5 * kWidth - std::abs(x)) : spacing;
    EXPECT_NEAR(p.spacing_mm, served, 0.5);
    const double speed = model->speed_for_angle(need * served).speed_mm_s;
    for (const double v : p.speed_mm_s) EXPECT_NEAR(v, speed, 0.051);
    EXPECT_FALSE(p.capped);
  }
  // Middle out: the first pass is the centre line, and no two consecutive passes are closer
  // than two spacings.
  EXPECT_NEAR(job.passes.front().path_plate_mm.front().x(), 0.0, 1e-6);
  for (std::size_t k = 1; k < job.passes.size(); ++k) {
    const double gap = std::abs(job.passes[k].path_plate_mm.front().x() -
                                job.passes[k - 1].path_plate_mm.front().x());
    EXPECT_GE(gap, 2 * spacing - 1e-6) << k;
  }
  EXPECT_EQ(r.summary.close_successions, 0);
  EXPECT_EQ(r.summary.shrink_passes, 0);
  // About the gain's share of the need is predicted to go.
  EXPECT_GT(job.prediction.improvement, 0.5);
  EXPECT_LT(job.prediction.improvement, 0.75);
  EXPECT_NEAR(job.prediction.rms_curvature_need_before_per_m, 1000.0 / R, 1e-3);
}

TEST(Planner, SpacingIsTheReferenceAngleOverTheNeedWhenNotClamped) {
  const double R = 20000.0;
  const PlanOptions o = options();
  const PlanResult r =
      plan(make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(R), test::flat()), o);
  expect_runnable(r.job, o);
  auto model = ProcessModel::create(o.model, kThickness, 90.0, o.limits);
  const double spacing = model->angle_rad(15.0) / (o.gain / R);  // ≈ 389 mm
  ASSERT_GT(spacing, 125.0);
  ASSERT_LT(spacing, 400.0);
  const auto lines = sorted_by_x(r.job);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_NEAR(lines[1]->path_plate_mm.front().x(), 0.0, 1e-6);
  EXPECT_NEAR(lines[2]->path_plate_mm.front().x() - lines[1]->path_plate_mm.front().x(), spacing,
              0.5);
  // The centre line serves exactly one spacing, so it runs at the reference speed.
  EXPECT_NEAR(lines[1]->spacing_mm, spacing, 0.5);
  for (const double v : lines[1]->speed_mm_s) EXPECT_NEAR(v, 15.0, 0.051);
}

// Lines that stop at the edge margin fold the plate by less than the free plate's θ/s: the
// plate model expects a share below 1, and the planner asks for gain / share of the change,
// which on a cylinder shows as a spacing θ_ref / (asked / R) at the reference speed.
TEST(Planner, CompensatesForThePlatesOwnAnswerByAskingForMore) {
  const double R = 20000.0;
  const auto grid =
      make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(R), test::flat());
  const PlanOptions plain_options = options();
  const PlanResult plain = plan(grid, plain_options);
  EXPECT_EQ(plain.summary.response_share, 1.0) << "not asked";
  EXPECT_EQ(plain.summary.asked_share, plain_options.gain);
  PlanOptions o = options();
  o.structural_compensation = true;
  const PlanResult compensated = plan(grid, o);
  expect_runnable(compensated.job, o);
  const double share = compensated.summary.response_share;
  EXPECT_GT(share, 0.6);
  EXPECT_LT(share, 0.95);
  EXPECT_DOUBLE_EQ(compensated.summary.asked_share,
                   std::clamp(o.gain / share, o.gain, o.max_compensated_gain));
  auto model = ProcessModel::create(o.model, kThickness, 90.0, o.limits);
  ASSERT_TRUE(model);
  const double spacing = model->angle_rad(15.0) / (compensated.summary.asked_share / R);
  const auto lines = sorted_by_x(compensated.job);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_NEAR(lines[2]->path_plate_mm.front().x() - lines[1]->path_plate_mm.front().x(), spacing,
              0.5);
  EXPECT_LT(spacing, model->angle_rad(15.0) / (o.gain / R) - 20.0) << "closer than without";
  for (const double v : lines[1]->speed_mm_s) EXPECT_NEAR(v, 15.0, 0.051);
}

// With the cap at the gain the compensation can ask for nothing more: the job is the plain one.
TEST(Planner, CompensationCappedAtTheGainChangesNothing) {
  const auto grid =
      make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(5000.0), test::flat());
  const PlanOptions plain_options = options();
  PlanOptions capped = options();
  capped.structural_compensation = true;
  capped.max_compensated_gain = capped.gain;
  const PlanResult a = plan(grid, plain_options);
  const PlanResult b = plan(grid, capped);
  EXPECT_LT(b.summary.response_share, 1.0);
  EXPECT_EQ(b.summary.asked_share, capped.gain);
  ASSERT_EQ(a.job.passes.size(), b.job.passes.size());
  for (std::size_t k = 0; k < a.job.passes.size(); ++k) {
    EXPECT_EQ(a.job.passes[k].path_plate_mm, b.job.passes[k].path_plate_mm);
    EXPECT_EQ(a.job.passes[k].speed_mm_s, b.job.passes[k].speed_mm_s);
  }
}

TEST(Planner, LinesFollowTheAxis) {
  const PlanOptions o = options();
  const PlanResult r = plan(
      make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_y(5000.0), test::flat()), o);
  expect_runnable(r.job, o);
  ASSERT_FALSE(r.job.passes.empty());
  for (const HeatingPass& p : r.job.passes) {
    EXPECT_GT(std::abs(direction(p).x()), std::cos(deg_to_rad(0.2)));
    EXPECT_NEAR(p.length_mm(), kWidth - 2 * kMargin, 0.5);
  }
}

TEST(Planner, BendingTowardTheBottomFaceAsksForTheTurnOverFirst) {
  const PlanOptions o = options();
  const PlanResult r = plan(
      make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(-5000.0), test::flat()), o);
  EXPECT_TRUE(r.job.passes.empty());
  EXPECT_TRUE(r.job.turn_over_after);
  EXPECT_TRUE(r.summary.deferred);
  EXPECT_EQ(r.summary.up_face_passes, 0);
  ASSERT_EQ(r.deferred_passes.size(), 7u);
  EXPECT_EQ(r.job.prediction.other_face_passes, 7);
  EXPECT_GT(r.job.prediction.other_face_heating_s, 0.0);
  for (const HeatingPass& p : r.deferred_passes) {
    EXPECT_EQ(p.side, PlateSide::Bottom);
    for (const Vec3& v : p.path_plate_mm)
      EXPECT_NEAR(v.z(), -kThickness, 1e-9);  // on the bottom face
  }
  // Turned over (the cell's up is the plate's −z), the same plate gets the seven passes.
  PlanOptions turned = o;
  turned.cell_from_plate = Eigen::AngleAxisd(std::numbers::pi, Vec3::UnitX());
  const PlanResult after =
      plan(make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(-5000.0), test::flat()),
           turned);
  expect_runnable(after.job, turned);
  EXPECT_EQ(after.job.passes.size(), 7u);
  EXPECT_FALSE(after.job.turn_over_after);
}

TEST(Planner, SaddleNeedsBothFaces) {
  for (const bool membrane : {false, true}) {
    SCOPED_TRACE(membrane ? "with membrane correction" : "bending only");
    PlanOptions o = options();
    o.membrane_correction = membrane;
    const PlanResult r = plan(
        make_grid(kRows, kCols, kWidth, kLength, test::saddle(5000.0, 5000.0), test::flat()), o);
    expect_runnable(r.job, o);
    EXPECT_TRUE(r.job.turn_over_after);
    EXPECT_FALSE(r.summary.deferred);  // equal work on both faces: the up face goes first
    ASSERT_FALSE(r.job.passes.empty());
    int bottom = 0;
    for (const HeatingPass& p : r.deferred_passes) bottom += p.side == PlateSide::Bottom;
    EXPECT_GT(bottom, 0);
    if (membrane) continue;
    // Concave up across x: top lines run along y; concave down across y: bottom lines along x.
    for (const HeatingPass& p : r.job.passes) EXPECT_GT(std::abs(direction(p).y()), 0.95);
    for (const HeatingPass& p : r.deferred_passes) EXPECT_GT(std::abs(direction(p).x()), 0.95);
  }
}

TEST(Planner, TheFaceWithMoreWorkGoesFirstAndNeverTwiceInARow) {
  PlanOptions o = options();
  o.membrane_correction = false;
  // Little to bend toward the top (20 m across x), much toward the bottom (4 m across y).
  const auto grid =
      make_grid(kRows, kCols, kWidth, kLength, test::saddle(20000.0, 4000.0), test::flat());
  const PlanResult first = plan(grid, o);
  EXPECT_TRUE(first.job.passes.empty());
  EXPECT_TRUE(first.job.turn_over_after);
  ASSERT_TRUE(first.summary.deferred);
  EXPECT_GT(first.summary.up_face_passes, 0);
  EXPECT_LT(first.summary.up_face_heating_s, 0.5 * first.summary.other_face_heating_s);
  // After the turn-over the face with more work is up: it is heated, then the turn-over.
  PlanOptions turned = o;
  turned.cell_from_plate = Eigen::AngleAxisd(std::numbers::pi, Vec3::UnitX());
  const PlanResult second = plan(grid, turned);
  expect_runnable(second.job, turned);
  EXPECT_FALSE(second.summary.deferred);
  EXPECT_FALSE(second.job.passes.empty());
  EXPECT_TRUE(second.job.turn_over_after);
  EXPECT_NEAR(second.summary.up_face_heating_s, first.summary.other_face_heating_s,
              1e-6 * first.summary.other_face_heating_s);
  // With deferral off the up face is heated whatever the other face needs.
  o.defer_ratio = 0.0;
  const PlanResult eager = plan(grid, o);
  EXPECT_FALSE(eager.job.passes.empty());
  EXPECT_TRUE(eager.job.turn_over_after);
}

TEST(Planner, ARemnantOnTheOtherFaceIsNotWorthATurnOver) {
  PlanOptions o = options();
  o.membrane_correction = false;
  // Strong bending toward the top (5 m), a trace toward the bottom (30 m): one pass there.
  const auto grid =
      make_grid(kRows, kCols, kWidth, kLength, test::saddle(5000.0, 30000.0), test::flat());
  o.min_turn_over_heating_s = 0.0;
  const PlanResult any = plan(grid, o);
  ASSERT_EQ(any.summary.other_face_passes, 1);
  EXPECT_TRUE(any.job.turn_over_after);
  const double remnant_s = any.summary.other_face_heating_s;
  o.min_turn_over_heating_s = 1.01 * remnant_s;
  const PlanResult thresholded = plan(grid, o);
  EXPECT_FALSE(thresholded.job.turn_over_after);
  EXPECT_EQ(thresholded.job.passes.size(), any.job.passes.size());
  EXPECT_EQ(thresholded.job.prediction.other_face_passes, 1);  // still reported
}

TEST(Planner, CurrentEqualToDesignGivesAnEmptyJob) {
  const PlanResult r = plan(make_grid(kRows, kCols, kWidth, kLength, test::wavy(), test::wavy()));
  EXPECT_TRUE(r.job.passes.empty());
  EXPECT_FALSE(r.job.turn_over_after);
  EXPECT_TRUE(r.deferred_passes.empty());
  EXPECT_EQ(r.job.heating_time_s(), 0.0);
  EXPECT_EQ(r.job.prediction.rms_curvature_need_before_per_m, 0.0);
  EXPECT_EQ(r.job.prediction.improvement, 0.0);
}

TEST(Planner, ExcludedNodesGetNoHeat) {
  auto grid =
      make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(5000.0), test::flat());
  // A corner of nodes with no correspondence (case 3), with nonsense points.
  for (int i = 0; i < 10; ++i) {
    for (int j = 0; j < 9; ++j) {
      grid.at(i, j).kind = geometry::CorrespondenceCase::None;
      grid.at(i, j).measured_point += Vec3(37.0, -91.0, 250.0);
    }
  }
  const PlanOptions o = options();
  const PlanResult r = plan(grid, o);
  expect_runnable(r.job, o);
  EXPECT_EQ(r.strain.valid_count, kRows * kCols - 90);
  // No vertex in the cells that touch the excluded corner.
  const Eigen::Vector2d corner = test::material(10, 9, kRows, kCols, kWidth, kLength);
  int shortened = 0;
  for (const HeatingPass& p : r.job.passes) {
    for (const Vec3& v : p.path_plate_mm) {
      EXPECT_FALSE(v.x() < corner.x() - 1e-6 && v.y() < corner.y() - 1e-6) << v.transpose();
      EXPECT_NEAR(v.z(), 0.0, 1e-9);  // on the plate, not on the nonsense points
    }
    shortened += p.length_mm() < kLength - 2 * kMargin - 1.0;
  }
  EXPECT_GT(shortened, 0);
  EXPECT_EQ(r.curvature_need_before_per_mm[0], 0.0);  // not analysed
}

TEST(Planner, PillowGetsShrinkLinesFromTheEdge) {
  const PlanOptions o = options();
  const PlanResult r = plan(
      make_grid(kRows, kCols, kWidth, kLength, test::sphere_equidistant(5000.0), test::flat()), o);
  expect_runnable(r.job, o);
  ASSERT_GT(r.summary.shrink_passes, 0);
  ASSERT_GT(r.summary.bending_passes, 0);
  bool shrink_seen = false;
  for (const HeatingPass& p : r.job.passes) {
    if (p.kind == PassKind::Bending) {
      EXPECT_FALSE(shrink_seen) << "bending passes go before shrink passes";
      continue;
    }
    shrink_seen = true;
    // Lines reaching in from the edge, roughly radial, in the outer part of the plate.
    const Vec3 outer = p.path_plate_mm.front().norm() > p.path_plate_mm.back().norm()
                           ? p.path_plate_mm.front()
                           : p.path_plate_mm.back();
    const double to_edge =
        std::min(0.5 * kWidth - std::abs(outer.x()), 0.5 * kLength - std::abs(outer.y()));
    EXPECT_LT(to_edge, kMargin + 1.0) << outer.transpose();
    const Vec3 middle = 0.5 * (p.path_plate_mm.front() + p.path_plate_mm.back());
    EXPECT_GT(std::abs(direction(p).dot(Vec3(middle.x(), middle.y(), 0).normalized())),
              std::cos(0.6));
    EXPECT_GT(middle.head<2>().norm(), 150.0);
  }
}

TEST(Planner, CurvedNeedGivesPolylinesWithinTheHeadsLimits) {
  // z = (r − r0)² / 2R about a centre 2 m off the plate: the principal directions are exactly
  // radial (1/R) and tangential, so the bending lines are circular arcs about that centre.
  const Vec3 centre(-2000.0, 0.0, 0.0);
  const double r0 = 2000.0;
  const auto design = [&](double x, double y) {
    const double r = std::hypot(x - centre.x(), y);
    return Vec3(x, y, (r - r0) * (r - r0) / (2.0 * 5000.0));
  };
  PlanOptions o = options();
  o.membrane_correction = false;
  const PlanResult r = plan(make_grid(kRows, kCols, kWidth, kLength, design, test::flat()), o);
  expect_runnable(r.job, o);
  int curved = 0;
  for (const HeatingPass& p : r.job.passes) {
    if (chord_deviation(p) <= 20.0) continue;
    ++curved;
    EXPECT_GT(p.path_plate_mm.size(), 3u);
    const double radius = (p.path_plate_mm.front() - centre).norm();
    for (const Vec3& v : p.path_plate_mm) EXPECT_NEAR((v - centre).norm(), radius, 1.0);
  }
  EXPECT_GE(curved, 5);
}

TEST(Planner, RequestsBeyondTheSlowestSpeedAreCappedAndFlagged) {
  const PlanOptions o = options();
  const PlanResult r = plan(
      make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(2000.0), test::flat()), o);
  expect_runnable(r.job, o);
  ASSERT_FALSE(r.job.passes.empty());
  EXPECT_EQ(r.summary.capped_passes, static_cast<int>(r.job.passes.size()));
  for (const HeatingPass& p : r.job.passes) {
    EXPECT_TRUE(p.capped);
    for (const double v : p.speed_mm_s) EXPECT_DOUBLE_EQ(v, 5.0);
  }
}

TEST(Planner, PassOutsideTheBedEnvelopeIsAnErrorNamingThePass) {
  PlanOptions o = options();
  o.limits.bed_envelope_cell_mm = geometry::Box3{Vec3(0, 0, -100), Vec3(3000, 2000, 500)};
  const auto grid =
      make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(5000.0), test::flat());
  o.cell_from_plate = Eigen::Translation3d(600.0, 1000.0, 0.0) * Eigen::Isometry3d::Identity();
  const PlanResult inside = plan(grid, o);
  expect_runnable(inside.job, o);
  ASSERT_EQ(inside.job.passes.size(), 7u);
  // Moved so that the line at x = −375 lies at cell x = −75.
  o.cell_from_plate = Eigen::Translation3d(300.0, 1000.0, 0.0) * Eigen::Isometry3d::Identity();
  auto outside = plan_heating(grid, o);
  ASSERT_FALSE(outside);
  EXPECT_EQ(outside.error().code, ErrorCode::Unsupported);
  const std::string& message = outside.error().message;
  EXPECT_NE(message.find("bed envelope"), std::string::npos) << message;
  EXPECT_NE(message.find("(-75.0,"), std::string::npos) << message;
  EXPECT_EQ(message.rfind("pass ", 0), 0u) << message;
  EXPECT_NE(message.find("(bending, 712 mm)"), std::string::npos) << message;
}

TEST(Planner, CheckPassNamesWhatIsWrong) {
  const MachineLimits limits;
  HeatingPass pass;
  pass.path_plate_mm = {Vec3(0, 0, 0), Vec3(200, 0, 0)};
  pass.path_cell_mm = pass.path_plate_mm;
  pass.speed_mm_s = {10.0};
  pass.power_kw = 90.0;
  EXPECT_TRUE(check_pass(pass, limits));
  HeatingPass slow = pass;
  slow.speed_mm_s = {3.0};
  auto error = check_pass(slow, limits);
  ASSERT_FALSE(error);
  EXPECT_NE(error.error().message.find("speed 3 mm/s on segment 0"), std::string::npos);
  HeatingPass hot = pass;
  hot.power_kw = 95.0;
  ASSERT_FALSE(check_pass(hot, limits));
  EXPECT_NE(check_pass(hot, limits).error().message.find("power 95 kW"), std::string::npos);
  HeatingPass short_speeds = pass;
  short_speeds.speed_mm_s.clear();
  EXPECT_FALSE(check_pass(short_speeds, limits));
  HeatingJob job;
  job.passes = {pass, hot};
  auto job_error = check_job(job, limits);
  ASSERT_FALSE(job_error);
  EXPECT_EQ(job_error.error().message.rfind("pass 1 (bending): power", 0), 0u)
      << job_error.error().message;
}

TEST(Planner, RejectsImpossibleRequests) {
  const auto grid =
      make_grid(kRows, kCols, kWidth, kLength, test::cylinder_across_x(5000.0), test::flat());
  PlanOptions o = options();
  o.power_kw = 120.0;
  auto r = plan_heating(grid, o);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::InvalidConfig);
  o = options();
  o.thickness_mm = 9.0;
  r = plan_heating(grid, o);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::Unsupported);
  EXPECT_NE(r.error().message.find("rising branch"), std::string::npos);
  o = options();
  o.gain = 1.5;
  EXPECT_FALSE(plan_heating(grid, o));
  o = options();
  o.max_compensated_gain = 0.5 * o.gain;
  r = plan_heating(grid, o);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("max_compensated_gain"), std::string::npos);
  o = options();
  o.thickness_mm = 0.0;
  EXPECT_FALSE(plan_heating(grid, o));
}

TEST(Planner, IsDeterministic) {
  const auto grid = make_grid(kRows, kCols, kWidth, kLength, test::sphere_equidistant(5000.0),
                              test::cylinder_across_y(20000.0));
  const PlanResult a = plan(grid);
  const PlanResult b = plan(grid);
  ASSERT_EQ(a.job.passes.size(), b.job.passes.size());
  for (std::size_t k = 0; k < a.job.passes.size(); ++k) {
    EXPECT_EQ(a.job.passes[k].path_plate_mm, b.job.passes[k].path_plate_mm);
    EXPECT_EQ(a.job.passes[k].speed_mm_s, b.job.passes[k].speed_mm_s);
  }
}

}  // namespace
}  // namespace hullform::forming
