// Process-model constants as YAML (hullform process model v1).

#include "hullform/io/process_model_file.hpp"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/parser.h>
#include <yaml-cpp/yaml.h>

#include <array>
#include <charconv>
#include <cmath>
#include <optional>
#include <sstream>
#include <string>

#include "file_util.hpp"
#include "yaml_documents.hpp"

namespace hullform::io {
namespace {

using forming::ProcessConstants;

struct NumberKey {
  const char* name;
  double ProcessConstants::*member;
  const char* comment;
};

constexpr std::array<NumberKey, 8> kNumbers = {{
    {"efficiency", &ProcessConstants::efficiency, "η: share of the head's power entering the plate"},
    {"angle_coefficient", &ProcessConstants::angle_coefficient, "C_θ"},
    {"shrink_coefficient", &ProcessConstants::shrink_coefficient, "C_T"},
    {"longitudinal_shrink_kn_per_j_mm", &ProcessConstants::longitudinal_shrink_kn_per_j_mm, "k_L"},
    {"thermal_diffusivity_mm2_s", &ProcessConstants::thermal_diffusivity_mm2_s, "κ_th"},
    {"coil_length_mm", &ProcessConstants::coil_length_mm, "w_c"},
    {"expansion_per_heat_mm3_j", &ProcessConstants::expansion_per_heat_mm3_j, "α / (ρc)"},
    {"youngs_modulus_mpa", &ProcessConstants::youngs_modulus_mpa, "E"},
}};

constexpr const char* kKind = "process-model";


bool is_yaml_non_finite(std::string_view text) {
  if (!text.empty() && (text.front() == '+' || text.front() == '-')) text.remove_prefix(1);
  return text == ".inf" || text == ".Inf" || text == ".INF" || text == ".nan" || text == ".NaN" ||
         text == ".NAN";
}

class Parser {
 public:
  explicit Parser(std::string_view source) : source_(source) {}

  Result<ProcessConstants> parse(std::string_view text) {
    const std::string owned(text);
    const YAML::Node root = YAML::Load(owned);
    if (!root.IsDefined() || root.IsNull()) {
      return make_error(ErrorCode::InvalidInput,
                        source_ + ":1:1: expected a mapping with 'kind: process-model', found an "
                                  "empty document");
    }
    if (const auto second = detail::second_document(owned)) {
      return make_error(ErrorCode::InvalidInput,
                        source_ + ":" + std::to_string(second->line + 1) + ":" +
                            std::to_string(second->column + 1) +
                            ": expected one YAML document, found a second one");
    }
    if (!root.IsMap()) return fail(root, "expected a mapping with 'kind: process-model'");
    ProcessConstants out;
    std::array<bool, kNumbers.size() + 2> seen{};  // numbers, kind, calibration_rounds
    for (auto it = root.begin(); it != root.end(); ++it) {
      const YAML::Node key = it->first;
      const YAML::Node value = it->second;
      if (!key.IsScalar()) return fail(key, "expected a key name");
      const std::string name = key.Scalar();
      std::size_t slot = 0;
      if (name == "kind") {
        slot = kNumbers.size();
      } else if (name == "calibration_rounds") {
        slot = kNumbers.size() + 1;
      } else {
        while (slot < kNumbers.size() && name != kNumbers[slot].name) ++slot;
        if (slot == kNumbers.size()) {
          return fail(key, "unknown key " + detail::quoted_excerpt(name) + " (expected kind, " +
                               "calibration_rounds or a constant: efficiency, angle_coefficient, "
                               "shrink_coefficient, longitudinal_shrink_kn_per_j_mm, "
                               "thermal_diffusivity_mm2_s, coil_length_mm, "
                               "expansion_per_heat_mm3_j, youngs_modulus_mpa)");
        }
      }
      if (seen[slot]) return fail(key, "duplicate key '" + name + "'");
      seen[slot] = true;
      if (slot == kNumbers.size()) {
        if (!value.IsScalar() || value.Scalar() != kKind) {
          return fail(value, "kind " + (value.IsScalar() ? detail::quoted_excerpt(value.Scalar())
                                                         : std::string("(not a name)")) +
                                 " is not supported (expected process-model)",
                      ErrorCode::Unsupported);
        }
      } else if (slot == kNumbers.size() + 1) {
        if (auto ok = rounds(value, out.calibration_rounds); !ok) return tl::unexpected(ok.error());
      } else {
        double& target = out.*kNumbers[slot].member;
        if (auto ok = positive(value, name, target); !ok) return tl::unexpected(ok.error());
      }
    }
    if (!seen[kNumbers.size()]) return fail(root, "missing key 'kind' (kind: process-model)");
    if (out.efficiency > 1.0) {
      return fail(root["efficiency"], "expected efficiency at most 1, found " +
                                          root["efficiency"].Scalar());
    }
    if (auto ok = forming::check_constants(out); !ok) return fail(root, ok.error().message);
    return out;
  }

 private:
  std::string at(const YAML::Node& node) const {
    const YAML::Mark mark = node.Mark();
    if (mark.is_null()) return source_ + ": ";
    return source_ + ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1) +
           ": ";
  }

  tl::unexpected<Error> fail(const YAML::Node& node, const std::string& what,
                             ErrorCode code = ErrorCode::InvalidInput) const {
    return make_error(code, at(node) + what);
  }

  Result<void> positive(const YAML::Node& node, const std::string& name, double& value) const {
    if (!node.IsScalar()) return fail(node, "expected " + name + ": a positive number");
    const std::string& text = node.Scalar();
    double parsed = 0.0;
    if (is_yaml_non_finite(text) || !detail::parse_double(text, parsed) || !std::isfinite(parsed)) {
      return fail(node, "expected " + name + ": a finite number, found " +
                            detail::quoted_excerpt(text));
    }
    if (!(parsed > 0.0)) {
      return fail(node, "expected " + name + " to be positive, found " + detail::quoted_excerpt(text));
    }
    value = parsed;
    return {};
  }

  Result<void> rounds(const YAML::Node& node, int& value) const {
    const std::string text = node.IsScalar() ? node.Scalar() : std::string();
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (!node.IsScalar() || ec != std::errc() || end != text.data() + text.size() || value < 0) {
      return fail(node, "expected calibration_rounds: a non-negative integer, found " +
                            (node.IsScalar() ? detail::quoted_excerpt(text) : std::string("a list or mapping")));
    }
    return {};
  }

  std::string source_;
};

}  // namespace

Result<ProcessConstants> parse_process_model_yaml(std::string_view text,
                                                  std::string_view source_name) {
  try {
    return Parser(source_name).parse(text);
  } catch (const YAML::Exception& e) {
    std::string where = std::string(source_name) + ":";
    if (!e.mark.is_null()) {
      where += std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) + ":";
    }
    return make_error(ErrorCode::InvalidInput, where + " expected valid YAML: " + e.msg);
  }
}

std::string process_model_to_yaml(const ProcessConstants& constants) {
  std::string out = "kind: process-model  # hullform process model v1\n";
  for (const NumberKey& key : kNumbers) {
    out += key.name;
    out += ": ";
    detail::append_double(out, constants.*key.member);
    out += "  # ";
    out += key.comment;
    out += "\n";
  }
  out += "calibration_rounds: " + std::to_string(constants.calibration_rounds) +
         "  # calibration updates these constants carry\n";
  return out;
}

Result<ProcessConstants> read_process_model(const std::filesystem::path& file) {
  auto input = detail::InputFile::open(file);
  if (!input) return tl::unexpected(input.error());
  return parse_process_model_yaml(input->bytes(), file.string());
}

Result<void> write_process_model(const ProcessConstants& constants,
                                 const std::filesystem::path& file) {
  if (auto ok = forming::check_constants(constants); !ok) {
    return make_error(ErrorCode::InvalidConfig, file.string() + ": " + ok.error().message);
  }
  return detail::write_file_atomic(file, process_model_to_yaml(constants));
}

}  // namespace hullform::io
