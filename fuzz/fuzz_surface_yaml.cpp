// libFuzzer target: the native YAML surface parser never crashes, and whatever it accepts
// writes back to text that parses to the same definition.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string_view>

#include "hullform/io/surface_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto surface = hullform::io::parse_surface_yaml(text, "fuzz.yaml");
  if (!surface) {
    if (surface.error().message.rfind("fuzz.yaml", 0) != 0) __builtin_trap();  // names the file
    return 0;
  }
  auto again = hullform::io::parse_surface_yaml(hullform::io::surface_to_yaml(*surface), "again");
  if (!again) __builtin_trap();
  const auto& a = surface->control_points();
  const auto& b = again->control_points();
  if (a.size() != b.size() || surface->knots_u() != again->knots_u() ||
      surface->knots_v() != again->knots_v() || surface->weights() != again->weights()) {
    __builtin_trap();
  }
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::memcmp(a[i].data(), b[i].data(), 3 * sizeof(double)) != 0) __builtin_trap();
  }
  return 0;
}
