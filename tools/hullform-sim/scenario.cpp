#include "scenario.hpp"

#include <cmath>
#include <string_view>
#include <vector>

#include "hullform/config/yaml.hpp"

namespace hullform::sim {
namespace {

using Keys = std::vector<std::string_view>;

// Reads the keys of one section into the scenario: absent keys keep their defaults, present
// ones must have the right type and lie in range.
class SectionReader {
 public:
  SectionReader(const config::Reader& reader, const config::Fields& fields)
      : reader_(reader), fields_(fields) {}

  Result<void> number(std::string_view key, double& target, double lo, double hi) const {
    const auto node = fields_.get(key);
    if (!node) return {};
    auto value = reader_.number(*node, key, lo, hi);
    if (!value) return tl::unexpected(value.error());
    target = *value;
    return {};
  }

  Result<void> whole(std::string_view key, int& target, int lo, int hi) const {
    double value = target;
    if (auto r = number(key, value, lo, hi); !r) return r;
    if (value != std::floor(value)) {
      return reader_.fail(*fields_.get(key), std::string(key) + ": expected a whole number");
    }
    target = static_cast<int>(value);
    return {};
  }

 private:
  const config::Reader& reader_;
  const config::Fields& fields_;
};

// The fields of an optional sub-mapping `key` of the scenario, or nullopt when it is absent.
Result<std::optional<config::Fields>> section(const config::Reader& reader,
                                              const config::Fields& root, std::string_view key,
                                              const Keys& known) {
  const auto node = root.get(key);
  if (!node) return std::optional<config::Fields>();
  auto fields = reader.fields(*node, known, key);
  if (!fields) return tl::unexpected(fields.error());
  return std::optional<config::Fields>(std::move(*fields));
}

Result<void> read_all(const std::vector<Result<void>>& reads) {
  for (const auto& r : reads) {
    if (!r) return r;
  }
  return {};
}

}  // namespace

Result<Scenario> parse_scenario(std::string_view text, const std::filesystem::path& file) {
  auto doc = config::parse_yaml(text, file.string(), ErrorCode::InvalidConfig);
  if (!doc) return tl::unexpected(doc.error());
  const config::Reader reader(doc->source, ErrorCode::InvalidConfig);
  const YAML::Node& root = doc->root;
  Scenario s;
  s.file = file;
  s.name = file.stem().string();
  if (!root.IsMap()) {
    return make_error(ErrorCode::InvalidConfig,
                      file.string() + ":1:1: a scenario is a mapping with at least 'design'");
  }
  auto fields = reader.fields(
      root,
      {"name", "design", "surface", "thickness_mm", "plant", "scanner", "placement",
       "max_iterations", "tolerance", "nodes", "fit_ctrl", "seed", "cell", "plc", "crane"},
      "the scenario");
  if (!fields) return tl::unexpected(fields.error());
  if (const auto name = fields->get("name")) {
    auto text_value = reader.text(*name, "name");
    if (!text_value) return tl::unexpected(text_value.error());
    s.name = *text_value;
  }
  const auto design = fields->get("design");
  if (!design || !design->IsScalar() || design->Scalar().empty()) {
    return reader.fail(design ? *design : root, "'design' (a surface file) is required");
  }
  s.design_file = design->Scalar();
  if (s.design_file.is_relative()) s.design_file = file.parent_path() / s.design_file;

  const SectionReader top(reader, *fields);
  if (auto r = read_all({top.whole("surface", s.surface_index, 0, 100000),
                         top.number("thickness_mm", s.thickness_mm, 4.0, 80.0),
                         top.whole("max_iterations", s.max_iterations, 0, 100),
                         top.whole("fit_ctrl", s.fit_ctrl, 4, 60)});
      !r) {
    return tl::unexpected(r.error());
  }
  if (fields->has("seed")) {
    double seed = 0;
    if (auto r = top.number("seed", seed, 0, 9e15); !r) return tl::unexpected(r.error());
    s.seed = static_cast<std::uint64_t>(seed);
  }

  auto plant = section(reader, *fields, "plant",
                       {"angle_gain", "shrink_gain", "scatter", "drift_per_pass", "mesh_edge_mm"});
  if (!plant) return tl::unexpected(plant.error());
  if (*plant) {
    const SectionReader in(reader, **plant);
    if (auto r = read_all({in.number("angle_gain", s.angle_gain, 0.1, 10.0),
                           in.number("shrink_gain", s.shrink_gain, 0.1, 10.0),
                           in.number("scatter", s.scatter, 0.0, 1.0),
                           in.number("drift_per_pass", s.drift_per_pass, -0.1, 0.1),
                           in.number("mesh_edge_mm", s.mesh_edge_mm, 5.0, 200.0)});
        !r) {
      return tl::unexpected(r.error());
    }
  }
  auto scanner = section(reader, *fields, "scanner",
                         {"noise_mm", "spacing_mm", "dropout_fraction", "outlier_fraction"});
  if (!scanner) return tl::unexpected(scanner.error());
  if (*scanner) {
    const SectionReader in(reader, **scanner);
    if (auto r = read_all({in.number("noise_mm", s.noise_mm, 0.0, 20.0),
                           in.number("spacing_mm", s.spacing_mm, 1.0, 200.0),
                           in.number("dropout_fraction", s.dropout_fraction, 0.0, 0.5),
                           in.number("outlier_fraction", s.outlier_fraction, 0.0, 0.1)});
        !r) {
      return tl::unexpected(r.error());
    }
  }
  auto placement = section(reader, *fields, "placement", {"x_mm", "y_mm", "yaw_deg"});
  if (!placement) return tl::unexpected(placement.error());
  if (*placement) {
    const SectionReader in(reader, **placement);
    if (auto r = read_all({in.number("x_mm", s.placement_x_mm, -6000, 6000),
                           in.number("y_mm", s.placement_y_mm, -2500, 2500),
                           in.number("yaw_deg", s.placement_yaw_deg, -360, 360)});
        !r) {
      return tl::unexpected(r.error());
    }
  }
  auto tolerance = section(reader, *fields, "tolerance", {"max_mm", "rms_mm"});
  if (!tolerance) return tl::unexpected(tolerance.error());
  if (*tolerance) {
    const SectionReader in(reader, **tolerance);
    if (auto r = read_all({in.number("max_mm", s.tolerance_max_mm, 0.1, 1000),
                           in.number("rms_mm", s.tolerance_rms_mm, 0.01, 1000)});
        !r) {
      return tl::unexpected(r.error());
    }
  }
  s.gantry_map = std::filesystem::path(HULLFORM_REGISTERS_DIR) / "gantry.yaml";
  s.head_map = std::filesystem::path(HULLFORM_REGISTERS_DIR) / "head.yaml";
  s.plc_map = std::filesystem::path(HULLFORM_REGISTERS_DIR) / "plc.yaml";
  auto cell = section(reader, *fields, "cell",
                      {"gantry_map", "head_map", "plc_map", "watchdog_timeout_ms",
                       "heater_permission", "scan_speed_mm_s"});
  if (!cell) return tl::unexpected(cell.error());
  if (*cell) {
    const SectionReader in(reader, **cell);
    if (auto r = read_all({in.whole("watchdog_timeout_ms", s.watchdog_timeout_ms, 100, 10000),
                           in.number("scan_speed_mm_s", s.scan_speed_mm_s, 1.0, 10000.0)});
        !r) {
      return tl::unexpected(r.error());
    }
    for (auto [key, target] :
         {std::pair{"gantry_map", &s.gantry_map}, std::pair{"head_map", &s.head_map},
          std::pair{"plc_map", &s.plc_map}}) {
      if (const auto node = (*cell)->get(key)) {
        auto path = reader.text(*node, key);
        if (!path) return tl::unexpected(path.error());
        *target = *path;
        if (target->is_relative()) *target = file.parent_path() / *target;
      }
    }
    if (const auto node = (*cell)->get("heater_permission")) {
      auto value = reader.boolean(*node, "heater_permission");
      if (!value) return tl::unexpected(value.error());
      s.heater_permission = *value;
    }
  }
  auto crane = section(reader, *fields, "crane", {"turn_over_s", "jitter_mm", "jitter_deg"});
  if (!crane) return tl::unexpected(crane.error());
  if (*crane) {
    const SectionReader in(reader, **crane);
    if (auto r = read_all({in.number("turn_over_s", s.crane_turn_over_s, 0.0, 36000.0),
                           in.number("jitter_mm", s.crane_jitter_mm, 0.0, 1000.0),
                           in.number("jitter_deg", s.crane_jitter_deg, 0.0, 180.0)});
        !r) {
      return tl::unexpected(r.error());
    }
  }
  auto plc =
      section(reader, *fields, "plc", {"host_heartbeat_timeout_ms", "heater_permission", "script"});
  if (!plc) return tl::unexpected(plc.error());
  if (*plc) {
    const SectionReader in(reader, **plc);
    if (auto r = in.whole("host_heartbeat_timeout_ms", s.plc_host_heartbeat_timeout_ms, 100, 60000);
        !r)
      return tl::unexpected(r.error());
    if (const auto node = (*plc)->get("heater_permission")) {
      auto value = reader.boolean(*node, "heater_permission");
      if (!value) return tl::unexpected(value.error());
      s.plc_heater_permission = *value;
    }
    if (const auto node = (*plc)->get("script")) {
      auto steps = reader.list(*node, "script");
      if (!steps) return tl::unexpected(steps.error());
      const std::vector<std::string_view> names = {"reset",  "start", "stop", "hold",
                                                   "unhold", "abort", "clear"};
      const int codes[] = {1, 2, 3, 4, 5, 8, 9};
      for (const auto& item : *steps) {
        auto step_fields = reader.fields(item, {"at_s", "command", "plate"}, "a PLC script step");
        if (!step_fields) return tl::unexpected(step_fields.error());
        Scenario::PlcStep step;
        const auto at = step_fields->get("at_s");
        const auto command = step_fields->get("command");
        if (!at || !command)
          return reader.fail(item, "a PLC script step needs 'at_s' and 'command'");
        auto at_value = reader.number(*at, "at_s", 0, 1e9);
        if (!at_value) return tl::unexpected(at_value.error());
        auto name = reader.choice(*command, "command", names);
        if (!name) return tl::unexpected(name.error());
        step.at_s = *at_value;
        for (std::size_t i = 0; i < names.size(); ++i)
          if (names[i] == *name) step.command = codes[i];
        if (const auto plate = step_fields->get("plate")) {
          auto plate_text = reader.text(*plate, "plate");
          if (!plate_text) return tl::unexpected(plate_text.error());
          step.plate = *plate_text;
        }
        s.plc_script.push_back(step);
      }
    }
  }
  if (const auto nodes = fields->get("nodes")) {
    if (!nodes->IsSequence() || nodes->size() != 2) {
      return reader.fail(*nodes, "nodes: expected [rows, cols], found " + config::found(*nodes));
    }
    auto rows = reader.integer((*nodes)[0], "nodes: rows", 4, 200);
    if (!rows) return tl::unexpected(rows.error());
    auto cols = reader.integer((*nodes)[1], "nodes: cols", 4, 200);
    if (!cols) return tl::unexpected(cols.error());
    s.nodes_rows = static_cast<int>(*rows);
    s.nodes_cols = static_cast<int>(*cols);
  }
  return s;
}

Result<Scenario> load_scenario(const std::filesystem::path& file) {
  auto text = config::read_text_file(file);
  if (!text) {
    return make_error(text.error().code,
                      file.string() + ": cannot open the scenario (" + text.error().message + ")");
  }
  return parse_scenario(*text, file);
}

}  // namespace hullform::sim
