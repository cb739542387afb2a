// Process-model constants as YAML (hullform process model v1).

#include "hullform/io/process_model_file.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "file_util.hpp"
#include "hullform/config/text.hpp"
#include "hullform/config/yaml.hpp"

namespace hullform::io {
namespace {

using forming::ProcessConstants;

struct NumberKey {
  const char* name;
  double ProcessConstants::*member;
  const char* comment;
};

constexpr std::array<NumberKey, 8> kNumbers = {{
    {"efficiency", &ProcessConstants::efficiency,
     "η: share of the head's power entering the plate"},
    {"angle_coefficient", &ProcessConstants::angle_coefficient, "C_θ"},
    {"shrink_coefficient", &ProcessConstants::shrink_coefficient, "C_T"},
    {"longitudinal_shrink_kn_per_j_mm", &ProcessConstants::longitudinal_shrink_kn_per_j_mm, "k_L"},
    {"thermal_diffusivity_mm2_s", &ProcessConstants::thermal_diffusivity_mm2_s, "κ_th"},
    {"coil_length_mm", &ProcessConstants::coil_length_mm, "w_c"},
    {"expansion_per_heat_mm3_j", &ProcessConstants::expansion_per_heat_mm3_j, "α / (ρc)"},
    {"youngs_modulus_mpa", &ProcessConstants::youngs_modulus_mpa, "E"},
}};

constexpr const char* kKind = "process-model";

// Every key the file may hold, in the order the messages list them.
std::vector<std::string_view> known_keys() {
  std::vector<std::string_view> keys = {"kind", "calibration_rounds"};
  for (const NumberKey& key : kNumbers) keys.emplace_back(key.name);
  return keys;
}

class Parser {
 public:
  explicit Parser(std::string_view source) : reader_(std::string(source)) {}

  Result<ProcessConstants> parse(std::string_view text) {
    auto doc = config::parse_yaml(text, reader_.source());
    if (!doc) return tl::unexpected(doc.error());
    const YAML::Node& root = doc->root;
    if (!root.IsDefined() || root.IsNull()) {
      return make_error(ErrorCode::InvalidInput,
                        reader_.source() +
                            ":1:1: expected a mapping with 'kind: process-model', "
                            "found an empty document");
    }
    if (!root.IsMap()) return fail(root, "expected a mapping with 'kind: process-model'");
    auto fields = reader_.fields(root, known_keys(), "the process model");
    if (!fields) return tl::unexpected(fields.error());
    ProcessConstants out;
    const auto kind = fields->get("kind");
    if (!kind) return fail(root, "missing key 'kind' (kind: process-model)");
    if (!kind->IsScalar() || kind->Scalar() != kKind) {
      return fail(*kind,
                  "kind " +
                      (kind->IsScalar() ? config::quoted_excerpt(kind->Scalar())
                                        : std::string("(not a name)")) +
                      " is not supported (expected process-model)",
                  ErrorCode::Unsupported);
    }
    if (const auto value = fields->get("calibration_rounds")) {
      if (auto ok = rounds(*value, out.calibration_rounds); !ok) return tl::unexpected(ok.error());
    }
    for (const NumberKey& key : kNumbers) {
      if (const auto value = fields->get(key.name)) {
        if (auto ok = positive(*value, key.name, out.*key.member); !ok) {
          return tl::unexpected(ok.error());
        }
      }
    }
    if (out.efficiency > 1.0) {
      const YAML::Node efficiency = *fields->get("efficiency");
      return fail(efficiency, "expected efficiency at most 1, found " + efficiency.Scalar());
    }
    if (auto ok = forming::check_constants(out); !ok) return fail(root, ok.error().message);
    return out;
  }

 private:
  tl::unexpected<Error> fail(const YAML::Node& node, const std::string& what,
                             ErrorCode code = ErrorCode::InvalidInput) const {
    return reader_.fail(node, what, code);
  }

  Result<void> positive(const YAML::Node& node, const std::string& name, double& value) const {
    if (!node.IsScalar()) return fail(node, "expected " + name + ": a positive number");
    const std::string& text = node.Scalar();
    const std::optional<double> number = config::parse_yaml_number(text);
    if (!number || !std::isfinite(*number)) {
      return fail(node,
                  "expected " + name + ": a finite number, found " + config::quoted_excerpt(text));
    }
    const double parsed = *number;
    if (!(parsed > 0.0)) {
      return fail(node,
                  "expected " + name + " to be positive, found " + config::quoted_excerpt(text));
    }
    value = parsed;
    return {};
  }

  Result<void> rounds(const YAML::Node& node, int& value) const {
    const std::optional<long long> parsed =
        node.IsScalar() ? config::parse_integer(node.Scalar()) : std::nullopt;
    if (!parsed || *parsed < 0 || *parsed > std::numeric_limits<int>::max()) {
      return fail(node, "expected calibration_rounds: a non-negative integer, found " +
                            config::found(node));
    }
    value = static_cast<int>(*parsed);
    return {};
  }

  config::Reader reader_;
};

}  // namespace

Result<ProcessConstants> parse_process_model_yaml(std::string_view text,
                                                  std::string_view source_name) {
  try {
    return Parser(source_name).parse(text);
  } catch (const std::exception& e) {  // yaml-cpp throws only inside parse_yaml; a safety net
    return make_error(ErrorCode::InvalidInput,
                      std::string(source_name) + ": cannot read the process model: " + e.what());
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
