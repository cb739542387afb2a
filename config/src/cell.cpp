#include "hullform/config/cell.hpp"

#include <array>
#include <map>
#include <system_error>

#include "hullform/config/text.hpp"
#include "hullform/config/yaml.hpp"
#include "hullform/core/expects.hpp"

namespace hullform::config {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string_view> kDeviceNames = {"gantry", "head"};
const std::vector<std::string_view> kDeviceKeys = {
    "transport", "host",      "port",      "unit",  "serial", "baud",
    "parity",    "data_bits", "stop_bits", "rs485", "map",    "response_timeout_ms"};
const std::vector<std::string_view> kTcpOnly = {"host", "port"};
const std::vector<std::string_view> kRtuOnly = {"serial",    "baud",      "parity",
                                                "data_bits", "stop_bits", "rs485"};
const std::vector<std::string_view> kPlateKeys = {"design", "thickness_mm"};
// sockaddr_un's sun_path holds 108 bytes with the terminating NUL.
constexpr std::size_t kMaxSocketPathBytes = 107;
constexpr std::size_t kMaxPlateIdChars = 32;

// One mapping of the cell file: its dotted path ("" for the file itself) and its keys. A key
// holding a mapping has a row of its own; every other key holds one value. The file reader and
// the --set check both read this table, so a new key is one word here plus the code reading it.
struct Section {
  std::string path;
  std::vector<std::string_view> keys;
};

const std::vector<Section>& schema() {
  static const std::vector<Section> rows = [] {
    std::vector<Section> s = {
        {"", {"cell", "devices", "plc", "designs_dir", "store", "control", "cycle", "scan"}},
        {"cell", {"name"}},
        {"devices", kDeviceNames},
        {"plc", {"listen_host", "listen_port", "map", "heartbeat_timeout_ms"}},
        {"store", {"dir"}},
        {"control", {"socket", "operators_group"}},
        {"cycle", {"tolerance", "max_iterations", "process_model", "hold_on_ambiguous_compare"}},
        {"cycle.tolerance", {"max_mm", "rms_mm"}},
        {"scan", {"area_mm", "line_spacing_mm", "point_spacing_mm", "noise_mm"}},
    };
    for (const std::string_view d : kDeviceNames)
      s.push_back({"devices." + std::string(d), kDeviceKeys});
    return s;
  }();
  return rows;
}

const Section* find_section(std::string_view path) {
  for (const Section& s : schema())
    if (s.path == path) return &s;
  return nullptr;
}

const std::vector<std::string_view>& keys_of(std::string_view path) {
  const Section* s = find_section(path);
  HF_EXPECTS(s != nullptr);
  return s->keys;
}

std::string section_name(std::string_view path) {
  return path.empty() ? "the cell file" : std::string(path);
}

std::string dotted(std::string_view path, std::string_view key) {
  return path.empty() ? std::string(key) : std::string(path) + "." + std::string(key);
}

bool contains(const std::vector<std::string_view>& words, std::string_view word) {
  for (const std::string_view w : words)
    if (w == word) return true;
  return false;
}

std::string join(const std::vector<std::string_view>& words) {
  std::string out;
  for (const std::string_view w : words) out += (out.empty() ? "" : ", ") + std::string(w);
  return out;
}

// The first key holding one value at or below `path`, as an example for messages.
std::string first_value_key(std::string path) {
  while (const Section* s = find_section(path)) path = dotted(path, s->keys.front());
  return path;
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

// An override's key checked against the schema, before it touches the document.
Result<void> check_override_key(const std::vector<std::string>& parts, const std::string& label) {
  for (const std::string& part : parts) {
    if (part.empty())
      return make_error(ErrorCode::InvalidConfig, label + ": expected dotted.key=value");
  }
  auto not_one_value = [&](const std::string& path) {
    const std::string example = first_value_key(path);
    return make_error(ErrorCode::InvalidConfig,
                      label + ": --set takes a key holding one value, such as " + example);
  };
  std::string path;
  for (const std::string& part : parts) {
    const Section* section = find_section(path);
    if (section == nullptr) return not_one_value(path);  // a value's key with more after it
    if (!contains(section->keys, part)) {
      std::string message = label + ": unknown key " + quoted_excerpt(part) + " in " +
                            section_name(path) + " (known: " + join(section->keys);
      if (const auto guess = closest_word(part, section->keys))
        message += "; did you mean '" + *guess + "'?";
      return make_error(ErrorCode::InvalidConfig, message + ")");
    }
    path = dotted(path, part);
  }
  if (find_section(path) != nullptr) return not_one_value(path);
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

enum class Exists { unchecked, file, folder };

// How a path key is checked: whether it must name an existing file or folder, and what that
// file is, for the message ("no register map at ...").
struct PathRule {
  Exists exists = Exists::unchecked;
  std::string_view what;
};

// One mapping of the cell file, its keys read through checks that name FILE:LINE:COL (or the
// --set that gave the value) and the dotted key.
class SectionReader {
 public:
  SectionReader(const Reader& reader, const Overrides& overrides, const fs::path& base_dir,
                Fields fields, std::string path)
      : r_(reader),
        overrides_(overrides),
        base_dir_(base_dir),
        fields_(std::move(fields)),
        path_(std::move(path)) {}

  [[nodiscard]] const Fields& fields() const { return fields_; }
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::string key(std::string_view k) const { return dotted(path_, k); }

  // The mapping at `k`, read against its row of the schema; nullopt when the key is absent.
  Result<std::optional<SectionReader>> section(std::string_view k) const {
    const auto node = fields_.get(k);
    if (!node) return std::optional<SectionReader>();
    auto fields = r_.fields(*node, keys_of(key(k)), key(k));
    if (!fields) return tl::unexpected(fields.error());
    return std::optional<SectionReader>(
        SectionReader(r_, overrides_, base_dir_, std::move(*fields), key(k)));
  }

  Result<void> missing(std::string_view k) const {
    return r_.fail(fields_.node(), section_name(path_) + ": missing key '" + std::string(k) + "'");
  }

  // An error at the value of `k` (which is present).
  Result<void> fail(std::string_view k, const std::string& what,
                    ErrorCode code = ErrorCode::InvalidConfig) const {
    return relabel(Result<void>(r_.fail(*fields_.get(k), key(k) + ": " + what, code)), k);
  }

  // An error at the key `k` itself (which is present).
  Result<void> fail_key(std::string_view k, const std::string& what) const {
    return relabel(Result<void>(r_.fail(*fields_.key_node(k), key(k) + ": " + what)), k);
  }

  Result<void> choice(std::string_view k, std::string& target,
                      const std::vector<std::string_view>& choices) const {
    const auto n = fields_.get(k);
    if (!n) return {};
    auto v = relabel(r_.choice(*n, key(k), choices), k);
    if (!v) return tl::unexpected(v.error());
    target = *v;
    return {};
  }

  // A number in [lo, hi].
  Result<void> number(std::string_view k, double& target, double lo, double hi) const {
    const auto n = fields_.get(k);
    if (!n) return {};
    auto v = relabel(r_.number(*n, key(k), lo, hi), k);
    if (!v) return tl::unexpected(v.error());
    target = *v;
    return {};
  }

  // A list of exactly target.size() numbers in [lo, hi].
  template <std::size_t N>
  Result<void> numbers(std::string_view k, std::array<double, N>& target, double lo,
                       double hi) const {
    const auto n = fields_.get(k);
    if (!n) return {};
    auto items = relabel(r_.list(*n, key(k)), k);
    if (!items) return tl::unexpected(items.error());
    if (items->size() != N)
      return fail(
          k, "expected " + std::to_string(N) + " numbers, found " + std::to_string(items->size()));
    for (std::size_t i = 0; i < N; ++i) {
      auto v = relabel(r_.number((*items)[i], key(k), lo, hi), k);
      if (!v) return tl::unexpected(v.error());
      target[i] = *v;
    }
    return {};
  }

  Result<void> boolean(std::string_view k, bool& target) const {
    const auto n = fields_.get(k);
    if (!n) return {};
    auto v = relabel(r_.boolean(*n, key(k)), k);
    if (!v) return tl::unexpected(v.error());
    target = *v;
    return {};
  }

  Result<void> integer(std::string_view k, int& target, long long lo, long long hi,
                       bool required = false) const {
    const auto n = fields_.get(k);
    if (!n) return required ? missing(k) : Result<void>();
    auto v = relabel(r_.integer(*n, key(k), lo, hi), k);
    if (!v) return tl::unexpected(v.error());
    target = static_cast<int>(*v);
    return {};
  }

  // A non-empty string, or (with `empty_ok`) also "" and a bare key.
  Result<void> text(std::string_view k, std::string& target, bool required = false,
                    bool empty_ok = false) const {
    const auto n = fields_.get(k);
    if (!n) return required ? missing(k) : Result<void>();
    if (empty_ok && n->IsNull()) {
      target.clear();
      return {};
    }
    auto v = relabel(r_.text(*n, key(k)), k);
    if (!v) return tl::unexpected(v.error());
    if (v->empty() && !empty_ok) return fail(k, "empty");
    target = *v;
    return {};
  }

  Result<void> positive(std::string_view k, double& target) const {
    const auto n = fields_.get(k);
    if (!n) return {};
    auto v = relabel(r_.number(*n, key(k)), k);
    if (!v) return tl::unexpected(v.error());
    if (!(*v > 0.0)) return fail(k, "expected a number > 0, found " + found(*n));
    target = *v;
    return {};
  }

  // A path, resolved against the cell file's folder; left as it is when the key is absent.
  Result<void> path(std::string_view k, fs::path& target, PathRule rule, bool required = false,
                    bool empty_ok = false) const {
    std::string text_value;
    if (auto ok = text(k, text_value, required, empty_ok); !ok || !fields_.has(k)) return ok;
    if (text_value.empty()) {
      target.clear();
      return {};
    }
    const fs::path given(text_value);
    target = given.is_absolute() ? given : base_dir_ / given;
    std::error_code ec;
    if (rule.exists == Exists::file && !fs::is_regular_file(target, ec))
      return fail(k, "no " + std::string(rule.what) + " at " + target.string(),
                  ErrorCode::NotFound);
    if (rule.exists == Exists::folder && !fs::is_directory(target, ec))
      return fail(k, "no folder at " + target.string(), ErrorCode::NotFound);
    return {};
  }

  template <typename T>
  Result<T> relabel(Result<T> result, std::string_view k) const {
    return overrides_.relabel(std::move(result), key(k), r_.source());
  }

 private:
  const Reader& r_;
  const Overrides& overrides_;
  const fs::path& base_dir_;
  Fields fields_;
  std::string path_;
};

Result<DeviceConfig> read_device(const SectionReader& s) {
  DeviceConfig d;
  d.name = s.path().substr(s.path().find('.') + 1);
  std::string transport;
  if (auto ok = s.choice("transport", transport, {"tcp", "rtu"}); !ok)
    return tl::unexpected(ok.error());
  d.transport = transport == "rtu" ? Transport::rtu : Transport::tcp;
  const bool tcp = d.transport == Transport::tcp;
  for (const std::string_view k : tcp ? kRtuOnly : kTcpOnly) {
    if (s.fields().has(k)) {
      return tl::unexpected(s.fail_key(k, std::string("only for transport ") +
                                              (tcp ? "rtu" : "tcp") + " (this device is " +
                                              (tcp ? "tcp" : "rtu") + ")")
                                .error());
    }
  }
  Result<void> ok;
  if (tcp) {
    ok = s.text("host", d.host, true);
    if (ok) ok = s.integer("port", d.port, 1, 65535, true);
    if (ok) ok = s.integer("unit", d.unit, 0, 255);
  } else {
    ok = s.text("serial", d.serial, true);
    if (ok) ok = s.integer("unit", d.unit, 1, 247);
    if (ok) ok = s.integer("baud", d.baud, 300, 4000000);
    if (ok) ok = s.integer("data_bits", d.data_bits, 5, 8);
    if (ok) ok = s.integer("stop_bits", d.stop_bits, 1, 2);
    std::string parity;
    if (ok) ok = s.choice("parity", parity, {"N", "E", "O"});
    if (ok && !parity.empty()) d.parity = parity[0];
    if (ok) ok = s.boolean("rs485", d.rs485);
  }
  if (ok) ok = s.integer("response_timeout_ms", d.response_timeout_ms, 10, 60000);
  if (ok) ok = s.path("map", d.map, {Exists::file, "register map"}, true);
  if (!ok) return tl::unexpected(ok.error());
  return d;
}

Result<PlcServerConfig> read_plc(const SectionReader& s) {
  PlcServerConfig plc;
  Result<void> ok = s.text("listen_host", plc.listen_host);
  if (ok) ok = s.integer("listen_port", plc.listen_port, 0, 65535);
  if (ok) ok = s.path("map", plc.map, {Exists::file, "register map"}, true);
  if (ok) ok = s.integer("heartbeat_timeout_ms", plc.heartbeat_timeout_ms, 1, 60000);
  if (!ok) return tl::unexpected(ok.error());
  return plc;
}

Result<void> read_control(const SectionReader& s, ControlConfig& control) {
  Result<void> ok = s.path("socket", control.socket, {});
  if (ok && s.fields().has("socket") && control.socket.string().size() > kMaxSocketPathBytes) {
    ok = s.fail("socket", control.socket.string() + " is " +
                              std::to_string(control.socket.string().size()) +
                              " bytes, more than a Unix socket path holds (" +
                              std::to_string(kMaxSocketPathBytes) + ")");
  }
  // "" (or a bare key): root alone may command.
  if (ok) ok = s.text("operators_group", control.operators_group, false, true);
  return ok;
}

Result<void> read_cycle(const SectionReader& s, CycleConfig& cycle) {
  auto tolerance = s.section("tolerance");
  if (!tolerance) return tl::unexpected(tolerance.error());
  Result<void> ok;
  if (*tolerance) {
    ok = (*tolerance)->positive("max_mm", cycle.tolerance_max_mm);
    if (ok) ok = (*tolerance)->positive("rms_mm", cycle.tolerance_rms_mm);
  }
  if (ok) ok = s.integer("max_iterations", cycle.max_iterations, 1, 100);
  if (ok) ok = s.boolean("hold_on_ambiguous_compare", cycle.hold_on_ambiguous_compare);
  if (ok)
    ok = s.path("process_model", cycle.process_model, {Exists::file, "process model"}, false, true);
  return ok;
}

Result<void> read_scan(const SectionReader& s, ScanConfig& scan) {
  constexpr double kBedLimitMm = 100000.0;
  Result<void> ok = s.numbers("area_mm", scan.area_mm, -kBedLimitMm, kBedLimitMm);
  if (ok && (scan.area_mm[2] <= scan.area_mm[0] || scan.area_mm[3] <= scan.area_mm[1])) {
    ok = s.fail("area_mm", "expected [x0, y0, x1, y1] with x1 > x0 and y1 > y0");
  }
  if (ok) ok = s.number("line_spacing_mm", scan.line_spacing_mm, 0.5, 1000.0);
  if (ok) ok = s.number("point_spacing_mm", scan.point_spacing_mm, 0.5, 1000.0);
  if (ok) ok = s.number("noise_mm", scan.noise_mm, 0.0, 50.0);
  return ok;
}

// The daemon's sections, each optional; absent keys keep CellConfig's defaults.
Result<void> read_daemon_sections(const SectionReader& top, CellConfig& cell) {
  auto plc = top.section("plc");
  if (!plc) return tl::unexpected(plc.error());
  if (*plc) {
    auto server = read_plc(**plc);
    if (!server) return tl::unexpected(server.error());
    cell.plc = *server;
  }
  if (auto ok = top.path("designs_dir", cell.designs_dir, {Exists::folder, "folder"}); !ok)
    return ok;
  auto store = top.section("store");
  if (!store) return tl::unexpected(store.error());
  if (*store) {
    if (auto ok = (*store)->path("dir", cell.store.dir, {}); !ok) return ok;
  }
  auto control = top.section("control");
  if (!control) return tl::unexpected(control.error());
  if (*control) {
    if (auto ok = read_control(**control, cell.control); !ok) return ok;
  }
  auto cycle = top.section("cycle");
  if (!cycle) return tl::unexpected(cycle.error());
  if (*cycle) {
    if (auto ok = read_cycle(**cycle, cell.cycle); !ok) return ok;
  }
  auto scan = top.section("scan");
  if (!scan) return tl::unexpected(scan.error());
  if (*scan) return read_scan(**scan, cell.scan);
  return {};
}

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
  auto top_fields = reader.fields(doc->root, keys_of(""), section_name(""));
  if (!top_fields) return tl::unexpected(top_fields.error());
  const SectionReader top(reader, applied, base_dir, std::move(*top_fields), "");
  CellConfig cell;
  cell.source = doc->source;
  cell.base_dir = base_dir;
  auto cell_section = top.section("cell");
  if (!cell_section) return tl::unexpected(cell_section.error());
  if (!*cell_section) return reader.fail(doc->root, "missing key 'cell' ({name: ...})");
  if (auto ok = (*cell_section)->text("name", cell.name, true); !ok)
    return tl::unexpected(ok.error());
  auto devices = top.section("devices");
  if (!devices) return tl::unexpected(devices.error());
  if (!*devices) return reader.fail(doc->root, "missing key 'devices' (gantry, head)");
  const YAML::Node& device_map = (*devices)->fields().node();
  for (auto it = device_map.begin(); it != device_map.end(); ++it) {
    auto device_section = (*devices)->section(it->first.Scalar());
    if (!device_section) return tl::unexpected(device_section.error());
    auto d = read_device(**device_section);
    if (!d) return tl::unexpected(d.error());
    cell.devices.push_back(std::move(*d));
  }
  if (cell.devices.empty()) return reader.fail(device_map, "devices: no device configured");
  if (auto ok = read_daemon_sections(top, cell); !ok) return tl::unexpected(ok.error());
  return cell;
}

Result<CellConfig> load_cell_config(const std::filesystem::path& file,
                                    const std::vector<std::string>& overrides) {
  auto text = read_text_file(file);
  if (!text) return tl::unexpected(text.error());
  std::error_code ec;
  fs::path absolute = fs::absolute(file, ec);
  if (ec) absolute = file;
  return parse_cell_config(*text, file.string(), absolute.parent_path(), overrides);
}

Result<void> check_plate_id(std::string_view plate_id) {
  const std::string shown = "plate id " + quoted_excerpt(plate_id);
  const char* rule = " (1 to 32 characters of A-Z a-z 0-9 . _ -, not starting with '.')";
  if (plate_id.empty())
    return make_error(ErrorCode::InvalidInput, "plate id: empty" + std::string(rule));
  if (plate_id.size() > kMaxPlateIdChars) {
    return make_error(ErrorCode::InvalidInput,
                      shown + ": " + std::to_string(plate_id.size()) + " characters, at most 32");
  }
  if (plate_id.front() == '.')
    return make_error(ErrorCode::InvalidInput, shown + ": starts with '.'" + rule);
  for (const char c : plate_id) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) {
      return make_error(ErrorCode::InvalidInput, shown + ": character " +
                                                     quoted_excerpt(std::string_view(&c, 1)) +
                                                     " is not allowed" + rule);
    }
  }
  return {};
}

Result<PlateDesign> load_plate_design(const std::filesystem::path& designs_dir,
                                      std::string_view plate_id) {
  if (auto ok = check_plate_id(plate_id); !ok) return tl::unexpected(ok.error());
  const std::string id(plate_id);
  if (designs_dir.empty()) {
    return make_error(ErrorCode::InvalidConfig,
                      "plate '" + id + "': the cell file has no designs_dir to find its design in");
  }
  const fs::path file = designs_dir / (id + ".yaml");
  auto text = read_text_file(file);
  if (!text && text.error().code == ErrorCode::NotFound) {
    return make_error(ErrorCode::NotFound,
                      file.string() + ": no plate file for plate '" + id + "' in designs_dir");
  }
  if (!text) return tl::unexpected(text.error());
  auto doc = parse_yaml(*text, file.string(), ErrorCode::InvalidConfig);
  if (!doc) return tl::unexpected(doc.error());
  const Reader reader(doc->source, ErrorCode::InvalidConfig);
  auto fields = reader.fields(doc->root, kPlateKeys, "the plate file");
  if (!fields) return tl::unexpected(fields.error());
  PlateDesign plate{id, {}, std::nullopt, doc->source};
  const auto design = fields->get("design");
  if (!design) return reader.fail(doc->root, "the plate file: missing key 'design'");
  auto design_text = reader.text(*design, "design");
  if (!design_text) return tl::unexpected(design_text.error());
  if (design_text->empty()) return reader.fail(*design, "design: empty");
  const fs::path given(*design_text);
  plate.design = given.is_absolute() ? given : file.parent_path() / given;
  std::error_code ec;
  if (!fs::is_regular_file(plate.design, ec)) {
    return reader.fail(*design, "design: no design file at " + plate.design.string(),
                       ErrorCode::NotFound);
  }
  if (const auto thickness = fields->get("thickness_mm")) {
    auto h = reader.number(*thickness, "thickness_mm");
    if (!h) return tl::unexpected(h.error());
    if (!(*h > 0.0))
      return reader.fail(*thickness,
                         "thickness_mm: expected a number > 0, found " + found(*thickness));
    plate.thickness_mm = *h;
  }
  return plate;
}

}  // namespace hullform::config
