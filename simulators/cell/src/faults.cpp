#include "hullform/sim_cell/faults.hpp"

#include "hullform/config/yaml.hpp"

namespace hullform::sim_cell {

const char* to_string(FaultAction action) {
  switch (action) {
    case FaultAction::drop_connection:
      return "drop_connection";
    case FaultAction::freeze:
      return "freeze";
    case FaultAction::delay_replies:
      return "delay_replies";
    case FaultAction::exception:
      return "exception";
    case FaultAction::corrupt_transaction_id:
      return "corrupt_transaction_id";
    case FaultAction::alarm:
      return "alarm";
    case FaultAction::estop:
      return "estop";
    case FaultAction::power_cycle:
      return "power_cycle";
    case FaultAction::move_plate:
      return "move_plate";
  }
  return "?";
}

namespace {

const std::vector<std::string_view> kActions = {
    "drop_connection", "freeze", "delay_replies", "exception", "corrupt_transaction_id",
    "alarm",           "estop",  "power_cycle",   "move_plate"};

Result<Fault> parse_fault(const config::Reader& reader, const YAML::Node& node) {
  Fault f;
  f.line = node.Mark().line + 1;
  auto fields = reader.fields(
      node, {"at", "device", "action", "for_s", "ms", "code", "count", "dx_mm", "dy_mm", "yaw_deg"},
      "a fault");
  if (!fields) return tl::unexpected(fields.error());
  const auto at = fields->get("at");
  if (!at) return reader.fail(node, "a fault needs 'at' ({sim_s: S} or {event: NAME, ...})");
  const auto action = fields->get("action");
  if (!action) return reader.fail(node, "a fault needs 'action' (one of drop_connection, ...)");
  const auto device = fields->get("device");
  if (!device) return reader.fail(node, "a fault needs 'device' (gantry, head, plc, crane or sim)");
  auto device_name = reader.choice(*device, "device", {"gantry", "head", "plc", "crane", "sim"});
  if (!device_name) return tl::unexpected(device_name.error());
  f.device = *device_name;
  auto action_name = reader.choice(*action, "action", kActions);
  if (!action_name) return tl::unexpected(action_name.error());
  for (std::size_t i = 0; i < kActions.size(); ++i)
    if (kActions[i] == *action_name) f.action = static_cast<FaultAction>(i);
  const bool link_action = f.action != FaultAction::move_plate;
  if (link_action && f.device != "gantry" && f.device != "head") {
    return reader.fail(*device, "device: " + *action_name +
                                    " acts on a device: gantry or head, found '" + f.device + "'");
  }
  // `at`
  if (!at->IsMap())
    return reader.fail(
        *at, "at: expected {sim_s: S} or {event: NAME, ...}, found " + config::found(*at));
  for (const auto& entry : *at) {
    if (!entry.first.IsScalar()) return reader.fail(entry.first, "at: expected a key name");
    const std::string key = entry.first.Scalar();
    if (key == "sim_s") {
      auto v = reader.number(entry.second, "at: sim_s", 0, 1e9);
      if (!v) return tl::unexpected(v.error());
      f.at_sim_s = *v;
    } else if (key == "event") {
      auto v = reader.text(entry.second, "at: event");
      if (!v) return tl::unexpected(v.error());
      f.at_event = *v;
    } else if (key == "occurrence") {
      auto v = reader.integer(entry.second, "at: occurrence", 1, 1000000);
      if (!v) return tl::unexpected(v.error());
      f.occurrence = static_cast<int>(*v);
    } else {
      if (!entry.second.IsScalar())
        return reader.fail(entry.second, "at: " + key + ": expected a value to match, found " +
                                             config::found(entry.second));
      const std::string text = entry.second.Scalar();
      char* end = nullptr;
      const double number = std::strtod(text.c_str(), &end);
      if (!text.empty() && end != nullptr && *end == '\0') {
        f.match[key] = number;
      } else if (text == "true" || text == "false") {
        f.match[key] = text == "true";
      } else {
        f.match[key] = text;
      }
    }
  }
  if (f.at_sim_s.has_value() == !f.at_event.empty()) {
    return reader.fail(*at, "at: give either sim_s or event");
  }
  auto number = [&](const char* key, double& target, double lo, double hi,
                    bool required) -> Result<void> {
    const auto n = fields->get(key);
    if (!n) {
      if (required) return reader.fail(node, std::string(*action_name) + " needs '" + key + "'");
      return {};
    }
    auto v = reader.number(*n, key, lo, hi);
    if (!v) return tl::unexpected(v.error());
    target = *v;
    return {};
  };
  double code = 0, count = 1;
  Result<void> r;
  switch (f.action) {
    case FaultAction::freeze:
      r = number("for_s", f.for_s, 0.001, 3600, true);
      break;
    case FaultAction::delay_replies:
      r = number("ms", f.ms, 1, 60000, true);
      if (r) r = number("for_s", f.for_s, 0.001, 3600, true);
      break;
    case FaultAction::exception:
      r = number("code", code, 1, 11, true);  // libmodbus 3.1.6 sends 1-11
      if (r) r = number("for_s", f.for_s, 0.001, 3600, true);
      break;
    case FaultAction::corrupt_transaction_id:
      r = number("count", count, 1, 100000, false);
      break;
    case FaultAction::alarm:
      r = number("code", code, 1, 16, true);
      break;
    case FaultAction::estop:
      f.for_s = 1;
      r = number("for_s", f.for_s, 0, 3600, false);
      break;
    case FaultAction::move_plate:
      r = number("dx_mm", f.dx_mm, -5000, 5000, false);
      if (r) r = number("dy_mm", f.dy_mm, -5000, 5000, false);
      if (r) r = number("yaw_deg", f.yaw_deg, -360, 360, false);
      break;
    default:
      break;
  }
  if (!r) return tl::unexpected(r.error());
  f.code = static_cast<int>(code);
  f.count = static_cast<int>(count);
  return f;
}

}  // namespace

Result<std::vector<Fault>> parse_faults(std::string_view text, std::string_view source) {
  auto doc = config::parse_yaml(text, source, ErrorCode::InvalidConfig);
  if (!doc) return tl::unexpected(doc.error());
  const config::Reader reader(doc->source, ErrorCode::InvalidConfig);
  std::vector<Fault> out;
  if (doc->root.IsNull()) return out;
  auto list = reader.list(doc->root, "the fault script");
  if (!list) return tl::unexpected(list.error());
  for (const auto& item : *list) {
    auto f = parse_fault(reader, item);
    if (!f) return tl::unexpected(f.error());
    out.push_back(std::move(*f));
  }
  return out;
}

Result<std::vector<Fault>> load_faults(const std::filesystem::path& file) {
  auto text = config::read_text_file(file);
  if (!text) return tl::unexpected(text.error());
  return parse_faults(*text, file.string());
}

}  // namespace hullform::sim_cell
