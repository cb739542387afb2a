// libFuzzer target: the scenario reader of hullform-sim never crashes or throws; an error
// names the file, and a scenario it accepts holds only values within the documented ranges.

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto s = hullform::sim::parse_scenario(text, "fuzz.yaml");
  if (!s) {
    if (s.error().message.rfind("fuzz.yaml", 0) != 0) __builtin_trap();  // names the file
    return 0;
  }
  if (s->design_file.empty()) __builtin_trap();
  if (!(s->thickness_mm >= 4.0 && s->thickness_mm <= 80.0)) __builtin_trap();
  if (s->max_iterations < 0 || s->max_iterations > 100) __builtin_trap();
  if (s->nodes_rows < 4 || s->nodes_rows > 200 || s->nodes_cols < 4 || s->nodes_cols > 200) {
    __builtin_trap();
  }
  if (!(s->scatter >= 0.0 && s->scatter <= 1.0)) __builtin_trap();
  return 0;
}
