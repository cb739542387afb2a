#include "hullform/drivers/register_bank.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace hullform::drivers {
namespace {

int table_slot(Table t) { return static_cast<int>(t); }

int read_u16(std::span<const std::uint8_t> pdu, std::size_t at) {
  return (pdu[at] << 8) | pdu[at + 1];
}

// Exception 03 where modbus_reply (3.1.6) would answer 03 itself: quantities outside the
// protocol's limits, a byte count that disagrees with its quantity, a coil value other than
// 0x0000/0xFF00. Also a frame shorter than its byte count says, whose values modbus_reply would
// take from past its end. What passes is answered normally by libmodbus.
std::optional<int> check_values(std::span<const std::uint8_t> pdu, const RequestRange& range) {
  auto within = [](int count, int limit) { return count >= 1 && count <= limit; };
  auto bytes_follow = [&](std::size_t at, std::size_t bytes) {
    return pdu.size() >= at + 1 && pdu[at] == bytes && pdu.size() >= at + 1 + bytes;
  };
  bool good = true;
  switch (range.function) {
    case 0x01:
    case 0x02:
      good = within(range.count, MODBUS_MAX_READ_BITS);
      break;
    case 0x03:
    case 0x04:
      good = within(range.count, MODBUS_MAX_READ_REGISTERS);
      break;
    case 0x05: {
      const int value = read_u16(pdu, 3);
      good = value == 0 || value == 0xFF00;
      break;
    }
    case 0x0F:
      good = within(range.count, MODBUS_MAX_WRITE_BITS) &&
             bytes_follow(5, static_cast<std::size_t>((range.count + 7) / 8));
      break;
    case 0x10:
      good = within(range.count, MODBUS_MAX_WRITE_REGISTERS) &&
             bytes_follow(5, static_cast<std::size_t>(2 * range.count));
      break;
    case 0x17:
      good = within(range.read_count, MODBUS_MAX_WR_READ_REGISTERS) &&
             within(range.count, MODBUS_MAX_WR_WRITE_REGISTERS) &&
             bytes_follow(9, static_cast<std::size_t>(2 * range.count));
      break;
    default:
      break;
  }
  if (good) return std::nullopt;
  return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
}

}  // namespace

RegisterBank::RegisterBank(RegisterMap map) : map_(std::move(map)) {
  int size[4] = {0, 0, 0, 0};
  for (std::size_t i = 0; i < map_.registers.size(); ++i) {
    const auto& r = map_.registers[i];
    by_name_[r.name] = i;
    int& s = size[table_slot(r.table)];
    s = std::max(s, r.last_address() + 1);
  }
  for (int t = 0; t < 4; ++t) owner_[t].assign(static_cast<std::size_t>(size[t]), -1);
  for (std::size_t i = 0; i < map_.registers.size(); ++i) {
    const auto& r = map_.registers[i];
    for (int a = r.address; a <= r.last_address(); ++a)
      owner_[table_slot(r.table)][static_cast<std::size_t>(a)] = static_cast<int>(i);
  }
  // At least one element per table, so an empty table still has a valid pointer; the checks
  // above refuse every address of it anyway.
  mapping_ = modbus_mapping_new_start_address(
      0, static_cast<unsigned>(std::max(1, size[table_slot(Table::coil)])), 0,
      static_cast<unsigned>(std::max(1, size[table_slot(Table::discrete)])), 0,
      static_cast<unsigned>(std::max(1, size[table_slot(Table::holding)])), 0,
      static_cast<unsigned>(std::max(1, size[table_slot(Table::input)])));
  if (mapping_ == nullptr) throw std::bad_alloc();
}

RegisterBank::~RegisterBank() { modbus_mapping_free(mapping_); }

void RegisterBank::clear() {
  std::fill_n(mapping_->tab_bits, mapping_->nb_bits, 0);
  std::fill_n(mapping_->tab_input_bits, mapping_->nb_input_bits, 0);
  std::fill_n(mapping_->tab_registers, mapping_->nb_registers, 0);
  std::fill_n(mapping_->tab_input_registers, mapping_->nb_input_registers, 0);
}

std::optional<int> RegisterBank::check(std::span<const std::uint8_t> pdu,
                                       RequestRange& range) const {
  if (pdu.empty()) return MODBUS_EXCEPTION_ILLEGAL_FUNCTION;
  range = {};
  range.function = pdu[0];
  auto need = [&](std::size_t bytes) { return pdu.size() >= bytes; };
  switch (range.function) {
    case 0x01:
      range.table = Table::coil;
      break;
    case 0x02:
      range.table = Table::discrete;
      break;
    case 0x03:
      range.table = Table::holding;
      break;
    case 0x04:
      range.table = Table::input;
      break;
    case 0x05:
      range.table = Table::coil;
      range.write = true;
      break;
    case 0x06:
      range.table = Table::holding;
      range.write = true;
      break;
    case 0x0F:
      range.table = Table::coil;
      range.write = true;
      break;
    case 0x10:
      range.table = Table::holding;
      range.write = true;
      break;
    case 0x17:
      range.table = Table::holding;
      range.write = true;
      break;
    default:
      return MODBUS_EXCEPTION_ILLEGAL_FUNCTION;
  }
  if (!need(5)) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
  range.address = read_u16(pdu, 1);
  range.count = (range.function == 0x05 || range.function == 0x06) ? 1 : read_u16(pdu, 3);
  if (range.function == 0x17) {
    if (!need(9)) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
    range.read_address = range.address;
    range.read_count = range.count;
    range.address = read_u16(pdu, 5);
    range.count = read_u16(pdu, 7);
  }
  if (auto refused = check_values(pdu, range)) return refused;
  auto inside = [&](int address, int count, bool write) -> std::optional<int> {
    const auto& owners = owner_[table_slot(range.table)];
    for (int a = address; a < address + count; ++a) {
      if (a >= static_cast<int>(owners.size()) || owners[static_cast<std::size_t>(a)] < 0)
        return MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
      if (write &&
          map_.registers[static_cast<std::size_t>(owners[static_cast<std::size_t>(a)])].access !=
              Access::read_write)
        return MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
    }
    return std::nullopt;
  };
  if (range.function == 0x17) {
    if (auto e = inside(range.read_address, range.read_count, false)) return e;
  }
  return inside(range.address, range.count, range.write);
}

const Register& RegisterBank::entry(std::string_view name) const {
  const auto it = by_name_.find(std::string(name));
  if (it == by_name_.end())
    throw std::logic_error(map_.source + ": the server needs register '" + std::string(name) + "'");
  return map_.registers[it->second];
}

std::uint16_t* RegisterBank::table_words(Table table) {
  return table == Table::holding ? mapping_->tab_registers : mapping_->tab_input_registers;
}
const std::uint16_t* RegisterBank::table_words(Table table) const {
  return table == Table::holding ? mapping_->tab_registers : mapping_->tab_input_registers;
}
std::uint8_t* RegisterBank::table_bits(Table table) {
  return table == Table::coil ? mapping_->tab_bits : mapping_->tab_input_bits;
}
const std::uint8_t* RegisterBank::table_bits(Table table) const {
  return table == Table::coil ? mapping_->tab_bits : mapping_->tab_input_bits;
}

std::vector<std::uint16_t> RegisterBank::words(std::string_view name) const {
  const auto& r = entry(name);
  const std::uint16_t* base = table_words(r.table) + r.address;
  return {base, base + r.size()};
}

std::vector<std::uint16_t> RegisterBank::block(Table table, int address, int count) const {
  const std::uint16_t* base = table_words(table) + address;
  return {base, base + count};
}

void RegisterBank::set_words(std::string_view name, std::span<const std::uint16_t> words,
                             int offset) {
  const auto& r = entry(name);
  const int n = std::min<int>(static_cast<int>(words.size()), r.size() - offset);
  std::copy_n(words.begin(), n, table_words(r.table) + r.address + offset);
}

std::vector<double> RegisterBank::numbers(std::string_view name) const {
  const auto& r = entry(name);
  const auto w = words(name);
  auto values = decode_numbers(map_, r, w, r.address);
  if (!values) throw std::logic_error(values.error().message);
  return *values;
}

double RegisterBank::number(std::string_view name, int index) const {
  const auto& r = entry(name);
  const int element = r.element_size();
  const std::uint16_t* base = table_words(r.table) + r.address + index * element;
  Register one = r;
  one.count = 1;
  auto values =
      decode_numbers(map_, one, std::span(base, static_cast<std::size_t>(element)), one.address);
  if (!values) throw std::logic_error(values.error().message);
  return values->front();
}

std::uint32_t RegisterBank::raw(std::string_view name) const {
  const auto& r = entry(name);
  const std::uint16_t* w = table_words(r.table) + r.address;
  if (r.element_size() == 1) return w[0];
  return map_.word_order == WordOrder::big ? (std::uint32_t{w[0]} << 16) | w[1]
                                           : (std::uint32_t{w[1]} << 16) | w[0];
}

void RegisterBank::set_raw(std::string_view name, std::uint32_t value) {
  const auto& r = entry(name);
  std::uint16_t* w = table_words(r.table) + r.address;
  if (r.element_size() == 1) {
    w[0] = static_cast<std::uint16_t>(value);
    return;
  }
  const auto high = static_cast<std::uint16_t>(value >> 16);
  const auto low = static_cast<std::uint16_t>(value & 0xFFFF);
  if (map_.word_order == WordOrder::big) {
    w[0] = high;
    w[1] = low;
  } else {
    w[0] = low;
    w[1] = high;
  }
}

void RegisterBank::set_number(std::string_view name, double value, int index) {
  const auto& r = entry(name);
  Register one = r;
  one.count = 1;
  one.address = static_cast<std::uint16_t>(r.address + index * r.element_size());
  const double v[1] = {value};
  auto w = encode_numbers(map_, one, v);
  if (!w) throw std::logic_error(r.name + ": " + w.error().message);
  std::copy(w->begin(), w->end(), table_words(r.table) + one.address);
}

void RegisterBank::set_text(std::string_view name, std::string_view text) {
  const auto& r = entry(name);
  auto w = encode_text(r, text);
  if (!w) throw std::logic_error(w.error().message);
  std::copy(w->begin(), w->end(), table_words(r.table) + r.address);
}

bool RegisterBank::bit(std::string_view name) const {
  const auto& r = entry(name);
  return table_bits(r.table)[r.address] != 0;
}

void RegisterBank::set_bit(std::string_view name, bool value) {
  const auto& r = entry(name);
  table_bits(r.table)[r.address] = value ? 1 : 0;
}

bool RegisterBank::touches(std::string_view name, int address, int count) const {
  const auto& r = entry(name);
  return address <= r.last_address() && address + count > r.address;
}

}  // namespace hullform::drivers
