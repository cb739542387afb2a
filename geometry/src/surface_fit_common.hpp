#pragma once
// What the surface fit's parts share (private to geometry): its errors, its parameters and
// C's best-fit plane.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <sstream>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::geometry::detail {

// An InvalidInput error "fit: " followed by the parts.
template <typename... Parts>
tl::unexpected<Error> fit_error(const Parts&... parts) {
  std::ostringstream out;
  out << "fit: ";
  (out << ... << parts);
  return make_error(ErrorCode::InvalidInput, out.str());
}

inline std::size_t to_index(int i) { return static_cast<std::size_t>(i); }

// C's best-fit plane: its centroid and principal axes.
struct PlaneFrame {
  Vec3 centroid = Vec3::Zero();
  Vec3 axis_u = Vec3::UnitX();  // largest spread
  Vec3 axis_v = Vec3::UnitY();
  Vec3 normal = Vec3::UnitZ();
};

// The principal axes of the points (nothing downstream depends on the in-plane axes' turn or
// sign: profiles and the outline are found by rules that are invariant in the plane).
Result<PlaneFrame> best_fit_plane(std::span<const Vec3> points);

// Coordinates of p in the plane's axes.
Vec2 in_plane(const PlaneFrame& frame, const Vec3& p);

// Each point's (u, v), and which domain edges it is held on during parameter correction:
// points that lie on the scan's outline keep the fit's boundary on the outline (left free,
// the boundary of a least-squares fit drifts outwards over the iterations, where no data hold
// it back).
enum Pin : std::uint8_t { kFree = 0, kUMin = 1, kUMax = 2, kVMin = 4, kVMax = 8 };
struct Parameters {
  std::vector<Vec2> uv;
  std::vector<std::uint8_t> pins;  // empty: none held

  [[nodiscard]] std::uint8_t pin(std::size_t i) const {
    return pins.empty() ? std::uint8_t{kFree} : pins[i];
  }
};

}  // namespace hullform::geometry::detail
