#pragma once
/// \file
/// The registers a Modbus server serves: a libmodbus mapping laid out by a register map, read
/// and written by name, and the checks a request passes before libmodbus answers it (every
/// address inside an entry of the map, writes only to rw entries). The simulated devices and
/// hullformd's PLC server both serve one.

#include <modbus/modbus.h>

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "hullform/drivers/register_map.hpp"

namespace hullform::drivers {

/// What a request asks of the tables, decoded from its PDU.
struct RequestRange {
  int function = 0;
  Table table = Table::holding;
  int address = 0;
  int count = 0;
  bool write = false;
  // FC 0x17 also reads.
  int read_address = 0;
  int read_count = 0;
};

class RegisterBank {
 public:
  explicit RegisterBank(RegisterMap map);
  ~RegisterBank();
  RegisterBank(const RegisterBank&) = delete;
  RegisterBank& operator=(const RegisterBank&) = delete;

  [[nodiscard]] const RegisterMap& map() const { return map_; }
  [[nodiscard]] modbus_mapping_t* mapping() { return mapping_; }
  /// Every register and bit back to 0 (power-on).
  void clear();

  /// The exception code to answer `pdu` with (without the transport header), or nullopt
  /// when libmodbus answers it normally: 01 for a function the servers do not serve, 03 for a
  /// quantity, byte count or coil value the protocol refuses (or a frame too short for its
  /// values), 02 when an address lies outside every entry or a write touches an `r` entry.
  /// `range` receives what the request asks.
  [[nodiscard]] std::optional<int> check(std::span<const std::uint8_t> pdu,
                                         RequestRange& range) const;

  // === Values by name (programmer errors, such as an unknown name, assert)
  [[nodiscard]] const Register& entry(std::string_view name) const;
  [[nodiscard]] std::vector<std::uint16_t> words(std::string_view name) const;
  void set_words(std::string_view name, std::span<const std::uint16_t> words, int offset = 0);
  [[nodiscard]] double number(std::string_view name, int index = 0) const;
  [[nodiscard]] std::vector<double> numbers(std::string_view name) const;
  /// Raw integer value (u16/u32/i16/i32 without scale).
  [[nodiscard]] std::uint32_t raw(std::string_view name) const;
  void set_number(std::string_view name, double value, int index = 0);
  void set_raw(std::string_view name, std::uint32_t value);
  void set_text(std::string_view name, std::string_view text);
  [[nodiscard]] bool bit(std::string_view name) const;
  void set_bit(std::string_view name, bool value);
  /// Registers [address, address + count) of a table, for records and CRCs.
  [[nodiscard]] std::vector<std::uint16_t> block(Table table, int address, int count) const;
  /// True when [address, address + count) of `table` overlaps entry `name`.
  [[nodiscard]] bool touches(std::string_view name, int address, int count) const;

 private:
  [[nodiscard]] std::uint16_t* table_words(Table table);
  [[nodiscard]] const std::uint16_t* table_words(Table table) const;
  [[nodiscard]] std::uint8_t* table_bits(Table table);
  [[nodiscard]] const std::uint8_t* table_bits(Table table) const;

  RegisterMap map_;
  std::unordered_map<std::string, std::size_t> by_name_;
  // Per table and address: -1 outside the map, else the entry's index.
  std::vector<int> owner_[4];
  modbus_mapping_t* mapping_ = nullptr;
};

}  // namespace hullform::drivers
