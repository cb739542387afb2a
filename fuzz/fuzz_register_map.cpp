// libFuzzer target: the register-map reader never crashes or throws; an error names the file;
// a map it accepts validates again, and every entry encodes and decodes within its own range.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "hullform/drivers/register_map.hpp"

using namespace hullform::drivers;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto map = parse_register_map(text, "fuzz.yaml");
  if (!map) {
    if (map.error().message.rfind("fuzz.yaml", 0) != 0) __builtin_trap();  // names the file
    return 0;
  }
  if (!validate_register_map(*map)) __builtin_trap();
  for (const Register& reg : map->registers) {
    if (reg.last_address() > 65535 || reg.count < 1) __builtin_trap();
    if (!split_transfer(reg.table, Transfer::read, reg.address, reg.size())) __builtin_trap();
    if (reg.type == ValueType::boolean) {
      const std::vector<char> raw(static_cast<std::size_t>(reg.count), 1);
      std::vector<std::uint8_t> bits(raw.begin(), raw.end());
      auto back = decode_bits(reg, bits, reg.address);
      if (!back || back->size() != bits.size()) __builtin_trap();
    } else if (reg.type == ValueType::ascii) {
      auto words = encode_text(reg, "A");
      if (!words) __builtin_trap();
      auto back = decode_text(reg, *words, reg.address);
      if (!back || *back != "A") __builtin_trap();
    } else {
      const std::vector<double> zeros(static_cast<std::size_t>(reg.count), 0.0);
      auto words = encode_numbers(*map, reg, zeros);
      if (!words || words->size() != static_cast<std::size_t>(reg.size())) __builtin_trap();
      auto back = decode_numbers(*map, reg, *words, reg.address);
      if (!back || *back != zeros) __builtin_trap();
    }
    (void)label_text(reg, 5);
  }
  return 0;
}
