// libFuzzer target: the PLY parser (ascii and both binary encodings) never crashes, never
// reads past the input, and never returns a non-finite point.

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "hullform/io/point_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  auto points = hullform::io::parse_ply(bytes, "fuzz.ply");
  if (!points) {
    if (points.error().message.rfind("fuzz.ply", 0) != 0) __builtin_trap();
    return 0;
  }
  if (points->empty()) __builtin_trap();
  for (const auto& p : *points) {
    if (!p.allFinite()) __builtin_trap();
  }
  return 0;
}
