// hullform develop / fit / map: the mapping data of paper §5.1-5.2 for the heating-line
// planner, each printing one JSON object on stdout (progress and file notes on stderr).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "commands.hpp"
#include "hullform/geometry/correspondence.hpp"
#include "hullform/geometry/development.hpp"
#include "hullform/geometry/dual_alignment.hpp"
#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/surface_fit.hpp"
#include "hullform/io/mapping_file.hpp"
#include "hullform/io/point_file.hpp"
#include "hullform/io/surface_file.hpp"
#include "output.hpp"

namespace hullform::tools {
namespace {

using geometry::BSplineSurface;
using geometry::Vec3;
using nlohmann::ordered_json;

int fail(const char* command, const std::string& message) {
  std::fprintf(stderr, "hullform %s: error: %s\n", command, message.c_str());
  return kExitBadInput;
}

Result<BSplineSurface> load(const char* command, const std::string& file, int index) {
  auto loaded = io::read_surface(file, index);
  if (!loaded) return tl::unexpected(loaded.error());
  std::fprintf(stderr, "hullform %s: %s: %s\n", command, file.c_str(), loaded->description.c_str());
  return std::move(loaded->surface);
}

double elapsed_ms(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

std::string development_csv(const geometry::Development& d) {
  std::string out = "i,j,u,v,a_x,a_y,a_z,b_x,b_y,b_z,strain_major,strain_minor\n";
  for (int i = 0; i < d.rows; ++i)
    for (int j = 0; j < d.cols; ++j) {
      const geometry::DevelopmentNode& n = d.at(i, j);
      out += std::to_string(i) + "," + std::to_string(j);
      for (double x : {n.u, n.v, n.design_point_reference.x(), n.design_point_reference.y(),
                       n.design_point_reference.z(), n.developed_point.x(), n.developed_point.y(),
                       n.developed_point.z(), n.strain_major, n.strain_minor}) {
        out += ',';
        append_exact(out, x);
      }
      out += '\n';
    }
  return out;
}

// The §5.1.1 placement of RA over RB from their node pairs: Horn's rotation on the pairs
// (mass centres matched), then RA lifted so its lowest point is on z = 0.
Eigen::Isometry3d place_above(const BSplineSurface& design, std::span<const Vec3> a,
                              std::span<const Vec3> b) {
  Eigen::Isometry3d t = geometry::horn_rigid_transform(a, b);
  const geometry::ParamDomain d = design.domain();
  double lowest = std::numeric_limits<double>::infinity();
  constexpr int kSamples = 64;
  for (int i = 0; i <= kSamples; ++i)
    for (int j = 0; j <= kSamples; ++j) {
      const Vec3 p = t * design.point(node_parameter(d.u_min, d.u_max, i, kSamples + 1),
                                      node_parameter(d.v_min, d.v_max, j, kSamples + 1));
      lowest = std::min(lowest, p.z());
    }
  Eigen::Isometry3d lift = Eigen::Isometry3d::Identity();
  lift.translation() = Vec3(0, 0, -lowest);
  return lift * t;
}

std::optional<geometry::Parameterization> parse_parameterization(const std::string& text) {
  if (text == "auto" || text == "automatic") return geometry::Parameterization::Automatic;
  if (text == "chordal") return geometry::Parameterization::Chordal;
  if (text == "base-surface") return geometry::Parameterization::BaseSurface;
  return std::nullopt;
}

}  // namespace

// The plate's mid-surface below the design face (up = the reference frame's Z, as a first
// development of the face places it), in the face's parameterisation: base-surface
// parameters on RA, knots over RA's domain, a net at least 12 x 12 (the offset of a patch is
// not a patch of the same net).
Result<BSplineSurface> mid_surface_of(const BSplineSurface& design, double thickness_mm,
                                      const geometry::DevelopmentOptions& o) {
  auto of_face = geometry::develop(design, o);
  if (!of_face) return tl::unexpected(of_face.error());
  const Vec3 up = of_face->reference_from_design.linear().transpose() * Vec3::UnitZ();
  const geometry::ParamDomain d = design.domain();
  geometry::SurfaceFitOptions layout;
  layout.ctrl_u = std::max(design.count_u(), 12);
  layout.ctrl_v = std::max(design.count_v(), 12);
  layout.knots_u =
      geometry::uniform_clamped_knots(layout.degree_u, layout.ctrl_u, d.u_min, d.u_max);
  layout.knots_v =
      geometry::uniform_clamped_knots(layout.degree_v, layout.ctrl_v, d.v_min, d.v_max);
  layout.parameterization = geometry::Parameterization::BaseSurface;
  layout.threads = o.threads;
  return geometry::mid_surface(design, up, thickness_mm, layout);
}

int run_develop(const DevelopOptions& options) {
  auto design = load("develop", options.design_file, options.surface_index);
  if (!design) return fail("develop", design.error().message);
  geometry::DevelopmentOptions o;
  o.rows = options.nodes[0];
  o.cols = options.nodes[1];
  o.threads = options.threads;
  const auto start = std::chrono::steady_clock::now();
  std::optional<BSplineSurface> mid;
  if (options.thickness_mm > 0.0) {
    auto made = mid_surface_of(*design, options.thickness_mm, o);
    if (!made)
      return fail("develop", options.design_file + ": mid-surface: " + made.error().message);
    mid = std::move(*made);
  }
  const auto developed = geometry::develop(mid ? *mid : *design, o);
  if (!developed) return fail("develop", developed.error().message);
  const double ms = elapsed_ms(start);
  if (auto written = io::write_surface_yaml(developed->developed_surface, options.out_file);
      !written) {
    return fail("develop", written.error().message);
  }
  std::fprintf(stderr, "hullform develop: developed plate RB in %s\n", options.out_file.c_str());
  if (!options.map_file.empty()) {
    std::FILE* f = std::fopen(options.map_file.c_str(), "wb");
    if (f == nullptr || !write_all(f, development_csv(*developed)) || std::fclose(f) != 0) {
      return fail("develop", "cannot write the node map " + options.map_file);
    }
    std::fprintf(stderr, "hullform develop: node map in %s\n", options.map_file.c_str());
  }
  ordered_json out;
  out["max_strain"] = developed->max_strain;
  out["mean_strain"] = developed->mean_strain;
  out["area_design_mm2"] = developed->area_design_mm2;
  out["area_developed_mm2"] = developed->area_developed_mm2;
  out["nodes"] = {developed->rows, developed->cols};
  out["iterations"] = developed->iterations;
  out["converged"] = developed->converged;
  out["developed_fit_max_mm"] = developed->developed_fit_max_mm;
  out["developed_surface"] = mid ? "mid-surface" : "design";
  out["thickness_mm"] = options.thickness_mm;
  out["reference_from_design"] = ordered_json::parse(matrix_rows(developed->reference_from_design));
  out["elapsed_ms"] = ms;
  std::printf("%s\n", out.dump().c_str());
  return kExitOk;
}

int run_fit(const FitOptions& options) {
  auto points = io::read_points(options.scan_file);
  if (!points) return fail("fit", points.error().message);
  const auto parameterization = parse_parameterization(options.parameterization);
  if (!parameterization) {
    std::fprintf(stderr,
                 "hullform fit: --parameterization must be auto, chordal or base-surface\n");
    return kExitUsage;
  }
  geometry::SurfaceFitOptions o;
  o.ctrl_u = options.ctrl[0];
  o.ctrl_v = options.ctrl[1];
  o.degree_u = o.degree_v = options.degree;
  o.parameterization = *parameterization;
  o.threads = options.threads;
  std::optional<BSplineSurface> knots_like, base;
  if (!options.knots_like_file.empty()) {
    auto like = load("fit", options.knots_like_file, 0);
    if (!like) return fail("fit", like.error().message);
    knots_like = std::move(*like);
    o.degree_u = knots_like->degree_u();
    o.degree_v = knots_like->degree_v();
    o.knots_u = knots_like->knots_u();
    o.knots_v = knots_like->knots_v();
    if (o.ctrl_u == 0) o.ctrl_u = knots_like->count_u();
    if (o.ctrl_v == 0) o.ctrl_v = knots_like->count_v();
  }
  if (!options.base_file.empty()) {
    auto b = load("fit", options.base_file, 0);
    if (!b) return fail("fit", b.error().message);
    base = std::move(*b);
    o.base_surface = &*base;
  }
  if (o.ctrl_u == 0 || o.ctrl_v == 0) {
    std::fprintf(stderr, "hullform fit: give --ctrl NUxNV (or --knots-like SURFACE)\n");
    return kExitUsage;
  }
  const auto start = std::chrono::steady_clock::now();
  const auto fitted = geometry::fit_surface(*points, o);
  if (!fitted) return fail("fit", options.scan_file + ": " + fitted.error().message);
  const double ms = elapsed_ms(start);
  if (auto written = io::write_surface_yaml(fitted->surface, options.out_file); !written) {
    return fail("fit", written.error().message);
  }
  std::fprintf(stderr, "hullform fit: RD in %s\n", options.out_file.c_str());
  ordered_json out;
  out["max_mm"] = fitted->max_mm;
  out["rms_mm"] = fitted->rms_mm;
  out["iterations"] = fitted->iterations;
  out["parameterization"] = geometry::to_string(fitted->used);
  out["profiles"] = fitted->profiles;
  out["points"] = points->size();
  out["elapsed_ms"] = ms;
  std::printf("%s\n", out.dump().c_str());
  return kExitOk;
}

int run_map(const MapOptions& options) {
  auto design = load("map", options.design_file, options.surface_index);
  if (!design) return fail("map", design.error().message);
  auto developed = load("map", options.developed_file, 0);
  if (!developed) return fail("map", developed.error().message);
  auto scan = io::read_points(options.scan_file);
  if (!scan) return fail("map", scan.error().message);
  const auto start = std::chrono::steady_clock::now();
  const int rows = options.nodes[0], cols = options.nodes[1];
  if (rows < 2 || cols < 2) {
    std::fprintf(stderr, "hullform map: --nodes needs at least 2x2\n");
    return kExitUsage;
  }

  // Node pairs: RB carries RA's parameterisation (hullform develop), so node (i, j) is at the
  // same (u, v) on both.
  const geometry::ParamDomain da = design->domain(), db = developed->domain();
  if (std::abs(da.u_min - db.u_min) > 1e-9 || std::abs(da.u_max - db.u_max) > 1e-9 ||
      std::abs(da.v_min - db.v_min) > 1e-9 || std::abs(da.v_max - db.v_max) > 1e-9) {
    return fail("map", options.developed_file +
                           ": the developed plate's parameter domain differs from the design's; "
                           "make it with hullform develop from this design");
  }
  std::vector<Vec3> a, b;
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const double u = node_parameter(da.u_min, da.u_max, i, rows);
      const double v = node_parameter(da.v_min, da.v_max, j, cols);
      a.push_back(design->point(u, v));
      b.push_back(developed->point(u, v));
    }
  const Eigen::Isometry3d reference_from_design = place_above(*design, a, b);
  for (Vec3& p : a) p = reference_from_design * p;
  const BSplineSurface design_reference = design->transformed(reference_from_design);

  // Register the scan on the design from any placement, then the paper's dual alignment.
  const geometry::FootpointSolver design_solver(*design);
  geometry::RegistrationOptions registration;
  registration.threads = options.threads;
  if (options.side_up != "auto") registration.flipped = options.side_up == "other";
  const auto registered = geometry::register_scan(design_solver, *scan, registration);
  if (!registered) return fail("map", options.scan_file + ": " + registered.error().message);
  const geometry::FootpointSolver design_ref_solver(design_reference);
  const geometry::FootpointSolver developed_solver(*developed);
  geometry::DualAlignmentOptions dual;
  dual.threads = options.threads;
  const auto aligned =
      geometry::align_dual(design_ref_solver, developed_solver, *scan,
                           reference_from_design * registered->design_from_scan, dual);
  if (!aligned) return fail("map", aligned.error().message);
  std::vector<Vec3> scan_reference;
  scan_reference.reserve(scan->size());
  for (const Vec3& p : *scan) scan_reference.push_back(aligned->reference_from_scan * p);

  // RD: given (in the scan's frame) or fitted to the aligned scan on the design's layout.
  std::optional<BSplineSurface> measured;
  ordered_json fit_json = nullptr;
  if (!options.measured_file.empty()) {
    auto rd = load("map", options.measured_file, 0);
    if (!rd) return fail("map", rd.error().message);
    measured = rd->transformed(aligned->reference_from_scan);
  } else {
    geometry::SurfaceFitOptions fit;
    fit.ctrl_u = options.ctrl[0] > 0 ? options.ctrl[0] : design->count_u();
    fit.ctrl_v = options.ctrl[1] > 0 ? options.ctrl[1] : design->count_v();
    fit.degree_u = design->degree_u();
    fit.degree_v = design->degree_v();
    if (options.ctrl[0] == 0 && options.ctrl[1] == 0 && !design->is_rational()) {
      fit.knots_u = design->knots_u();
      fit.knots_v = design->knots_v();
    }
    fit.base_surface = &design_reference;
    fit.threads = options.threads;
    const auto fitted = geometry::fit_surface(scan_reference, fit);
    if (!fitted) return fail("map", options.scan_file + ": fitting RD: " + fitted.error().message);
    measured = fitted->surface;
    fit_json = {{"max_mm", fitted->max_mm},
                {"rms_mm", fitted->rms_mm},
                {"iterations", fitted->iterations},
                {"parameterization", geometry::to_string(fitted->used)}};
  }
  const geometry::FootpointSolver measured_solver(*measured);
  geometry::CorrespondenceOptions correspondence;
  correspondence.threads = options.threads;
  const auto grid =
      geometry::map_correspondences(measured_solver, rows, cols, a, b, correspondence);
  if (!grid) return fail("map", grid.error().message);
  const double ms = elapsed_ms(start);
  if (auto written = io::write_mapping_csv(*grid, options.out_file); !written) {
    return fail("map", written.error().message);
  }
  std::fprintf(stderr, "hullform map: %d x %d nodes in %s\n", rows, cols, options.out_file.c_str());

  int inside = 0, margin = 0, none = 0;
  double max_line_mm = 0;
  for (const auto& n : grid->nodes) {
    inside += n.kind == geometry::CorrespondenceCase::Inside;
    margin += n.kind == geometry::CorrespondenceCase::Margin;
    none += n.kind == geometry::CorrespondenceCase::None;
    if (n.kind != geometry::CorrespondenceCase::None)
      max_line_mm = std::max(max_line_mm, n.line_distance_mm);
  }
  ordered_json out;
  out["nodes"] = {rows, cols};
  out["inside"] = inside;
  out["margin"] = margin;
  out["none"] = none;
  out["max_line_distance_mm"] = max_line_mm;
  out["compare_rms_mm"] = registered->stats.rms_mm;
  out["compare_max_mm"] = registered->stats.max_mm;
  out["flipped"] = registered->flipped;
  out["dual_iterations"] = aligned->iterations;
  out["dual_converged"] = aligned->converged;
  out["dual_rms_mm"] = std::sqrt(aligned->mean_squares_mm2 / 2.0);
  out["fit"] = fit_json;
  out["reference_from_design"] = ordered_json::parse(matrix_rows(reference_from_design));
  out["reference_from_scan"] = ordered_json::parse(matrix_rows(aligned->reference_from_scan));
  out["elapsed_ms"] = ms;
  std::printf("%s\n", out.dump().c_str());
  return kExitOk;
}

}  // namespace hullform::tools
