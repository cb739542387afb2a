// bench/forming: how fast the offline loop forms plates a user would bring, not only the
// shipped scenarios. A seeded family of plates — bowls (K > 0) and saddles (K < 0) 20-130 mm
// deep (the design's height range over its developed plate), aspect 1:1 to 4.5:1, 16-30 mm
// thick, and nearly developable strips cut from the hull files in data/hulls/ — each formed
// from its developed plate by `hullform-sim form`'s loop (the cycle library's step with the
// plate plant), the plant's constants 10-30 % off the planner's in either direction and
// scattered 7 % per pass, scanner sigma 0.5 mm every 20 mm.
//
// Per plate: the heating jobs and scans until some placement puts it within 10 mm max / 3 mm
// RMS, the machine time (scans at the gantry's 225 mm/s, heating at the planned speeds, 2 min
// per turn-over), and the planner's final C_theta and C_T against the plant's. At the end: the
// share within tolerance after 5 heating jobs (all plates, and those up to 100 mm deep), the
// median machine time against the paper's 5 x 70 min, and the wall time.
//
//   build/bench/forming [--plates N] [--budget JOBS] [--seed K] [--only NAME] [--mesh-mm E]
//                       [--verbose] [--list]
//
// --plates takes the first N of the family (interleaved bowl, saddle, strip, so a short run
// is still mixed; default 12, the full family is 42); --budget caps the heating jobs per plate
// (default 6); --only runs the plates whose name contains NAME; --verbose prints every scan.

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "../tools/hullform-sim/form_loop.hpp"
#include "hullform/cycle/plate.hpp"
#include "hullform/io/surface_file.hpp"

namespace {

using hullform::geometry::BSplineSurface;
using hullform::geometry::ParamDomain;
using hullform::geometry::Vec3;
using Clock = std::chrono::steady_clock;

constexpr double kPaperMachineMin = 5 * 70.0;  // Park et al.: 10 min scan + 60 min heating, x5
constexpr int kJobsTarget = 5;
constexpr double kDeepLimitMm = 100.0;  // the target covers plates up to this depth

struct Plate {
  std::string name;
  std::string kind;  // bowl, saddle, strip
  std::optional<BSplineSurface> surface;
  double length_mm = 0, width_mm = 0, depth_mm = 0, thickness_mm = 0;
  double angle_gain = 1, shrink_gain = 1;
  double yaw_deg = 0;
};

// Height range of a surface over its least-squares plane (a 13 x 13 sample): the depth the
// forming must make from the flat plate.
double depth_over_plane(const BSplineSurface& s) {
  const ParamDomain d = s.domain();
  std::vector<Vec3> pts;
  for (int i = 0; i <= 12; ++i)
    for (int j = 0; j <= 12; ++j)
      pts.push_back(
          s.point(d.u_min + (d.u_max - d.u_min) * i / 12, d.v_min + (d.v_max - d.v_min) * j / 12));
  Vec3 mean = Vec3::Zero();
  for (const Vec3& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const Vec3& p : pts) cov += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  const Vec3 n = eig.eigenvectors().col(0);
  double lo = 1e300, hi = -1e300;
  for (const Vec3& p : pts) {
    lo = std::min(lo, n.dot(p - mean));
    hi = std::max(hi, n.dot(p - mean));
  }
  return hi - lo;
}

// A length x width bicubic plate with heights z(X, Y) at its Greville points (X, Y in
// [-1, 1]); more control points along the length for long plates.
template <typename Height>
BSplineSurface plate_with(double length_mm, double width_mm, Height z) {
  const int nu = length_mm > 2.5 * width_mm ? 9 : 6;
  auto knots = [](int n) {
    std::vector<double> k(4, 0.0);
    for (int i = 1; i < n - 3; ++i) k.push_back(static_cast<double>(i) / (n - 3));
    k.insert(k.end(), 4, 1.0);
    return k;
  };
  auto greville = [](const std::vector<double>& k, int i) {
    return (k[i + 1] + k[i + 2] + k[i + 3]) / 3;
  };
  const std::vector<double> ku = knots(nu), kv = knots(6);
  std::vector<Vec3> pts;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < 6; ++j) {
      const double gu = greville(ku, i), gv = greville(kv, j);
      pts.emplace_back(length_mm * gu, width_mm * gv, z(2 * gu - 1, 2 * gv - 1));
    }
  return BSplineSurface(3, 3, ku, kv, nu, 6, pts);
}

double uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// 10-30 % off the planner's constant, either way.
double off_gain(std::mt19937_64& rng) {
  const double off = uniform(rng, 0.10, 0.30);
  return uniform(rng, 0, 1) < 0.5 ? 1 - off : 1 + off;
}

void draw_common(Plate& p, std::mt19937_64& rng) {
  p.thickness_mm = std::round(uniform(rng, 16, 30));
  p.angle_gain = off_gain(rng);
  p.shrink_gain = off_gain(rng);
  p.yaw_deg = uniform(rng, 0, 360);
}

// A bowl or saddle: z = a X^2 + b Y^2 with a small cubic that breaks the half-turn symmetry
// (a symmetric plate registers ambiguously and is not heated).
Plate synthetic(bool saddle, int index, std::uint64_t seed) {
  std::mt19937_64 rng(seed * 1000003 + static_cast<std::uint64_t>(2 * index + (saddle ? 1 : 0)));
  Plate p;
  p.kind = saddle ? "saddle" : "bowl";
  // More short plates than long ones (the long ones cost the most wall time).
  const double aspect = 1.0 + 3.5 * std::pow(uniform(rng, 0, 1), 2);
  p.width_mm = std::min(uniform(rng, 800, 1300), 4500 / aspect);
  p.length_mm = aspect * p.width_mm;
  const double depth = uniform(rng, 20, 130);
  const double ratio = uniform(rng, 0.3, 1.0);  // the weaker direction's share
  // Split the depth between the two directions in proportion to curvature x span^2.
  const double a = depth / (1 + ratio), b = ratio * depth / (1 + ratio);
  const double sb = saddle ? -1.0 : 1.0;
  const double twist = 0.03 * depth;
  p.surface = plate_with(p.length_mm, p.width_mm, [&](double x, double y) {
    return a * x * x + sb * b * y * y + twist * x * x * x;
  });
  p.depth_mm = depth_over_plane(*p.surface);
  draw_common(p, rng);
  char name[96];
  std::snprintf(name, sizeof name, "%s-%02d", p.kind.c_str(), index);
  p.name = name;
  return p;
}

struct Hull {
  std::string file;
  int index = 0;
  BSplineSurface surface;
};

std::vector<Hull> load_hulls() {
  std::vector<Hull> out;
  const std::string dir = HULLFORM_DATA_DIR "/hulls/";
  for (const char* file : {"ship_part4.igs", "wavebem_series_60.iges", "ship_5415.igs"}) {
    const int count = std::max(1, hullform::io::count_surfaces(dir + file).value_or(1));
    for (int k = 0; k < count; ++k) {
      auto loaded = hullform::io::read_surface(dir + file, k);
      if (!loaded) {
        std::fprintf(stderr, "forming: %s\n", loaded.error().message.c_str());
        continue;
      }
      out.push_back({file, k, loaded->surface});
    }
  }
  return out;
}

// A strip of a hull surface (an exact sub-patch, as `hullform extract` cuts it), about 1 m
// wide and aspect x that long, at a seeded place; redrawn until its depth lies in 20-130 mm.
std::optional<Plate> strip(const std::vector<Hull>& hulls, int index, std::uint64_t seed) {
  std::mt19937_64 rng(seed * 2000003 + static_cast<std::uint64_t>(index));
  for (int attempt = 0; attempt < 400; ++attempt) {
    const Hull& hull = hulls[std::uniform_int_distribution<std::size_t>(0, hulls.size() - 1)(rng)];
    const ParamDomain d = hull.surface.domain();
    const double uc = d.u_min + uniform(rng, 0.1, 0.9) * (d.u_max - d.u_min);
    const double vc = d.v_min + uniform(rng, 0.1, 0.9) * (d.v_max - d.v_min);
    const auto der = hull.surface.derivatives(uc, vc);
    if (der.du.norm() < 1e-9 || der.dv.norm() < 1e-9) continue;
    const double aspect = 1.0 + 3.5 * std::pow(uniform(rng, 0, 1), 2);
    const double width_mm = uniform(rng, 900, 1200);
    const bool along_u = uniform(rng, 0, 1) < 0.5;
    const double lu = (along_u ? aspect : 1.0) * width_mm / der.du.norm();
    const double lv = (along_u ? 1.0 : aspect) * width_mm / der.dv.norm();
    const double u0 = uc - 0.5 * lu, u1 = uc + 0.5 * lu;
    const double v0 = vc - 0.5 * lv, v1 = vc + 0.5 * lv;
    if (u0 < d.u_min || u1 > d.u_max || v0 < d.v_min || v1 > d.v_max) continue;
    Plate p;
    p.kind = "strip";
    p.surface = hull.surface.sub_patch(u0, u1, v0, v1);
    p.depth_mm = depth_over_plane(*p.surface);
    if (p.depth_mm < 20 || p.depth_mm > 130) continue;
    p.length_mm = aspect * width_mm;
    p.width_mm = width_mm;
    draw_common(p, rng);
    char name[160];
    std::snprintf(name, sizeof name, "strip-%02d %s#%d", index, hull.file.c_str(), hull.index);
    p.name = name;
    return p;
  }
  return std::nullopt;
}

// Interleaved bowl, saddle, strip: the first N are a mixed family.
std::vector<Plate> family(int count, std::uint64_t seed) {
  const std::vector<Hull> hulls = load_hulls();
  std::vector<Plate> out;
  for (int k = 0; static_cast<int>(out.size()) < count && k < 10 * count; ++k) {
    const int which = k % 3, index = k / 3;
    if (which == 2) {
      if (hulls.empty()) continue;
      if (auto p = strip(hulls, index, seed)) out.push_back(std::move(*p));
    } else {
      out.push_back(synthetic(which == 1, index, seed));
    }
  }
  return out;
}

struct Outcome {
  bool ran = false;
  std::string error;
  double start_max = 0, start_rms = 0, end_max = 0, end_rms = 0;
  int jobs_to_tolerance = -1;  // -1: not within in the budget
  int scans = 0, jobs = 0, bare_turn_overs = 0;
  double scan_min = 0, heat_min = 0, turn_min = 0;
  double c_theta = 0, c_t = 0, plant_c_theta = 0, plant_c_t = 0;
  double worst_compute_s = 0;
  [[nodiscard]] double machine_min() const { return scan_min + heat_min + turn_min; }
};

Outcome form(const Plate& plate, int budget, double mesh_mm, bool verbose) {
  hullform::sim::Scenario s;
  s.name = plate.name;
  s.design_file = plate.name;
  s.thickness_mm = plate.thickness_mm;
  s.angle_gain = plate.angle_gain;
  s.shrink_gain = plate.shrink_gain;
  s.scatter = 0.07;
  s.mesh_edge_mm = mesh_mm;
  s.noise_mm = 0.5;
  s.spacing_mm = 20;
  s.placement_yaw_deg = plate.yaw_deg;
  s.max_iterations = budget;
  s.seed = std::hash<std::string>{}(plate.name) % 100000 + 1;
  // Jobs reach the plant through the head's register map, as a scenario file's default.
  s.head_map = std::filesystem::path(HULLFORM_REGISTERS_DIR) / "head.yaml";
  hullform::sim::LoopOptions options;
  if (verbose) {
    options.on_row = [](const hullform::sim::IterationRow& r) {
      std::printf(
          "    scan %d: %7.2f / %5.2f mm (largest %.0f mm from the edge, %.0f %% of the points "
          "over within 100 mm of it), %2d passes, %5.1f min heat%s, C_theta %.3f C_T %.3f, "
          "%.2f s  %s\n",
          r.iteration, r.max_mm, r.rms_mm, r.max_from_edge_mm, 100 * r.over_tolerance_near_edge,
          r.passes, r.heating_min, r.turn_over ? ", turn" : "", r.model_angle_coefficient,
          r.model_shrink_coefficient, r.compute_s, r.note.c_str());
      std::fflush(stdout);
    };
  }
  Outcome o;
  auto result = hullform::sim::run_form_loop(s, *plate.surface, options);
  if (!result) {
    o.error = result.error().message;
    return o;
  }
  o.ran = true;
  const auto& rows = result->rows;
  o.start_max = rows.front().max_mm;
  o.start_rms = rows.front().rms_mm;
  const auto& last = rows.back();
  o.end_max = last.within_tolerance ? last.accepted_max_mm : last.max_mm;
  o.end_rms = last.within_tolerance ? last.accepted_rms_mm : last.rms_mm;
  if (result->within_tolerance) o.jobs_to_tolerance = last.iteration;
  o.scans = static_cast<int>(rows.size());
  for (const auto& r : rows) {
    o.scan_min += r.scan_min;
    o.heat_min += r.heating_min;
    if (r.turn_over) o.turn_min += 2.0;
    if (r.passes > 0 || r.turn_over) ++o.jobs;
    if (r.passes == 0 && r.turn_over) ++o.bare_turn_overs;
    o.worst_compute_s = std::max(o.worst_compute_s, r.compute_s);
  }
  o.c_theta = last.model_angle_coefficient;
  o.c_t = last.model_shrink_coefficient;
  o.plant_c_theta = result->plant_angle_coefficient;
  o.plant_c_t = result->plant_shrink_coefficient;
  return o;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  int count = 12, budget = 6;
  std::uint64_t seed = 1;
  double mesh_mm = 25;
  std::string only;
  bool verbose = false, list = false;
  for (int i = 1; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (!std::strcmp(argv[i], "--plates") && has_value) {
      count = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--budget") && has_value) {
      budget = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--seed") && has_value) {
      seed = std::strtoull(argv[++i], nullptr, 10);
    } else if (!std::strcmp(argv[i], "--mesh-mm") && has_value) {
      mesh_mm = std::atof(argv[++i]);
    } else if (!std::strcmp(argv[i], "--only") && has_value) {
      only = argv[++i];
    } else if (!std::strcmp(argv[i], "--verbose")) {
      verbose = true;
    } else if (!std::strcmp(argv[i], "--list")) {
      list = true;
    } else {
      std::fprintf(stderr,
                   "usage: forming [--plates N] [--budget JOBS] [--seed K] [--only NAME] "
                   "[--mesh-mm E] [--verbose] [--list]\n");
      return 2;
    }
  }
  if (count < 1 || budget < 1 || mesh_mm < 5) {
    std::fprintf(stderr, "forming: --plates and --budget must be >= 1, --mesh-mm >= 5\n");
    return 2;
  }
  const auto started = Clock::now();
  const std::vector<Plate> plates = family(count, seed);
  if (list) {
    for (const Plate& p : plates) {
      // The membrane strain the forming must make: the development's (of the mid-surface).
      hullform::cycle::PlateOptions plate_options;
      plate_options.thickness_mm = p.thickness_mm;
      auto prepared = hullform::cycle::prepare_plate(*p.surface, plate_options);
      const double strain = prepared ? prepared->development().max_strain : -1.0;
      std::printf(
          "%-32s %6s %4.1f x %3.1f m, %2.0f mm, %5.1f mm deep, development strain "
          "%.2e, plant angle x%.2f, shrink x%.2f\n",
          p.name.c_str(), p.kind.c_str(), p.length_mm / 1000, p.width_mm / 1000, p.thickness_mm,
          p.depth_mm, strain, p.angle_gain, p.shrink_gain);
    }
    return 0;
  }
  std::printf(
      "# bench/forming: %zu plates (seed %llu), budget %d heating jobs, tolerance 10 mm "
      "max / 3 mm RMS; plant 10-30 %% off, scatter 7 %%, scanner 0.5 mm every 20 mm, "
      "plant mesh %.0f mm\n",
      plates.size(), static_cast<unsigned long long>(seed), budget, mesh_mm);
  std::printf(
      "%-32s %6s %5s %3s %6s %5s %5s  %13s %13s %4s %5s %4s %7s  %5s %5s %5s  %5s/%5s "
      "%5s/%5s %6s\n",
      "plate", "kind", "LxW_m", "h", "depth", "a_g", "s_g", "start_mm", "end_mm", "jobs", "scans",
      "bare", "mach_min", "scan", "heat", "turn", "Cth", "plant", "CT", "plant", "max_s");
  std::vector<double> machine;
  int ran = 0, within5 = 0, shallow = 0, shallow_within5 = 0;
  for (const Plate& plate : plates) {
    if (!only.empty() && plate.name.find(only) == std::string::npos) continue;
    const Outcome o = form(plate, budget, mesh_mm, verbose);
    char size[32];
    std::snprintf(size, sizeof size, "%.1fx%.1f", plate.length_mm / 1000, plate.width_mm / 1000);
    // A run that fails (a plant that does not settle, a plan the machine cannot run) counts
    // as a plate not formed.
    ++ran;
    if (plate.depth_mm <= kDeepLimitMm) ++shallow;
    if (!o.ran) {
      std::printf("%-32s %6s %5s %3.0f %6.1f %5.2f %5.2f  error: %s\n", plate.name.c_str(),
                  plate.kind.c_str(), size, plate.thickness_mm, plate.depth_mm, plate.angle_gain,
                  plate.shrink_gain, o.error.c_str());
      continue;
    }
    const bool in5 = o.jobs_to_tolerance >= 0 && o.jobs_to_tolerance <= kJobsTarget;
    within5 += in5;
    if (plate.depth_mm <= kDeepLimitMm) shallow_within5 += in5;
    machine.push_back(o.machine_min());
    char jobs[16];
    if (o.jobs_to_tolerance >= 0)
      std::snprintf(jobs, sizeof jobs, "%d", o.jobs_to_tolerance);
    else
      std::snprintf(jobs, sizeof jobs, ">%d", budget);
    std::printf(
        "%-32s %6s %5s %3.0f %6.1f %5.2f %5.2f  %6.1f/%5.1f %6.1f/%5.1f %4s %5d %4d %7.0f  "
        "%5.0f %5.0f %5.0f  %5.3f/%5.3f %5.3f/%5.3f %6.2f\n",
        plate.name.c_str(), plate.kind.c_str(), size, plate.thickness_mm, plate.depth_mm,
        plate.angle_gain, plate.shrink_gain, o.start_max, o.start_rms, o.end_max, o.end_rms, jobs,
        o.scans, o.bare_turn_overs, o.machine_min(), o.scan_min, o.heat_min, o.turn_min, o.c_theta,
        o.plant_c_theta, o.c_t, o.plant_c_t, o.worst_compute_s);
    std::fflush(stdout);
  }
  const double wall_s = std::chrono::duration<double>(Clock::now() - started).count();
  std::printf(
      "# within tolerance after %d heating jobs: %d of %d plates (%.0f %%); up to %.0f mm "
      "deep: %d of %d\n",
      kJobsTarget, within5, ran, ran ? 100.0 * within5 / ran : 0.0, kDeepLimitMm, shallow_within5,
      shallow);
  std::printf(
      "# median machine time %.0f min (scans + heating + turn-overs, to tolerance or the "
      "budget) against the paper's 5 x 70 = %.0f min (target below %.0f)\n",
      median(machine), kPaperMachineMin, kPaperMachineMin / 2);
  std::printf("# wall time %.0f s\n", wall_s);
  return 0;
}
