// bench/pose_search: is the pose search ever sure of the wrong basin? Full compares (no hint)
// of plates cut from the public hull files in data/hulls/ (strips of aspect 1:1 to 6:1 from the
// mid-body, nearly developable, and from the ends, doubly curved; the model-scale hulls scaled
// to full scale first) and of the sample shapes in data/samples/ plus nearly and exactly
// symmetric plates, each at seeded random placements on the bed (any yaw, either side up,
// tilted up to 10 degrees), with 0, 5 and 10 % gross outliers (20-200 mm off the plate), 1433
// points, sigma 0.5 mm. Against the known placement it counts wrong basins (a design corner more
// than 25 mm from where the placement puts it), how many of those the compare reported
// `ambiguous` (the daemon then asks the operator instead of heating), how many compares it
// reported ambiguous, on plates that a half turn maps onto themselves to within the scanner's
// noise (no scan can place those) and on the others, the smallest margin of a right unambiguous
// compare and the time per compare. Exits 1 if any compare put the plate in a wrong basin
// without calling it ambiguous.
//
//   build/bench/pose_search [--placements N] [--seed K] [--points N] [--only NAME] [--verbose]
//
// --only runs the plates whose name contains NAME; --verbose prints every compare.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "hullform/geometry/registration.hpp"
#include "hullform/io/surface_file.hpp"
#include "hullform/testing/scans.hpp"

namespace {

using hullform::geometry::BSplineSurface;
using hullform::geometry::ParamDomain;
using hullform::geometry::Vec3;
using hullform::testing::corner_error_mm;
using hullform::testing::plate_with;
using Clock = std::chrono::steady_clock;

constexpr double kWrongBasinMm = 25.0;
constexpr double kNoiseMm = 0.5;
// A plate is "nearly developable" when its largest |Gaussian curvature| is below this
// (1/mm^2; a cylinder of any radius has 0, the sample plate reaches 4e-7, the strip of a
// mid-body that went into the wrong basin 1.3e-8).
constexpr double kDevelopableBelow = 2e-8;
// A plate whose half-turned copy fits the plate to this RMS (mm) or better cannot be placed by a
// scan with the scanner's noise: either placement fits to the noise.
constexpr double kSymmetricWithinMm = kNoiseMm;
// Hull strips whose half-turned copy fits them to this RMS (mm): at most this many are kept.
constexpr double kExactTwinMm = 0.01;
constexpr int kExactTwinStrips = 12;

struct Plate {
  std::string name;
  BSplineSurface surface;
  double aspect = 1;       // length over width
  bool symmetric = false;  // exactly symmetric under a half turn: either basin is right
};

// The hull surface at full scale: the model-scale hulls (DTMB 5415 at 5.72 m, Wigley at 2.5 m)
// scaled up to the ships their plates come from (142 m, 100 m).
BSplineSurface full_scale(const BSplineSurface& s, double factor) {
  if (factor == 1.0) return s;
  std::vector<Vec3> points = s.control_points();
  for (Vec3& p : points) p *= factor;
  return BSplineSurface(s.degree_u(), s.degree_v(), s.knots_u(), s.knots_v(), s.count_u(),
                        s.count_v(), points, s.weights());
}

// Strips cut from a hull surface as exact sub-patches: 1000 mm wide and aspect x 1000 mm long
// along u or along v, at places in the middle of the surface and towards its ends (where a hull
// is doubly curved). Windows that do not fit are skipped.
void cut_strips(const std::string& file_name, const BSplineSurface& hull, int surface_index,
                std::vector<Plate>& out) {
  const ParamDomain d = hull.domain();
  const double centres[][2] = {{0.35, 0.4}, {0.6, 0.6}, {0.12, 0.5}, {0.88, 0.5}, {0.5, 0.15}};
  const double aspects[] = {1, 2, 3, 4.3, 6};
  constexpr double kWidthMm = 1000;
  for (const auto& c : centres) {
    const double uc = d.u_min + c[0] * (d.u_max - d.u_min);
    const double vc = d.v_min + c[1] * (d.v_max - d.v_min);
    for (double aspect : aspects) {
      for (int along_u = 0; along_u < 2; ++along_u) {
        if (aspect == 1 && along_u == 1) continue;
        const double lu = (along_u ? aspect : 1.0) * kWidthMm;
        const double lv = (along_u ? 1.0 : aspect) * kWidthMm;
        const auto strip = hullform::testing::strip_of(hull, uc, vc, lu, lv);
        if (!strip) continue;
        char name[160];
        std::snprintf(name, sizeof name, "%s#%d@%.2f,%.2f %.0fx%.0f", file_name.c_str(),
                      surface_index, c[0], c[1], aspect * kWidthMm, kWidthMm);
        out.push_back({name, *strip, aspect});
      }
    }
  }
}

// The half turn of the design about its normal (axis 0) or a parameter direction (1, 2) at the
// middle, through the corners' centroid.
Eigen::Isometry3d half_turn(const BSplineSurface& s, int axis) {
  const ParamDomain d = s.domain();
  const auto middle = s.derivatives(0.5 * (d.u_min + d.u_max), 0.5 * (d.v_min + d.v_max));
  const Vec3 normal = middle.du.cross(middle.dv).normalized();
  const Vec3 along_u = middle.du.normalized();
  const Vec3 axes[3] = {normal, along_u, normal.cross(along_u)};
  const Vec3 centre = 0.25 * (s.point(d.u_min, d.v_min) + s.point(d.u_max, d.v_min) +
                              s.point(d.u_min, d.v_max) + s.point(d.u_max, d.v_max));
  Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
  turn.linear() = Eigen::AngleAxisd(std::numbers::pi, axes[axis]).toRotationMatrix();
  turn.translation() = centre - turn.linear() * centre;
  return turn;
}

// How well the plate fits itself half turned (the best of the three turns): the RMS distance of
// its turned, noise-free samples after a rigid fit started at the turn. Below the noise no scan
// can tell the two placements apart.
double twin_rms_mm(const hullform::geometry::FootpointSolver& solver) {
  const BSplineSurface& s = solver.surface();
  double best = 1e300;
  for (int axis = 0; axis < 3; ++axis) {
    const Eigen::Isometry3d turn = half_turn(s, axis);
    const std::vector<Vec3> turned = hullform::testing::scan_of(s, turn, 1433, 0.0, 5);
    hullform::geometry::RegistrationOptions o;
    o.robust = hullform::geometry::RobustLoss::None;
    o.design_from_scan_hint = Eigen::Isometry3d::Identity();
    if (const auto r = hullform::geometry::register_scan(solver, turned, o)) {
      best = std::min(best, r->stats.rms_mm);
    }
  }
  return best;
}

std::vector<Plate> plates() {
  std::vector<Plate> out, strips;
  const std::string hulls = HULLFORM_DATA_DIR "/hulls/";
  const std::pair<const char*, double> files[] = {{"ship_part4.igs", 1.0},
                                                  {"wavebem_series_60.iges", 1.0},
                                                  {"ship_5415.igs", 142.0 / 5.72},
                                                  {"wavebem_wigley.iges", 40.0}};
  for (const auto& [file, scale] : files) {
    const int count = std::max(1, hullform::io::count_surfaces(hulls + file).value_or(1));
    for (int k = 0; k < count; ++k) {
      auto loaded = hullform::io::read_surface(hulls + file, k);
      if (!loaded) {
        std::fprintf(stderr, "pose_search: %s\n", loaded.error().message.c_str());
        continue;
      }
      cut_strips(file, full_scale(loaded->surface, scale), k, strips);
    }
  }
  // Flat and cylindrical strips (the mid-body's sides and bottom) fit their half-turned copies
  // exactly: a few of them show that they are reported ambiguous, more would only say it again.
  int exact_twins = 0;
  for (Plate& strip : strips) {
    const double twin_mm = twin_rms_mm(hullform::geometry::FootpointSolver(strip.surface));
    if (twin_mm < kExactTwinMm && ++exact_twins > kExactTwinStrips) continue;
    out.push_back(std::move(strip));
  }
  const std::string samples = HULLFORM_DATA_DIR "/samples/";
  for (const char* file :
       {"plate.yaml", "saddle.yaml", "pillow.yaml", "twisted.yaml", "series60-stern.yaml"}) {
    auto loaded = hullform::io::read_surface(samples + file);
    if (loaded) out.push_back({file, loaded->surface});
  }
  // Nearly symmetric: a bowl and a cylinder with 1-3 mm that breaks the half turn.
  out.push_back({"bowl+2mm", plate_with([](double x, double y) {
                   return 60 * x * x + 40 * y * y + 2 * x * x * x;
                 })});
  out.push_back({"cylinder+3mm", plate_with([](double x, double y) {
                   return 80 * x * x + 3 * x * x * x + 0 * y;
                 })});
  out.push_back({"saddle+1mm", plate_with([](double x, double y) {
                   return 50 * x * x - 30 * y * y + 1 * y * y * y;
                 })});
  // Exactly symmetric under a half turn about the normal: either basin is right.
  out.push_back({"bowl symmetric",
                 plate_with([](double x, double y) { return 60 * x * x + 40 * y * y; }), 1, true});
  return out;
}

struct Tally {
  int compares = 0, wrong = 0, wrong_flagged = 0, ambiguous = 0, failed = 0;
  int symmetric_compares = 0, symmetric_ambiguous = 0;  // on plates symmetric within the noise
  double time_ms = 0, worst_ms = 0;
  double smallest_clear_margin = 1e300;  // right and not ambiguous
  double largest_right_error_mm = 0;
  void add(const Tally& t) {
    compares += t.compares, wrong += t.wrong, wrong_flagged += t.wrong_flagged;
    ambiguous += t.ambiguous, failed += t.failed, time_ms += t.time_ms;
    symmetric_compares += t.symmetric_compares, symmetric_ambiguous += t.symmetric_ambiguous;
    worst_ms = std::max(worst_ms, t.worst_ms);
    smallest_clear_margin = std::min(smallest_clear_margin, t.smallest_clear_margin);
    largest_right_error_mm = std::max(largest_right_error_mm, t.largest_right_error_mm);
  }
};

void print_header() {
  std::printf("\n%-26s %8s %6s %8s %9s %13s %6s %8s %9s %10s %8s\n", "", "compares", "wrong",
              "wrong+a", "ambiguous", "of them symm.", "failed", "ms/each", "worst ms",
              "min margin", "max err");
}

void print_row(const char* label, const Tally& t) {
  char symmetric[32];
  std::snprintf(symmetric, sizeof symmetric, "%d/%d", t.symmetric_ambiguous, t.symmetric_compares);
  std::printf("%-26s %8d %6d %8d %9d %13s %6d %8.2f %9.1f %10.3f %8.2f\n", label, t.compares,
              t.wrong - t.wrong_flagged, t.wrong_flagged, t.ambiguous, symmetric, t.failed,
              t.compares > 0 ? t.time_ms / t.compares : 0.0, t.worst_ms,
              t.smallest_clear_margin > 1e299 ? 0.0 : t.smallest_clear_margin,
              t.largest_right_error_mm);
}

}  // namespace

int main(int argc, char** argv) {
  int placements = 4;
  std::uint64_t seed = 1;
  std::size_t points = 1433;
  bool verbose = false;
  std::string only;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--placements" && a + 1 < argc) {
      placements = std::atoi(argv[++a]);
    } else if (arg == "--seed" && a + 1 < argc) {
      seed = std::strtoull(argv[++a], nullptr, 10);
    } else if (arg == "--points" && a + 1 < argc) {
      points = std::strtoull(argv[++a], nullptr, 10);
    } else if (arg == "--only" && a + 1 < argc) {
      only = argv[++a];
    } else if (arg == "--verbose") {
      verbose = true;
    } else {
      std::fprintf(stderr,
                   "usage: pose_search [--placements N] [--seed K] [--points N] [--only NAME] "
                   "[--verbose]\n");
      return 2;
    }
  }
  const std::vector<Plate> all = plates();
  std::mt19937_64 rng(seed);
  Tally by_kind[3];    // nearly developable, doubly curved, (nearly) symmetric sample shapes
  Tally by_aspect[3];  // hull strips 1:1, 2-3:1, 4.3-6:1
  Tally by_outliers[3];
  const double shares[] = {0.0, 0.05, 0.10};
  std::printf(
      "pose_search: %zu plates x %d placements x 3 outlier shares, %zu points, "
      "sigma %.1f mm, seed %llu\n",
      all.size(), placements, points, kNoiseMm, static_cast<unsigned long long>(seed));
  std::uint64_t scan_seed = seed * 1000003;
  for (const Plate& plate : all) {
    if (!only.empty() && plate.name.find(only) == std::string::npos) continue;
    const hullform::geometry::FootpointSolver solver(plate.surface);
    const bool sample_shape = plate.name.find('#') == std::string::npos;
    const double gaussian = hullform::testing::max_abs_gaussian(plate.surface);
    const int kind = sample_shape ? 2 : (gaussian < kDevelopableBelow ? 0 : 1);
    const double twin_mm = twin_rms_mm(solver);
    const bool symmetric = twin_mm < kSymmetricWithinMm;
    Tally plate_tally;
    for (int p = 0; p < placements; ++p) {
      const Eigen::Isometry3d placement = hullform::testing::random_placement(rng, 10.0);
      for (int o = 0; o < 3; ++o) {
        const std::vector<Vec3> scan = hullform::testing::scan_with_outliers(
            plate.surface, placement, points, kNoiseMm, shares[o], ++scan_seed, rng);
        Tally t;
        t.compares = 1;
        t.symmetric_compares = symmetric ? 1 : 0;
        const auto start = Clock::now();
        const auto r = hullform::geometry::register_scan(solver, scan);
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
        t.time_ms = ms, t.worst_ms = ms;
        if (!r) {
          t.failed = 1;
          std::printf("  FAILED %s: %s\n", plate.name.c_str(), r.error().message.c_str());
        } else {
          double error = corner_error_mm(plate.surface, r->design_from_scan, placement);
          if (plate.symmetric) {
            error = std::min(error, corner_error_mm(plate.surface, r->design_from_scan,
                                                    placement * half_turn(plate.surface, 0)));
          }
          const bool wrong = error > kWrongBasinMm;
          t.ambiguous = r->ambiguous ? 1 : 0;
          t.symmetric_ambiguous = symmetric && r->ambiguous ? 1 : 0;
          t.wrong = wrong ? 1 : 0;
          t.wrong_flagged = wrong && r->ambiguous ? 1 : 0;
          if (!wrong) t.largest_right_error_mm = error;
          if (!wrong && !r->ambiguous && r->basin_margin)
            t.smallest_clear_margin = *r->basin_margin;
          if (verbose || (wrong && !r->ambiguous)) {
            std::printf(
                "  %s %s placement %d outliers %.0f%%: corner error %.1f mm, margin %.3f "
                "(%.1f standard errors)%s, rms %.2f mm, %.1f ms\n",
                wrong ? (r->ambiguous ? "wrong (ambiguous)" : "WRONG") : "right",
                plate.name.c_str(), p, 100 * shares[o], error, r->basin_margin.value_or(-1),
                r->basin_margin_standard_errors, r->ambiguous ? " ambiguous" : "", r->stats.rms_mm,
                ms);
          }
        }
        plate_tally.add(t);
        by_outliers[o].add(t);
      }
    }
    by_kind[kind].add(plate_tally);
    if (!sample_shape)
      by_aspect[plate.aspect < 1.5 ? 0 : (plate.aspect < 4 ? 1 : 2)].add(plate_tally);
    if (verbose) {
      std::printf("%s: max |K| %.2e /mm2, half-turned copy fits at %.3f mm RMS\n",
                  plate.name.c_str(), gaussian, twin_mm);
      print_header();
      print_row(plate.name.c_str(), plate_tally);
    }
  }
  print_header();
  print_row("hull strips, developable", by_kind[0]);
  print_row("hull strips, doubly curved", by_kind[1]);
  print_row("sample and symmetric", by_kind[2]);
  print_row("strips 1:1", by_aspect[0]);
  print_row("strips 2:1 to 3:1", by_aspect[1]);
  print_row("strips 4.3:1 to 6:1", by_aspect[2]);
  print_row("0 % outliers", by_outliers[0]);
  print_row("5 % outliers", by_outliers[1]);
  print_row("10 % outliers", by_outliers[2]);
  Tally total;
  for (const Tally& t : by_kind) total.add(t);
  print_row("all", total);
  std::printf(
      "(wrong: a corner > %.0f mm off, not reported ambiguous; wrong+a: wrong and reported "
      "ambiguous; of them symm.: ambiguous compares / compares of plates whose half-turned copy "
      "fits them within %.1f mm RMS, which no scan can place; min margin: smallest basin_margin "
      "of a right, unambiguous compare; max err: largest corner error of a right one, mm)\n",
      kWrongBasinMm, kSymmetricWithinMm);
  return total.wrong - total.wrong_flagged > 0 ? 1 : 0;
}
