// Values to and from raw registers, enumeration labels, block splitting and CRC-32.

#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "hullform/drivers/register_map.hpp"

namespace hullform::drivers {
namespace {

tl::unexpected<Error> bad(const Register& reg, const std::string& what) {
  return make_error(ErrorCode::InvalidInput, "register '" + reg.name + "': " + what);
}

bool is_number(ValueType type) { return type != ValueType::boolean && type != ValueType::ascii; }

// Raw range of an integer type.
void integer_range(ValueType type, double& lo, double& hi) {
  switch (type) {
    case ValueType::u16:
      lo = 0;
      hi = 65535;
      return;
    case ValueType::i16:
      lo = -32768;
      hi = 32767;
      return;
    case ValueType::u32:
      lo = 0;
      hi = 4294967295.0;
      return;
    case ValueType::i32:
      lo = -2147483648.0;
      hi = 2147483647.0;
      return;
    default:
      lo = hi = 0;
      return;
  }
}

// The two registers of a 32-bit pattern in the map's word order.
void put32(std::uint32_t bits, WordOrder order, std::uint16_t* out) {
  const auto high = static_cast<std::uint16_t>(bits >> 16);
  const auto low = static_cast<std::uint16_t>(bits & 0xFFFFu);
  out[0] = order == WordOrder::big ? high : low;
  out[1] = order == WordOrder::big ? low : high;
}

std::uint32_t get32(const std::uint16_t* in, WordOrder order) {
  const std::uint16_t high = order == WordOrder::big ? in[0] : in[1];
  const std::uint16_t low = order == WordOrder::big ? in[1] : in[0];
  return (std::uint32_t{high} << 16) | low;
}

// The entry's words inside a block read from block_address, or an error.
Result<std::span<const std::uint16_t>> slice(const Register& reg,
                                             std::span<const std::uint16_t> words,
                                             std::uint16_t block_address) {
  const long offset = long{reg.address} - long{block_address};
  if (offset < 0 || offset + reg.size() > static_cast<long>(words.size())) {
    return bad(reg, "the block of " + std::to_string(words.size()) + " from address " +
                        std::to_string(block_address) + " does not cover addresses " +
                        std::to_string(reg.address) + ".." + std::to_string(reg.last_address()));
  }
  return words.subspan(static_cast<std::size_t>(offset), static_cast<std::size_t>(reg.size()));
}

}  // namespace

Result<std::vector<std::uint16_t>> encode_numbers(const RegisterMap& map, const Register& reg,
                                                  std::span<const double> values) {
  if (!is_number(reg.type))
    return bad(reg, std::string("a ") + to_string(reg.type) + " is not a number");
  if (values.size() != static_cast<std::size_t>(reg.count)) {
    return bad(reg, "expected " + std::to_string(reg.count) + " value(s), found " +
                        std::to_string(values.size()));
  }
  std::vector<std::uint16_t> out(static_cast<std::size_t>(reg.size()));
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double raw = values[i] / reg.scale;
    if (!std::isfinite(raw))
      return bad(reg, "value " + std::to_string(values[i]) + " is not finite");
    std::uint16_t* slot = out.data() + i * static_cast<std::size_t>(reg.element_size());
    if (reg.type == ValueType::f32) {
      if (std::abs(raw) > std::numeric_limits<float>::max()) {
        return bad(reg, "value " + std::to_string(values[i]) + " does not fit a f32");
      }
      put32(std::bit_cast<std::uint32_t>(static_cast<float>(raw)), map.word_order, slot);
      continue;
    }
    double lo = 0, hi = 0;
    integer_range(reg.type, lo, hi);
    const double rounded = std::nearbyint(raw);
    if (rounded < lo || rounded > hi) {
      return bad(reg, "value " + std::to_string(values[i]) + " is outside the " +
                          to_string(reg.type) + " range [" + std::to_string(lo * reg.scale) + ", " +
                          std::to_string(hi * reg.scale) + "]");
    }
    switch (reg.type) {
      case ValueType::u16:
        slot[0] = static_cast<std::uint16_t>(rounded);
        break;
      case ValueType::i16:
        slot[0] = static_cast<std::uint16_t>(static_cast<std::int16_t>(rounded));
        break;
      case ValueType::u32:
        put32(static_cast<std::uint32_t>(rounded), map.word_order, slot);
        break;
      case ValueType::i32:
        put32(static_cast<std::uint32_t>(static_cast<std::int32_t>(rounded)), map.word_order, slot);
        break;
      default:
        break;
    }
  }
  return out;
}

Result<std::vector<double>> decode_numbers(const RegisterMap& map, const Register& reg,
                                           std::span<const std::uint16_t> words,
                                           std::uint16_t block_address) {
  if (!is_number(reg.type))
    return bad(reg, std::string("a ") + to_string(reg.type) + " is not a number");
  auto mine = slice(reg, words, block_address);
  if (!mine) return tl::unexpected(mine.error());
  std::vector<double> out(static_cast<std::size_t>(reg.count));
  for (std::size_t i = 0; i < out.size(); ++i) {
    const std::uint16_t* slot = mine->data() + i * static_cast<std::size_t>(reg.element_size());
    double raw = 0;
    switch (reg.type) {
      case ValueType::u16:
        raw = slot[0];
        break;
      case ValueType::i16:
        raw = static_cast<std::int16_t>(slot[0]);
        break;
      case ValueType::u32:
        raw = get32(slot, map.word_order);
        break;
      case ValueType::i32:
        raw = static_cast<std::int32_t>(get32(slot, map.word_order));
        break;
      case ValueType::f32:
        raw = std::bit_cast<float>(get32(slot, map.word_order));
        break;
      default:
        break;
    }
    out[i] = raw * reg.scale;
  }
  return out;
}

Result<std::vector<std::uint16_t>> encode_text(const Register& reg, std::string_view text) {
  if (reg.type != ValueType::ascii)
    return bad(reg, std::string("a ") + to_string(reg.type) + " is not text");
  if (text.size() > static_cast<std::size_t>(2 * reg.count)) {
    return bad(reg, "text of " + std::to_string(text.size()) + " characters is longer than " +
                        std::to_string(2 * reg.count));
  }
  std::vector<std::uint16_t> out(static_cast<std::size_t>(reg.count), 0);
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c > 0x7e)
      return bad(reg, "character " + std::to_string(i) + " is not printable ASCII");
    out[i / 2] = static_cast<std::uint16_t>(out[i / 2] | (i % 2 == 0 ? c << 8 : c));
  }
  return out;
}

Result<std::string> decode_text(const Register& reg, std::span<const std::uint16_t> words,
                                std::uint16_t block_address) {
  if (reg.type != ValueType::ascii)
    return bad(reg, std::string("a ") + to_string(reg.type) + " is not text");
  auto mine = slice(reg, words, block_address);
  if (!mine) return tl::unexpected(mine.error());
  std::string out;
  for (const std::uint16_t word : *mine) {
    for (const int shift : {8, 0}) {
      const char c = static_cast<char>((word >> shift) & 0xFF);
      if (c == '\0') return out;
      out.push_back(c);
    }
  }
  return out;
}

Result<std::vector<std::uint8_t>> encode_bits(const Register& reg, std::span<const bool> values) {
  if (reg.type != ValueType::boolean)
    return bad(reg, std::string("a ") + to_string(reg.type) + " is not a bit");
  if (values.size() != static_cast<std::size_t>(reg.count)) {
    return bad(reg, "expected " + std::to_string(reg.count) + " bit(s), found " +
                        std::to_string(values.size()));
  }
  std::vector<std::uint8_t> out(values.size());
  for (std::size_t i = 0; i < values.size(); ++i) out[i] = values[i] ? 1 : 0;
  return out;
}

Result<std::vector<bool>> decode_bits(const Register& reg, std::span<const std::uint8_t> bits,
                                      std::uint16_t block_address) {
  if (reg.type != ValueType::boolean)
    return bad(reg, std::string("a ") + to_string(reg.type) + " is not a bit");
  const long offset = long{reg.address} - long{block_address};
  if (offset < 0 || offset + reg.count > static_cast<long>(bits.size())) {
    return bad(reg, "the block of " + std::to_string(bits.size()) + " bits from address " +
                        std::to_string(block_address) + " does not cover it");
  }
  std::vector<bool> out(static_cast<std::size_t>(reg.count));
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = bits[static_cast<std::size_t>(offset) + i] != 0;
  return out;
}

// === Labels

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '.')) s.remove_suffix(1);
  return s;
}

// The list after the last "Codes:" or "Bits:", or empty.
std::string_view label_list(const std::string& description, bool* bits) {
  const auto codes = description.rfind("Codes:");
  const auto bit_list = description.rfind("Bits:");
  if (codes == std::string::npos && bit_list == std::string::npos) return {};
  const bool use_bits =
      bit_list != std::string::npos && (codes == std::string::npos || bit_list > codes);
  if (bits) *bits = use_bits;
  const std::size_t start = use_bits ? bit_list + 5 : codes + 6;
  return std::string_view(description).substr(start);
}

}  // namespace

std::vector<Label> labels(const Register& reg) {
  std::vector<Label> out;
  std::string_view list = label_list(reg.description, nullptr);
  while (!list.empty()) {
    const auto end = list.find(';');
    const std::string_view item = trim(list.substr(0, end));
    list = end == std::string_view::npos ? std::string_view() : list.substr(end + 1);
    const auto eq = item.find(" = ");
    if (eq == std::string_view::npos) continue;
    const std::string_view number = trim(item.substr(0, eq));
    // A code is a register value: at most five digits (a longer number is prose, not a code).
    int value = 0;
    bool ok = !number.empty() && number.size() <= 5;
    for (const char c : number) {
      if (c < '0' || c > '9') ok = false;
      if (ok) value = value * 10 + (c - '0');
    }
    if (ok) out.push_back({value, std::string(trim(item.substr(eq + 3)))});
  }
  return out;
}

bool has_bit_labels(const Register& reg) {
  bool bits = false;
  (void)label_list(reg.description, &bits);
  return bits;
}

std::string label_text(const Register& reg, long long value) {
  const std::vector<Label> known = labels(reg);
  if (!has_bit_labels(reg)) {
    for (const Label& label : known) {
      if (label.value == value) return label.text;
    }
    return "code " + std::to_string(value);
  }
  std::string out;
  for (int bit = 0; bit < 32; ++bit) {
    if (((value >> bit) & 1) == 0) continue;
    std::string text = "bit " + std::to_string(bit);
    for (const Label& label : known) {
      if (label.value == bit) text = label.text;
    }
    out += (out.empty() ? "" : ", ") + text;
  }
  return out;
}

// === Blocks

Result<std::vector<Block>> split_transfer(Table table, Transfer direction, int address, int count) {
  if (direction == Transfer::write && (table == Table::input || table == Table::discrete)) {
    return make_error(ErrorCode::InvalidInput,
                      std::string("the ") + to_string(table) + " table cannot be written");
  }
  if (count < 1 || address < 0 || address + count - 1 > 65535) {
    return make_error(ErrorCode::InvalidInput, "transfer of " + std::to_string(count) +
                                                   " from address " + std::to_string(address) +
                                                   " is outside 0..65535");
  }
  const bool bits = is_bit_table(table);
  const int limit = direction == Transfer::read ? (bits ? kMaxReadBits : kMaxReadRegisters)
                                                : (bits ? kMaxWriteBits : kMaxWriteRegisters);
  std::vector<Block> out;
  for (int done = 0; done < count; done += limit) {
    out.push_back({static_cast<std::uint16_t>(address + done), std::min(limit, count - done)});
  }
  return out;
}

Block span_of(const Register& first, const Register& last) {
  const int lo = std::min<int>(first.address, last.address);
  const int hi = std::max(first.last_address(), last.last_address());
  return {static_cast<std::uint16_t>(lo), hi - lo + 1};
}

// === CRC-32

std::uint32_t crc32(std::span<const std::uint8_t> bytes, std::uint32_t crc) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t n = 0; n < 256; ++n) {
      std::uint32_t c = n;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[n] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (const std::uint8_t b : bytes) crc = table[(crc ^ b) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

std::uint32_t crc32_registers(std::span<const std::uint16_t> words, std::uint32_t crc) {
  for (const std::uint16_t w : words) {
    const std::array<std::uint8_t, 2> bytes = {static_cast<std::uint8_t>(w >> 8),
                                               static_cast<std::uint8_t>(w & 0xFF)};
    crc = crc32(bytes, crc);
  }
  return crc;
}

}  // namespace hullform::drivers
