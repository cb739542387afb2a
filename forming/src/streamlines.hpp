#pragma once
/// \file
/// Evenly spaced streamlines of a line-direction field on the node grid (Jobard & Lefer,
/// "Creating evenly-spaced streamlines of arbitrary density", 1997), with a separation that
/// varies with the local need: the heating lines of one family before they become passes.

#include <algorithm>
#include <functional>
#include <limits>
#include <optional>
#include <vector>

#include "grid_math.hpp"

namespace hullform::forming {

/// What a family needs at a point: how much (curvature in 1/mm, or strain) and across which
/// direction (unit, in the tangent plane: the direction that must bend or shrink). Lines run
/// perpendicular to `across`.
struct FamilyNeed {
  double need = 0.0;
  geometry::Vec3 across = geometry::Vec3::Zero();
  /// The most bending across the line the face can take (1/mm), for shrink families.
  double bending_limit = std::numeric_limits<double>::infinity();
};

struct FamilySpec {
  std::function<FamilyNeed(const GridPoint&, const LocalFrame&)> sample;
  double threshold = 0.0;  ///< the family's mask: need ≥ threshold
  double reference = 0.0;  ///< what one pass gives at the reference speed (rad or mm)
  double min_spacing_mm = 100.0;
  double max_spacing_mm = 400.0;

  /// The separation of the lines where the need is `need`: reference / need, clamped.
  [[nodiscard]] double spacing(double need) const {
    if (!(need > 0.0)) return max_spacing_mm;
    return std::clamp(reference / need, min_spacing_mm, max_spacing_mm);
  }
};

struct TraceOptions {
  double step_mm = 10.0;
  double edge_margin_mm = 43.5;  ///< lines stop this far from the plate edge
  double min_length_mm = 150.0;  ///< shorter lines are dropped
  double test_fraction = 0.5;    ///< a line stops this fraction of the separation from another
  double max_length_mm = 50000.0;
};

struct LineSample {
  GridPoint uv = GridPoint::Zero();
  geometry::Vec3 position = geometry::Vec3::Zero();
  geometry::Vec3 normal = geometry::Vec3::Zero();
  geometry::Vec3 tangent = geometry::Vec3::Zero();  ///< along the line, unit
  geometry::Vec3 across = geometry::Vec3::Zero();   ///< normal × ... : the direction served
  double arc_mm = 0.0;                              ///< from the line's start
  double need = 0.0;
  double bending_limit = std::numeric_limits<double>::infinity();  ///< see FamilyNeed
  double spacing_mm = 0.0;  ///< the separation asked for here
  double left_mm = 0.0;     ///< width served on the −across side
  double right_mm = 0.0;    ///< on the +across side

  [[nodiscard]] double served_mm() const { return left_mm + right_mm; }
};

struct Streamline {
  std::vector<LineSample> samples;
  [[nodiscard]] double length_mm() const {
    return samples.empty() ? 0.0 : samples.back().arc_mm - samples.front().arc_mm;
  }
};

/// Traces the family's lines, the first through the middle of its mask and the others
/// outward from it, each stopped at the mask's border, at the edge margin, or half a
/// separation from another line; lines shorter than min_length_mm are dropped. Then fills
/// every sample's served widths (left_mm, right_mm): half the gap to the neighbouring line on
/// each side, or the distance to where the need ends or the plate ends, at most one
/// separation.
[[nodiscard]] std::vector<Streamline> trace_family(const FieldSampler& sampler,
                                                   const FamilySpec& spec,
                                                   const TraceOptions& options);

}  // namespace hullform::forming
