// bench/pose_search: is the pose search ever sure of the wrong basin? Full compares (no hint)
// of plates cut from the public hull files in data/hulls/ (strips of aspect 1:1 to 6:1, nearly
// developable and doubly curved) and of the sample shapes in data/samples/ plus nearly and
// exactly symmetric plates, each at seeded random placements on the bed (any yaw, either side
// up, tilted up to 10 degrees), with 0, 5 and 10 % gross outliers (20-200 mm off the plate),
// 1433 points, sigma 0.5 mm. Against the known placement it counts wrong basins (a design
// corner more than 25 mm from where the placement puts it), how many of those the compare
// reported `ambiguous` (the daemon then asks the operator instead of heating), how many right
// ones it reported ambiguous, the smallest margin of a right unambiguous compare and the time
// per compare. Exits 1 if any compare put the plate in a wrong basin without calling it
// ambiguous.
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

#include "hullform/core/units.hpp"
#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/sampling.hpp"
#include "hullform/io/surface_file.hpp"

namespace {

using hullform::geometry::BSplineSurface;
using hullform::geometry::ParamDomain;
using hullform::geometry::Vec3;
using Clock = std::chrono::steady_clock;

constexpr double kWrongBasinMm = 25.0;
constexpr double kNoiseMm = 0.5;
// A plate is "nearly developable" when its largest |Gaussian curvature| is below this
// (1/mm^2; a cylinder of any radius has 0, the sample plate reaches 4e-7, the strip of a
// mid-body that went into the wrong basin 1.3e-8).
constexpr double kDevelopableBelow = 2e-8;

struct Plate {
  std::string name;
  BSplineSurface surface;
  bool symmetric = false;  // exactly symmetric under a half turn: either basin is right
};

double max_abs_gaussian(const BSplineSurface& s) {
  const ParamDomain d = s.domain();
  double worst = 0;
  for (int i = 0; i <= 12; ++i)
    for (int j = 0; j <= 12; ++j) {
      const double u = d.u_min + (d.u_max - d.u_min) * i / 12;
      const double v = d.v_min + (d.v_max - d.v_min) * j / 12;
      worst = std::max(worst, std::abs(s.curvatures(u, v).gaussian_per_mm2));
    }
  return worst;
}

// Strips cut from a hull surface as exact sub-patches (as `hullform extract` cuts them): at
// a few places on the surface, `width_mm` wide and aspect x width long along u or along v,
// the window sized from the surface's speed there. Windows that do not fit are skipped.
void cut_strips(const std::string& file_name, const BSplineSurface& hull, int surface_index,
                std::vector<Plate>& out) {
  const ParamDomain d = hull.domain();
  const double centres[][2] = {{0.35, 0.4}, {0.6, 0.6}};
  const double aspects[] = {1, 2.5, 4.3, 6};
  for (const auto& c : centres) {
    const double uc = d.u_min + c[0] * (d.u_max - d.u_min);
    const double vc = d.v_min + c[1] * (d.v_max - d.v_min);
    const auto der = hull.derivatives(uc, vc);
    for (double width_mm : {1000.0}) {
      for (double aspect : aspects) {
        for (int along_u = 0; along_u < 2; ++along_u) {
          if (aspect == 1 && along_u == 1) continue;
          const double lu = (along_u ? aspect : 1.0) * width_mm / der.du.norm();
          const double lv = (along_u ? 1.0 : aspect) * width_mm / der.dv.norm();
          const double u0 = uc - 0.5 * lu, u1 = uc + 0.5 * lu;
          const double v0 = vc - 0.5 * lv, v1 = vc + 0.5 * lv;
          if (u0 < d.u_min || u1 > d.u_max || v0 < d.v_min || v1 > d.v_max) continue;
          char name[160];
          std::snprintf(name, sizeof name, "%s#%d %.0fx%.0f", file_name.c_str(), surface_index,
                        aspect * width_mm, width_mm);
          out.push_back({name, hull.sub_patch(u0, u1, v0, v1)});
        }
      }
    }
  }
}

// A 949 x 799 mm bicubic plate with heights z(X, Y) at the Greville points (X, Y in [-1, 1]).
template <typename Height>
BSplineSurface plate_with(Height z) {
  const std::vector<double> k{0, 0, 0, 0, 1.0 / 3, 2.0 / 3, 1, 1, 1, 1};
  const double g[6] = {0, 1.0 / 9, 1.0 / 3, 2.0 / 3, 8.0 / 9, 1};
  std::vector<Vec3> pts;
  for (double gu : g)
    for (double gv : g) pts.emplace_back(949 * gu, 799 * gv, z(2 * gu - 1, 2 * gv - 1));
  return BSplineSurface(3, 3, k, k, 6, 6, pts);
}

std::vector<Plate> plates() {
  std::vector<Plate> out;
  const std::string hulls = HULLFORM_DATA_DIR "/hulls/";
  for (const char* file :
       {"ship_part4.igs", "wavebem_series_60.iges", "ship_5415.igs", "wavebem_wigley.iges"}) {
    const int count = std::max(1, hullform::io::count_surfaces(hulls + file).value_or(1));
    for (int k = 0; k < count; ++k) {
      auto loaded = hullform::io::read_surface(hulls + file, k);
      if (!loaded) {
        std::fprintf(stderr, "pose_search: %s\n", loaded.error().message.c_str());
        continue;
      }
      cut_strips(file, loaded->surface, k, out);
    }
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
                 plate_with([](double x, double y) { return 60 * x * x + 40 * y * y; }), true});
  return out;
}

// Anywhere on the bed: yaw 0-360 deg, tilt up to 10 deg about any axis, either side up.
Eigen::Isometry3d random_placement(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0, 1);
  const double yaw = hullform::deg_to_rad(360 * unit(rng));
  const double tilt = hullform::deg_to_rad(10 * unit(rng));
  const double tilt_axis = hullform::deg_to_rad(360 * unit(rng));
  const bool upside_down = unit(rng) < 0.5;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = (Eigen::AngleAxisd(tilt, Vec3(std::cos(tilt_axis), std::sin(tilt_axis), 0)) *
                Eigen::AngleAxisd(yaw, Vec3::UnitZ()) *
                Eigen::AngleAxisd(upside_down ? std::numbers::pi : 0.0, Vec3::UnitX()))
                   .toRotationMatrix();
  t.translation() = Vec3(12000 * unit(rng), 4000 * unit(rng), 300 * unit(rng));
  return t;
}

// The design corner farthest from where the true placement puts it.
double corner_error_mm(const BSplineSurface& s, const Eigen::Isometry3d& design_from_scan,
                       const Eigen::Isometry3d& scan_from_design) {
  const ParamDomain d = s.domain();
  double worst = 0;
  for (double u : {d.u_min, d.u_max})
    for (double v : {d.v_min, d.v_max}) {
      const Vec3 c = s.point(u, v);
      worst = std::max(worst, (design_from_scan * (scan_from_design * c) - c).norm());
    }
  return worst;
}

// The same against the half turn of the placement about the design's normal at the middle
// (the other basin of a symmetric plate).
double turned_corner_error_mm(const BSplineSurface& s, const Eigen::Isometry3d& design_from_scan,
                              const Eigen::Isometry3d& scan_from_design) {
  const ParamDomain d = s.domain();
  const double um = 0.5 * (d.u_min + d.u_max), vm = 0.5 * (d.v_min + d.v_max);
  const Vec3 centre = 0.25 * (s.point(d.u_min, d.v_min) + s.point(d.u_max, d.v_min) +
                              s.point(d.u_min, d.v_max) + s.point(d.u_max, d.v_max));
  Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
  turn.linear() = Eigen::AngleAxisd(std::numbers::pi, s.normal(um, vm)).toRotationMatrix();
  turn.translation() = centre - turn.linear() * centre;
  return corner_error_mm(s, design_from_scan, scan_from_design * turn);
}

std::vector<Vec3> scan_of(const BSplineSurface& s, const Eigen::Isometry3d& placement,
                          std::size_t count, double outlier_share, std::uint64_t seed) {
  hullform::geometry::SampleOptions o;
  o.count = count;
  o.noise_sigma_mm = kNoiseMm;
  o.seed = seed;
  std::vector<Vec3> out;
  std::mt19937_64 rng(seed * 7919 + 1);
  std::uniform_real_distribution<double> unit(0, 1);
  for (const auto& p : hullform::geometry::sample_surface(s, o, placement)) {
    out.push_back(p.point);
    if (unit(rng) >= outlier_share) continue;
    // Off the plate along its own normal there (a hull strip's normal may lie in any direction
    // of the design frame), either side.
    const Vec3 normal = placement.linear() * s.normal(p.u, p.v);
    out.back() += (unit(rng) < 0.5 ? -1 : 1) * (20 + 180 * unit(rng)) * normal;
  }
  return out;
}

struct Tally {
  int compares = 0, wrong = 0, wrong_flagged = 0, ambiguous = 0, failed = 0;
  double time_ms = 0, worst_ms = 0;
  double smallest_clear_margin = 1e300;  // right and not ambiguous
  double largest_right_error_mm = 0;
  void add(const Tally& t) {
    compares += t.compares, wrong += t.wrong, wrong_flagged += t.wrong_flagged;
    ambiguous += t.ambiguous, failed += t.failed, time_ms += t.time_ms;
    worst_ms = std::max(worst_ms, t.worst_ms);
    smallest_clear_margin = std::min(smallest_clear_margin, t.smallest_clear_margin);
    largest_right_error_mm = std::max(largest_right_error_mm, t.largest_right_error_mm);
  }
};

void print_row(const char* label, const Tally& t) {
  std::printf("%-26s %8d %6d %8d %9d %6d %9.2f %9.1f %10.3f %9.2f\n", label, t.compares,
              t.wrong - t.wrong_flagged, t.wrong_flagged, t.ambiguous, t.failed,
              t.compares > 0 ? t.time_ms / t.compares : 0.0, t.worst_ms,
              t.smallest_clear_margin > 1e299 ? 0.0 : t.smallest_clear_margin,
              t.largest_right_error_mm);
}

}  // namespace

int main(int argc, char** argv) {
  int placements = 14;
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
  Tally by_kind[3];  // nearly developable, doubly curved, (nearly) symmetric sample shapes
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
    const int kind =
        sample_shape ? 2 : (max_abs_gaussian(plate.surface) < kDevelopableBelow ? 0 : 1);
    Tally plate_tally;
    for (int p = 0; p < placements; ++p) {
      const Eigen::Isometry3d placement = random_placement(rng);
      for (int o = 0; o < 3; ++o) {
        const std::vector<Vec3> scan =
            scan_of(plate.surface, placement, points, shares[o], ++scan_seed);
        Tally t;
        t.compares = 1;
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
            error = std::min(error,
                             turned_corner_error_mm(plate.surface, r->design_from_scan, placement));
          }
          const bool wrong = error > kWrongBasinMm;
          t.ambiguous = r->ambiguous ? 1 : 0;
          t.wrong = wrong ? 1 : 0;
          t.wrong_flagged = wrong && r->ambiguous ? 1 : 0;
          if (!wrong) t.largest_right_error_mm = error;
          if (!wrong && !r->ambiguous && r->basin_margin)
            t.smallest_clear_margin = *r->basin_margin;
          if (verbose || (wrong && !r->ambiguous)) {
            std::printf(
                "  %s %s placement %d outliers %.0f%%: corner error %.1f mm, margin %.3f%s, "
                "rms %.2f mm, %.1f ms\n",
                wrong ? (r->ambiguous ? "wrong (ambiguous)" : "WRONG") : "right",
                plate.name.c_str(), p, 100 * shares[o], error, r->basin_margin.value_or(-1),
                r->ambiguous ? " ambiguous" : "", r->stats.rms_mm, ms);
          }
        }
        plate_tally.add(t);
        by_outliers[o].add(t);
      }
    }
    by_kind[kind].add(plate_tally);
    if (verbose) print_row(plate.name.c_str(), plate_tally);
  }
  std::printf("\n%-26s %8s %6s %8s %9s %6s %9s %9s %10s %9s\n", "", "compares", "wrong", "wrong+a",
              "ambiguous", "failed", "ms/each", "worst ms", "min margin", "max err");
  print_row("hull strips, developable", by_kind[0]);
  print_row("hull strips, doubly curved", by_kind[1]);
  print_row("sample and symmetric", by_kind[2]);
  print_row("0 % outliers", by_outliers[0]);
  print_row("5 % outliers", by_outliers[1]);
  print_row("10 % outliers", by_outliers[2]);
  Tally total;
  for (const Tally& t : by_kind) total.add(t);
  print_row("all", total);
  std::printf(
      "(wrong: a corner > %.0f mm off, not reported ambiguous; wrong+a: wrong and reported "
      "ambiguous; min margin: smallest basin_margin of a right, unambiguous compare; max "
      "err: largest corner error of a right one, mm)\n",
      kWrongBasinMm);
  return total.wrong - total.wrong_flagged > 0 ? 1 : 0;
}
