#pragma once
/// \file
/// The compare report (`hullform compare --report DIR`): what a person looks at after a scan
/// was compared with its design (Park, Shin & Ko 2007 §4, Figs. 9, 16, 17).
///
/// write_compare_report() creates DIR (and its parents) and writes, each file atomically
/// (temporary file + rename; index.html last, so its presence means the report is complete):
///
/// - `deviation.svg`   plan view of the plate, signed deviation of every scan point on one
///                     symmetric diverging scale (blue = below the design, i.e. behind its
///                     normal; white = on it; red = above), an interpolated map under the dots,
///                     rejected points (weight 0) as grey crosses, design outline, frame
///                     lines, legend in mm.
/// - `curvature.svg`   Gaussian curvature of the design in the same plan view, 1/m^2
///                     (orange = elliptic K > 0, purple = hyperbolic K < 0).
/// - `histogram.svg`   signed-deviation histogram with the tolerance lines.
/// - `template_gaps.svg`, `template_gaps.csv`   virtual templates at the frame lines against
///                     the JSQS bands (±2.5 mm standard, ±5 mm limit).
/// - `points.csv`      every point: index,x,y,z,u,v,signed_mm,distance_mm,region,weight.
/// - `summary.json`    CompareReportInput::summary, 2-space indent.
/// - `index.html`      one page with the summary table, the four figures and the templates.
///
/// Plan view: the plane through the centroid of a grid of surface samples whose normal is
/// their direction of least variance (PCA), oriented so it agrees with the design's normal
/// (the map looks down from the side positive deviations lie on); the horizontal axis follows
/// the design's u direction. Axes in mm from the lower-left corner of the plate's plan box.
///
/// Deviation colour scale: ±L with L = max(largest |signed deviation| of the points kept by
/// the fit, tolerance) rounded up to a nice number (1, 2, 2.5, 5 x 10^k). Every kept point is
/// inside the scale (nothing saturates), and a plate within tolerance is always drawn on
/// ±tolerance, so successive iterations of one plate share one scale (the paper's Fig. 17
/// point). Rejected points do not set the scale: one 200 mm outlier must not wash out the map.

#include <filesystem>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/geometry/registration.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::io {

/// JSQS bands of a template gap (Japanese Shipbuilding Quality Standard, hull plates).
inline constexpr double kJsqsStandardMm = 2.5;
inline constexpr double kJsqsLimitMm = 5.0;

/// Everything the report shows. Pointers and the span are borrowed for the call.
struct CompareReportInput {
  const geometry::BSplineSurface* design = nullptr;      ///< RA, design frame, mm
  std::span<const geometry::Vec3> scan_in_design;        ///< aligned scan points, design frame
  const geometry::RegistrationResult* result = nullptr;  ///< footpoints[i] belongs to point i
  double tolerance_mm = 10.0;
  /// Normalised u positions in (0, 1) of the virtual templates; empty = evenly spaced.
  std::vector<double> frame_lines;
  int frame_line_count = 5;            ///< when frame_lines is empty: positions i / (count + 1)
  std::string design_name, scan_name;  ///< file names for titles
  nlohmann::ordered_json summary;      ///< what `hullform compare --json` prints
};

/// How a template gap compares with the JSQS bands.
enum class TemplateVerdict { WithinStandard, WithinLimit, OutOfLimit, NoData };

/// "within_standard", "within_limit", "out_of_limit", "no_data" (the CSV's words).
const char* to_string(TemplateVerdict verdict);

/// |gap| <= 2.5 mm: within standard; <= 5 mm: within limit; else out of limit.
[[nodiscard]] TemplateVerdict template_verdict(double gap_mm);

/// One virtual template: the plate cut at u = const, the scan points near the cut.
///
/// A point belongs to the line when its footpoint lies within `band_mm` of it, measured along
/// the surface as |u - u_line| |S_u|. band_mm = min(half the spacing to the nearest other
/// line (or to the plate's edge), 15 mm). Only points the fit kept (weight > 0) count: a
/// rejected outlier is not the plate.
struct TemplateGap {
  int line = 0;             ///< 1-based, in order of u
  double u_normalised = 0;  ///< in (0, 1)
  double u = 0;             ///< surface parameter
  double position_mm = 0;   ///< arc length from the u_min edge, along the middle v
  double band_mm = 0;       ///< half-width of the band
  double length_mm = 0;     ///< arc length of the cut from v_min to v_max
  std::size_t points = 0;
  double max_gap_mm = 0;  ///< signed deviation of largest magnitude (+ = above design)
  double at_v = 0;        ///< where: surface parameter v ...
  double at_mm = 0;       ///< ... and arc length along the cut from the v_min edge
  TemplateVerdict verdict = TemplateVerdict::NoData;
  /// The line's profile: (mm along the cut, signed deviation mm) of its points, by position.
  std::vector<geometry::Vec2> profile;
};

/// The frame lines of `input` (given or evenly spaced) with their gaps. Positions outside
/// (0, 1) are dropped; the rest are sorted.
[[nodiscard]] std::vector<TemplateGap> compute_template_gaps(const CompareReportInput& input);

/// Writes the report into `dir` (created with its parents). IoError naming the path when the
/// directory cannot be created or a file cannot be written; every file is written atomically.
/// Preconditions (HF_EXPECTS): design and result set, result->footpoints.size() equals
/// scan_in_design.size(), weights empty or of the same size.
[[nodiscard]] Result<void> write_compare_report(const std::filesystem::path& dir,
                                                const CompareReportInput& input);

}  // namespace hullform::io
