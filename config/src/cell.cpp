#include "hullform/config/cell.hpp"

#include <map>

#include "hullform/config/text.hpp"
#include "hullform/config/yaml.hpp"

namespace hullform::config {
namespace {

const std::vector<std::string_view> kTopKeys = {"cell", "devices"};
const std::vector<std::string_view> kCellKeys = {"name"};
const std::vector<std::string_view> kDeviceNames = {"gantry", "head"};
const std::vector<std::string_view> kDeviceKeys = {
    "transport", "host",      "port",      "unit",  "serial", "baud",
    "parity",    "data_bits", "stop_bits", "rs485", "map",    "response_timeout_ms"};
const std::vector<std::string_view> kTcpOnly = {"host", "port"};
const std::vector<std::string_view> kRtuOnly = {"serial",    "baud",      "parity",
                                                "data_bits", "stop_bits", "rs485"};

std::string join(const std::vector<std::string_view>& words) {
  std::string out;
  for (const std::string_view w : words) out += (out.empty() ? "" : ", ") + std::string(w);
  return out;
}

std::vector<std::string> split_dots(std::string_view key) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t dot = key.find('.', start);
    parts.emplace_back(key.substr(start, dot == std::string_view::npos ? dot : dot - start));
    if (dot == std::string_view::npos) return parts;
    start = dot + 1;
  }
}

// An override's key checked against the file's schema, before it touches the document.
Result<void> check_override_key(const std::vector<std::string>& parts, const std::string& label) {
  auto unknown = [&](const std::string& word, const std::vector<std::string_view>& known,
                     const std::string& section) {
    std::string message = label + ": unknown key " + quoted_excerpt(word) + " in " + section +
                          " (known: " + join(known);
    if (const auto guess = closest_word(word, known)) message += "; did you mean '" + *guess + "'?";
    return make_error(ErrorCode::InvalidConfig, message + ")");
  };
  auto known = [](const std::string& word, const std::vector<std::string_view>& list) {
    for (const std::string_view k : list)
      if (k == word) return true;
    return false;
  };
  for (const std::string& part : parts) {
    if (part.empty())
      return make_error(ErrorCode::InvalidConfig, label + ": expected dotted.key=value");
  }
  if (!known(parts[0], kTopKeys)) return unknown(parts[0], kTopKeys, "the cell file");
  const bool cell = parts[0] == "cell";
  const std::size_t depth = cell ? 2 : 3;
  if (parts.size() >= 2 && cell && !known(parts[1], kCellKeys))
    return unknown(parts[1], kCellKeys, "cell");
  if (parts.size() >= 2 && !cell && !known(parts[1], kDeviceNames))
    return unknown(parts[1], kDeviceNames, "devices");
  if (parts.size() >= 3 && !cell && !known(parts[2], kDeviceKeys))
    return unknown(parts[2], kDeviceKeys, "devices." + parts[1]);
  if (parts.size() != depth) {
    return make_error(ErrorCode::InvalidConfig,
                      label + ": --set takes a key holding one value, such as " +
                          (cell ? std::string("cell.name") : "devices.head.port"));
  }
  return {};
}

// The --set options applied to the document; remembers which key each one set, so an error
// about that value names the --set rather than the file.
class Overrides {
 public:
  Result<void> apply(YAML::Node& root, const std::vector<std::string>& texts) {
    for (const std::string& text : texts) {
      const std::string label = "--set " + text;
      const std::size_t eq = text.find('=');
      if (eq == std::string::npos || eq == 0)
        return make_error(ErrorCode::InvalidConfig, label + ": expected dotted.key=value");
      const std::string key = text.substr(0, eq);
      const auto parts = split_dots(key);
      if (auto ok = check_override_key(parts, label); !ok) return ok;
      if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
      // reset(), not operator=: assigning one yaml-cpp handle to another rewrites the node
      // the first one referred to.
      YAML::Node node;
      node.reset(root);
      std::string path = "the cell file";
      for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
        if (!node.IsMap())
          return make_error(ErrorCode::InvalidConfig, label + ": " + path + " is not a mapping");
        if (!node[parts[i]] || node[parts[i]].IsNull())
          node[parts[i]] = YAML::Node(YAML::NodeType::Map);
        YAML::Node child = node[parts[i]];
        node.reset(child);
        path = i == 0 ? parts[0] : path + "." + parts[i];
      }
      if (!node.IsMap())
        return make_error(ErrorCode::InvalidConfig, label + ": " + path + " is not a mapping");
      node[parts.back()] = YAML::Node(text.substr(eq + 1));
      labels_[key] = label;
    }
    return {};
  }

  // An error about `key` read from a --set carries the --set, not the file's name.
  template <typename T>
  Result<T> relabel(Result<T> result, const std::string& key, const std::string& source) const {
    if (result) return result;
    const auto it = labels_.find(key);
    const std::string prefix = source + ": ";
    if (it == labels_.end() || result.error().message.rfind(prefix, 0) != 0) return result;
    return make_error(result.error().code,
                      it->second + ": " + result.error().message.substr(prefix.size()));
  }

 private:
  std::map<std::string, std::string> labels_;
};

class CellReader {
 public:
  CellReader(const Reader& reader, const Overrides& overrides, std::filesystem::path base_dir)
      : r_(reader), overrides_(overrides), base_dir_(std::move(base_dir)) {}

  Result<DeviceConfig> device(const std::string& name, const YAML::Node& node) const {
    const std::string section = "devices." + name;
    auto fields = r_.fields(node, kDeviceKeys, section);
    if (!fields) return tl::unexpected(fields.error());
    DeviceConfig d;
    d.name = name;
    auto get = [&](std::string_view key) { return fields->get(key); };
    auto key = [&](std::string_view k) { return section + "." + std::string(k); };
    if (const auto n = get("transport")) {
      auto t = relabel(r_.choice(*n, key("transport"), {"tcp", "rtu"}), key("transport"));
      if (!t) return tl::unexpected(t.error());
      d.transport = *t == "rtu" ? Transport::rtu : Transport::tcp;
    }
    const bool tcp = d.transport == Transport::tcp;
    for (const std::string_view k : tcp ? kRtuOnly : kTcpOnly) {
      if (const auto n = fields->key_node(k)) {
        return relabel(Result<DeviceConfig>(
                           r_.fail(*n, key(k) + ": only for transport " + (tcp ? "rtu" : "tcp") +
                                           " (this device is " + (tcp ? "tcp" : "rtu") + ")")),
                       key(k));
      }
    }
    auto integer = [&](std::string_view k, int& target, long long lo, long long hi,
                       bool required) -> Result<void> {
      const auto n = get(k);
      if (!n) {
        if (!required) return {};
        return r_.fail(node, section + ": missing key '" + std::string(k) + "'");
      }
      auto v = relabel(r_.integer(*n, key(k), lo, hi), key(k));
      if (!v) return tl::unexpected(v.error());
      target = static_cast<int>(*v);
      return {};
    };
    auto text = [&](std::string_view k, std::string& target) -> Result<void> {
      const auto n = get(k);
      if (!n) return r_.fail(node, section + ": missing key '" + std::string(k) + "'");
      auto v = relabel(r_.text(*n, key(k)), key(k));
      if (!v) return tl::unexpected(v.error());
      if (v->empty()) return relabel(Result<void>(r_.fail(*n, key(k) + ": empty")), key(k));
      target = *v;
      return {};
    };
    Result<void> ok;
    if (tcp) {
      ok = text("host", d.host);
      if (ok) ok = integer("port", d.port, 1, 65535, true);
      if (ok) ok = integer("unit", d.unit, 0, 255, false);
    } else {
      ok = text("serial", d.serial);
      if (ok) ok = integer("unit", d.unit, 1, 247, false);
      if (ok) ok = integer("baud", d.baud, 300, 4000000, false);
      if (ok) ok = integer("data_bits", d.data_bits, 5, 8, false);
      if (ok) ok = integer("stop_bits", d.stop_bits, 1, 2, false);
      if (ok) {
        if (const auto n = get("parity")) {
          auto p = relabel(r_.choice(*n, key("parity"), {"N", "E", "O"}), key("parity"));
          if (!p) return tl::unexpected(p.error());
          d.parity = (*p)[0];
        }
        if (const auto n = get("rs485")) {
          auto b = relabel(r_.boolean(*n, key("rs485")), key("rs485"));
          if (!b) return tl::unexpected(b.error());
          d.rs485 = *b;
        }
      }
    }
    if (ok) ok = integer("response_timeout_ms", d.response_timeout_ms, 10, 60000, false);
    std::string map;
    if (ok) ok = text("map", map);
    if (!ok) return tl::unexpected(ok.error());
    d.map = std::filesystem::path(map).is_absolute() ? std::filesystem::path(map) : base_dir_ / map;
    std::error_code ec;
    if (!std::filesystem::is_regular_file(d.map, ec)) {
      return relabel(Result<DeviceConfig>(
                         r_.fail(*get("map"), key("map") + ": no register map at " + d.map.string(),
                                 ErrorCode::NotFound)),
                     key("map"));
    }
    return d;
  }

  template <typename T>
  Result<T> relabel(Result<T> result, const std::string& key) const {
    return overrides_.relabel(std::move(result), key, r_.source());
  }

 private:
  const Reader& r_;
  const Overrides& overrides_;
  std::filesystem::path base_dir_;
};

}  // namespace

std::string DeviceConfig::endpoint() const {
  if (transport == Transport::rtu) {
    return "rtu " + serial + " unit " + std::to_string(unit);
  }
  const bool v6 = host.find(':') != std::string::npos;
  return "tcp " + (v6 ? "[" + host + "]" : host) + ":" + std::to_string(port) + " unit " +
         std::to_string(unit);
}

const DeviceConfig* CellConfig::find(std::string_view device_name) const {
  for (const DeviceConfig& d : devices)
    if (d.name == device_name) return &d;
  return nullptr;
}

Result<const DeviceConfig*> CellConfig::device(std::string_view device_name) const {
  if (const DeviceConfig* d = find(device_name)) return d;
  std::string names;
  for (const DeviceConfig& d : devices) names += (names.empty() ? "" : ", ") + d.name;
  return make_error(ErrorCode::NotFound, source + ": no device '" + std::string(device_name) +
                                             "' under devices (configured: " + names + ")");
}

const std::vector<std::string_view>& known_device_names() { return kDeviceNames; }

Result<CellConfig> parse_cell_config(std::string_view text, std::string_view source,
                                     const std::filesystem::path& base_dir,
                                     const std::vector<std::string>& overrides) {
  auto doc = parse_yaml(text, source, ErrorCode::InvalidConfig);
  if (!doc) return tl::unexpected(doc.error());
  Overrides applied;
  if (auto ok = applied.apply(doc->root, overrides); !ok) return tl::unexpected(ok.error());
  const Reader reader(doc->source, ErrorCode::InvalidConfig);
  auto top = reader.fields(doc->root, kTopKeys, "the cell file");
  if (!top) return tl::unexpected(top.error());
  CellConfig cell;
  cell.source = doc->source;
  const auto cell_node = top->get("cell");
  if (!cell_node) return reader.fail(doc->root, "missing key 'cell' ({name: ...})");
  auto cell_fields = reader.fields(*cell_node, kCellKeys, "cell");
  if (!cell_fields) return tl::unexpected(cell_fields.error());
  const auto name = cell_fields->get("name");
  if (!name) return reader.fail(*cell_node, "cell: missing key 'name'");
  auto name_text = applied.relabel(reader.text(*name, "cell.name"), "cell.name", doc->source);
  if (!name_text) return tl::unexpected(name_text.error());
  cell.name = *name_text;
  const auto devices = top->get("devices");
  if (!devices) return reader.fail(doc->root, "missing key 'devices' (gantry, head)");
  auto device_fields = reader.fields(*devices, kDeviceNames, "devices");
  if (!device_fields) return tl::unexpected(device_fields.error());
  const CellReader cell_reader(reader, applied, base_dir);
  for (auto it = devices->begin(); it != devices->end(); ++it) {
    auto d = cell_reader.device(it->first.Scalar(), it->second);
    if (!d) return tl::unexpected(d.error());
    cell.devices.push_back(std::move(*d));
  }
  if (cell.devices.empty()) return reader.fail(*devices, "devices: no device configured");
  return cell;
}

Result<CellConfig> load_cell_config(const std::filesystem::path& file,
                                    const std::vector<std::string>& overrides) {
  auto text = read_text_file(file);
  if (!text) return tl::unexpected(text.error());
  return parse_cell_config(*text, file.string(), file.parent_path(), overrides);
}

}  // namespace hullform::config
