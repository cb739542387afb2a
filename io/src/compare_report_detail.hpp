#pragma once
/// \file
/// Private pieces of the compare report: the plan view, nice numbers, colour scales, text
/// formatting and the SVG figures (compare_report_svg.cpp).

#include <string>
#include <string_view>
#include <vector>

#include "hullform/io/compare_report.hpp"

namespace hullform::io::detail {

// === Plan view

/// The design's best plane (PCA of surface samples) as a 2-D frame: plan(p) = ((p - o).e1,
/// (p - o).e2) with o chosen so the plate's plan box starts at (0, 0).
struct PlanView {
  geometry::Vec3 origin = geometry::Vec3::Zero();
  geometry::Vec3 e1 = geometry::Vec3::UnitX();  ///< along the design's u direction
  geometry::Vec3 e2 = geometry::Vec3::UnitY();
  geometry::Vec3 e3 = geometry::Vec3::UnitZ();     ///< plane normal, agrees with the design normal
  geometry::Vec2 extent = geometry::Vec2::Ones();  ///< plan box size, mm (box is [0, extent])

  [[nodiscard]] geometry::Vec2 project(const geometry::Vec3& p) const {
    const geometry::Vec3 d = p - origin;
    return {d.dot(e1), d.dot(e2)};
  }
};

[[nodiscard]] PlanView make_plan_view(const geometry::BSplineSurface& design);

// === Numbers

/// Smallest 1, 2, 2.5 or 5 x 10^k >= x (x > 0; 1 for x <= 0 or non-finite).
[[nodiscard]] double nice_ceil(double x);
/// A tick step of 1, 2, 2.5 or 5 x 10^k giving about `target` ticks over `range`.
[[nodiscard]] double nice_step(double range, int target);
/// Fixed-point text with `decimals` digits; "-0.0" is printed as "0.0".
[[nodiscard]] std::string fixed(double value, int decimals);
/// The same with an explicit sign ("+1.2", "-3.4", "0.0").
[[nodiscard]] std::string signed_fixed(double value, int decimals);

// === Colour

struct Rgb {
  double r = 1, g = 1, b = 1;  ///< in [0, 1]
};
/// "#rrggbb".
[[nodiscard]] std::string hex(const Rgb& c);
/// Diverging blue-white-red (ColorBrewer RdBu, reversed) at t in [-1, 1] (clamped):
/// -1 dark blue, 0 near white, +1 dark red.
[[nodiscard]] Rgb deviation_colour(double t);
/// Diverging purple-white-orange (ColorBrewer PuOr, reversed) at t in [-1, 1]:
/// -1 purple (hyperbolic), +1 orange/brown (elliptic).
[[nodiscard]] Rgb curvature_colour(double t);

// === Derived data shared by the figures

/// Everything the figures need, computed once.
struct ReportData {
  const CompareReportInput* input = nullptr;
  PlanView view;
  double scale_limit_mm = 1;  ///< deviation colour scale is ±scale_limit_mm
  bool within_tolerance = false;
  std::size_t rejected = 0;  ///< points with weight 0
  std::vector<TemplateGap> gaps;

  [[nodiscard]] double weight(std::size_t i) const;
  [[nodiscard]] std::size_t size() const { return input->scan_in_design.size(); }
};

[[nodiscard]] std::string deviation_svg(const ReportData& data);
[[nodiscard]] std::string curvature_svg(const ReportData& data);
[[nodiscard]] std::string histogram_svg(const ReportData& data);
[[nodiscard]] std::string template_gaps_svg(const ReportData& data);

}  // namespace hullform::io::detail
