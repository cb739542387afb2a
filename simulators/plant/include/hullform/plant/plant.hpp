#pragma once
/// \file
/// The plate plant: the physical truth the closed forming loop is tested against. A plate on
/// the bed of the cell, modelled as a discrete elastic shell (shell.hpp); a heating job leaves
/// inherent strain and curvature in a band along each pass, from the plant's own constants
/// (process.hpp, scattered per pass, optionally drifting), and the plate then takes its
/// elastic equilibrium; a scan returns points on its top face as a gantry scanner sees them.
///
/// It knows nothing of the planner: it links only the plain job types (hullform::job,
/// forming/job.hpp).
/// Frames: `cell` (bed: X along the gantry, Z up) and `plate` (the frame of the initial
/// surface). Millimetres, seconds, kilowatts, degrees at the boundary.
///
/// How a pass is applied (shared/research/line-heating.md §5(b)):
///  - the cell-frame path is sampled every few mm and projected vertically onto the plate's
///    current top face; parts that miss the plate do nothing;
///  - per segment speed v: Q = eta P / v, d = 2 sqrt(kappa_th w_c / v), b = max(w_c, 2d),
///    delta_T, theta and F = k_L Q from process.hpp with the true constants;
///  - every triangle gets the share f of its area that lies within b/2 of the path (exact
///    clipping against the nearest path segment, so the band's integral does not depend on
///    the mesh) of eps*_perp = -delta_T / b, eps*_par = -F / (E b h), kappa*_perp = theta /
///    (b (1 + nu r)) toward the heated face and kappa*_par = r kappa*_perp (r = 0.1): the plate
///    either side of a long line holds kappa*_par back, which through Poisson's ratio adds
///    nu r kappa*_perp across the line, so the line's fold is theta;
///  - all of it ramps from end_start_factor at the ends of the path's on-plate part to 1 at
///    end_ramp_mm from them; the curvature is multiplied by overlap_angle_factor (blended
///    by area share) where the band covers a band already heated earlier in the same job.
/// Equilibrium is solved after every pass by default, so later passes land on the plate as it
/// is by then (between passes to intermediate_relative_tolerance, the last to the full one;
/// the factorisation carries over from pass to pass), or once per job: ten passes on the
/// sample plate at 20 mm take 0.75 s against 0.30 s CPU and end within 0.07 mm of each other.
/// After each solve the plate is put back on the bed (see turn_over()).

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/forming/job.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/plant/process.hpp"
#include "hullform/plant/shell.hpp"

namespace hullform::plant {

/// A structured triangle mesh of a surface over its parameter domain.
struct SurfaceMesh {
  TriangleMesh mesh;
  int rows = 0;                    ///< nodes along u
  int columns = 0;                 ///< nodes along v; node (i, j) is vertex i * columns + j
  std::vector<geometry::Vec2> uv;  ///< parameters of every vertex
};

/// Meshes `surface` with edges close to target_edge_mm (at least 2 cells each way): nodes at
/// even arc length along the domain's middle iso-curves, every grid cell split along the same
/// diagonal (a translation-invariant pattern keeps the mid-edge curvature operator
/// consistent). Triangles are oriented with the surface normal S_u x S_v.
[[nodiscard]] SurfaceMesh mesh_surface(const geometry::BSplineSurface& surface,
                                       double target_edge_mm);

/// When the plant solves for equilibrium during a job.
enum class SolveSchedule { AfterEachPass, OncePerJob };

struct PlantOptions {
  double thickness_mm = 29.0;
  /// Mesh edge length. The narrowest band is the coil width (50 mm by default); 16 mm puts
  /// three elements across it.
  double target_edge_mm = 16.0;
  double youngs_modulus_mpa = 206000.0;
  double poisson_ratio = 0.3;
  ProcessConstants constants;  ///< nominal constants; the truth is these times truth's gains
  PlantTruth truth;
  double end_ramp_mm = 75.0;      ///< length of the end-of-path ramp; 0 = no edge effect
  double end_start_factor = 0.5;  ///< effect at the very end of a path, relative to mid-path
  double overlap_angle_factor = 0.7;
  double longitudinal_curvature_ratio = 0.1;  ///< kappa*_par / kappa*_perp
  SolveSchedule schedule = SolveSchedule::AfterEachPass;
  /// The equilibrium a job ends in (and every solve of OncePerJob).
  ShellSolveOptions solver;
  /// The solves between passes (AfterEachPass) only place the next pass on the plate as
  /// it is: 1e-4 of a pass's load leaves positions within a micrometre or so, at a third of
  /// the cost. The job's last pass is solved to `solver`'s tolerance.
  double intermediate_relative_tolerance = 1e-4;
};

/// What the plant did with one pass: the true response it applied, for reports and for
/// checking a calibration against the truth.
struct PassResponse {
  int index = 0;                   ///< the pass's index field
  bool on_plate = false;           ///< some of the path lies over the plate
  double path_on_plate_mm = 0.0;   ///< length of the path's parts over the plate (cell frame)
  double angle_multiplier = 1.0;   ///< angle_gain x scatter x drift applied to C_theta
  double shrink_multiplier = 1.0;  ///< shrink_gain x scatter x drift applied to C_T and k_L
  /// The true fold angle and width loss away from the path's ends, at the pass's time-mean
  /// speed, before any overlap reduction.
  double angle_deg = 0.0;
  double transverse_shrink_mm = 0.0;
  std::size_t triangles_heated = 0;
  ShellSolveReport solve;  ///< the solve after this pass (AfterEachPass)
};

struct HeatReport {
  std::vector<PassResponse> passes;
  /// The solve at the end of the job: OncePerJob, or AfterEachPass when the last pass
  /// missed the plate (the passes before it were solved to the intermediate tolerance).
  ShellSolveReport job_solve;
  int newton_iterations = 0;  ///< over the whole job
  int factorizations = 0;
};

/// The gantry scanner: straight profiles along the bed's X, one every spacing_mm in Y.
struct ScannerOptions {
  double spacing_mm = 10.0;         ///< between profiles (Y) and between points (X)
  double point_spacing_mm = 0.0;    ///< along a profile, when different; 0 = spacing_mm
  double noise_mm = 0.2;            ///< Gaussian sigma along the line of sight (Z)
  double dropout_fraction = 0.01;   ///< share of points on the plate that are not returned
  double outlier_fraction = 0.001;  ///< share of returned points lifted by outlier_min..max_mm
  double outlier_min_mm = 5.0;
  double outlier_max_mm = 50.0;
};

/// An organised scan: profile by profile in increasing Y, each in increasing X. Grid point
/// (row r, column c) is at x0_mm + c * point_spacing_mm, y0_mm + r * line_spacing_mm; points
/// exist only where the line of sight meets the plate and no dropout took them.
struct PlantScan {
  std::vector<Vec3> points_cell_mm;
  std::vector<std::size_t> profile_offsets;  ///< profile r is [offsets[r], offsets[r + 1])
  std::vector<int> columns;                  ///< grid column of every point
  double x0_mm = 0.0;
  double y0_mm = 0.0;
  double point_spacing_mm = 0.0;
  double line_spacing_mm = 0.0;
  std::size_t dropouts = 0;
  std::size_t outliers = 0;
  [[nodiscard]] std::size_t profile_count() const {
    return profile_offsets.empty() ? 0 : profile_offsets.size() - 1;
  }
};

class Plant {
 public:
  /// A stress-free plate in the shape of `plate` (plate frame), placed on the bed by
  /// `cell_from_plate`; the lowest point of its bottom face marks the bed height it keeps.
  /// Errors: options out of range (InvalidConfig), a surface that meshes into degenerate
  /// triangles (Unsupported).
  [[nodiscard]] static Result<Plant> create(const geometry::BSplineSurface& plate,
                                            const Eigen::Isometry3d& cell_from_plate,
                                            const PlantOptions& options = {});

  /// Runs the job's passes in order: `top` heats the face that is up now, `bottom` the face
  /// that is down (it bends the plate the other way). The plant's own thickness and
  /// constants are used; the job's thickness and predictions are ignored. A job asking for
  /// `turn_over_after` is not turned here: the caller turns the plate (turn_over()), as the
  /// cell's crane does. Every pass is checked before any is run (InvalidInput naming the
  /// pass and field); a solve that does not converge is an Internal error.
  [[nodiscard]] Result<HeatReport> heat(const forming::HeatingJob& job);

  /// The same pass by pass, as a heating head runs a job: heat_pass() for each pass in
  /// order (`last` for the job's last one), then end_job(). The plate ends exactly as heat()
  /// leaves it for the same passes (same overlap bookkeeping, same solves). A pass cut short
  /// is simply a shorter pass. Errors as heat().
  [[nodiscard]] Result<PassResponse> heat_pass(const forming::HeatingPass& pass, bool last);
  [[nodiscard]] Result<ShellSolveReport> end_job();

  /// Turns the plate over: 180 degrees about the bed's X axis through the plate's middle,
  /// back down onto the bed (the face that was down is up). cell_from_plate() follows.
  /// After every solve and turn-over the plate rests on the bed: its mean plane (area
  /// weighted) keeps the orientation it had at the start, which for a plate lying flat is a
  /// plate resting on its own middle, and its lowest point is at the bed height.
  void turn_over();

  /// Moves the plate on the bed as a crane would, without turning it: by (dx_mm, dy_mm) and
  /// yaw_deg about the vertical through the middle of its bounding box. Its shape and bed
  /// height stay; cell_from_plate() follows.
  void move_on_bed(double dx_mm, double dy_mm, double yaw_deg);

  /// Scans the top face. Deterministic for a seed; the same seed gives the same dropouts and
  /// outliers whatever the noise. Errors: spacing <= 0, fractions outside [0, 1], negative
  /// noise, outlier range reversed, or more than 2e7 grid points (InvalidInput).
  [[nodiscard]] Result<PlantScan> scan(const ScannerOptions& options, std::uint64_t seed) const;

  // === The current shape
  /// Mid-surface vertices in the cell frame.
  [[nodiscard]] const std::vector<Vec3>& vertices_cell() const { return shell_.positions(); }
  /// The same in the plate frame (cell_from_plate()^-1).
  [[nodiscard]] std::vector<Vec3> vertices_plate() const;
  [[nodiscard]] const std::vector<std::array<int, 3>>& triangles() const {
    return shell_.triangles();
  }
  /// Unit vertex normals toward the face that is up now (cell frame).
  [[nodiscard]] std::vector<Vec3> up_normals_cell() const;
  /// Top-face points over every vertex: mid-surface + h/2 along up_normals_cell().
  [[nodiscard]] std::vector<Vec3> top_face_cell() const;
  /// Maps the plate frame into the cell frame: the initial placement, then every turn-over
  /// and settling on the bed (the deformation itself is in the plate frame's coordinates).
  [[nodiscard]] const Eigen::Isometry3d& cell_from_plate() const { return cell_from_plate_; }
  /// True while the face that was up at the start is up (false after an odd number of turns).
  [[nodiscard]] bool initial_face_up() const;
  [[nodiscard]] int rows() const { return rows_; }
  [[nodiscard]] int columns() const { return columns_; }
  [[nodiscard]] const std::vector<geometry::Vec2>& vertex_uv() const { return uv_; }
  [[nodiscard]] const DiscreteShell& shell() const { return shell_; }
  [[nodiscard]] const PlantOptions& options() const { return options_; }
  /// Passes run so far (the drift's pass counter).
  [[nodiscard]] int passes_run() const { return passes_run_; }

 private:
  Plant(DiscreteShell shell, const SurfaceMesh& mesh, const Eigen::Isometry3d& cell_from_plate,
        const PlantOptions& options);
  /// +1 when the mesh's own normal side is up, -1 when it is down.
  [[nodiscard]] double mesh_side_up() const;
  PassResponse apply_pass(const forming::HeatingPass& pass, std::vector<double>& heated_share);
  /// Puts the plate back on the bed after it changed shape: its mean plane turned back to
  /// the orientation it had at the start, its lowest point at the bed height.
  void settle_on_bed();
  void begin_job();

  DiscreteShell shell_;
  PlantOptions options_;
  Eigen::Isometry3d cell_from_plate_ = Eigen::Isometry3d::Identity();
  double bed_z_mm_ = 0.0;
  Vec3 level_normal_ = Vec3::UnitZ();  ///< the mean plane's normal on the bed (z > 0)
  double initial_side_up_ = 1.0;
  int rows_ = 0;
  int columns_ = 0;
  std::vector<geometry::Vec2> uv_;
  int passes_run_ = 0;
  // The job heat_pass() is in: overlap shares, the largest pass load, whether the last solve
  // was to the full tolerance.
  bool job_open_ = false;
  std::vector<double> job_heated_share_;
  double job_load_scale_n_ = 0.0;
  bool job_at_final_tolerance_ = true;
};

}  // namespace hullform::plant
