#pragma once
// The surface fit's starting parameters (private to geometry): chordal along the profiles of
// an ordered scan, footpoints on a base surface (Ma & Kruth), or footpoints on C's best-fit
// plane mapped through the scan's outline.

#include <optional>

#include "hullform/geometry/bspline_surface.hpp"
#include "surface_fit_common.hpp"

namespace hullform::geometry::detail {

// Where each profile (row) of an ordered scan starts, by the rule documented at find_profiles;
// nothing when the points are not profiles.
std::optional<std::vector<std::size_t>> profiles_in_plane(std::span<const Vec3> points,
                                                          const PlaneFrame& frame);

// Chordal parameters of profiles as rows: v is each point's chord fraction along its profile,
// u the fraction of the chord across the profiles, both scaled to the fit's domain. Across,
// neighbouring profiles of a dense scan lie closer together than the scanner's noise, so the
// chord is taken between every s-th profile (about 64 of them, sampled at nine matching
// fractions along each) and shared out among the profiles between in proportion to their
// distances in C's best-fit plane, where the noise along the normal hardly shows. Profiles that
// run against the first one (a zigzag scan) count v from their other end. The ends of every
// profile and the first and last profiles are the outline.
Parameters chordal_parameters(std::span<const Vec3> points, const std::vector<std::size_t>& starts,
                              const PlaneFrame& frame, const ParamDomain& domain);

// Footpoints on the best-fit plane, mapped onto the domain through the scan's outline: the
// four corners of the largest quadrilateral in the outline's convex hull go to the domain's
// corners (bilinearly), so a four-sided plate fills the domain whatever its size, shape or
// turn in the plane. (The plane's own axes would not do: for a near-square plate they turn
// with the sampling.) Those corners are sample points, a little inside the true ones, so the
// range of (s, t) the points take is what maps onto the domain. The corner nearest the first
// point becomes (u_min, v_min), and u runs along the longer pair of opposite sides. No point
// is held on the outline: a sparse scan's outline is known only to about its point spacing.
// An outline that is no quadrilateral (less than half its area in the largest one, e.g. a
// triangle) falls back on the plane's axes.
Parameters plane_parameters(std::span<const Vec3> points, const PlaneFrame& frame,
                            const ParamDomain& domain, int threads);

// Footpoints on the base surface, its domain mapped affinely onto the fit's.
Parameters base_surface_parameters(std::span<const Vec3> points, const BSplineSurface& base,
                                   const ParamDomain& domain, int threads);

}  // namespace hullform::geometry::detail
