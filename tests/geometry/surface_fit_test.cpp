// The measured surface RD (fit_surface): exact recovery of known B-splines, the residual
// against the scanner's noise, accuracy against the true plate (not only the data), holes,
// the choice of parameterisation, knots reuse, invariance under rigid motions and thread
// counts, and the errors bad input gets.

#include "hullform/geometry/surface_fit.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <numeric>
#include <sstream>
#include <tuple>
#include <utility>

#include "hullform/geometry/sampling.hpp"
#include "shapes.hpp"

namespace hullform::geometry {
namespace {

// Every number in `text` (the sample plate file's layout is simple enough for this).
std::vector<double> numbers_in(const std::string& text) {
  std::vector<double> out;
  const char* at = text.c_str();
  while (*at != '\0') {
    if (std::isdigit(static_cast<unsigned char>(*at)) != 0 || *at == '-' || *at == '.') {
      char* end = nullptr;
      const double value = std::strtod(at, &end);
      if (end != at) {
        out.push_back(value);
        at = end;
        continue;
      }
    }
    ++at;
  }
  return out;
}

// data/samples/plate.yaml: bicubic, 6 x 6, knots and net as the file gives them.
BSplineSurface sample_plate() {
  std::ifstream in(std::string(HULLFORM_DATA_DIR) + "/samples/plate.yaml");
  std::stringstream all;
  all << in.rdbuf();
  const std::string text = all.str();
  const auto section = [&](const std::string& key, const std::string& next) {
    const auto from = text.find(key);
    const auto to = next.empty() ? std::string::npos : text.find(next);
    EXPECT_NE(from, std::string::npos) << key;
    return numbers_in(text.substr(from + key.size(), to - from - key.size()));
  };
  const std::vector<double> ku = section("knots_u:", "knots_v:");
  const std::vector<double> kv = section("knots_v:", "control_points:");
  const std::vector<double> xyz = section("control_points:", "");
  std::vector<Vec3> net;
  for (std::size_t i = 0; i + 2 < xyz.size(); i += 3)
    net.emplace_back(xyz[i], xyz[i + 1], xyz[i + 2]);
  return {3, 3, ku, kv, 6, 6, net};
}

std::vector<Vec3> scan_of(const BSplineSurface& s, std::size_t count, double sigma,
                          std::uint64_t seed, bool grid = false) {
  SampleOptions o;
  o.count = count;
  o.noise_sigma_mm = sigma;
  o.seed = seed;
  o.grid = grid;
  std::vector<Vec3> points;
  for (const SurfaceSample& sample : sample_surface(s, o)) points.push_back(sample.point);
  return points;
}

double max_control_point_error(const BSplineSurface& a, const BSplineSurface& b) {
  double worst = 0;
  for (std::size_t k = 0; k < a.control_points().size(); ++k) {
    worst = std::max(worst, (a.control_points()[k] - b.control_points()[k]).norm());
  }
  return worst;
}

// Deviation of `from` from `onto` on a grid of `from`: the component along the normal of
// `onto` at the footpoint (the shape), and what is left along the surface (where `from`
// reaches beyond `onto`'s edge).
struct Deviation {
  double max_mm = 0;
  double rms_mm = 0;
  double beyond_edge_mm = 0;
};

Deviation deviation(const BSplineSurface& from, const BSplineSurface& onto, int grid = 60) {
  const FootpointSolver solver(onto);
  const ParamDomain d = from.domain();
  Deviation out;
  double sum = 0;
  for (int i = 0; i <= grid; ++i) {
    for (int j = 0; j <= grid; ++j) {
      const Vec3 p = from.point(d.u_min + (d.u_max - d.u_min) * i / grid,
                                d.v_min + (d.v_max - d.v_min) * j / grid);
      const Footpoint fp = solver.project(p);
      const Vec3 r = p - fp.point;
      const double along_normal = std::abs(r.dot(fp.normal));
      out.max_mm = std::max(out.max_mm, along_normal);
      out.beyond_edge_mm = std::max(out.beyond_edge_mm, (r - r.dot(fp.normal) * fp.normal).norm());
      sum += along_normal * along_normal;
    }
  }
  out.rms_mm = std::sqrt(sum / ((grid + 1.0) * (grid + 1.0)));
  return out;
}

// The larger deviation of the two directions: RD's grid on the truth, the truth's on RD.
Deviation shape_error(const BSplineSurface& fitted, const BSplineSurface& truth) {
  const Deviation a = deviation(fitted, truth);
  const Deviation b = deviation(truth, fitted);
  return {std::max(a.max_mm, b.max_mm), std::max(a.rms_mm, b.rms_mm),
          std::max(a.beyond_edge_mm, b.beyond_edge_mm)};
}

// === Exact data

TEST(SurfaceFit, ExactSamplesOfAKnownSplineGiveItBackWithItsOwnParameters) {
  // Footpoints on the surface itself are the true parameters: the fit into the same layout
  // must return the same control net (smoothing and fairing fade out with exact data).
  for (const BSplineSurface& known : {sample_plate(), test::shape("wavy-deg4x2").surface}) {
    const std::vector<Vec3> points = scan_of(known, 2500, 0.0, 11);
    SurfaceFitOptions o = SurfaceFitOptions::like(known);
    o.parameterization = Parameterization::BaseSurface;
    o.base_surface = &known;
    const auto fit = fit_surface(points, o);
    ASSERT_TRUE(fit) << fit.error().message;
    EXPECT_LT(max_control_point_error(fit->surface, known), 1e-9);
    EXPECT_EQ(fit->surface.knots_u(), known.knots_u());
    EXPECT_EQ(fit->surface.knots_v(), known.knots_v());
    EXPECT_LT(fit->max_mm, 1e-9);
  }
}

TEST(SurfaceFit, ExactProfilesConvergeOnTheShapeFromChordalParameters) {
  // Chord length is not the plate's own parameter, so the net comes back reparameterised;
  // the shape must still be the plate's.
  const BSplineSurface plate = sample_plate();
  const auto fit = fit_surface(scan_of(plate, 4000, 0.0, 1, true), SurfaceFitOptions::like(plate));
  ASSERT_TRUE(fit) << fit.error().message;
  EXPECT_EQ(fit->used, Parameterization::Chordal);
  const Deviation e = shape_error(fit->surface, plate);
  EXPECT_LT(e.max_mm, 5e-3);
  EXPECT_LT(e.beyond_edge_mm, 5e-3);  // the outline is held: RD ends where the plate does
  EXPECT_LT(fit->rms_mm, 1e-3);
}

// === Noise

TEST(SurfaceFit, NoisyResidualRmsIsTheNoiseWithinTenPercent) {
  const BSplineSurface plate = sample_plate();
  for (const bool grid : {false, true}) {
    for (const double sigma : {0.1, 0.5, 2.0}) {
      SCOPED_TRACE(testing::Message() << "grid " << grid << " sigma " << sigma);
      const auto fit =
          fit_surface(scan_of(plate, 5000, sigma, 5, grid), SurfaceFitOptions::like(plate));
      ASSERT_TRUE(fit) << fit.error().message;
      EXPECT_NEAR(fit->rms_mm, sigma, 0.1 * sigma);
      EXPECT_GT(fit->max_mm, 2 * sigma);  // Gaussian tails are there: the fit did not chase them
    }
  }
}

// === Against the true plate

TEST(SurfaceFit, ScatteredScansOf1433PointsMatchTheTruePlate) {
  // The target case: 1433 scattered points, sigma 0.5 mm, the sample plate's own 6 x 6 layout,
  // no design to project on (best-fit plane). Targets: max <= 0.7 mm and RMS <= 0.1 mm between
  // RD and the true plate, along the normal (a sparse scan's outline is uncertain by its
  // spacing, ~25 mm here: RD's edges are not the plate's). The noise makes each scan's error a
  // draw, largest at the corners, which the data fix worst: even with the exact parameters
  // plain least squares meets both targets in only half the scans. Over 30 scans: the medians
  // meet them, at least 70 % of the scans meet both (100 scans measured: 83 %), and the
  // fairing prior is what gets there (without it, fewer than half: 37 of 100).
  const BSplineSurface plate = sample_plate();
  constexpr int kScans = 30;
  int met = 0;
  int met_without_fairing = 0;
  std::vector<double> max_mm;
  std::vector<double> rms_mm;
  for (std::uint64_t seed = 1; seed <= kScans; ++seed) {
    SCOPED_TRACE(testing::Message() << "seed " << seed);
    const std::vector<Vec3> points = scan_of(plate, 1433, 0.5, seed);
    SurfaceFitOptions o = SurfaceFitOptions::like(plate);
    const auto fit = fit_surface(points, o);
    ASSERT_TRUE(fit) << fit.error().message;
    EXPECT_EQ(fit->used, Parameterization::BaseSurface);
    const Deviation e = shape_error(fit->surface, plate);
    max_mm.push_back(e.max_mm);
    rms_mm.push_back(e.rms_mm);
    EXPECT_LT(e.max_mm, 1.5);
    EXPECT_LT(e.rms_mm, 0.12);
    if (e.max_mm <= 0.7 && e.rms_mm <= 0.1) ++met;
    o.fairing = 0;
    const auto plain = fit_surface(points, o);
    ASSERT_TRUE(plain) << plain.error().message;
    const Deviation p = shape_error(plain->surface, plate);
    if (p.max_mm <= 0.7 && p.rms_mm <= 0.1) ++met_without_fairing;
  }
  std::sort(max_mm.begin(), max_mm.end());
  std::sort(rms_mm.begin(), rms_mm.end());
  EXPECT_LE(max_mm[kScans / 2], 0.7);
  EXPECT_LE(rms_mm[kScans / 2], 0.1);
  EXPECT_GE(met, 7 * kScans / 10);
  EXPECT_LT(met_without_fairing, kScans / 2);
}

TEST(SurfaceFit, WithTheDesignAsBaseSurfaceRdEndsOnThePlatesOutline) {
  // With the design as base surface (the workflow after registration) RD's domain is the
  // design's: its edges come out where the plate's are, not only its shape.
  const BSplineSurface plate = sample_plate();
  SurfaceFitOptions o = SurfaceFitOptions::like(plate);
  o.base_surface = &plate;
  const auto fit = fit_surface(scan_of(plate, 1433, 0.5, 2007), o);
  ASSERT_TRUE(fit) << fit.error().message;
  const Deviation e = shape_error(fit->surface, plate);
  EXPECT_LE(e.rms_mm, 0.11);
  EXPECT_LE(e.beyond_edge_mm, 0.2);
}

TEST(SurfaceFit, DenseScanGetsCloserToTheTruthThanASparseOne) {
  // 100 000 points take the subset path (corrections on a spread subset, one full fit).
  const BSplineSurface plate = sample_plate();
  for (const bool grid : {false, true}) {
    SCOPED_TRACE(testing::Message() << "grid " << grid);
    const auto fit =
        fit_surface(scan_of(plate, 100000, 0.5, 3, grid), SurfaceFitOptions::like(plate));
    ASSERT_TRUE(fit) << fit.error().message;
    const Deviation e = shape_error(fit->surface, plate);
    // Noise alone: 0.5 * sqrt(36 / 1e5) = 0.0095 mm RMS.
    EXPECT_LT(e.rms_mm, 0.015);
    EXPECT_LT(e.max_mm, 0.1);
    EXPECT_NEAR(fit->rms_mm, 0.5, 0.01);
  }
}

// === Holes

TEST(SurfaceFit, AHoleInTheScanLeavesNoWiggle) {
  // A 240 mm disc of the scan is gone under a 30 x 30 net (spans of ~32 mm): without the
  // smoothing energy the net is not determined; with it the surface carries the plate's
  // curvature across the hole.
  const BSplineSurface plate = sample_plate();
  const Vec3 centre = plate.point(0.45, 0.55);
  constexpr double kRadius = 120;
  for (const bool grid : {false, true}) {
    SCOPED_TRACE(testing::Message() << "grid " << grid);
    std::vector<Vec3> points;
    for (const Vec3& p : scan_of(plate, 20000, 0.5, 8, grid)) {
      if ((p - centre).head<2>().norm() > kRadius) points.push_back(p);
    }
    SurfaceFitOptions o;
    o.ctrl_u = o.ctrl_v = 30;
    const auto fit = fit_surface(points, o);
    ASSERT_TRUE(fit) << fit.error().message;
    const FootpointSolver solver(fit->surface);
    double in_hole = 0;
    for (int i = 0; i <= 100; ++i) {
      for (int j = 0; j <= 100; ++j) {
        const Vec3 p = plate.point(i / 100.0, j / 100.0);
        if ((p - centre).head<2>().norm() > kRadius) continue;
        const Footpoint fp = solver.project(p);
        in_hole = std::max(in_hole, std::abs((p - fp.point).dot(fp.normal)));
      }
    }
    EXPECT_LT(in_hole, 0.5);
    EXPECT_LT(shape_error(fit->surface, plate).max_mm, 1.0);
    o.smoothing = 0;
    const auto unsmoothed = fit_surface(points, o);
    ASSERT_FALSE(unsmoothed);
    EXPECT_NE(unsmoothed.error().message.find("do not determine"), std::string::npos);
  }
}

// === Parameterisation

TEST(SurfaceFit, ChordalForProfilesBaseSurfaceForAShuffledScan) {
  const BSplineSurface plate = sample_plate();
  std::vector<Vec3> profiles = scan_of(plate, 1433, 0.5, 4, true);
  const auto organised = fit_surface(profiles, SurfaceFitOptions::like(plate));
  ASSERT_TRUE(organised) << organised.error().message;
  EXPECT_EQ(organised->used, Parameterization::Chordal);
  // sample_surface's grid: rows along v at even u steps, as many as it chose.
  const std::size_t cols = static_cast<std::size_t>(
      std::find_if(profiles.begin() + 1, profiles.end(),
                   [&](const Vec3& p) { return p.y() < profiles[1].y(); }) -
      profiles.begin());
  EXPECT_EQ(organised->profiles, profiles.size() / cols);

  std::vector<std::size_t> order(profiles.size());
  std::iota(order.begin(), order.end(), 0);
  test::Rng rng(9);
  std::shuffle(order.begin(), order.end(), rng.gen);
  std::vector<Vec3> shuffled;
  for (const std::size_t i : order) shuffled.push_back(profiles[i]);
  EXPECT_FALSE(find_profiles(shuffled));
  const auto unorganised = fit_surface(shuffled, SurfaceFitOptions::like(plate));
  ASSERT_TRUE(unorganised) << unorganised.error().message;
  EXPECT_EQ(unorganised->used, Parameterization::BaseSurface);
  EXPECT_EQ(unorganised->profiles, 0U);
  // Both describe the same plate.
  EXPECT_LT(shape_error(unorganised->surface, organised->surface).rms_mm, 0.1);

  SurfaceFitOptions chordal = SurfaceFitOptions::like(plate);
  chordal.parameterization = Parameterization::Chordal;
  const auto refused = fit_surface(shuffled, chordal);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("profiles"), std::string::npos);
}

TEST(SurfaceFit, ProfilesAreFoundInZigzagOrderAndAcrossDropouts) {
  const BSplineSurface plate = sample_plate();
  const std::vector<Vec3> raster = scan_of(plate, 2000, 0.5, 6, true);
  const auto starts = find_profiles(raster);
  ASSERT_TRUE(starts);
  // Every other profile reversed (a zigzag scan), and a run of points missing from a few.
  std::vector<Vec3> zigzag;
  for (std::size_t k = 0; k < starts->size(); ++k) {
    const std::size_t begin = (*starts)[k];
    const std::size_t end = k + 1 < starts->size() ? (*starts)[k + 1] : raster.size();
    std::vector<Vec3> row(raster.begin() + static_cast<std::ptrdiff_t>(begin),
                          raster.begin() + static_cast<std::ptrdiff_t>(end));
    if (k % 7 == 3) row.erase(row.begin() + 10, row.begin() + 20);  // dropout mid-profile
    if (k % 2 == 1) std::reverse(row.begin(), row.end());
    zigzag.insert(zigzag.end(), row.begin(), row.end());
  }
  const auto zigzag_starts = find_profiles(zigzag);
  ASSERT_TRUE(zigzag_starts);
  EXPECT_EQ(zigzag_starts->size(), starts->size());
  const auto fit = fit_surface(zigzag, SurfaceFitOptions::like(plate));
  ASSERT_TRUE(fit) << fit.error().message;
  EXPECT_EQ(fit->used, Parameterization::Chordal);
  EXPECT_LT(shape_error(fit->surface, plate).rms_mm, 0.1);
}

// === Layout

TEST(SurfaceFit, KnotsLikeReusesAnotherSurfacesLayout) {
  const BSplineSurface& wavy =
      test::shape("wavy-deg4x2").surface;  // 4 x 2, double knot, v in [10, 12]
  const auto fit = fit_surface(scan_of(wavy, 3000, 0.2, 7), SurfaceFitOptions::like(wavy));
  ASSERT_TRUE(fit) << fit.error().message;
  EXPECT_EQ(fit->surface.degree_u(), 4);
  EXPECT_EQ(fit->surface.degree_v(), 2);
  EXPECT_EQ(fit->surface.count_u(), wavy.count_u());
  EXPECT_EQ(fit->surface.count_v(), wavy.count_v());
  EXPECT_EQ(fit->surface.knots_u(), wavy.knots_u());
  EXPECT_EQ(fit->surface.knots_v(), wavy.knots_v());
  for (const Vec2& uv : fit->parameters)
    EXPECT_TRUE(fit->surface.domain().contains(uv.x(), uv.y()));
  EXPECT_NEAR(fit->rms_mm, 0.2, 0.02);

  // Default: uniform clamped knots on [0, 1].
  SurfaceFitOptions uniform;
  uniform.ctrl_u = 7;
  uniform.ctrl_v = 5;
  const auto plain = fit_surface(scan_of(wavy, 3000, 0.2, 7), uniform);
  ASSERT_TRUE(plain) << plain.error().message;
  EXPECT_EQ(plain->surface.knots_u(),
            (std::vector<double>{0, 0, 0, 0, 0.25, 0.5, 0.75, 1, 1, 1, 1}));
  EXPECT_EQ(plain->surface.knots_v(), (std::vector<double>{0, 0, 0, 0, 0.5, 1, 1, 1, 1}));
}

// === Invariance

TEST(SurfaceFit, RigidMotionOfTheScanMovesTheFitWithIt) {
  const BSplineSurface plate = sample_plate();
  test::Rng rng(21);
  for (const bool grid : {false, true}) {
    const std::vector<Vec3> points = scan_of(plate, 1433, 0.5, 12, grid);
    const auto fit = fit_surface(points, SurfaceFitOptions::like(plate));
    ASSERT_TRUE(fit) << fit.error().message;
    for (int trial = 0; trial < 3; ++trial) {
      const Eigen::Isometry3d motion = test::random_rigid(rng);
      SCOPED_TRACE(testing::Message()
                   << "grid " << grid << " " << rng.trace() << " trial " << trial);
      std::vector<Vec3> moved;
      for (const Vec3& p : points) moved.push_back(motion * p);
      const auto moved_fit = fit_surface(moved, SurfaceFitOptions::like(plate));
      ASSERT_TRUE(moved_fit) << moved_fit.error().message;
      EXPECT_LT(max_control_point_error(moved_fit->surface, fit->surface.transformed(motion)),
                1e-6);
      EXPECT_NEAR(moved_fit->rms_mm, fit->rms_mm, 1e-9);
      EXPECT_EQ(moved_fit->iterations, fit->iterations);
    }
  }
}

TEST(SurfaceFit, ResultDoesNotDependOnTheThreadCount) {
  const BSplineSurface plate = sample_plate();
  SurfaceFitOptions fine;
  fine.ctrl_u = fine.ctrl_v = 30;
  // Whole and subset (6 x 6: more than 40 000 points; 30 x 30: more than 115 200).
  for (const auto& [count, layout] : {std::pair{std::size_t{1433}, SurfaceFitOptions::like(plate)},
                                      std::pair{std::size_t{60000}, SurfaceFitOptions::like(plate)},
                                      std::pair{std::size_t{120000}, fine}}) {
    SCOPED_TRACE(testing::Message()
                 << count << " points, " << layout.ctrl_u << " x " << layout.ctrl_v);
    const std::vector<Vec3> points = scan_of(plate, count, 0.5, 13);
    SurfaceFitOptions o = layout;
    o.threads = 1;
    const auto one = fit_surface(points, o);
    o.threads = 3;
    const auto three = fit_surface(points, o);
    ASSERT_TRUE(one && three);
    EXPECT_EQ(one->surface.control_points(), three->surface.control_points());
    EXPECT_EQ(one->rms_mm, three->rms_mm);
    EXPECT_EQ(one->parameters, three->parameters);
  }
}

// === Large scans

TEST(SurfaceFit, LargeScansNewtonShortcutGivesTheFitOfTheFootpointSearch) {
  // The points outside the corrections' subset take one Newton step towards their footpoints
  // where its error bound is below 1e-5 mm, the footpoint search elsewhere. Against the search
  // for every point the nets agree to ~1e-8 mm on these scans (a step taken without its
  // bound, at sigma 2 mm, moves them by 2e-4 to 9e-4 mm). (30 x 30 nets agree as closely:
  // ~1e-8 mm at 10^5 and 10^6 points, too slow a check for this suite.)
  const BSplineSurface plate = sample_plate();
  const BSplineSurface stand_in = test::shape("plate").surface;  // z to 120 mm
  struct Case {
    const BSplineSurface& surface;
    double sigma_mm;
    bool grid;
    SurfaceFitOptions layout;
    std::size_t count;
  };
  for (const Case& c : {Case{plate, 0.5, false, SurfaceFitOptions::like(plate), 60000},
                        Case{stand_in, 2.0, false, SurfaceFitOptions::like(stand_in), 60000},
                        Case{stand_in, 2.0, true, SurfaceFitOptions::like(stand_in), 60000}}) {
    SCOPED_TRACE(testing::Message()
                 << c.count << " points, sigma " << c.sigma_mm << ", grid " << c.grid << ", "
                 << c.layout.ctrl_u << " x " << c.layout.ctrl_v);
    const std::vector<Vec3> points = scan_of(c.surface, c.count, c.sigma_mm, 17, c.grid);
    SurfaceFitOptions o = c.layout;
    const auto shortcut = fit_surface(points, o);
    o.newton_shortcut = false;
    const auto search = fit_surface(points, o);
    ASSERT_TRUE(shortcut && search);
    EXPECT_LT(max_control_point_error(shortcut->surface, search->surface), 1e-6);
    EXPECT_NEAR(shortcut->rms_mm, search->rms_mm, 1e-9);
    EXPECT_NEAR(shortcut->max_mm, search->max_mm, 1e-6);
    EXPECT_EQ(shortcut->iterations, search->iterations);
    double worst_uv = 0;
    for (std::size_t i = 0; i < points.size(); ++i) {
      worst_uv = std::max(worst_uv,
                          (shortcut->parameters[i] - search->parameters[i]).cwiseAbs().maxCoeff());
    }
    EXPECT_LT(worst_uv, 1e-9);  // of a unit domain ~1000 mm across: 1e-6 mm
  }
}

TEST(SurfaceFit, LargeScansParametersAreEachPointsFootpointInInputOrder) {
  // A large scan is worked on sorted by Bezier span; its parameters come back in input order,
  // each the footpoint of its own point: the residual they give is the one reported, and the
  // point lies on the normal there (where the footpoint is inside the domain, not on an edge).
  const BSplineSurface plate = sample_plate();
  SurfaceFitOptions o;
  o.ctrl_u = o.ctrl_v = 30;
  const std::vector<Vec3> points = scan_of(plate, 120000, 0.5, 19);
  const auto fit = fit_surface(points, o);
  ASSERT_TRUE(fit) << fit.error().message;
  ASSERT_EQ(fit->parameters.size(), points.size());
  double sum_sq = 0;
  double worst = 0;
  double worst_tangential = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Vec2& uv = fit->parameters[i];
    const SurfaceDerivatives d = fit->surface.derivatives(uv.x(), uv.y());
    const Vec3 r = points[i] - d.point;
    sum_sq += r.squaredNorm();
    worst = std::max(worst, r.norm());
    const ParamDomain domain = fit->surface.domain();
    if (uv.x() > domain.u_min && uv.x() < domain.u_max && uv.y() > domain.v_min &&
        uv.y() < domain.v_max) {
      worst_tangential = std::max({worst_tangential, std::abs(r.dot(d.du.normalized())),
                                   std::abs(r.dot(d.dv.normalized()))});
    }
  }
  EXPECT_NEAR(std::sqrt(sum_sq / static_cast<double>(points.size())), fit->rms_mm, 1e-12);
  EXPECT_NEAR(worst, fit->max_mm, 1e-12);
  EXPECT_LT(worst_tangential, 1e-9);
}

// === Bad input

TEST(SurfaceFit, BadInputGetsAnErrorThatSaysWhat) {
  const BSplineSurface plate = sample_plate();
  const std::vector<Vec3> points = scan_of(plate, 500, 0.5, 14);
  const auto message = [](const Result<SurfaceFitResult>& r) {
    EXPECT_FALSE(r);
    if (r) return std::string();
    EXPECT_EQ(r.error().code, ErrorCode::InvalidInput);
    return r.error().message;
  };
  SurfaceFitOptions o = SurfaceFitOptions::like(plate);
  EXPECT_NE(message(fit_surface(std::span(points).first(20), o)).find("need at least 36"),
            std::string::npos);

  SurfaceFitOptions knots = o;
  knots.knots_u->pop_back();
  EXPECT_NE(message(fit_surface(points, knots)).find("knots_u"), std::string::npos);
  knots = o;
  knots.knots_v = std::vector<double>{0, 0, 0, 0.5, 0.2, 1, 1, 1, 1, 1};
  EXPECT_NE(message(fit_surface(points, knots)).find("knots_v"), std::string::npos);

  SurfaceFitOptions degree;
  degree.ctrl_u = 3;
  degree.ctrl_v = 6;
  EXPECT_NE(message(fit_surface(points, degree)).find("too small for degree"), std::string::npos);
  degree.ctrl_u = 6;
  degree.degree_v = 0;
  EXPECT_NE(message(fit_surface(points, degree)).find("degree"), std::string::npos);

  std::vector<Vec3> line;
  for (int i = 0; i < 100; ++i) line.emplace_back(3.0 * i, 2.0 * i, -1.0 * i);
  EXPECT_NE(message(fit_surface(line, o)).find("one line"), std::string::npos);
  const std::vector<Vec3> same(100, Vec3(1, 2, 3));
  EXPECT_NE(message(fit_surface(same, o)).find("coincide"), std::string::npos);

  std::vector<Vec3> with_nan = points;
  with_nan[17].y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(fit_surface(with_nan, o)).find("point 17"), std::string::npos);

  SurfaceFitOptions weights = o;
  weights.smoothing = -1;
  EXPECT_NE(message(fit_surface(points, weights)).find("smoothing"), std::string::npos);
  weights = o;
  weights.fairing = std::numeric_limits<double>::infinity();
  EXPECT_NE(message(fit_surface(points, weights)).find("fairing"), std::string::npos);
  weights = o;
  weights.max_corrections = 0;
  EXPECT_NE(message(fit_surface(points, weights)).find("max_corrections"), std::string::npos);

  // A net finer than the points can fix, with the smoothing off.
  SurfaceFitOptions fine;
  fine.ctrl_u = fine.ctrl_v = 20;
  fine.smoothing = 0;
  EXPECT_NE(message(fit_surface(points, fine)).find("do not determine"), std::string::npos);
}

}  // namespace
}  // namespace hullform::geometry
