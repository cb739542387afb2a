#include "hullform/plant/plant.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>
#include <string>

#include "hullform/core/units.hpp"
#include "vertical_rays.hpp"

namespace hullform::plant {
namespace {

using Vec2 = Eigen::Vector2d;

// === Options

std::optional<std::string> check_options(const PlantOptions& o) {
  std::ostringstream out;
  auto positive = [&](double value, const char* name) {
    if (!(value > 0 && std::isfinite(value))) out << name << " must be > 0 (is " << value << "); ";
  };
  auto within = [&](double value, double lo, double hi, const char* name) {
    if (!(value >= lo && value <= hi)) {
      out << name << " must be in [" << lo << ", " << hi << "] (is " << value << "); ";
    }
  };
  positive(o.thickness_mm, "thickness_mm");
  positive(o.target_edge_mm, "target_edge_mm");
  positive(o.youngs_modulus_mpa, "youngs_modulus_mpa");
  within(o.poisson_ratio, 0.0, 0.49, "poisson_ratio");
  positive(o.constants.efficiency, "constants.efficiency");
  within(o.constants.transverse_shrink_coeff, 0.0, 10.0, "constants.transverse_shrink_coeff");
  within(o.constants.angle_coeff, 0.0, 10.0, "constants.angle_coeff");
  within(o.constants.longitudinal_force_kn_per_j_mm, 0.0, 10.0,
         "constants.longitudinal_force_kn_per_j_mm");
  positive(o.constants.thermal_diffusivity_mm2_s, "constants.thermal_diffusivity_mm2_s");
  positive(o.constants.coil_width_mm, "constants.coil_width_mm");
  positive(o.constants.expansion_per_heat_mm3_j, "constants.expansion_per_heat_mm3_j");
  positive(o.truth.angle_gain, "truth.angle_gain");
  positive(o.truth.shrink_gain, "truth.shrink_gain");
  within(o.truth.scatter, 0.0, 1.0, "truth.scatter");
  within(o.truth.drift_per_pass, -0.5, 0.5, "truth.drift_per_pass");
  within(o.end_ramp_mm, 0.0, 1e4, "end_ramp_mm");
  within(o.end_start_factor, 0.0, 1.0, "end_start_factor");
  within(o.overlap_angle_factor, 0.0, 1.0, "overlap_angle_factor");
  within(o.longitudinal_curvature_ratio, -1.0, 1.0, "longitudinal_curvature_ratio");
  positive(o.solver.relative_tolerance, "solver.relative_tolerance");
  positive(o.intermediate_relative_tolerance, "intermediate_relative_tolerance");
  if (o.solver.max_iterations < 1) out << "solver.max_iterations must be >= 1; ";
  const std::string text = out.str();
  if (text.empty()) return std::nullopt;
  return "plant options: " + text.substr(0, text.size() - 2);
}

std::optional<std::string> check_pass(const forming::HeatingPass& p, std::size_t position) {
  std::ostringstream where;
  where << "pass " << position << " (index " << p.index << "): ";
  if (p.path_cell_mm.size() < 2) {
    return where.str() + "path_cell_mm has " + std::to_string(p.path_cell_mm.size()) +
           " vertices; need at least 2";
  }
  if (p.speed_mm_s.size() + 1 != p.path_cell_mm.size()) {
    return where.str() + "speed_mm_s has " + std::to_string(p.speed_mm_s.size()) + " entries for " +
           std::to_string(p.path_cell_mm.size()) + " path vertices; need " +
           std::to_string(p.path_cell_mm.size() - 1);
  }
  for (std::size_t k = 0; k < p.path_cell_mm.size(); ++k) {
    if (!p.path_cell_mm[k].allFinite()) {
      return where.str() + "path_cell_mm[" + std::to_string(k) + "] is not finite";
    }
  }
  for (std::size_t k = 0; k < p.speed_mm_s.size(); ++k) {
    if (!(p.speed_mm_s[k] > 0 && std::isfinite(p.speed_mm_s[k]))) {
      std::ostringstream out;
      out << where.str() << "speed_mm_s[" << k << "] = " << p.speed_mm_s[k] << "; must be > 0";
      return out.str();
    }
  }
  if (!(p.power_kw >= 0 && std::isfinite(p.power_kw))) {
    std::ostringstream out;
    out << where.str() << "power_kw = " << p.power_kw << "; must be >= 0";
    return out.str();
  }
  return std::nullopt;
}

// === Per-pass randomness: a pure function of (seed, pass number), so the k-th pass gets the
// same draw however the plant got there.
std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::array<double, 2> standard_normals(std::uint64_t seed, int pass_number) {
  std::mt19937_64 rng(splitmix64(seed ^ splitmix64(static_cast<std::uint64_t>(pass_number))));
  std::normal_distribution<double> normal(0.0, 1.0);
  const double a = normal(rng);
  return {a, normal(rng)};
}

// === Band geometry

// A small convex polygon in a segment's (along, across) coordinates.
struct Polygon {
  std::array<Vec2, 12> p;
  int n = 0;
};

// Keeps the part where direction . q <= limit (Sutherland-Hodgman, one edge).
void clip(Polygon& poly, const Vec2& direction, double limit) {
  Polygon out;
  for (int i = 0; i < poly.n; ++i) {
    const Vec2& a = poly.p[static_cast<std::size_t>(i)];
    const Vec2& b = poly.p[static_cast<std::size_t>((i + 1) % poly.n)];
    const double fa = direction.dot(a) - limit;
    const double fb = direction.dot(b) - limit;
    if (fa <= 0) out.p[static_cast<std::size_t>(out.n++)] = a;
    if ((fa < 0 && fb > 0) || (fa > 0 && fb < 0)) {
      out.p[static_cast<std::size_t>(out.n++)] = a + (fa / (fa - fb)) * (b - a);
    }
  }
  poly = out;
}

double polygon_area(const Polygon& poly) {
  double twice = 0.0;
  for (int i = 0; i < poly.n; ++i) {
    const Vec2& a = poly.p[static_cast<std::size_t>(i)];
    const Vec2& b = poly.p[static_cast<std::size_t>((i + 1) % poly.n)];
    twice += a.x() * b.y() - a.y() * b.x();
  }
  return 0.5 * std::abs(twice);
}

double point_segment_distance_sq(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * ab)).squaredNorm();
}

// The pass's path over the plate: short chords between vertical projections onto the top
// face, carried to the mid-surface, with the along-path distance of the cell-frame path.
struct BandSegment {
  Vec3 a, b;  // mid-surface points
  double s_a = 0, s_b = 0;
  int path_segment = 0;  // which segment of the pass (its speed)
  bool run_start = false;
  bool run_end = false;
};

// Area-weighted mean plane of the mid-surface: centroid and unit normal with z >= 0.
std::pair<Vec3, Vec3> mean_plane(const DiscreteShell& shell) {
  double area = 0.0;
  Vec3 centre = Vec3::Zero();
  std::vector<std::pair<Vec3, double>> samples;
  samples.reserve(shell.triangle_count());
  for (std::size_t t = 0; t < shell.triangle_count(); ++t) {
    const auto& tri = shell.triangles()[t];
    const Vec3 c = (shell.positions()[static_cast<std::size_t>(tri[0])] +
                    shell.positions()[static_cast<std::size_t>(tri[1])] +
                    shell.positions()[static_cast<std::size_t>(tri[2])]) /
                   3.0;
    const double a = shell.triangle_area(t);
    samples.emplace_back(c, a);
    centre += a * c;
    area += a;
  }
  centre /= area;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& [c, a] : samples) scatter += a * (c - centre) * (c - centre).transpose();
  Vec3 normal = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvectors().col(0);
  if (normal.z() < 0) normal = -normal;
  return {centre, normal};
}

}  // namespace

// === Construction

Plant::Plant(DiscreteShell shell, const SurfaceMesh& mesh, const Eigen::Isometry3d& cell_from_plate,
             const PlantOptions& options)
    : shell_(std::move(shell)),
      options_(options),
      cell_from_plate_(cell_from_plate),
      rows_(mesh.rows),
      columns_(mesh.columns),
      uv_(mesh.uv) {
  initial_side_up_ = mesh_side_up();
  level_normal_ = mean_plane(shell_).second;
  bed_z_mm_ = std::numeric_limits<double>::infinity();
  const std::vector<Vec3> normals = up_normals_cell();
  for (std::size_t i = 0; i < shell_.vertex_count(); ++i) {
    bed_z_mm_ =
        std::min(bed_z_mm_, (shell_.positions()[i] - 0.5 * options_.thickness_mm * normals[i]).z());
  }
}

Result<Plant> Plant::create(const geometry::BSplineSurface& plate,
                            const Eigen::Isometry3d& cell_from_plate, const PlantOptions& options) {
  if (auto problem = check_options(options)) return make_error(ErrorCode::InvalidConfig, *problem);
  SurfaceMesh mesh = mesh_surface(plate, options.target_edge_mm);
  if (mesh.mesh.vertices.size() > 2'000'000) {
    return make_error(ErrorCode::InvalidConfig,
                      "plant options: target_edge_mm = " + std::to_string(options.target_edge_mm) +
                          " gives " + std::to_string(mesh.mesh.vertices.size()) +
                          " vertices; use a longer edge");
  }
  const double min_area = 1e-6 * options.target_edge_mm * options.target_edge_mm;
  for (std::size_t t = 0; t < mesh.mesh.triangles.size(); ++t) {
    const auto& tri = mesh.mesh.triangles[t];
    const auto& v = mesh.mesh.vertices;
    const Vec3& p0 = v[static_cast<std::size_t>(tri[0])];
    const double area = 0.5 * (v[static_cast<std::size_t>(tri[1])] - p0)
                                  .cross(v[static_cast<std::size_t>(tri[2])] - p0)
                                  .norm();
    if (!(area > min_area)) {
      return make_error(
          ErrorCode::Unsupported,
          "plant: the plate surface meshes into a degenerate triangle near (u, v) = (" +
              std::to_string(mesh.uv[static_cast<std::size_t>(tri[0])].x()) + ", " +
              std::to_string(mesh.uv[static_cast<std::size_t>(tri[0])].y()) +
              ") (collapsed edge or fold)");
    }
  }
  for (Vec3& p : mesh.mesh.vertices) p = cell_from_plate * p;
  ShellMaterial material{options.thickness_mm, options.youngs_modulus_mpa, options.poisson_ratio};
  DiscreteShell shell(mesh.mesh, material);
  return Plant(std::move(shell), mesh, cell_from_plate, options);
}

// === Shape

double Plant::mesh_side_up() const {
  double up = 0.0;
  for (std::size_t t = 0; t < shell_.triangle_count(); ++t) {
    up += shell_.triangle_area(t) * shell_.triangle_normal(t).z();
  }
  return up >= 0 ? 1.0 : -1.0;
}

bool Plant::initial_face_up() const { return mesh_side_up() == initial_side_up_; }

std::vector<Vec3> Plant::vertices_plate() const {
  const Eigen::Isometry3d plate_from_cell = cell_from_plate_.inverse();
  std::vector<Vec3> out;
  out.reserve(shell_.vertex_count());
  for (const Vec3& p : shell_.positions()) out.push_back(plate_from_cell * p);
  return out;
}

std::vector<Vec3> Plant::up_normals_cell() const {
  std::vector<Vec3> normals = shell_.vertex_normals();
  const double side = mesh_side_up();
  for (Vec3& n : normals) n *= side;
  return normals;
}

std::vector<Vec3> Plant::top_face_cell() const {
  std::vector<Vec3> top = up_normals_cell();
  for (std::size_t i = 0; i < top.size(); ++i) {
    top[i] = shell_.positions()[i] + 0.5 * options_.thickness_mm * top[i];
  }
  return top;
}

void Plant::settle_on_bed() {
  const auto [centre, normal] = mean_plane(shell_);
  const Eigen::Isometry3d level = Eigen::Translation3d(centre) *
                                  Eigen::Quaterniond::FromTwoVectors(normal, level_normal_) *
                                  Eigen::Translation3d(-centre);
  shell_.transform(level);
  cell_from_plate_ = level * cell_from_plate_;
  const std::vector<Vec3> normals = up_normals_cell();
  double lowest = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < shell_.vertex_count(); ++i) {
    lowest =
        std::min(lowest, (shell_.positions()[i] - 0.5 * options_.thickness_mm * normals[i]).z());
  }
  const Eigen::Isometry3d lift(Eigen::Translation3d(0.0, 0.0, bed_z_mm_ - lowest));
  shell_.transform(lift);
  cell_from_plate_ = lift * cell_from_plate_;
}

void Plant::turn_over() {
  Eigen::AlignedBox3d box;
  for (const Vec3& p : shell_.positions()) box.extend(p);
  const Vec3 middle = box.center();
  const Eigen::Isometry3d flip = Eigen::Translation3d(middle) *
                                 Eigen::AngleAxisd(std::numbers::pi, Vec3::UnitX()) *
                                 Eigen::Translation3d(-middle);
  shell_.transform(flip);
  cell_from_plate_ = flip * cell_from_plate_;
  level_normal_ = -(flip.linear() * level_normal_);  // back on the bed's side (z > 0)
  settle_on_bed();
}

void Plant::move_on_bed(double dx_mm, double dy_mm, double yaw_deg) {
  Eigen::AlignedBox3d box;
  for (const Vec3& p : shell_.positions()) box.extend(p);
  const Vec3 middle(box.center().x(), box.center().y(), 0.0);
  const Eigen::Isometry3d move = Eigen::Translation3d(middle + Vec3(dx_mm, dy_mm, 0.0)) *
                                 Eigen::AngleAxisd(deg_to_rad(yaw_deg), Vec3::UnitZ()) *
                                 Eigen::Translation3d(-middle);
  shell_.transform(move);
  cell_from_plate_ = move * cell_from_plate_;
  level_normal_ = move.linear() * level_normal_;
}

// === Heating

namespace {

tl::unexpected<Error> not_converged(const ShellSolveReport& s, const std::string& what) {
  std::ostringstream out;
  out << "plant: equilibrium did not converge " << what << " (" << s.iterations
      << " iterations, residual " << s.final_residual_n << " N of " << s.initial_residual_n
      << " N)";
  return make_error(ErrorCode::Internal, out.str());
}

}  // namespace

Result<HeatReport> Plant::heat(const forming::HeatingJob& job) {
  for (std::size_t i = 0; i < job.passes.size(); ++i) {
    if (auto problem = check_pass(job.passes[i], i)) {
      return make_error(ErrorCode::InvalidInput, "heating job '" + job.plate_id + "': " + *problem);
    }
  }
  HeatReport report;
  begin_job();
  for (std::size_t i = 0; i < job.passes.size(); ++i) {
    auto response = heat_pass(job.passes[i], i + 1 == job.passes.size());
    if (!response) return tl::unexpected(response.error());
    report.newton_iterations += response->solve.iterations;
    report.factorizations += response->solve.factorizations;
    report.passes.push_back(*response);
  }
  auto job_solve = end_job();
  if (!job_solve) return tl::unexpected(job_solve.error());
  report.job_solve = *job_solve;
  report.newton_iterations += job_solve->iterations;
  report.factorizations += job_solve->factorizations;
  return report;
}

void Plant::begin_job() {
  job_open_ = true;
  job_heated_share_.assign(shell_.triangle_count(), 0.0);
  // The job ends in equilibrium to the full tolerance, relative to the largest pass load.
  job_load_scale_n_ = 0.0;
  job_at_final_tolerance_ = true;
}

Result<PassResponse> Plant::heat_pass(const forming::HeatingPass& pass, bool last) {
  if (auto problem = check_pass(pass, static_cast<std::size_t>(std::max(pass.index, 0)))) {
    return make_error(ErrorCode::InvalidInput, "heating pass: " + *problem);
  }
  if (!job_open_) begin_job();
  PassResponse response = apply_pass(pass, job_heated_share_);
  if (options_.schedule == SolveSchedule::AfterEachPass && response.triangles_heated > 0) {
    ShellSolveOptions solver = options_.solver;
    if (!last) {
      solver.relative_tolerance =
          std::max(solver.relative_tolerance, options_.intermediate_relative_tolerance);
    }
    response.solve = shell_.solve(solver);
    if (!response.solve.converged)
      return not_converged(response.solve, "after pass " + std::to_string(pass.index));
    job_load_scale_n_ = std::max(job_load_scale_n_, response.solve.initial_residual_n);
    job_at_final_tolerance_ = last;
    settle_on_bed();
  }
  return response;
}

Result<ShellSolveReport> Plant::end_job() {
  ShellSolveReport solve;
  const bool open = job_open_;
  job_open_ = false;
  if (open && (options_.schedule == SolveSchedule::OncePerJob || !job_at_final_tolerance_)) {
    ShellSolveOptions solver = options_.solver;
    solver.reference_residual_n = job_load_scale_n_;  // 0 for OncePerJob: its own start
    solve = shell_.solve(solver);
    if (!solve.converged) return not_converged(solve, "at the end of the job");
    settle_on_bed();
  }
  return solve;
}

PassResponse Plant::apply_pass(const forming::HeatingPass& pass,
                               std::vector<double>& heated_share) {
  PassResponse out;
  out.index = pass.index;
  const double h = options_.thickness_mm;
  const PlantTruth& truth = options_.truth;

  // The truth for this pass: gains, a lognormal draw, the drift so far.
  const auto z = standard_normals(truth.seed, passes_run_);
  const double drift = std::pow(1.0 + truth.drift_per_pass, passes_run_);
  ++passes_run_;
  out.angle_multiplier = truth.angle_gain * std::exp(truth.scatter * z[0]) * drift;
  out.shrink_multiplier = truth.shrink_gain * std::exp(truth.scatter * z[1]) * drift;
  ProcessConstants constants = options_.constants;
  constants.angle_coeff *= out.angle_multiplier;
  constants.transverse_shrink_coeff *= out.shrink_multiplier;
  constants.longitudinal_force_kn_per_j_mm *= out.shrink_multiplier;
  if (pass.heating_time_s() > 0) {
    const double mean_speed = pass.length_mm() / pass.heating_time_s();
    const InherentDeformation mean = inherent_deformation(constants, h, mean_speed, pass.power_kw);
    out.angle_deg = rad_to_deg(mean.angle_rad);
    out.transverse_shrink_mm = mean.transverse_shrink_mm;
  }
  if (pass.power_kw <= 0) return out;
  std::vector<InherentDeformation> per_segment;
  double widest_band = 0.0;
  for (double speed : pass.speed_mm_s) {
    per_segment.push_back(inherent_deformation(constants, h, speed, pass.power_kw));
    widest_band = std::max(widest_band, per_segment.back().band_width_mm);
  }

  // Project the path vertically onto the top face, a few mm at a time.
  const std::vector<Vec3> top = top_face_cell();
  const VerticalRays rays(top, shell_.triangles());
  const std::vector<Vec3>& mid = shell_.positions();
  struct Sample {
    std::optional<Vec3> mid;
    double s = 0.0;
    int segment = 0;
  };
  std::vector<Sample> samples;
  const double step_mm = std::clamp(0.25 * options_.target_edge_mm, 1.0, 5.0);
  double s_start_of_segment = 0.0;
  for (std::size_t k = 0; k + 1 < pass.path_cell_mm.size(); ++k) {
    const Vec3& a = pass.path_cell_mm[k];
    const Vec3& b = pass.path_cell_mm[k + 1];
    const double length = (b - a).norm();
    const int pieces = std::max(1, static_cast<int>(std::ceil(length / step_mm)));
    for (int j = (k == 0 ? 0 : 1); j <= pieces; ++j) {
      const double t = static_cast<double>(j) / pieces;
      const Vec3 q = a + t * (b - a);
      Sample sample;
      sample.s = s_start_of_segment + t * length;
      sample.segment = static_cast<int>(k);
      if (const auto hit = rays.cast_down(q.x(), q.y())) {
        const auto& tri = shell_.triangles()[hit->triangle];
        sample.mid = hit->barycentric(0) * mid[static_cast<std::size_t>(tri[0])] +
                     hit->barycentric(1) * mid[static_cast<std::size_t>(tri[1])] +
                     hit->barycentric(2) * mid[static_cast<std::size_t>(tri[2])];
      }
      samples.push_back(sample);
    }
    s_start_of_segment += length;
  }
  std::vector<BandSegment> band;
  for (std::size_t i = 0; i + 1 < samples.size(); ++i) {
    if (!samples[i].mid || !samples[i + 1].mid) continue;
    if ((*samples[i + 1].mid - *samples[i].mid).norm() < 1e-9) continue;
    BandSegment seg;
    seg.a = *samples[i].mid;
    seg.b = *samples[i + 1].mid;
    seg.s_a = samples[i].s;
    seg.s_b = samples[i + 1].s;
    seg.path_segment = samples[i + 1].segment;
    seg.run_start = i == 0 || !samples[i - 1].mid;
    seg.run_end = i + 2 >= samples.size() || !samples[i + 2].mid;
    band.push_back(seg);
  }
  if (band.empty()) return out;
  // A closed path wholly on the plate has no ends to clip.
  if (samples.front().mid && samples.back().mid && band.front().run_start && band.back().run_end &&
      (*samples.front().mid - *samples.back().mid).norm() < 1e-6) {
    band.front().run_start = false;
    band.back().run_end = false;
  }
  out.on_plate = true;
  double s_first = std::numeric_limits<double>::infinity();
  double s_last = -s_first;
  Eigen::AlignedBox3d reach;
  for (const BandSegment& seg : band) {
    out.path_on_plate_mm += seg.s_b - seg.s_a;
    s_first = std::min(s_first, seg.s_a);
    s_last = std::max(s_last, seg.s_b);
    reach.extend(seg.a);
    reach.extend(seg.b);
  }

  // Heated face relative to the mesh's own normal side.
  const double heated_side = mesh_side_up() * (pass.side == forming::PlateSide::Top ? 1.0 : -1.0);
  const double youngs_modulus = options_.youngs_modulus_mpa;
  std::vector<double> share_now(shell_.triangle_count(), 0.0);
  for (std::size_t t = 0; t < shell_.triangle_count(); ++t) {
    const auto& tri = shell_.triangles()[t];
    const std::array<Vec3, 3> x{mid[static_cast<std::size_t>(tri[0])],
                                mid[static_cast<std::size_t>(tri[1])],
                                mid[static_cast<std::size_t>(tri[2])]};
    const Vec3 centroid = (x[0] + x[1] + x[2]) / 3.0;
    double radius = 0.0;
    for (const Vec3& p : x) radius = std::max(radius, (p - centroid).norm());
    if (reach.exteriorDistance(centroid) > 0.5 * widest_band + radius) continue;
    std::size_t nearest = 0;
    double nearest_sq = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < band.size(); ++k) {
      const double d = point_segment_distance_sq(centroid, band[k].a, band[k].b);
      if (d < nearest_sq) {
        nearest_sq = d;
        nearest = k;
      }
    }
    const BandSegment& seg = band[nearest];
    const InherentDeformation& deformation =
        per_segment[static_cast<std::size_t>(seg.path_segment)];
    const double half_band = 0.5 * deformation.band_width_mm;
    if (std::sqrt(nearest_sq) > half_band + radius) continue;

    // The triangle in the segment's (along, across) frame, clipped to the band.
    const Vec3 normal = shell_.triangle_normal(t);
    const Vec3 chord = seg.b - seg.a;
    const double chord_length = chord.norm();
    const Vec3 along = (chord - chord.dot(normal) * normal).normalized();
    const Vec3 across = normal.cross(along);
    Polygon poly;
    for (const Vec3& p : x)
      poly.p[static_cast<std::size_t>(poly.n++)] =
          Vec2((p - seg.a).dot(along), (p - seg.a).dot(across));
    const double full_area = polygon_area(poly);
    clip(poly, Vec2(0, 1), half_band);
    clip(poly, Vec2(0, -1), half_band);
    if (seg.run_start) clip(poly, Vec2(-1, 0), 0.0);
    if (seg.run_end) clip(poly, Vec2(1, 0), chord_length);
    const double share = poly.n >= 3 ? polygon_area(poly) / full_area : 0.0;
    if (share <= 1e-12) continue;

    // Edge effect, from where the centroid lies along the path.
    const double along_chord = std::clamp((centroid - seg.a).dot(along), 0.0, chord_length);
    const double s = seg.s_a + (seg.s_b - seg.s_a) * along_chord / chord_length;
    double ramp = 1.0;
    if (options_.end_ramp_mm > 0) {
      const double from_end = std::min(s - s_first, s_last - s);
      ramp = options_.end_start_factor + (1.0 - options_.end_start_factor) *
                                             std::clamp(from_end / options_.end_ramp_mm, 0.0, 1.0);
    }
    const double overlap =
        1.0 - (1.0 - options_.overlap_angle_factor) * std::min(1.0, heated_share[t]);
    const double b = deformation.band_width_mm;
    const double strain_across = -deformation.transverse_shrink_mm / b;
    const double strain_along = -deformation.longitudinal_force_n / (youngs_modulus * b * h);
    // The along-line curvature is held back by the flat plate either side of the band and,
    // through Poisson's ratio, adds nu * kappa_par across it; scaling kappa_perp makes the fold
    // of a long line the constant theta.
    const double curvature_across =
        heated_side * deformation.angle_rad /
        (b * (1.0 + options_.poisson_ratio * options_.longitudinal_curvature_ratio));
    const double curvature_along = options_.longitudinal_curvature_ratio * curvature_across;
    const Eigen::Matrix3d across_across = across * across.transpose();
    const Eigen::Matrix3d along_along = along * along.transpose();
    const double weight = share * ramp;
    shell_.add_inherent_deformation(
        t, weight * (strain_across * across_across + strain_along * along_along),
        weight * overlap * (curvature_across * across_across + curvature_along * along_along));
    share_now[t] = share;
    ++out.triangles_heated;
  }
  for (std::size_t t = 0; t < share_now.size(); ++t)
    heated_share[t] = std::max(heated_share[t], share_now[t]);
  return out;
}

}  // namespace hullform::plant
