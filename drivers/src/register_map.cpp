// Loading and validating register maps.

#include "hullform/drivers/register_map.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "hullform/config/yaml.hpp"

namespace hullform::drivers {
namespace {

const std::vector<std::string_view> kTables = {"holding", "input", "coil", "discrete"};
const std::vector<std::string_view> kTypes = {"u16", "i16", "u32", "i32", "f32", "bool", "ascii"};

bool valid_name(std::string_view name) {
  return !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
  });
}

std::string place(const RegisterMap& map, const Register& reg) {
  return map.source + ":" + std::to_string(reg.line);
}

// "'name' (holding 10..11)"
std::string describe(const Register& reg) {
  std::string out =
      "'" + reg.name + "' (" + to_string(reg.table) + " " + std::to_string(reg.address);
  if (reg.size() > 1) out += ".." + std::to_string(reg.last_address());
  return out + ")";
}

Result<Register> read_register(const config::Reader& reader, const YAML::Node& node,
                               std::size_t index) {
  const std::string section = "registers[" + std::to_string(index) + "]";
  auto fields = reader.fields(
      node, {"name", "table", "address", "type", "count", "scale", "unit", "access", "description"},
      section);
  if (!fields) return tl::unexpected(fields.error());
  for (const char* key : {"name", "table", "address", "type", "access"}) {
    if (!fields->has(key)) return reader.fail(node, section + ": missing key '" + key + "'");
  }
  Register reg;
  reg.line = static_cast<int>(node.Mark().line) + 1;
  auto name = reader.text(*fields->get("name"), "name");
  if (!name) return tl::unexpected(name.error());
  if (!valid_name(*name)) {
    return reader.fail(*fields->get("name"),
                       "name: expected [a-z0-9_]+, found " + config::found(*fields->get("name")));
  }
  reg.name = *name;
  auto table = reader.choice(*fields->get("table"), "table", kTables);
  if (!table) return tl::unexpected(table.error());
  reg.table =
      static_cast<Table>(std::find(kTables.begin(), kTables.end(), *table) - kTables.begin());
  auto address = reader.integer(*fields->get("address"), "address", 0, 65535);
  if (!address) return tl::unexpected(address.error());
  reg.address = static_cast<std::uint16_t>(*address);
  auto type = reader.choice(*fields->get("type"), "type", kTypes);
  if (!type) return tl::unexpected(type.error());
  reg.type =
      static_cast<ValueType>(std::find(kTypes.begin(), kTypes.end(), *type) - kTypes.begin());
  if (const auto count = fields->get("count")) {
    auto value = reader.integer(*count, "count", 1, 65536);
    if (!value) return tl::unexpected(value.error());
    reg.count = static_cast<int>(*value);
  }
  if (const auto scale = fields->get("scale")) {
    auto value = reader.number(*scale, "scale");
    if (!value) return tl::unexpected(value.error());
    if (*value == 0.0) return reader.fail(*scale, "scale: expected a number other than 0");
    if (*value != 1.0 && (reg.type == ValueType::boolean || reg.type == ValueType::ascii)) {
      return reader.fail(*scale, "scale: type " + *type + " has no scale");
    }
    reg.scale = *value;
  }
  if (const auto unit = fields->get("unit")) {
    auto value = reader.text(*unit, "unit");
    if (!value) return tl::unexpected(value.error());
    reg.unit = *value;
  }
  auto access = reader.choice(*fields->get("access"), "access", {"r", "rw"});
  if (!access) return tl::unexpected(access.error());
  reg.access = *access == "rw" ? Access::read_write : Access::read;
  if (const auto description = fields->get("description")) {
    auto value = reader.text(*description, "description");
    if (!value) return tl::unexpected(value.error());
    reg.description = *value;
  }
  return reg;
}

}  // namespace

// === Names

const char* to_string(Table table) {
  switch (table) {
    case Table::holding:
      return "holding";
    case Table::input:
      return "input";
    case Table::coil:
      return "coil";
    case Table::discrete:
      return "discrete";
  }
  return "?";
}

const char* to_string(ValueType type) {
  switch (type) {
    case ValueType::u16:
      return "u16";
    case ValueType::i16:
      return "i16";
    case ValueType::u32:
      return "u32";
    case ValueType::i32:
      return "i32";
    case ValueType::f32:
      return "f32";
    case ValueType::boolean:
      return "bool";
    case ValueType::ascii:
      return "ascii";
  }
  return "?";
}

const char* to_string(WordOrder order) { return order == WordOrder::big ? "big" : "little"; }
const char* to_string(Access access) { return access == Access::read ? "r" : "rw"; }

int Register::element_size() const {
  return type == ValueType::u32 || type == ValueType::i32 || type == ValueType::f32 ? 2 : 1;
}

int Register::size() const { return count * element_size(); }

const Register* RegisterMap::find(std::string_view name) const {
  for (const Register& reg : registers) {
    if (reg.name == name) return &reg;
  }
  return nullptr;
}

Result<const Register*> RegisterMap::get(std::string_view name) const {
  if (const Register* reg = find(name)) return reg;
  return make_error(ErrorCode::NotFound,
                    source + ": no register '" + std::string(name) + "' in " + device);
}

// === Validation

Result<void> validate_register_map(const RegisterMap& map) {
  for (std::size_t i = 0; i < map.registers.size(); ++i) {
    const Register& reg = map.registers[i];
    if (!valid_name(reg.name)) {
      return make_error(ErrorCode::InvalidConfig,
                        place(map, reg) + ": register name '" + reg.name + "' is not [a-z0-9_]+");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (map.registers[j].name == reg.name) {
        return make_error(ErrorCode::InvalidConfig,
                          place(map, reg) + ": duplicate register name '" + reg.name +
                              "' (first at " + place(map, map.registers[j]) + ")");
      }
    }
    if (reg.count < 1) {
      return make_error(ErrorCode::InvalidConfig,
                        place(map, reg) + ": register " + describe(reg) + " has count < 1");
    }
    if ((reg.type == ValueType::boolean) != is_bit_table(reg.table)) {
      return make_error(ErrorCode::InvalidConfig,
                        place(map, reg) + ": register '" + reg.name + "' of type " +
                            to_string(reg.type) + " cannot live in the " + to_string(reg.table) +
                            " table (bool belongs in coil or discrete, every other type in "
                            "holding or input)");
    }
    if (reg.access == Access::read_write &&
        (reg.table == Table::input || reg.table == Table::discrete)) {
      return make_error(ErrorCode::InvalidConfig, place(map, reg) + ": register '" + reg.name +
                                                      "' is rw, but the " + to_string(reg.table) +
                                                      " table cannot be written over Modbus");
    }
    if (reg.last_address() > 65535) {
      return make_error(ErrorCode::InvalidConfig, place(map, reg) + ": register " + describe(reg) +
                                                      " ends beyond address 65535");
    }
    if (!std::isfinite(reg.scale) || reg.scale == 0.0) {
      return make_error(ErrorCode::InvalidConfig, place(map, reg) + ": register '" + reg.name +
                                                      "' has scale 0 or not finite");
    }
  }
  // Overlaps, per table, in address order.
  std::vector<const Register*> sorted;
  for (const Register& reg : map.registers) sorted.push_back(&reg);
  std::stable_sort(sorted.begin(), sorted.end(), [](const Register* a, const Register* b) {
    return a->table != b->table ? a->table < b->table : a->address < b->address;
  });
  for (std::size_t k = 1; k < sorted.size(); ++k) {
    const Register& a = *sorted[k - 1];
    const Register& b = *sorted[k];
    if (a.table == b.table && b.address <= a.last_address()) {
      const Register& later = a.line > b.line ? a : b;
      const Register& earlier = a.line > b.line ? b : a;
      return make_error(ErrorCode::InvalidConfig,
                        place(map, later) + ": register " + describe(later) + " overlaps " +
                            describe(earlier) + " at " + place(map, earlier));
    }
  }
  return {};
}

// === Loading

Result<RegisterMap> parse_register_map(std::string_view text, std::string_view source) {
  auto doc = config::parse_yaml(text, source, ErrorCode::InvalidConfig);
  if (!doc) return tl::unexpected(doc.error());
  const config::Reader reader(doc->source, ErrorCode::InvalidConfig);
  auto fields = reader.fields(doc->root, {"device", "word_order", "registers"}, "the register map");
  if (!fields) return tl::unexpected(fields.error());
  RegisterMap map;
  map.source = doc->source;
  for (const char* key : {"device", "word_order", "registers"}) {
    if (!fields->has(key)) {
      return reader.fail(doc->root, std::string("the register map: missing key '") + key + "'");
    }
  }
  auto device = reader.text(*fields->get("device"), "device");
  if (!device) return tl::unexpected(device.error());
  if (device->empty()) return reader.fail(*fields->get("device"), "device: expected a name");
  map.device = *device;
  auto order = reader.choice(*fields->get("word_order"), "word_order", {"big", "little"});
  if (!order) return tl::unexpected(order.error());
  map.word_order = *order == "big" ? WordOrder::big : WordOrder::little;
  auto list = reader.list(*fields->get("registers"), "registers");
  if (!list) return tl::unexpected(list.error());
  if (list->size() == 0) return reader.fail(*list, "registers: expected at least one register");
  for (std::size_t i = 0; i < list->size(); ++i) {
    auto reg = read_register(reader, (*list)[i], i);
    if (!reg) return tl::unexpected(reg.error());
    map.registers.push_back(std::move(*reg));
  }
  if (auto ok = validate_register_map(map); !ok) return tl::unexpected(ok.error());
  return map;
}

Result<RegisterMap> load_register_map(const std::filesystem::path& file) {
  auto text = config::read_text_file(file);
  if (!text) return tl::unexpected(text.error());
  return parse_register_map(*text, file.string());
}

}  // namespace hullform::drivers
