// bench/registration: the full compare (pose search from an unknown placement, refinement,
// statistics, pose uncertainty) of the sample plate at 1433 and 1,000,000 points, timed, with
// the error against the true placement; and, on the same scans, the peers a user would reach
// for: PCL's point-to-plane ICP (TransformationEstimationPointToPlaneLLS) and Open3D's
// registration_icp (TransformationEstimationPointToPlane). The peers register to a dense
// sampling of the design (250,000 points with analytic normals) and cannot search for the pose,
// so they start from the true pose perturbed by 10 degrees and 110 mm; hullform gets no hint.
// A peer that is not installed is reported as missing (scripts/bench installs both).
// --robust none|trim|huber|tukey and --reweight-sigmas K set hullform's options (defaults:
// register_scan's), in both modes.

#include "hullform/geometry/registration.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <numbers>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "hullform/core/units.hpp"
#include "hullform/geometry/sampling.hpp"
#include "hullform/io/surface_file.hpp"
#include "hullform/testing/scans.hpp"
#include "peers/peer_icp.hpp"

namespace {

using hullform::bench::PeerIcpRun;
using hullform::bench::PeerIcpSettings;
using hullform::bench::PeerTarget;
using hullform::geometry::BSplineSurface;
using hullform::geometry::Vec3;
using Clock = std::chrono::steady_clock;
using hullform::deg_to_rad;
using hullform::rad_to_deg;
using hullform::testing::corner_error_mm;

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
  t.linear() = (Eigen::AngleAxisd(deg_to_rad(7), Vec3(0.6, 0.8, 0)) *
                Eigen::AngleAxisd(deg_to_rad(-128), Vec3::UnitZ()) *
                Eigen::AngleAxisd(std::numbers::pi, Vec3::UnitX()))
                   .toRotationMatrix();
  t.translation() = Vec3(6200, 1800, 350);
  return t;
}

double rotation_error_deg(const Eigen::Isometry3d& design_from_scan,
                          const Eigen::Isometry3d& scan_from_design) {
  return rad_to_deg(Eigen::AngleAxisd((design_from_scan * scan_from_design).linear()).angle());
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
                                  Eigen::AngleAxisd(deg_to_rad(kPerturbationDeg), axis) *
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
                  const Eigen::Isometry3d& placement, double target_ms,
                  const hullform::geometry::RegistrationOptions& options) {
  const auto start = Clock::now();
  const hullform::geometry::FootpointSolver solver(plate);
  const auto result = hullform::geometry::register_scan(solver, scan, options);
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
  if (!run.note.empty())
    notes.push_back(std::string(method) + ", " + std::to_string(points) + " points: " + run.note);
}

void run_size(const BSplineSurface& plate, const DesignSampling& design, std::size_t count,
              double target_ms, const hullform::geometry::RegistrationOptions& options,
              std::vector<std::string>& notes) {
  const Eigen::Isometry3d placement = bed_placement();
  const std::vector<Vec3> scan = hullform::testing::scan_of(plate, placement, count, 0.5, 2007);
  run_hullform(plate, scan, placement, target_ms, options);

  const Eigen::Isometry3d guess = perturbed(placement.inverse(), design.centroid);
  const PeerTarget target{design.points, design.normals};
  const PeerIcpSettings settings = peer_settings();
#ifdef HULLFORM_HAVE_PCL
  report_peer("PCL point-to-plane LLS", plate, count, placement,
              hullform::bench::pcl_point_to_plane_icp(scan, target, guess, settings), notes);
#else
  std::printf(
      "%-26s %9zu   PCL missing: this build has no PCL (scripts/bench installs "
      "libpcl-dev and builds with it)\n",
      "PCL point-to-plane LLS", count);
#endif
  report_peer("Open3D point-to-plane", plate, count, placement,
              hullform::bench::open3d_point_to_plane_icp(scan, target, guess, settings), notes);
}

// Placement k of the accuracy sweep: k = 0 is the bed placement of the timed runs, the others
// yaw, tilt and shift it (either side up) so a bias tied to one placement shows.
Eigen::Isometry3d sweep_placement(int k) {
  if (k == 0) return bed_placement();
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = (Eigen::AngleAxisd(deg_to_rad(3.0 + 2.0 * k), Vec3(0.8, -0.6, 0)) *
                Eigen::AngleAxisd(deg_to_rad(37.0 + 71.0 * k), Vec3::UnitZ()) *
                Eigen::AngleAxisd(k % 2 == 0 ? std::numbers::pi : 0.0, Vec3::UnitX()))
                   .toRotationMatrix();
  t.translation() = Vec3(2000.0 + 1500.0 * k, 900.0 + 400.0 * k, 300.0);
  return t;
}

// --seeds N [--placements K] [--points M]: hullform alone on M points (default 1,000,000) for N
// noise seeds x K placements, each (seed, placement) its own scan (sampling seed 2007 +
// placement x N + seed: the same draw moved to another placement would only move its error
// with it, and add no statistics): time (wall and process CPU: the machine may be shared), corner
// error next to the reported sigma, and the error of the pose in the design frame (rotation
// about the plate's centre x its half-diagonal, and the centre's shift), averaged over the
// runs so a bias stands out from the scatter, and scored against the reported covariance.
int run_accuracy_sweep(const BSplineSurface& plate, int seeds, int placements, std::size_t count,
                       const hullform::geometry::RegistrationOptions& options) {
  const auto d = plate.domain();
  const Vec3 centre = plate.point(0.5 * (d.u_min + d.u_max), 0.5 * (d.v_min + d.v_max));
  const double radius_mm =
      0.5 * (plate.point(d.u_min, d.v_min) - plate.point(d.u_max, d.v_max)).norm();
  std::printf(
      "accuracy sweep: %zu points, sigma 0.5 mm, %d seeds x %d placements, robust %s "
      "(reweight at %g sigmas)\n",
      count, seeds, placements, hullform::geometry::to_string(options.robust),
      options.reweight_sigmas);
  std::printf("%4s %6s %9s %9s %5s %10s %9s   %-27s %-27s\n", "pose", "seed", "ms", "cpu ms",
              "iter", "corner mm", "sigma mm", "rot x radius (mm, design)",
              "centre shift (mm, design)");
  Eigen::Matrix<double, 6, 1> sum = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 1> sum2 = Eigen::Matrix<double, 6, 1>::Zero();
  double corner_sum2 = 0, sigma_sum = 0, best_ms = 1e300, chi2_sum = 0;
  int runs = 0;
  for (int k = 0; k < placements; ++k) {
    const Eigen::Isometry3d placement = sweep_placement(k);
    for (int seed = 0; seed < seeds; ++seed) {
      const std::vector<Vec3> scan = hullform::testing::scan_of(
          plate, placement, count, 0.5, 2007 + static_cast<std::uint64_t>(k * seeds + seed));
      const auto start = Clock::now();
      const std::clock_t cpu_start = std::clock();
      const hullform::geometry::FootpointSolver solver(plate);
      const auto result = hullform::geometry::register_scan(solver, scan, options);
      const double ms = ms_since(start);
      const double cpu_ms = 1000.0 * static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
      if (!result) {
        std::printf("FAILED: %s\n", result.error().message.c_str());
        return 1;
      }
      const Eigen::Isometry3d error = result->design_from_scan * placement;
      Eigen::Matrix<double, 6, 1> e;
      const Eigen::AngleAxisd rotation(error.linear());
      e.head<3>() = rotation.angle() * rotation.axis() * radius_mm;
      e.tail<3>() = error * centre - centre;
      const double corner = corner_error_mm(plate, result->design_from_scan, placement);
      std::printf("%4d %6d %9.1f %9.1f %5d %10.4f %9.4f   %8.4f %8.4f %8.4f  %8.4f %8.4f %8.4f\n",
                  k, seed, ms, cpu_ms, result->iterations, corner, result->pose_sigma_mm, e(0),
                  e(1), e(2), e(3), e(4), e(5));
      // The same error in the reported covariance's terms (rotation vector, shift of the
      // covariance centre): per-component z and chi^2 with 6 degrees of freedom (mean 6 when the
      // reported uncertainty is honest and there is no bias).
      Eigen::Matrix<double, 6, 1> m;
      m.head<3>() = rotation.angle() * rotation.axis();
      m.tail<3>() = error * result->covariance_centre - result->covariance_centre;
      const Eigen::Matrix<double, 6, 6>& cov = result->pose_covariance;
      const double chi2 = m.dot(cov.ldlt().solve(m));
      std::printf("       z:");
      for (int q = 0; q < 6; ++q) std::printf(" %6.2f", m(q) / std::sqrt(cov(q, q)));
      std::printf("  chi2(6) %.2f  sd:", chi2);
      for (int q = 0; q < 6; ++q)
        std::printf(" %.5f", std::sqrt(cov(q, q)) * (q < 3 ? radius_mm : 1.0));
      std::printf("\n");
      chi2_sum += chi2;
      sum += e;
      sum2 += e.cwiseProduct(e);
      corner_sum2 += corner * corner;
      sigma_sum += result->pose_sigma_mm;
      best_ms = std::min(best_ms, ms);
      ++runs;
    }
  }
  const Eigen::Matrix<double, 6, 1> mean = sum / runs;
  const Eigen::Matrix<double, 6, 1> rms = (sum2 / runs).cwiseSqrt();
  std::printf("mean   %8.4f %8.4f %8.4f  %8.4f %8.4f %8.4f\n", mean(0), mean(1), mean(2), mean(3),
              mean(4), mean(5));
  std::printf("rms    %8.4f %8.4f %8.4f  %8.4f %8.4f %8.4f\n", rms(0), rms(1), rms(2), rms(3),
              rms(4), rms(5));
  std::printf(
      "corner error rms %.4f mm, mean reported sigma %.4f mm, best time %.1f ms, "
      "mean chi2(6) %.2f\n",
      std::sqrt(corner_sum2 / runs), sigma_sum / runs, best_ms, chi2_sum / runs);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  int seeds = 0, placements = 1;
  std::size_t sweep_count = 1000000;
  hullform::geometry::RegistrationOptions options;
  std::string file = std::string(HULLFORM_DATA_DIR) + "/samples/plate.yaml";
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--seeds" && a + 1 < argc) {
      seeds = std::stoi(argv[++a]);
    } else if (arg == "--placements" && a + 1 < argc) {
      placements = std::stoi(argv[++a]);
    } else if (arg == "--points" && a + 1 < argc) {
      sweep_count = static_cast<std::size_t>(std::stoul(argv[++a]));
    } else if (arg == "--robust" && a + 1 < argc) {
      const auto robust = hullform::geometry::parse_robust_loss(argv[++a]);
      if (!robust) {
        std::fprintf(stderr, "bench/registration: --robust is none|trim|huber|tukey\n");
        return 1;
      }
      options.robust = *robust;
    } else if (arg == "--reweight-sigmas" && a + 1 < argc) {
      options.reweight_sigmas = std::stod(argv[++a]);
    } else {
      file = arg;
    }
  }
  auto plate = hullform::io::read_surface(file);
  if (!plate) {
    std::fprintf(stderr, "bench/registration: %s\n", plate.error().message.c_str());
    return 1;
  }
  const BSplineSurface& design = plate->surface;
  if (seeds > 0) return run_accuracy_sweep(design, seeds, placements, sweep_count, options);
  const auto sampling_start = Clock::now();
  const DesignSampling sampling = sample_design(design);
  const double sampling_ms = ms_since(sampling_start);
  const Eigen::Isometry3d placement = bed_placement();
  const Eigen::Isometry3d guess = perturbed(placement.inverse(), sampling.centroid);
  const PeerIcpSettings settings = peer_settings();

  std::printf(
      "bench/registration: full compare of %s, sigma 0.5 mm, plate turned over on the bed; "
      "hullform robust %s (reweight at %g sigmas)\n",
      file.c_str(), hullform::geometry::to_string(options.robust), options.reweight_sigmas);
  std::printf(
      "peers: target = %zu design points with analytic normals (sampled in %.0f ms, not "
      "timed below); start = true pose turned %.0f deg and shifted %.0f mm (corner error "
      "%.1f mm, rotation %.1f deg); correspondence distance %.0f mm, at most %d "
      "iterations\n",
      sampling.points.size(), sampling_ms, kPerturbationDeg, kPerturbationMm,
      corner_error_mm(design, guess, placement), rotation_error_deg(guess, placement),
      settings.max_correspondence_mm, settings.max_iterations);
  print_header();
  std::vector<std::string> notes;
  run_size(design, sampling, 1433, 10.0, options, notes);
  run_size(design, sampling, 1000000, 1000.0, options, notes);
  std::printf(
      "ms: hullform's whole compare (pose search, refinement, statistics, uncertainty); "
      "the peers' ICP call alone. tree ms: the peer's target KD-tree build, outside its ms "
      "(PCL, built once and handed over) or, marked *, inside it (Open3D builds its own "
      "in registration_icp; timed here by a separate build). stop: conv = the method's "
      "convergence test, cap = iteration limit.\n");
  for (const auto& note : notes) std::printf("  %s\n", note.c_str());
  return 0;
}
