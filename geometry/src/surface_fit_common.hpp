#pragma once
// What the surface fit's parts share (private to geometry): its errors and its parameters (C's
// best-fit plane is planar_hull.hpp's).

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <sstream>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/types.hpp"
#include "planar_hull.hpp"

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
