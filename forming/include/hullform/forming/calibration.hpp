#pragma once
/// \file
/// Calibration of the process model from the cell's own response (research note §5(a)9):
/// after a job has run and the plate has been rescanned, compare the curvature change and
/// the shrinkage each pass actually produced over its heated band with what the model
/// predicted, and move the constants toward what was observed.
///
/// A pass's band is the strip it serves: halfway to the nearest parallel pass on each side
/// (found at the pass's middle), and the rest of its spacing on a side without one (an
/// outer line also serves the strip to the plate edge); up to half a spacing past its ends.
/// Each node takes part with the share of its width across the pass inside the band, so the
/// weights across a band add up to its width whatever the node spacing (a node on the border
/// of two bands is shared). Over the bands:
///
///   observed curvature   fᵀ(Δκ_before − Δκ_after)f    predicted  ±θ(v) / spacing
///   observed strain      fᵀ(E_before − E_after)f       predicted  −δ_T(v) / spacing
///
/// with f across the path and θ, δ_T at the speed of the segment that heated the node. Each
/// pass gives its weighted least-squares ratio Σ w obs·pred / Σ w pred²; r is their median
/// weighted by Σ w pred² (the pooled least-squares ratio when the passes agree, unmoved by a
/// few passes the scan sees badly, as next to the plate edge where smoothing across a fold
/// overstates it).
///
/// By default the predicted curvature is the plate's own answer instead (structural_prediction):
/// the planner's shell model of the scanned plate (response.hpp) is loaded with every pass's
/// inherent curvature, shrinkage and tendon strain in its heated band b = max(w_c, 2d) — ramped
/// near the path's ends, reduced where it crosses a band heated earlier in the job — and its
/// after-shape is analysed like a scan; r is then the observed over the predicted fold over
/// all the used passes' bands, Σ w obs / Σ w pred, pooled because two scans mapped with
/// slightly different poses move fold between neighbouring bands (per pass the twisted
/// plate's first job read 0.42-2.7, pooled 1.06; over five scenarios and five seeds the
/// median of the passes left 15 of 20 learning runs nearer the plant than they started, the
/// pooled fold 20 of 20). C ← C (1 − λ + λ r), with λ = 0.5, the step bounded to ±30 %; a
/// ratio outside [1/1.6, 1.6] (no plant 10-30 % off gives it: in bench/forming a 2.7 m bowl
/// read 0.36 and a 3.1 m hull strip 3.95, which drove C_θ away from the plant) or a plate
/// prediction that did not settle leaves the constant alone; passes
/// with fewer than three band nodes, and updates whose predicted signal is below a floor,
/// are left out; a ratio ≤ 0 (no change at all, or the plate changed the other way: the
/// heater did not fire, or the scans are inconsistent, e.g. a turn-over registered with the
/// wrong face up) is no evidence about the constants and changes nothing.
///
/// C_T is learned from the plate's outline (shrink_from_outline): the scan sees the whole
/// plate up to its edges, and the job's shrinkage shortens it. The mid-surface area inside the
/// outline (plate_area: the scanned face's area taken to the mid-surface with its curvature,
/// so bending, which stretches one face and shortens the other, leaves it alone) changes by
/// the trace of the job's inherent strain over the plate, Σ_k tr(ε*_k) A_k — a free plate's
/// elastic strains average out — which only C_T and k_L scale: r_T = ΔA observed / ΔA
/// predicted, told apart from bending by construction. The update is used only when the
/// predicted change is at least min_outline_sigmas times the 1σ of the measured change (where
/// the scan's raster cuts the outline), r_T passes the same bounds as C_θ's ratio, and both
/// scans saw the same face (OutlineChange::same_face); its step is weighted by how far the
/// scans resolve the change.
///
/// η is never updated: the model has it only in the products η C_θ and η C_T, so a scan
/// cannot separate it from them even when the power varies. Shrinkage is poorly observable
/// through the mapping (the points d follow the lines a_i b_i, not the material), so its
/// strain-based update is off unless asked for.

#include <optional>
#include <span>
#include <string>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/forming/job.hpp"
#include "hullform/forming/process_model.hpp"
#include "hullform/forming/response.hpp"
#include "hullform/forming/strain.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/geometry/footpoint.hpp"
#include "hullform/geometry/mapping_grid.hpp"

namespace hullform::forming {

/// The plate's mid-surface area inside its outline, as one scan sees it (plate_area()).
struct PlateArea {
  double area_mm2 = 0.0;
  /// 1σ of area_mm2 from where the scan's raster cuts the outline (each cell the outline
  /// crosses is counted whole or not at all).
  double sigma_mm2 = 0.0;
  int profiles = 0;  ///< scan profiles (rows of constant cell Y) over the plate
  /// The scanned face's own area inside the outline: area_mm2 differs from it by the offset
  /// to the mid-surface, which rests on RD's curvature.
  double face_area_mm2 = 0.0;
};

/// The mid-surface area of the plate a raster scan saw: the scan points (cell frame, profiles
/// along X at constant Y, as the gantry and the plant take them), their footpoints on RD
/// (`on_rd`, RD in the frame `rd_from_cell` takes the scan to), a thickness. Each profile's
/// run from its first to its last point counts its cells whole (a dropout inside is filled);
/// a cell stands for Δx Δy of the cell's XY plane, taken to the scanned face by the slope
/// and to the mid-surface, half a thickness into the plate, by RD's principal curvatures:
/// dA_mid = dA_face (1 − d k₁)(1 − d k₂). InvalidInput when the sizes differ, the thickness
/// is not positive, or fewer than three profiles of three points are found.
[[nodiscard]] Result<PlateArea> plate_area(std::span<const geometry::Vec3> scan_cell_mm,
                                           std::span<const geometry::Footpoint> on_rd,
                                           const geometry::BSplineSurface& rd,
                                           const Eigen::Isometry3d& rd_from_cell,
                                           double thickness_mm);

/// The outline areas of the scans before and after a job.
struct OutlineChange {
  PlateArea before;
  PlateArea after;
  /// Both scans saw the same face (no turn-over between them). Across a turn-over the whole
  /// offset to the mid-surface enters the change, and RD's curvature gets it wrong by more
  /// than a job's shrinkage: in the shipped scenarios the jobs followed by a turn-over read
  /// 1.12-1.27 of the predicted shrinkage where the plant gave 0.85-1.2 times the model (the
  /// sample plate 1.15 against 0.85), those without one 0.78-0.85 against 0.8. So only
  /// same-face pairs are used.
  bool same_face = true;
};

struct CalibrationOptions {
  double learning_rate = 0.5;  ///< λ
  /// A ratio outside [1 / max_ratio, max_ratio] is rejected (the constant is left alone), not
  /// clamped: no plant is that far off its model, so the scans disagree with the model about
  /// something else. 1.6: the offline runs' plants are 10-30 % off.
  double max_ratio = 1.6;
  int min_band_nodes = 3;  ///< a pass with fewer band nodes is not used
  /// No C_θ update when the predicted curvature change over the bands is smaller (RMS).
  double min_curvature_signal_per_m = 0.01;
  /// No C_T update when the predicted strain over the bands is smaller (RMS).
  double min_strain_signal = 5e-5;
  /// Off by default: through the mapping grid the shrinkage a pass made hardly shows (the
  /// points d follow the lines a_i b_i, not the material). In the offline loop on a
  /// cylinder target every C_T update observed about no shrinkage and hit the lower clamp,
  /// against a plant 0.8 times the model. Turn it on when d follows the material (markers,
  /// or a mapping that tracks it), as in the synthetic tests.
  bool update_shrink = false;
  /// Learn C_T from the shape instead (structural_prediction only): the plate model answers
  /// the job's membrane load (shrinkage across and along the lines) with a change of shape of
  /// its own, which the scans see as curvature change. The observed change over the bands is
  /// fitted as r_θ × the bending load's answer + r_T × the membrane load's; C_T and k_L move
  /// by r_T together (the shape answers their sum), and C_θ by the fold the bending part made.
  /// The fit is used only when the scan can support it: the two answers are not alike
  /// (|correlation| ≤ max_shape_correlation) and r_T's 1σ from the residual is at most
  /// max_membrane_sigma; else C_T is left alone and the note says why.
  bool shrink_from_shape = false;
  /// Learn C_T (and k_L with it) from the change of the plate's mid-surface area between the
  /// scans (`outline`, see the file comment); used before the other C_T updates whenever the
  /// outline is given.
  bool shrink_from_outline = true;
  std::optional<OutlineChange> outline;
  /// The outline update needs the predicted area change to be at least this many 1σ of the
  /// measured one: both scans' raster errors (PlateArea::sigma_mm2, an upper estimate where
  /// the outline is inclined to the raster: the sample plate at 23° to it, scanned every 15 mm
  /// from six placements, spread by 290 mm² against a σ of 1120; right where it runs along it,
  /// 7700 against 6000-7700) and outline_offset_error of the change of the offset to the
  /// mid-surface. The step is λ s²/(1 + s²) for a change of s σ.
  double min_outline_sigmas = 1.5;
  /// Share of the face-to-mid-surface offset's area that RD's curvature gets wrong: on the
  /// sample plate after a job, 2055 and 2093 mm² against the plant's 1792 and 1790 (0.15).
  double outline_offset_error = 0.2;
  double max_shape_correlation = 0.9;
  double max_membrane_sigma = 0.25;
  /// Neighbouring nodes' curvatures share their errors (the analysis smooths over about two
  /// node spacings each way): the residual's variance is counted this many times over.
  double shape_correlated_nodes = 4.0;
  /// A constant moves by at most this share per update (after λ and the clamp on r).
  double max_step = 0.3;
  /// Predict each band's curvature change with the plate's own stiffness (response.hpp: the
  /// model's after-shape analysed like a scan, compared fold for fold over each band) rather
  /// than the free plate's θ/s. Where a job changes the Gaussian curvature a plate answers
  /// with less, lines that stop short of the edge fold less, and a line's ends give less: a
  /// comparison with θ/s learns an effective constant below the process's (the offline
  /// pillow ended at 0.24 against a plant at 0.375; with the model 0.32). Only the grid
  /// overload can use it; the field overload always compares with θ/s.
  bool structural_prediction = true;
  ResponseOptions response;
  /// A pass over plate already heated in the same job bends it by this share of its angle
  /// (research note §2.3: a line near or across an earlier one gives less).
  double overlap_angle_factor = 0.7;
  /// The edge effect (§2.3: within about a thickness to 100 mm of a path's start and end the
  /// pass gives less): the plate model's load ramps from end_start_factor at the ends to 1 at
  /// end_ramp_mm from them (0: no ramp).
  double end_ramp_mm = 100.0;
  double end_start_factor = 0.5;
  /// Analysis of the scan before and after the job (after a turn-over the scanned face
  /// differs: see StrainOptions::measured_offset_mm). The up face is the job's.
  StrainOptions before;
  StrainOptions after;
};

/// One pass's response: means over its band nodes.
struct PassResponse {
  int index = 0;
  int band_nodes = 0;
  bool used = false;
  double predicted_curvature_per_m = 0.0;
  double observed_curvature_per_m = 0.0;
  double predicted_strain = 0.0;
  double observed_strain = 0.0;
};

struct CalibrationResult {
  ProcessConstants constants;  ///< the updated constants (calibration_rounds + 1 if updated)
  double angle_ratio = 1.0;    ///< observed / predicted curvature change (weighted median)
  double shrink_ratio = 1.0;   ///< observed / predicted strain (area change, from the outline)
  /// The outline's mid-surface area change, observed and predicted (mm², 0 without outline).
  double observed_area_change_mm2 = 0.0;
  double predicted_area_change_mm2 = 0.0;
  bool angle_updated = false;
  bool shrink_updated = false;
  /// How much of the free plate's θ/s the prediction expects the plate to show over the bands
  /// (least-squares share; 1 with structural_prediction off).
  double structural_share = 1.0;
  std::vector<PassResponse> passes;
  std::string note;  ///< why a constant was left alone, for the log
};

/// Calibrates from two strain fields of the same node grid, both analysed with the job's up
/// face. InvalidInput when the grids differ in size, the fields were analysed with different
/// up faces, the job has no thickness, or `constants` is invalid.
[[nodiscard]] Result<CalibrationResult> calibrate(const HeatingJob& job, const StrainField& before,
                                                  const StrainField& after,
                                                  const ProcessConstants& constants,
                                                  const CalibrationOptions& options = {});

/// What the plate model is loaded with for `job` on the plate `field` describes, at
/// `constants`: each pass's inherent deformation in its heated band (see the file comment).
[[nodiscard]] InherentLoad job_inherent_load(const HeatingJob& job, const StrainField& field,
                                             const ProcessConstants& constants,
                                             const CalibrationOptions& options = {});

/// How much of the free plate's bending θ/s the plate model (response.hpp) expects `job` to
/// show across its passes over their bands on the plate `grid` describes: the least-squares
/// share, as CalibrationResult::structural_share (below 1 where the job changes the Gaussian
/// curvature, near a line's ends, where it stops short of the edge). `field` is `grid`
/// analysed with `options.before`. The planner divides its request by it.
[[nodiscard]] Result<double> predicted_bending_share(const HeatingJob& job,
                                                     const StrainField& field,
                                                     const geometry::MappingGrid& grid,
                                                     const ProcessConstants& constants,
                                                     const CalibrationOptions& options = {});

/// The same from the mapping grids of the scans before and after the job.
[[nodiscard]] Result<CalibrationResult> calibrate(const HeatingJob& job,
                                                  const geometry::MappingGrid& before,
                                                  const geometry::MappingGrid& after,
                                                  const ProcessConstants& constants,
                                                  const CalibrationOptions& options = {});

}  // namespace hullform::forming
