#include "commands.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <span>

#include "hullform/core/units.hpp"
#include "hullform/geometry/deviation.hpp"
#include "hullform/geometry/footpoint.hpp"
#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/sampling.hpp"
#include "hullform/io/compare_report.hpp"
#include "hullform/io/point_file.hpp"
#include "hullform/io/surface_file.hpp"
#include "output.hpp"

namespace hullform::tools {
namespace {

using geometry::BSplineSurface;
using geometry::Vec3;
using nlohmann::ordered_json;

int report_error(const char* command, const Error& error) {
  std::fprintf(stderr, "hullform %s: error: %s\n", command, error.message.c_str());
  return kExitBadInput;
}

// Loads a surface and tells the user on stderr which one was taken and from which unit.
Result<io::LoadedSurface> load_surface(const char* command, const std::string& file, int index) {
  auto loaded = io::read_surface(file, index);
  if (loaded) {
    std::fprintf(stderr, "hullform %s: %s: %s\n", command, file.c_str(),
                 loaded->description.c_str());
  }
  return loaded;
}

// Ranges of a quantity over a sampling grid.
struct Range {
  double min = std::numeric_limits<double>::infinity();
  double max = -std::numeric_limits<double>::infinity();
  void add(double x) {
    min = std::min(min, x);
    max = std::max(max, x);
  }
};

// Grid parameters along one direction: 8 per Bezier span, at least 33.
std::vector<double> grid_parameters(const std::vector<double>& breaks) {
  const int spans = static_cast<int>(breaks.size()) - 1;
  const int per_span = std::max(8, (32 + spans - 1) / spans);
  std::vector<double> out;
  for (int s = 0; s < spans; ++s) {
    for (int k = 0; k < per_span; ++k) {
      out.push_back(breaks[static_cast<std::size_t>(s)] + (breaks[static_cast<std::size_t>(s + 1)] -
                                                           breaks[static_cast<std::size_t>(s)]) *
                                                              k / per_span);
    }
  }
  out.push_back(breaks.back());
  return out;
}

ordered_json range_json(const Range& r) { return ordered_json::array({r.min, r.max}); }

}  // namespace

int run_info(const InfoOptions& options) {
  auto loaded = load_surface("info", options.surface_file, options.surface_index);
  if (!loaded) return report_error("info", loaded.error());
  const BSplineSurface& s = loaded->surface;
  geometry::Box3 box;
  Range gaussian, mean, k1, k2;
  for (double u : grid_parameters(s.breakpoints_u())) {
    for (double v : grid_parameters(s.breakpoints_v())) {
      box.extend(s.point(u, v));
      const geometry::Curvatures c = s.curvatures(u, v);
      gaussian.add(c.gaussian_per_mm2);
      mean.add(c.mean_per_mm);
      k1.add(c.k1_per_mm);
      k2.add(c.k2_per_mm);
    }
  }
  const geometry::ParamDomain d = s.domain();
  ordered_json j;
  j["file"] = options.surface_file;
  j["surface"] = loaded->index;
  j["surfaces_in_file"] = loaded->available;
  j["format"] = loaded->source_format;
  j["file_unit"] = loaded->source_unit;
  j["degree"] = {s.degree_u(), s.degree_v()};
  j["control_net"] = {s.count_u(), s.count_v()};
  j["bezier_spans"] = {s.breakpoints_u().size() - 1, s.breakpoints_v().size() - 1};
  j["rational"] = s.is_rational();
  j["domain"] = {{"u", {d.u_min, d.u_max}}, {"v", {d.v_min, d.v_max}}};
  j["bounding_box_mm"] = {{"min", {box.min.x(), box.min.y(), box.min.z()}},
                          {"max", {box.max.x(), box.max.y(), box.max.z()}},
                          {"size", {box.size().x(), box.size().y(), box.size().z()}}};
  j["area_mm2"] = s.area_mm2();
  j["gaussian_curvature_per_mm2"] = range_json(gaussian);
  j["mean_curvature_per_mm"] = range_json(mean);
  j["k1_per_mm"] = range_json(k1);
  j["k2_per_mm"] = range_json(k2);
  if (options.json) {
    std::printf("%s\n", j.dump(2).c_str());
    return kExitOk;
  }
  const auto size = box.size();
  std::printf("surface        %d of %d (%s, file unit %s)\n", loaded->index, loaded->available,
              loaded->source_format.c_str(), loaded->source_unit.c_str());
  std::printf("degree         %d x %d%s\n", s.degree_u(), s.degree_v(),
              s.is_rational() ? " (rational)" : "");
  std::printf("control net    %d x %d, %zu x %zu Bezier spans\n", s.count_u(), s.count_v(),
              s.breakpoints_u().size() - 1, s.breakpoints_v().size() - 1);
  std::printf("domain         u [%g, %g]  v [%g, %g]\n", d.u_min, d.u_max, d.v_min, d.v_max);
  std::printf(
      "bounding box   %.3f x %.3f x %.3f mm  from (%.3f, %.3f, %.3f) to (%.3f, %.3f, %.3f)\n",
      size.x(), size.y(), size.z(), box.min.x(), box.min.y(), box.min.z(), box.max.x(), box.max.y(),
      box.max.z());
  std::printf("area           %.1f mm^2 (%.4f m^2)\n", s.area_mm2(), s.area_mm2() * 1e-6);
  std::printf("Gaussian K     %.4g .. %.4g 1/mm^2\n", gaussian.min, gaussian.max);
  std::printf("mean H         %.4g .. %.4g 1/mm\n", mean.min, mean.max);
  std::printf("principal k1   %.4g .. %.4g 1/mm (radius >= %.4g mm)\n", k1.min, k1.max,
              1.0 / std::max({std::abs(k1.min), std::abs(k1.max), 1e-300}));
  std::printf("principal k2   %.4g .. %.4g 1/mm\n", k2.min, k2.max);
  return kExitOk;
}

namespace {

// The --summary object: the kernel's deviation statistics plus where the footpoints lie.
ordered_json summary_json(std::span<const geometry::Footpoint> footpoints) {
  const geometry::DeviationStats stats = geometry::deviation_stats(footpoints);
  ordered_json j;
  j["count"] = stats.count;
  j["max_mm"] = stats.max_mm;
  j["rms_mm"] = stats.rms_mm;
  j["mean_signed_mm"] = stats.mean_signed_mm;
  j["mean_abs_mm"] = stats.mean_abs_mm;
  j["p50_mm"] = stats.p50_mm;
  j["p90_mm"] = stats.p90_mm;
  j["p95_mm"] = stats.p95_mm;
  j["p99_mm"] = stats.p99_mm;
  j["min_signed_mm"] = stats.min_signed_mm;
  j["max_signed_mm"] = stats.max_signed_mm;
  std::size_t counts[3] = {0, 0, 0};
  for (const auto& fp : footpoints) ++counts[static_cast<int>(fp.region)];
  j["regions"] = {{"interior", counts[0]}, {"edge", counts[1]}, {"corner", counts[2]}};
  return j;
}

// Writes the per-point CSV to `out` in 1 MiB blocks; false when a write fails.
bool write_footpoint_csv(std::FILE* out, std::span<const geometry::Footpoint> footpoints) {
  std::string buffer = "u,v,x,y,z,distance_mm,signed_mm,region\n";
  for (const geometry::Footpoint& fp : footpoints) {
    for (double value : {fp.u, fp.v, fp.point.x(), fp.point.y(), fp.point.z(), fp.distance_mm,
                         fp.signed_distance_mm}) {
      append_exact(buffer, value);
      buffer += ',';
    }
    buffer += geometry::to_string(fp.region);
    buffer += '\n';
    if (buffer.size() > (1U << 20)) {
      if (!write_all(out, buffer)) return false;
      buffer.clear();
    }
  }
  return write_all(out, buffer) && std::fflush(out) == 0;
}

// Writes the CSV to `file` through a temporary name, so a failed run leaves no half file.
Result<void> write_footpoint_csv_file(const std::string& file,
                                      std::span<const geometry::Footpoint> footpoints) {
  const std::filesystem::path temp = file + ".partial";
  std::FILE* out = std::fopen(temp.c_str(), "wb");
  if (out == nullptr) {
    return make_error(ErrorCode::IoError, "cannot write " + file + ": " + std::strerror(errno));
  }
  const bool written = write_footpoint_csv(out, footpoints);
  const bool closed = std::fclose(out) == 0;
  std::error_code ec;
  if (written && closed) std::filesystem::rename(temp, file, ec);
  if (!written || !closed || ec) {
    std::filesystem::remove(temp, ec);
    return make_error(ErrorCode::IoError, "cannot write " + file);
  }
  return {};
}

}  // namespace

int run_project(const ProjectOptions& options) {
  auto loaded = load_surface("project", options.surface_file, options.surface_index);
  if (!loaded) return report_error("project", loaded.error());
  auto points = io::read_points(options.points_file);
  if (!points) return report_error("project", points.error());
  const geometry::FootpointSolver solver(loaded->surface);
  const std::vector<geometry::Footpoint> footpoints = solver.project_all(*points, options.threads);

  // CSV to --out when given, else to stdout unless only the summary is asked for.
  if (!options.out_file.empty()) {
    if (auto written = write_footpoint_csv_file(options.out_file, footpoints); !written) {
      return report_error("project", written.error());
    }
  } else if (!options.summary && !write_footpoint_csv(stdout, footpoints)) {
    return report_error("project", Error{ErrorCode::IoError, "cannot write to stdout"});
  }
  if (options.summary) std::printf("%s\n", summary_json(footpoints).dump().c_str());
  return kExitOk;
}

int run_extract(const ExtractOptions& options) {
  const auto in_unit = [](const std::array<double, 2>& w) {
    return w[0] >= 0.0 && w[1] <= 1.0 && w[0] < w[1];
  };
  if (!in_unit(options.u_window) || !in_unit(options.v_window)) {
    std::fprintf(stderr,
                 "hullform extract: error: --u and --v take A,B with 0 <= A < B <= 1 (parameters "
                 "normalised over the surface's own range)\n");
    return kExitUsage;
  }
  auto loaded = load_surface("extract", options.hull_file, options.surface_index);
  if (!loaded) return report_error("extract", loaded.error());
  const BSplineSurface& hull = loaded->surface;
  const geometry::ParamDomain d = hull.domain();
  const auto at_u = [&](double t) { return d.u_min + t * (d.u_max - d.u_min); };
  const auto at_v = [&](double t) { return d.v_min + t * (d.v_max - d.v_min); };
  const BSplineSurface plate = hull.sub_patch(at_u(options.u_window[0]), at_u(options.u_window[1]),
                                              at_v(options.v_window[0]), at_v(options.v_window[1]));
  if (auto written = io::write_surface_yaml(plate, options.out_file); !written) {
    return report_error("extract", written.error());
  }
  const geometry::Box3 box = plate.control_box();
  std::printf("wrote %s: degree %d x %d, net %d x %d, about %.1f x %.1f x %.1f mm, area %.4f m^2\n",
              options.out_file.c_str(), plate.degree_u(), plate.degree_v(), plate.count_u(),
              plate.count_v(), box.size().x(), box.size().y(), box.size().z(),
              plate.area_mm2() * 1e-6);
  return kExitOk;
}

int run_sample(const SampleCommandOptions& options) {
  if (options.count == 0 || !(options.noise_mm >= 0.0)) {
    std::fprintf(stderr, "hullform sample: error: --count must be > 0 and --noise-mm >= 0\n");
    return kExitUsage;
  }
  auto loaded = load_surface("sample", options.surface_file, options.surface_index);
  if (!loaded) return report_error("sample", loaded.error());
  // scan = Rz * Ry * Rx * design + t: rotations about the design frame's fixed axes, X first.
  Eigen::Isometry3d scan_from_design = Eigen::Isometry3d::Identity();
  scan_from_design.linear() = (Eigen::AngleAxisd(deg_to_rad(options.rotate_deg[2]), Vec3::UnitZ()) *
                               Eigen::AngleAxisd(deg_to_rad(options.rotate_deg[1]), Vec3::UnitY()) *
                               Eigen::AngleAxisd(deg_to_rad(options.rotate_deg[0]), Vec3::UnitX()))
                                  .toRotationMatrix();
  scan_from_design.translation() =
      Vec3(options.translate_mm[0], options.translate_mm[1], options.translate_mm[2]);
  geometry::SampleOptions sample;
  sample.count = options.count;
  sample.grid = options.grid;
  sample.noise_sigma_mm = options.noise_mm;
  sample.seed = options.seed;
  const auto samples = geometry::sample_surface(loaded->surface, sample, scan_from_design);
  std::vector<Vec3> points;
  points.reserve(samples.size());
  for (const auto& s : samples) points.push_back(s.point);
  const std::string ext = std::filesystem::path(options.out_file).extension().string();
  std::string lower = ext;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  const Result<void> written = lower == ".ply" ? io::write_points_ply(points, options.out_file)
                                               : io::write_points_xyz(points, options.out_file);
  if (!written) return report_error("sample", written.error());
  ordered_json j;
  j["points"] = points.size();
  j["out"] = options.out_file;
  j["grid"] = options.grid;
  j["noise_mm"] = options.noise_mm;
  j["seed"] = options.seed;
  j["rotate_deg"] = options.rotate_deg;
  j["translate_mm"] = options.translate_mm;
  j["scan_from_design"] = ordered_json::parse(matrix_rows(scan_from_design));
  std::printf("%s\n", j.dump().c_str());
  return kExitOk;
}

namespace {

// The operator's placement hint: {"cell_from_design": [[...4x4...]]} (the scan is in the
// cell frame), turned into design_from_scan.
Result<Eigen::Isometry3d> read_hint(const std::string& file) {
  auto hint = read_transform_file(file, {"cell_from_design"}, "the placement hint");
  if (!hint) return tl::unexpected(hint.error());
  return hint->transform.inverse();
}

ordered_json compare_json(const geometry::RegistrationResult& r, double tolerance_mm,
                          double elapsed_ms) {
  ordered_json j;
  j["design_from_scan"] = ordered_json::parse(matrix_rows(r.design_from_scan));
  j["rms_mm"] = r.stats.rms_mm;
  j["max_mm"] = r.stats.max_mm;
  j["mean_abs_mm"] = r.stats.mean_abs_mm;
  j["mean_signed_mm"] = r.stats.mean_signed_mm;
  j["p95_mm"] = r.stats.p95_mm;
  j["points"] = r.stats.count;
  j["iterations"] = r.iterations;
  j["converged"] = r.converged;
  j["tolerance_mm"] = tolerance_mm;
  j["within_tolerance"] = r.stats.max_mm <= tolerance_mm;
  j["method"] = geometry::to_string(r.method);
  j["inlier_fraction"] = r.inlier_fraction;
  j["pose_sigma_mm"] = r.pose_sigma_mm;
  j["pose_sigma_deg"] = r.pose_sigma_deg;
  j["noise_sigma_mm"] = r.noise_sigma_mm;
  j["flipped"] = r.flipped;
  j["basin_margin"] = r.basin_margin ? ordered_json(*r.basin_margin) : ordered_json(nullptr);
  j["ambiguous"] = r.ambiguous;
  j["elapsed_ms"] = elapsed_ms;
  return j;
}

void print_compare_text(const geometry::RegistrationResult& r, double tolerance_mm,
                        double elapsed_ms) {
  const auto& s = r.stats;
  std::printf("points          %zu (%.1f %% used by the fit)\n", s.count, 100 * r.inlier_fraction);
  std::printf("method          %s, %d iterations, %s\n", geometry::to_string(r.method),
              r.iterations, r.converged ? "converged" : "NOT converged");
  std::printf("max deviation   %.3f mm   (tolerance %.3f mm: %s)\n", s.max_mm, tolerance_mm,
              s.max_mm <= tolerance_mm ? "WITHIN TOLERANCE" : "out of tolerance");
  std::printf("RMS             %.3f mm\n", s.rms_mm);
  std::printf("mean |d|        %.3f mm, mean signed %+.3f mm, p95 %.3f mm\n", s.mean_abs_mm,
              s.mean_signed_mm, s.p95_mm);
  std::printf("pose 1-sigma    %.3f mm, %.4f deg (noise %.3f mm)%s\n", r.pose_sigma_mm,
              r.pose_sigma_deg, r.noise_sigma_mm, r.flipped ? "; plate lies upside down" : "");
  if (r.basin_margin) {
    std::printf(
        "basin margin    %.3f over the next placement%s\n", *r.basin_margin,
        r.ambiguous ? ": AMBIGUOUS, another placement fits about as well (give --hint)" : "");
  }
  const Eigen::Matrix4d m = r.design_from_scan.matrix();
  std::printf("design_from_scan\n");
  for (int row = 0; row < 4; ++row) {
    std::printf("  %12.8f %12.8f %12.8f %14.6f\n", m(row, 0), m(row, 1), m(row, 2), m(row, 3));
  }
  std::printf("elapsed         %.1f ms\n", elapsed_ms);
}

}  // namespace

int run_compare(const CompareOptions& options) {
  const auto method = geometry::parse_registration_method(options.method);
  const auto robust = geometry::parse_robust_loss(options.robust);
  if (!method || !robust || !(options.trim_fraction >= 0.1 && options.trim_fraction <= 1) ||
      !(options.reweight_sigmas >= 0) || !(options.tolerance_mm > 0) ||
      !(options.edge_weight > 0)) {
    std::fprintf(stderr,
                 "hullform compare: error: --method is point-to-plane|paper|minimax, --robust "
                 "none|trim|huber|tukey, 0.1 <= --trim-fraction <= 1, --reweight-sigmas >= 0, "
                 "--tolerance-mm > 0, --edge-weight > 0\n");
    return kExitUsage;
  }
  auto loaded = load_surface("compare", options.design_file, options.surface_index);
  if (!loaded) return report_error("compare", loaded.error());
  auto scan = io::read_points(options.scan_file);
  if (!scan) return report_error("compare", scan.error());

  geometry::RegistrationOptions o;
  o.method = *method;
  o.robust = *robust;
  o.trim_fraction = options.trim_fraction;
  o.reweight_sigmas = options.reweight_sigmas;
  o.edge_weight = options.edge_weight;
  o.edge_band_mm = options.edge_band_mm;
  o.noise_sigma_mm = options.noise_mm;
  o.threads = options.threads;
  if (!options.hint_file.empty()) {
    auto hint = read_hint(options.hint_file);
    if (!hint) return report_error("compare", hint.error());
    o.design_from_scan_hint = *hint;
  }
  const auto start = std::chrono::steady_clock::now();
  const geometry::FootpointSolver solver(loaded->surface);
  const auto result = geometry::register_scan(solver, *scan, o);
  const double elapsed_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (!result) {
    return report_error(
        "compare", Error{result.error().code, options.scan_file + ": " + result.error().message});
  }
  const ordered_json summary = compare_json(*result, options.tolerance_mm, elapsed_ms);
  if (!options.report_dir.empty()) {
    std::vector<Vec3> aligned;
    aligned.reserve(scan->size());
    for (const Vec3& p : *scan) aligned.push_back(result->design_from_scan * p);
    io::CompareReportInput input;
    input.design = &loaded->surface;
    input.scan_in_design = aligned;
    input.result = &*result;
    input.tolerance_mm = options.tolerance_mm;
    input.frame_lines = options.frame_lines;
    input.frame_line_count = options.frame_line_count;
    input.design_name = std::filesystem::path(options.design_file).filename().string();
    input.scan_name = std::filesystem::path(options.scan_file).filename().string();
    input.summary = summary;
    if (auto written = io::write_compare_report(options.report_dir, input); !written) {
      return report_error("compare", written.error());
    }
    std::fprintf(stderr, "hullform compare: report in %s/index.html\n", options.report_dir.c_str());
  }
  if (options.json) {
    std::printf("%s\n", summary.dump().c_str());
  } else {
    print_compare_text(*result, options.tolerance_mm, elapsed_ms);
  }
  return kExitOk;
}

}  // namespace hullform::tools
