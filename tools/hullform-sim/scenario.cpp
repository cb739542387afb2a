#include "scenario.hpp"

#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

namespace hullform::sim {
namespace {

std::string where(const std::filesystem::path& file, const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  std::ostringstream out;
  out << file.string() << ":" << mark.line + 1 << ":" << mark.column + 1;
  return out.str();
}

tl::unexpected<Error> bad(const std::filesystem::path& file, const YAML::Node& node,
                          const std::string& message) {
  return make_error(ErrorCode::InvalidConfig, where(file, node) + ": " + message);
}

// A number within [lo, hi] at `key`.
Result<void> read_number(const std::filesystem::path& file, const YAML::Node& map,
                         const std::string& key, double& target, double lo, double hi) {
  const YAML::Node node = map[key];
  if (!node) return {};
  double value = 0;
  if (!node.IsScalar() || !YAML::convert<double>::decode(node, value) || !std::isfinite(value)) {
    return bad(file, node, key + ": expected a number, found " + (node.IsScalar() ? "'" + node.Scalar() + "'" : std::string("a structure")));
  }
  if (value < lo || value > hi) {
    std::ostringstream message;
    message << key << ": " << value << " is outside [" << lo << ", " << hi << "]";
    return bad(file, node, message.str());
  }
  target = value;
  return {};
}

Result<void> read_int(const std::filesystem::path& file, const YAML::Node& map,
                      const std::string& key, int& target, int lo, int hi) {
  double value = target;
  if (auto r = read_number(file, map, key, value, lo, hi); !r) return r;
  if (value != std::floor(value)) return bad(file, map[key], key + ": expected a whole number");
  target = static_cast<int>(value);
  return {};
}

Result<void> only_keys(const std::filesystem::path& file, const YAML::Node& map,
                       const std::set<std::string>& allowed, const std::string& section) {
  if (!map.IsMap()) return bad(file, map, section + ": expected a mapping of keys");
  for (const auto& entry : map) {
    const std::string key = entry.first.as<std::string>();
    if (!allowed.contains(key)) {
      std::string list;
      for (const auto& k : allowed) list += (list.empty() ? "" : ", ") + k;
      return bad(file, entry.first, "unknown key '" + key + "' in " + section + " (known: " + list + ")");
    }
  }
  return {};
}

}  // namespace

Result<Scenario> load_scenario(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) return make_error(ErrorCode::NotFound, file.string() + ": cannot open the scenario");
  YAML::Node root;
  try {
    root = YAML::Load(in);
  } catch (const YAML::ParserException& e) {
    std::ostringstream message;
    message << file.string() << ":" << e.mark.line + 1 << ":" << e.mark.column + 1 << ": " << e.msg;
    return make_error(ErrorCode::InvalidConfig, message.str());
  }
  Scenario s;
  s.file = file;
  s.name = file.stem().string();
  if (!root || !root.IsMap()) {
    return make_error(ErrorCode::InvalidConfig, file.string() + ":1:1: a scenario is a mapping with at least 'design'");
  }
  if (auto r = only_keys(file, root, {"name", "design", "surface", "thickness_mm", "plant", "scanner", "placement",
                                      "max_iterations", "tolerance", "nodes", "fit_ctrl", "seed"}, "the scenario");
      !r) {
    return tl::unexpected(r.error());
  }
  if (root["name"]) s.name = root["name"].as<std::string>();
  if (!root["design"] || !root["design"].IsScalar()) {
    return make_error(ErrorCode::InvalidConfig, where(file, root) + ": 'design' (a surface file) is required");
  }
  s.design_file = root["design"].as<std::string>();
  if (s.design_file.is_relative()) s.design_file = file.parent_path() / s.design_file;
  std::vector<std::function<Result<void>()>> reads = {
      [&] { return read_int(file, root, "surface", s.surface_index, 0, 100000); },
      [&] { return read_number(file, root, "thickness_mm", s.thickness_mm, 4.0, 80.0); },
      [&] { return read_int(file, root, "max_iterations", s.max_iterations, 0, 100); },
      [&] { return read_int(file, root, "fit_ctrl", s.fit_ctrl, 4, 60); },
  };
  for (auto& read : reads) {
    if (auto r = read(); !r) return tl::unexpected(r.error());
  }
  if (root["seed"]) {
    double seed = 0;
    if (auto r = read_number(file, root, "seed", seed, 0, 9e15); !r) return tl::unexpected(r.error());
    s.seed = static_cast<std::uint64_t>(seed);
  }
  if (const YAML::Node plant = root["plant"]) {
    if (auto r = only_keys(file, plant, {"angle_gain", "shrink_gain", "scatter", "drift_per_pass", "mesh_edge_mm"}, "plant"); !r) return tl::unexpected(r.error());
    for (auto r : {read_number(file, plant, "angle_gain", s.angle_gain, 0.1, 10.0),
                   read_number(file, plant, "shrink_gain", s.shrink_gain, 0.1, 10.0),
                   read_number(file, plant, "scatter", s.scatter, 0.0, 1.0),
                   read_number(file, plant, "drift_per_pass", s.drift_per_pass, -0.1, 0.1),
                   read_number(file, plant, "mesh_edge_mm", s.mesh_edge_mm, 5.0, 200.0)}) {
      if (!r) return tl::unexpected(r.error());
    }
  }
  if (const YAML::Node scanner = root["scanner"]) {
    if (auto r = only_keys(file, scanner, {"noise_mm", "spacing_mm", "dropout_fraction", "outlier_fraction"}, "scanner"); !r) return tl::unexpected(r.error());
    for (auto r : {read_number(file, scanner, "noise_mm", s.noise_mm, 0.0, 20.0),
                   read_number(file, scanner, "spacing_mm", s.spacing_mm, 1.0, 200.0),
                   read_number(file, scanner, "dropout_fraction", s.dropout_fraction, 0.0, 0.5),
                   read_number(file, scanner, "outlier_fraction", s.outlier_fraction, 0.0, 0.1)}) {
      if (!r) return tl::unexpected(r.error());
    }
  }
  if (const YAML::Node placement = root["placement"]) {
    if (auto r = only_keys(file, placement, {"x_mm", "y_mm", "yaw_deg"}, "placement"); !r) return tl::unexpected(r.error());
    for (auto r : {read_number(file, placement, "x_mm", s.placement_x_mm, -6000, 6000),
                   read_number(file, placement, "y_mm", s.placement_y_mm, -2500, 2500),
                   read_number(file, placement, "yaw_deg", s.placement_yaw_deg, -360, 360)}) {
      if (!r) return tl::unexpected(r.error());
    }
  }
  if (const YAML::Node tolerance = root["tolerance"]) {
    if (auto r = only_keys(file, tolerance, {"max_mm", "rms_mm"}, "tolerance"); !r) return tl::unexpected(r.error());
    for (auto r : {read_number(file, tolerance, "max_mm", s.tolerance_max_mm, 0.1, 1000),
                   read_number(file, tolerance, "rms_mm", s.tolerance_rms_mm, 0.01, 1000)}) {
      if (!r) return tl::unexpected(r.error());
    }
  }
  if (const YAML::Node nodes = root["nodes"]) {
    if (!nodes.IsSequence() || nodes.size() != 2) return bad(file, nodes, "nodes: expected [rows, cols]");
    double rows = 0, cols = 0;
    if (!YAML::convert<double>::decode(nodes[0], rows) || !YAML::convert<double>::decode(nodes[1], cols) ||
        rows < 4 || cols < 4 || rows > 200 || cols > 200) {
      return bad(file, nodes, "nodes: expected two counts in [4, 200]");
    }
    s.nodes_rows = static_cast<int>(rows);
    s.nodes_cols = static_cast<int>(cols);
  }
  return s;
}

}  // namespace hullform::sim
