// bench/registration: the full compare (pose search from an unknown placement, refinement,
// statistics, pose uncertainty) of the sample plate at 1433 and 1,000,000 points, timed, with
// the error against the true placement; and, on the same scans, the peers a user would reach
// for: PCL's point-to-plane ICP (TransformationEstimationPointToPlaneLLS) and Open3D's
// registration_icp (TransformationEstimationPointToPlane). The peers register to a dense
// sampling of the design (250,000 points with analytic normals) and cannot search for the pose,
// so they start from the true pose perturbed by 10 degrees and 110 mm; hullform gets no hint.
// A peer that is not installed is reported as missing (scripts/bench installs both).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/sampling.hpp"
#include "hullform/io/surface_file.hpp"
#include "peers/peer_icp.hpp"

namespace {

using hullform::bench::PeerIcpRun;
using hullform::bench::PeerIcpSettings;
using hullform::bench::PeerTarget;
using hullform::geometry::BSplineSurface;
using hullform::geometry::Vec3;
using Clock = std::chrono::steady_clock;

constexpr double kRad = std::numbers::pi / 180.0;
constexpr std::size_t kTargetCount = 250'000;
constexpr double kPerturbationDeg = 10.0;
constexpr double kPerturbationMm = 110.0;
constexpr std::uint64_t kPerturbationSeed = 3;

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// A placement somewhere on the 12 x 4 m bed, turned over, yawed and tilted.
Eigen::Isometry3d bed_placement() {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = (Eigen::AngleAxisd(7 * kRad, Vec3(0.6, 0.8, 0)) *
                Eigen::AngleAxisd(-128 * kRad, Vec3::UnitZ()) *
                Eigen::AngleAxisd(std::numbers::pi, Vec3::UnitX()))
                   .toRotationMatrix();
  t.translation() = Vec3(6200, 1800, 350);
  return t;
}

double corner_error_mm(const BSplineSurface& s, const Eigen::Isometry3d& design_from_scan,
                       const Eigen::Isometry3d& scan_from_design) {
  const auto d = s.domain();
  double worst = 0;
  for (double u : {d.u_min, d.u_max})
    for (double v : {d.v_min, d.v_max}) {
      const Vec3 c = s.point(u, v);
      worst = std::max(worst, (design_from_scan * (scan_from_design * c) - c).norm());
    }
  return worst;
}

double rotation_error_deg(const Eigen::Isometry3d& design_from_scan,
                          const Eigen::Isometry3d& scan_from_design) {
  return Eigen::AngleAxisd((design_from_scan * scan_from_design).linear()).angle() / kRad;
}

// The design sampled densely with its analytic normals: what the peers register to.
struct DesignSampling {
  std::vector<Vec3> points;
  std::vector<Vec3> normals;
  Vec3 centroid = Vec3::Zero();
};

DesignSampling sample_design(const BSplineSurface& plate) {
  hullform::geometry::SampleOptions options;
  options.count = kTargetCount;
  options.seed = 1907;  // not the scan's seed: the target does not share the scan's points
  DesignSampling design;
  for (const auto& s : hullform::geometry::sample_surface(plate, options)) {
    design.points.push_back(s.point);
    design.normals.push_back(plate.normal(s.u, s.v));
    design.centroid += s.point;
  }
  design.centroid /= static_cast<double>(design.points.size());
  return design;
}

// A unit vector uniform on the sphere, from the engine's raw output (portable, unlike the
// standard distributions).
Vec3 random_direction(std::mt19937_64& rng) {
  const auto unit = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  const double z = 2.0 * unit() - 1.0;
  const double phi = 2.0 * std::numbers::pi * unit();
  const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
  return {r * std::cos(phi), r * std::sin(phi), z};
}

// The peers' pre-alignment: the true design_from_scan, then turned by 10 degrees about a random
// axis through the design's centroid (so the turn does not also shift the plate) and shifted by
// 110 mm in a random direction. Seeded: the same start for every size and both peers.
Eigen::Isometry3d perturbed(const Eigen::Isometry3d& design_from_scan, const Vec3& centroid) {
  std::mt19937_64 rng(kPerturbationSeed);
  const Vec3 axis = random_direction(rng);
  const Vec3 shift = kPerturbationMm * random_direction(rng);
  const Eigen::Isometry3d error = Eigen::Translation3d(shift + centroid) *
                                  Eigen::AngleAxisd(kPerturbationDeg * kRad, axis) *
                                  Eigen::Translation3d(-centroid);
  return error * design_from_scan;
}

// What a reasonable user sets on both peers, and why:
// - correspondence distance 250 mm: the pre-alignment is off by up to 10 degrees and 110 mm, so
//   a scan point can start 110 + 620 * 2 sin 5° ≈ 220 mm (half-diagonal 620 mm) from where it
//   belongs; a tighter gate would drop the points that carry the correction. The scans have no
//   outliers and the target covers the whole design, so a wide gate costs no accuracy.
// - at most 100 iterations, stopping when a step no longer changes anything that matters at the
//   scanner's 0.5 mm: PCL when a step moves by ≤ 1 µm (translation² ≤ 1e-6 mm²; the step turns
//   about the design origin, a plate corner, so this also bounds its rotation; PCL's rotation
//   cosine test, set to 1 - 1e-10, is below float resolution and passes once the turn is under
//   ~0.015°) or the correspondences' MSE changes by < 1e-6 of itself; Open3D at its defaults
//   (fitness and inlier RMSE each changing by < 1e-6, in mm for the RMSE).
// What to expect: both peers minimise distances to the target's tangent planes, which do not
// end at the plate's edges, so a scan point may hang beyond an edge at no cost. At 1433 points
// their optimum (both agree to 0.001 mm) has a corner error of ~2.7 mm, with a few points up to
// ~1.5 mm beyond an edge and a sum of squared distances to the real surface above the true
// pose's; the least-squares fit to the exact surface, whose footpoints stop at the boundary, is
// ~0.6 mm off. With 1M points the edge points are a small share.
PeerIcpSettings peer_settings() { return PeerIcpSettings{}; }

struct Row {
  const char* method;
  std::size_t points;
  double ms;
  double tree_ms;  // < 0: not applicable
  bool tree_in_ms;
  double target_ms;  // < 0: no target
  int iterations;
  bool converged;
  double corner_mm;
  double rotation_deg;
  double sigma_mm;  // < 0: the method does not say
  double sigma_deg;
};

void print_header() {
  std::printf("%-26s %9s %10s %10s %9s %5s %5s %11s %11s %9s %9s\n", "method", "points", "ms",
              "tree ms", "target ms", "iter", "stop", "corner mm", "rot err deg", "sigma mm",
              "sigma deg");
}

std::string optional_number(double value, const char* format, const char* suffix = "") {
  if (value < 0) return "-";
  char text[32];
  std::snprintf(text, sizeof text, format, value);
  return std::string(text) + suffix;
}

void print_row(const Row& row) {
  std::printf("%-26s %9zu %10.1f %10s %9s %5d %5s %11.4f %11.5f %9s %9s\n", row.method, row.points,
              row.ms, optional_number(row.tree_ms, "%.1f", row.tree_in_ms ? "*" : "").c_str(),
              optional_number(row.target_ms, "%.0f").c_str(), row.iterations,
              row.converged ? "conv" : "cap", row.corner_mm, row.rotation_deg,
              optional_number(row.sigma_mm, "%.4f").c_str(),
              optional_number(row.sigma_deg, "%.5f").c_str());
}

void run_hullform(const BSplineSurface& plate, std::span<const Vec3> scan,
                  const Eigen::Isometry3d& placement, double target_ms) {
  const auto start = Clock::now();
  const hullform::geometry::FootpointSolver solver(plate);
  const auto result = hullform::geometry::register_scan(solver, scan);
  const double ms = ms_since(start);
  if (!result) {
    std::printf("hullform, %zu points: FAILED: %s\n", scan.size(), result.error().message.c_str());
    return;
  }
  print_row({"hullform (no hint)", scan.size(), ms, -1, false, target_ms, result->iterations,
             result->converged, corner_error_mm(plate, result->design_from_scan, placement),
             rotation_error_deg(result->design_from_scan, placement), result->pose_sigma_mm,
             result->pose_sigma_deg});
}

void report_peer(const char* method, const BSplineSurface& plate, std::size_t points,
                 const Eigen::Isometry3d& placement, const PeerIcpRun& run,
                 std::vector<std::string>& notes) {
  if (!run.available || !run.ok) {
    std::printf("%-26s %9zu   %s\n", method, points, run.note.c_str());
    return;
  }
  print_row({method, points, run.icp_ms, run.target_build_ms, run.target_build_in_icp, -1,
             run.iterations, run.converged, corner_error_mm(plate, run.design_from_scan, placement),
             rotation_error_deg(run.design_from_scan, placement), -1, -1});
  if (!run.note.empty()) notes.push_back(std::string(method) + ", " + std::to_string(points) +
                                         " points: " + run.note);
}

void run_size(const BSplineSurface& plate, const DesignSampling& design, std::size_t count,
              double target_ms, std::vector<std::string>& notes) {
  hullform::geometry::SampleOptions sample;
  sample.count = count;
  sample.noise_sigma_mm = 0.5;
  sample.seed = 2007;
  const Eigen::Isometry3d placement = bed_placement();
  std::vector<Vec3> scan;
  for (const auto& s : hullform::geometry::sample_surface(plate, sample, placement)) {
    scan.push_back(s.point);
  }
  run_hullform(plate, scan, placement, target_ms);

  const Eigen::Isometry3d guess = perturbed(placement.inverse(), design.centroid);
  const PeerTarget target{design.points, design.normals};
  const PeerIcpSettings settings = peer_settings();
#ifdef HULLFORM_HAVE_PCL
  report_peer("PCL point-to-plane LLS", plate, count, placement,
              hullform::bench::pcl_point_to_plane_icp(scan, target, guess, settings), notes);
#else
  std::printf("%-26s %9zu   PCL missing: this build has no PCL (scripts/bench installs "
              "libpcl-dev and builds with it)\n", "PCL point-to-plane LLS", count);
#endif
  report_peer("Open3D point-to-plane", plate, count, placement,
              hullform::bench::open3d_point_to_plane_icp(scan, target, guess, settings), notes);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string file = argc > 1 ? argv[1] : std::string(HULLFORM_DATA_DIR) + "/samples/plate.yaml";
  auto plate = hullform::io::read_surface(file);
  if (!plate) {
    std::fprintf(stderr, "bench/registration: %s\n", plate.error().message.c_str());
    return 1;
  }
  const BSplineSurface& design = plate->surface;
  const auto sampling_start = Clock::now();
  const DesignSampling sampling = sample_design(design);
  const double sampling_ms = ms_since(sampling_start);
  const Eigen::Isometry3d placement = bed_placement();
  const Eigen::Isometry3d guess = perturbed(placement.inverse(), sampling.centroid);
  const PeerIcpSettings settings = peer_settings();

  std::printf("bench/registration: full compare of %s, sigma 0.5 mm, plate turned over on the bed\n",
              file.c_str());
  std::printf("peers: target = %zu design points with analytic normals (sampled in %.0f ms, not "
              "timed below); start = true pose turned %.0f deg and shifted %.0f mm (corner error "
              "%.1f mm, rotation %.1f deg); correspondence distance %.0f mm, at most %d "
              "iterations\n",
              sampling.points.size(), sampling_ms, kPerturbationDeg, kPerturbationMm,
              corner_error_mm(design, guess, placement), rotation_error_deg(guess, placement),
              settings.max_correspondence_mm, settings.max_iterations);
  print_header();
  std::vector<std::string> notes;
  run_size(design, sampling, 1433, 10.0, notes);
  run_size(design, sampling, 1000000, 1000.0, notes);
  std::printf("ms: hullform's whole compare (pose search, refinement, statistics, uncertainty); "
              "the peers' ICP call alone. tree ms: the peer's target KD-tree build, outside its ms "
              "(PCL, built once and handed over) or, marked *, inside it (Open3D builds its own "
              "in registration_icp; timed here by a separate build). stop: conv = the method's "
              "convergence test, cap = iteration limit.\n");
  for (const auto& note : notes) std::printf("  %s\n", note.c_str());
  return 0;
}
