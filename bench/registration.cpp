// bench/registration: the full compare (pose search from an unknown placement, refinement,
// statistics, pose uncertainty) of the sample plate at 1433 and 1,000,000 points, timed, with
// the error against the true placement. The peers (PCL point-to-plane ICP, Open3D's
// registration_icp) are not in this run yet: they need libpcl-dev / python3-open3d installed by
// scripts/bench; until then this program says so and prints hullform's own figures.

#include <chrono>
#include <cstdio>
#include <numbers>
#include <string>

#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/sampling.hpp"
#include "hullform/io/surface_file.hpp"

namespace {

using hullform::geometry::BSplineSurface;
using hullform::geometry::Vec3;

// A placement somewhere on the 12 x 4 m bed, turned over, yawed and tilted.
Eigen::Isometry3d bed_placement() {
  constexpr double kRad = std::numbers::pi / 180.0;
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

void run(const BSplineSurface& plate, std::size_t count, double target_ms) {
  hullform::geometry::SampleOptions sample;
  sample.count = count;
  sample.noise_sigma_mm = 0.5;
  sample.seed = 2007;
  const Eigen::Isometry3d placement = bed_placement();
  std::vector<Vec3> scan;
  for (const auto& s : hullform::geometry::sample_surface(plate, sample, placement)) {
    scan.push_back(s.point);
  }
  const auto start = std::chrono::steady_clock::now();
  const hullform::geometry::FootpointSolver solver(plate);
  const auto result = hullform::geometry::register_scan(solver, scan);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (!result) {
    std::printf("%zu points: FAILED: %s\n", count, result.error().message.c_str());
    return;
  }
  const Eigen::AngleAxisd rotation_error((result->design_from_scan * placement).linear());
  std::printf("%-28s %10zu %10.1f %10.1f %6d %12.4f %12.5f %10.4f %10.5f\n", "hullform (no hint)", count,
              ms, target_ms, result->iterations, corner_error_mm(plate, result->design_from_scan, placement),
              rotation_error.angle() * 180.0 / std::numbers::pi, result->pose_sigma_mm,
              result->pose_sigma_deg);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string file = argc > 1 ? argv[1] : std::string(HULLFORM_DATA_DIR) + "/samples/plate.yaml";
  auto plate = hullform::io::read_surface(file);
  if (!plate) {
    std::fprintf(stderr, "bench/registration: %s\n", plate.error().message.c_str());
    return 1;
  }
  std::printf("bench/registration: full compare of %s, sigma 0.5 mm, plate turned over on the bed\n",
              file.c_str());
  std::printf("%-28s %10s %10s %10s %6s %12s %12s %10s %10s\n", "method", "points", "ms",
              "target ms", "iter", "corner mm", "rot err deg", "sigma mm", "sigma deg");
  run(plate->surface, 1433, 10.0);
  run(plate->surface, 1000000, 1000.0);
  std::printf("peers: PCL TransformationEstimationPointToPlaneLLS and Open3D registration_icp are "
              "not built in this run (libpcl-dev / python3-open3d not installed by scripts/bench yet)\n");
  return 0;
}
