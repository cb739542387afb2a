// Native YAML surface files (hullform surface v1).

#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "file_util.hpp"
#include "hullform/config/text.hpp"
#include "hullform/config/yaml.hpp"
#include "hullform/io/surface_file.hpp"
#include "surface_formats.hpp"

namespace hullform::io {
namespace detail {
namespace {

constexpr std::array<std::string_view, 7> kKeys = {"kind",    "units",          "degree", "knots_u",
                                                   "knots_v", "control_points", "weights"};

using config::node_kind;

class YamlSurfaceParser {
 public:
  explicit YamlSurfaceParser(std::string_view source) : reader_(std::string(source)) {}

  Result<YamlSurface> parse(std::string_view text) {
    auto doc = config::parse_yaml(text, reader_.source());
    if (!doc) return tl::unexpected(doc.error());
    const YAML::Node& root = doc->root;
    if (!root.IsDefined() || root.IsNull()) {
      return make_error(ErrorCode::InvalidInput, reader_.source() +
                                                     ":1:1: expected a mapping with 'kind: "
                                                     "bspline-surface', found an empty document");
    }
    if (!root.IsMap()) {
      return fail(root, std::string("expected a mapping (kind, units, degree, knots_u, "
                                    "knots_v, control_points), found ") +
                            node_kind(root));
    }

    auto fields = reader_.fields(root, std::vector<std::string_view>(kKeys.begin(), kKeys.end()),
                                 "the surface");
    if (!fields) return tl::unexpected(fields.error());
    std::array<std::optional<YAML::Node>, kKeys.size()> slots;
    for (std::size_t k = 0; k < kKeys.size(); ++k) slots[k] = fields->get(kKeys[k]);
    for (std::size_t k = 0; k + 1 < kKeys.size(); ++k) {  // all but weights are required
      if (!slots[k]) return fail(root, "missing key '" + std::string(kKeys[k]) + "'");
    }

    // kind, units
    const YAML::Node& kind = *slots[0];
    if (!kind.IsScalar()) return fail(kind, "expected kind: bspline-surface");
    if (kind.Scalar() != "bspline-surface") {
      return fail(
          kind,
          "kind " + quoted_excerpt(kind.Scalar()) + " is not supported (expected bspline-surface)",
          ErrorCode::Unsupported);
    }
    const YAML::Node& units = *slots[1];
    if (!units.IsScalar()) return fail(units, "expected a length unit (" + yaml_unit_names() + ")");
    const std::string unit = units.Scalar();
    const std::optional<double> unit_mm = unit_to_mm(unit);
    if (!unit_mm) {
      return fail(units,
                  "unit " + quoted_excerpt(units.Scalar()) + " is not supported (expected " +
                      yaml_unit_names() + ")",
                  ErrorCode::Unsupported);
    }
    const double scale_to_mm = *unit_mm;

    // degree
    const YAML::Node& degree = *slots[2];
    if (!degree.IsSequence() || degree.size() != 2) {
      return fail(degree, "expected degree: [p, q] (two integers)");
    }
    int p = 0;
    int q = 0;
    if (auto ok = degree_value(degree[0], p); !ok) return tl::unexpected(ok.error());
    if (auto ok = degree_value(degree[1], q); !ok) return tl::unexpected(ok.error());

    // knots
    std::vector<double> knots_u;
    std::vector<double> knots_v;
    if (auto ok = knot_list(*slots[3], "knots_u", knots_u); !ok) return tl::unexpected(ok.error());
    if (auto ok = knot_list(*slots[4], "knots_v", knots_v); !ok) return tl::unexpected(ok.error());

    // control net
    const YAML::Node& net = *slots[5];
    if (!net.IsSequence() || net.size() == 0) {
      return fail(net, "expected control_points: a list of rows, each a list of [x, y, z]");
    }
    const int n_u = static_cast<int>(net.size());
    int n_v = -1;
    std::vector<geometry::Vec3> points;
    for (int i = 0; i < n_u; ++i) {
      const YAML::Node row = net[static_cast<std::size_t>(i)];
      if (!row.IsSequence() || row.size() == 0) {
        return fail(row, "expected row " + std::to_string(i) +
                             " of control_points: a list of [x, y, z], found " + node_kind(row));
      }
      if (n_v < 0) {
        n_v = static_cast<int>(row.size());
        points.reserve(static_cast<std::size_t>(n_u) * static_cast<std::size_t>(n_v));
      } else if (static_cast<int>(row.size()) != n_v) {
        return fail(row, "expected " + std::to_string(n_v) + " points in row " + std::to_string(i) +
                             " of control_points (like row 0), found " +
                             std::to_string(row.size()));
      }
      for (int j = 0; j < n_v; ++j) {
        const YAML::Node point = row[static_cast<std::size_t>(j)];
        if (!point.IsSequence() || point.size() != 3) {
          return fail(point, "expected a point [x, y, z] at control_points[" + std::to_string(i) +
                                 "][" + std::to_string(j) + "], found " + node_kind(point) +
                                 (point.IsSequence() ? " of " + std::to_string(point.size())
                                                     : std::string()));
        }
        geometry::Vec3 xyz;
        for (int k = 0; k < 3; ++k) {
          if (auto ok = number(point[static_cast<std::size_t>(k)], "a coordinate", xyz[k]); !ok) {
            return tl::unexpected(ok.error());
          }
        }
        points.push_back(scale_to_mm == 1.0 ? xyz : geometry::Vec3(xyz * scale_to_mm));
      }
    }

    // weights
    std::vector<double> weights;
    if (slots[6]) {
      const YAML::Node& w = *slots[6];
      if (!w.IsSequence() || static_cast<int>(w.size()) != n_u) {
        return fail(w, "expected weights: " + std::to_string(n_u) +
                           " rows like control_points, found " + node_kind(w) +
                           (w.IsSequence() ? " of " + std::to_string(w.size()) : std::string()));
      }
      weights.reserve(points.size());
      for (int i = 0; i < n_u; ++i) {
        const YAML::Node row = w[static_cast<std::size_t>(i)];
        if (!row.IsSequence() || static_cast<int>(row.size()) != n_v) {
          return fail(row,
                      "expected " + std::to_string(n_v) + " weights in row " + std::to_string(i) +
                          " of weights, found " + node_kind(row) +
                          (row.IsSequence() ? " of " + std::to_string(row.size()) : std::string()));
        }
        for (int j = 0; j < n_v; ++j) {
          const YAML::Node value = row[static_cast<std::size_t>(j)];
          double weight = 0;
          if (auto ok = number(value, "a weight", weight); !ok) return tl::unexpected(ok.error());
          if (!(weight > 0)) {
            return fail(value,
                        "expected a positive weight, found " + quoted_excerpt(value.Scalar()));
          }
          weights.push_back(weight);
        }
      }
    }

    // Counts the user can fix by looking at one line.
    if (auto ok = knot_count(*slots[3], "knots_u", knots_u.size(), n_u, p, "n_u"); !ok) {
      return tl::unexpected(ok.error());
    }
    if (auto ok = knot_count(*slots[4], "knots_v", knots_v.size(), n_v, q, "n_v"); !ok) {
      return tl::unexpected(ok.error());
    }
    if (auto problem = geometry::BSplineSurface::check_definition(p, q, knots_u, knots_v, n_u, n_v,
                                                                  points, weights)) {
      return fail(net, "invalid surface: " + *problem);
    }
    return YamlSurface{geometry::BSplineSurface(p, q, std::move(knots_u), std::move(knots_v), n_u,
                                                n_v, std::move(points), std::move(weights)),
                       unit, scale_to_mm};
  }

 private:
  tl::unexpected<Error> fail(const YAML::Node& node, const std::string& what,
                             ErrorCode code = ErrorCode::InvalidInput) const {
    return reader_.fail(node, what, code);
  }

  Result<void> number(const YAML::Node& node, const char* what, double& value) const {
    if (!node.IsScalar()) {
      return fail(node, std::string("expected ") + what + " (a number), found " + node_kind(node));
    }
    const std::optional<double> parsed = config::parse_yaml_number(node.Scalar());
    if (!parsed) {
      return fail(node, std::string("expected ") + what + " (a number), found " +
                            quoted_excerpt(node.Scalar()));
    }
    value = *parsed;
    if (!std::isfinite(value)) {
      return fail(node, std::string("expected ") + what + " (a finite number), found " +
                            quoted_excerpt(node.Scalar()));
    }
    return {};
  }

  Result<void> degree_value(const YAML::Node& node, int& value) const {
    if (!node.IsScalar())
      return fail(node, std::string("expected an integer degree, found ") + node_kind(node));
    const std::string& s = node.Scalar();
    const std::optional<long long> parsed = config::parse_integer(s);
    if (!parsed) return fail(node, "expected an integer degree, found " + quoted_excerpt(s));
    if (*parsed < 1 || *parsed > geometry::kMaxDegree) {
      return fail(node, "expected a degree from 1 to " + std::to_string(geometry::kMaxDegree) +
                            ", found " + s);
    }
    value = static_cast<int>(*parsed);
    return {};
  }

  Result<void> knot_list(const YAML::Node& node, const char* key,
                         std::vector<double>& knots) const {
    if (!node.IsSequence() || node.size() == 0) {
      return fail(node, std::string("expected ") + key + ": a list of knot values, found " +
                            node_kind(node));
    }
    knots.reserve(node.size());
    for (std::size_t i = 0; i < node.size(); ++i) {
      const YAML::Node value = node[i];
      double knot = 0;
      if (auto ok = number(value, "a knot value", knot); !ok) return ok;
      if (!knots.empty() && knot < knots.back()) {
        return fail(value, std::string("expected non-decreasing knots in ") + key + ", found " +
                               value.Scalar() + " after a larger knot");
      }
      knots.push_back(knot);
    }
    return {};
  }

  Result<void> knot_count(const YAML::Node& node, const char* key, std::size_t found, int n,
                          int degree, const char* n_name) const {
    const std::size_t expected = static_cast<std::size_t>(n) + static_cast<std::size_t>(degree) + 1;
    if (found == expected) return {};
    return fail(node, std::string("expected ") + std::to_string(expected) + " knots in " + key +
                          " (" + n_name + " + degree + 1 = " + std::to_string(n) + " + " +
                          std::to_string(degree) + " + 1), found " + std::to_string(found));
  }

  config::Reader reader_;
};

}  // namespace

namespace {

struct NamedUnit {
  std::string_view name;
  double mm;
};

// The units a native file may declare, in the order messages list them.
constexpr std::array<NamedUnit, 5> kYamlUnits{
    {{"mm", 1.0}, {"cm", 10.0}, {"m", 1000.0}, {"in", 25.4}, {"ft", 304.8}}};

}  // namespace

std::optional<double> unit_to_mm(std::string_view unit) {
  for (const NamedUnit& known : kYamlUnits) {
    if (known.name == unit) return known.mm;
  }
  return std::nullopt;
}

std::string yaml_unit_names() {
  std::array<std::string_view, kYamlUnits.size()> names;
  for (std::size_t i = 0; i < kYamlUnits.size(); ++i) names[i] = kYamlUnits[i].name;
  return one_of(names);
}

Result<YamlSurface> parse_surface_yaml_with_unit(std::string_view text,
                                                 std::string_view source_name) {
  try {
    return YamlSurfaceParser(source_name).parse(text);
  } catch (const std::exception& e) {  // allocation failure for a hostile control net
    return make_error(ErrorCode::InvalidInput,
                      std::string(source_name) + ": cannot read the surface: " + e.what());
  }
}

}  // namespace detail

// === Public API

Result<geometry::BSplineSurface> parse_surface_yaml(std::string_view text,
                                                    std::string_view source_name) {
  auto parsed = detail::parse_surface_yaml_with_unit(text, source_name);
  if (!parsed) return tl::unexpected(parsed.error());
  return std::move(parsed->surface);
}

std::string surface_to_yaml(const geometry::BSplineSurface& surface) {
  std::string out;
  out.reserve(64 + 80 * surface.control_points().size());
  out += "kind: bspline-surface      # hullform surface v1\nunits: mm\ndegree: [";
  out += std::to_string(surface.degree_u());
  out += ", ";
  out += std::to_string(surface.degree_v());
  out += "]             # [p (u), q (v)]\n";
  const auto list = [&out](const std::vector<double>& values) {
    out.push_back('[');
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (i > 0) out += ", ";
      detail::append_double(out, values[i]);
    }
    out += "]\n";
  };
  out += "knots_u: ";
  list(surface.knots_u());
  out += "knots_v: ";
  list(surface.knots_v());
  out += "control_points:            # n_u rows; row i holds the n_v points of u-index i\n";
  for (int i = 0; i < surface.count_u(); ++i) {
    out += "  - [";
    for (int j = 0; j < surface.count_v(); ++j) {
      if (j > 0) out += ", ";
      const geometry::Vec3& p = surface.control_point(i, j);
      out.push_back('[');
      detail::append_double(out, p.x());
      out += ", ";
      detail::append_double(out, p.y());
      out += ", ";
      detail::append_double(out, p.z());
      out.push_back(']');
    }
    out += "]\n";
  }
  if (surface.is_rational()) {
    out += "weights:                   # same n_u x n_v shape as control_points\n";
    for (int i = 0; i < surface.count_u(); ++i) {
      out += "  - [";
      for (int j = 0; j < surface.count_v(); ++j) {
        if (j > 0) out += ", ";
        detail::append_double(out, surface.weight(i, j));
      }
      out += "]\n";
    }
  }
  return out;
}

Result<void> write_surface_yaml(const geometry::BSplineSurface& surface,
                                const std::filesystem::path& file) {
  return detail::write_file_atomic(file, surface_to_yaml(surface));
}

}  // namespace hullform::io
