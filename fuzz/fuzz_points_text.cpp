// libFuzzer target: the point text parser (.xyz/.csv) never crashes and never returns a
// non-finite point; every error names the input.

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "hullform/io/point_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto points = hullform::io::parse_points_text(text, "fuzz.xyz");
  if (!points) {
    if (points.error().message.rfind("fuzz.xyz", 0) != 0) __builtin_trap();
    return 0;
  }
  if (points->empty()) __builtin_trap();
  for (const auto& p : *points) {
    if (!p.allFinite()) __builtin_trap();
  }
  return 0;
}
