#pragma once
/// \file
/// Register maps (config/registers/*.yaml): which named value lives at which Modbus address,
/// in which type, scale and word order. Drivers, simulators, `hullform registers` and the docs
/// read the same files through this codec, so nothing device-specific is hard-coded.
///
/// \code
/// device: heating-head
/// word_order: big            # 32-bit values: big = high word first (ABCD), little = CDAB
/// registers:
///   - name: heartbeat        # [a-z0-9_]+, unique in the file
///     table: holding         # holding | input | coil | discrete
///     address: 0             # 0-based address on the wire
///     type: u16              # u16 | i16 | u32 | i32 | f32 | bool (coil/discrete) | ascii
///     count: 1               # optional: elements of an array, or registers of an ascii field
///     scale: 1               # optional: engineering value = raw x scale
///     unit: ""               # optional
///     access: rw             # r | rw, as the client sees it
///     description: "..."
/// \endcode
///
/// Loading validates the whole map: overlapping entries in a table, addresses beyond 65535
/// (address + size included), unknown tables and types, bool outside coil/discrete tables and
/// other types inside them, rw on a table the protocol cannot write, duplicate names. Errors
/// are InvalidConfig naming FILE:LINE and, for conflicts, both entries.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "hullform/core/result.hpp"

namespace hullform::drivers {

/// Modbus data tables: 16-bit registers (holding rw, input r) and bits (coil rw, discrete r).
enum class Table { holding, input, coil, discrete };
enum class ValueType { u16, i16, u32, i32, f32, boolean, ascii };
/// How a 32-bit value lies in two registers: big = high word first (ABCD), little = CDAB.
enum class WordOrder { big, little };
enum class Access { read, read_write };

[[nodiscard]] const char* to_string(Table table);
[[nodiscard]] const char* to_string(ValueType type);  ///< "bool" for ValueType::boolean
[[nodiscard]] const char* to_string(WordOrder order);
[[nodiscard]] const char* to_string(Access access);  ///< "r" or "rw"

/// True for the bit tables (coil, discrete).
[[nodiscard]] constexpr bool is_bit_table(Table table) {
  return table == Table::coil || table == Table::discrete;
}

/// One entry of a map.
struct Register {
  std::string name;
  Table table = Table::holding;
  std::uint16_t address = 0;
  ValueType type = ValueType::u16;
  int count = 1;       ///< array elements; for ascii, registers (two characters each)
  double scale = 1.0;  ///< engineering value = raw x scale (numbers only)
  std::string unit;
  Access access = Access::read;
  std::string description;
  int line = 0;  ///< line of the entry in the map file (1-based), for messages

  /// 16-bit registers (or bits, in a bit table) the entry occupies.
  [[nodiscard]] int size() const;
  /// Registers of one element: 2 for 32-bit types, 1 otherwise.
  [[nodiscard]] int element_size() const;
  /// Last address it occupies.
  [[nodiscard]] int last_address() const { return address + size() - 1; }
};

/// A validated map of one device.
struct RegisterMap {
  std::string device;
  WordOrder word_order = WordOrder::big;
  std::vector<Register> registers;  ///< in file order
  std::string source;               ///< the file it was read from, for messages

  /// The entry called `name`, or nullptr.
  [[nodiscard]] const Register* find(std::string_view name) const;
  /// The entry called `name`; NotFound "SOURCE: no register 'name' in DEVICE" otherwise.
  [[nodiscard]] Result<const Register*> get(std::string_view name) const;
};

/// Parses and validates a map held in memory; `source` names it in errors.
[[nodiscard]] Result<RegisterMap> parse_register_map(std::string_view text,
                                                     std::string_view source);
/// Reads a map file. Errors as parse_register_map, and NotFound / IoError for the file.
[[nodiscard]] Result<RegisterMap> load_register_map(const std::filesystem::path& file);
/// Checks a map built in code the way loading checks a file (duplicate names, overlaps, limits).
[[nodiscard]] Result<void> validate_register_map(const RegisterMap& map);

// === Values

/// Encodes `values` (engineering units, one per element) into the entry's raw registers,
/// `reg.size()` words. Integers are rounded to the nearest raw value. InvalidInput when the
/// count differs, a value is not finite or does not fit the type. Numeric types only.
[[nodiscard]] Result<std::vector<std::uint16_t>> encode_numbers(const RegisterMap& map,
                                                                const Register& reg,
                                                                std::span<const double> values);
/// Decodes an entry's values from `words`, a block read from `block_address` that covers the
/// entry (or exactly the entry's registers when block_address is its address). InvalidInput
/// when the block does not cover it or the entry is not numeric.
[[nodiscard]] Result<std::vector<double>> decode_numbers(const RegisterMap& map,
                                                         const Register& reg,
                                                         std::span<const std::uint16_t> words,
                                                         std::uint16_t block_address);
/// ascii: two characters a register, high byte first, padded with NUL. InvalidInput when the
/// text is longer than 2 x count or holds a byte outside printable ASCII.
[[nodiscard]] Result<std::vector<std::uint16_t>> encode_text(const Register& reg,
                                                             std::string_view text);
/// The text of an ascii entry, up to its first NUL. InvalidInput as decode_numbers.
[[nodiscard]] Result<std::string> decode_text(const Register& reg,
                                              std::span<const std::uint16_t> words,
                                              std::uint16_t block_address);
/// bool entries: one byte (0 or 1) a bit, as libmodbus's bit functions take them.
[[nodiscard]] Result<std::vector<std::uint8_t>> encode_bits(const Register& reg,
                                                            std::span<const bool> values);
[[nodiscard]] Result<std::vector<bool>> decode_bits(const Register& reg,
                                                    std::span<const std::uint8_t> bits,
                                                    std::uint16_t block_address);

// === Enumerations in descriptions

/// One value of an enumeration or bit word: "Codes: 0 = none; 1 = busy" gives {0, "none"},
/// {1, "busy"}; "Bits: 0 = e-stop; 1 = ..." gives the bit numbers.
struct Label {
  int value = 0;
  std::string text;
};
/// The labels listed after "Codes:" or "Bits:" in an entry's description (empty when none).
[[nodiscard]] std::vector<Label> labels(const Register& reg);
/// True when the description lists bits ("Bits:"), false for codes or nothing.
[[nodiscard]] bool has_bit_labels(const Register& reg);
/// The text of `value`: its code's label, or for a bit word the labels of its set bits joined
/// by ", "; "code N" / "bit N" for values the map does not list.
[[nodiscard]] std::string label_text(const Register& reg, long long value);

// === Block transfers

/// The per-request limits of the Modbus protocol.
inline constexpr int kMaxReadRegisters = 125;
inline constexpr int kMaxWriteRegisters = 123;
inline constexpr int kMaxReadBits = 2000;
inline constexpr int kMaxWriteBits = 1968;

enum class Transfer { read, write };

/// One request: `count` registers (or bits) from `address`.
struct Block {
  std::uint16_t address = 0;
  int count = 0;
  friend bool operator==(const Block&, const Block&) = default;
};

/// Splits a transfer of `count` registers (bits) from `address` into requests within the
/// protocol's limits for the table and direction, in address order. InvalidInput when the
/// range passes 65535, count < 1, or the table cannot be written (input, discrete).
[[nodiscard]] Result<std::vector<Block>> split_transfer(Table table, Transfer direction,
                                                        int address, int count);

/// The smallest range of one table covering the entries `first` to `last` (inclusive, in
/// address order), as {address, count}.
[[nodiscard]] Block span_of(const Register& first, const Register& last);

// === CRC-32

/// CRC-32 (IEEE 802.3, zlib's crc32) of `bytes`, continuing `crc` (0 to start): crc32(b,
/// crc32(a)) == crc32(a then b).
[[nodiscard]] std::uint32_t crc32(std::span<const std::uint8_t> bytes, std::uint32_t crc = 0);
/// crc32() of registers as they travel, each register as two bytes, high byte first.
[[nodiscard]] std::uint32_t crc32_registers(std::span<const std::uint16_t> words,
                                            std::uint32_t crc = 0);

}  // namespace hullform::drivers
