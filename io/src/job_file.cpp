// Heating jobs as JSON (hullform heating job v1).

#include "hullform/io/job_file.hpp"

#include <cmath>
#include <cstdio>
#include <string>

#include "file_util.hpp"

namespace hullform::io {
namespace {

using forming::HeatingJob;
using forming::HeatingPass;
using Json = nlohmann::json;

constexpr const char* kFormat = "hullform-heating-job";
constexpr int kVersion = 1;
constexpr double kCellPathTolerance_mm = 0.01;

nlohmann::ordered_json point(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

nlohmann::ordered_json path(const std::vector<Eigen::Vector3d>& points) {
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  for (const auto& p : points) out.push_back(point(p));
  return out;
}

const char* json_kind(const Json& j) {
  switch (j.type()) {
    case Json::value_t::null:
      return "null";
    case Json::value_t::object:
      return "an object";
    case Json::value_t::array:
      return "an array";
    case Json::value_t::string:
      return "a string";
    case Json::value_t::boolean:
      return "true or false";
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
    case Json::value_t::number_float:
      return "a number";
    case Json::value_t::binary:
      return "binary data";
    case Json::value_t::discarded:
      return "nothing";
  }
  return "something else";
}

// Reads fields of one JSON object, naming them in errors as "<source>: <path>: ...".
class Reader {
 public:
  explicit Reader(std::string_view source) : source_(source) {}

  tl::unexpected<Error> fail(const std::string& field, const std::string& what,
                             ErrorCode code = ErrorCode::InvalidInput) const {
    return make_error(code, source_ + ": " + field + ": " + what);
  }

  Result<const Json*> member(const Json& object, const std::string& parent, const char* key,
                             bool required) const {
    const auto it = object.find(key);
    if (it == object.end()) {
      if (!required) return static_cast<const Json*>(nullptr);
      return fail(join(parent, key), "missing");
    }
    return &*it;
  }

  Result<double> number(const Json& j, const std::string& field) const {
    if (!j.is_number()) return fail(field, std::string("expected a number, found ") + json_kind(j));
    const double value = j.get<double>();
    if (!std::isfinite(value)) return fail(field, "expected a finite number");
    return value;
  }

  Result<double> positive(const Json& j, const std::string& field) const {
    auto value = number(j, field);
    if (!value) return value;
    if (!(*value > 0.0)) return fail(field, "expected a positive number, found " + j.dump());
    return value;
  }

  Result<Eigen::Vector3d> vec3(const Json& j, const std::string& field) const {
    if (!j.is_array() || j.size() != 3) {
      return fail(field, std::string("expected [x, y, z], found ") + json_kind(j) +
                             (j.is_array() ? " of " + std::to_string(j.size()) : ""));
    }
    Eigen::Vector3d out;
    for (int k = 0; k < 3; ++k) {
      auto v = number(j[static_cast<std::size_t>(k)], field + "[" + std::to_string(k) + "]");
      if (!v) return tl::unexpected(v.error());
      out[k] = *v;
    }
    return out;
  }

  static std::string join(const std::string& parent, const char* key) {
    return parent.empty() ? std::string(key) : parent + "." + key;
  }

 private:
  std::string source_;
};

#define HF_TRY_ASSIGN(lhs, expr)                                    \
  do {                                                              \
    auto hf_try_value = (expr);                                     \
    if (!hf_try_value) return tl::unexpected(hf_try_value.error()); \
    lhs = *hf_try_value;                                            \
  } while (false)

Result<Eigen::Isometry3d> read_transform(const Reader& r, const Json& j) {
  const std::string field = "cell_from_plate";
  if (!j.is_object())
    return r.fail(field, std::string("expected an object, found ") + json_kind(j));
  const Json* rotation = nullptr;
  const Json* translation = nullptr;
  HF_TRY_ASSIGN(rotation, r.member(j, field, "rotation", true));
  HF_TRY_ASSIGN(translation, r.member(j, field, "translation_mm", true));
  if (!rotation->is_array() || rotation->size() != 3) {
    return r.fail(field + ".rotation", "expected three rows of three numbers");
  }
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d row;
    HF_TRY_ASSIGN(row, r.vec3((*rotation)[static_cast<std::size_t>(i)],
                              field + ".rotation[" + std::to_string(i) + "]"));
    m.row(i) = row.transpose();
  }
  if ((m * m.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      m.determinant() < 0.0) {
    return r.fail(field + ".rotation", "expected a proper rotation (orthonormal rows, det +1)");
  }
  Eigen::Vector3d t;
  HF_TRY_ASSIGN(t, r.vec3(*translation, field + ".translation_mm"));
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = m;
  out.translation() = t;
  return out;
}

Result<std::vector<Eigen::Vector3d>> read_path(const Reader& r, const Json& j,
                                               const std::string& field) {
  if (!j.is_array())
    return r.fail(field, std::string("expected an array of [x, y, z], found ") + json_kind(j));
  if (j.size() < 2) {
    return r.fail(field, "expected at least two vertices, found " + std::to_string(j.size()));
  }
  std::vector<Eigen::Vector3d> out;
  out.reserve(j.size());
  for (std::size_t k = 0; k < j.size(); ++k) {
    Eigen::Vector3d p;
    HF_TRY_ASSIGN(p, r.vec3(j[k], field + "[" + std::to_string(k) + "]"));
    out.push_back(p);
  }
  return out;
}

Result<HeatingPass> read_pass(const Reader& r, const Json& j, std::size_t position,
                              const Eigen::Isometry3d& cell_from_plate) {
  const std::string field = "passes[" + std::to_string(position) + "]";
  if (!j.is_object())
    return r.fail(field, std::string("expected an object, found ") + json_kind(j));
  HeatingPass pass;
  const Json* value = nullptr;

  HF_TRY_ASSIGN(value, r.member(j, field, "index", true));
  if (!value->is_number_integer() || value->get<long long>() != static_cast<long long>(position)) {
    return r.fail(field + ".index", "expected " + std::to_string(position) +
                                        " (passes are listed in execution order), found " +
                                        value->dump());
  }
  pass.index = static_cast<int>(position);

  HF_TRY_ASSIGN(value, r.member(j, field, "kind", true));
  if (*value == "bending") {
    pass.kind = forming::PassKind::Bending;
  } else if (*value == "shrink") {
    pass.kind = forming::PassKind::Shrink;
  } else {
    return r.fail(field + ".kind", "expected \"bending\" or \"shrink\", found " + value->dump());
  }
  HF_TRY_ASSIGN(value, r.member(j, field, "side", true));
  if (*value == "top") {
    pass.side = forming::PlateSide::Top;
  } else if (*value == "bottom") {
    pass.side = forming::PlateSide::Bottom;
  } else {
    return r.fail(field + ".side", "expected \"top\" or \"bottom\", found " + value->dump());
  }
  HF_TRY_ASSIGN(value, r.member(j, field, "power_kw", true));
  HF_TRY_ASSIGN(pass.power_kw, r.positive(*value, field + ".power_kw"));

  HF_TRY_ASSIGN(value, r.member(j, field, "path_plate_mm", true));
  HF_TRY_ASSIGN(pass.path_plate_mm, read_path(r, *value, field + ".path_plate_mm"));
  HF_TRY_ASSIGN(value, r.member(j, field, "path_cell_mm", true));
  HF_TRY_ASSIGN(pass.path_cell_mm, read_path(r, *value, field + ".path_cell_mm"));
  if (pass.path_cell_mm.size() != pass.path_plate_mm.size()) {
    return r.fail(field + ".path_cell_mm", "expected " + std::to_string(pass.path_plate_mm.size()) +
                                               " vertices like path_plate_mm, found " +
                                               std::to_string(pass.path_cell_mm.size()));
  }
  for (std::size_t k = 0; k < pass.path_cell_mm.size(); ++k) {
    const double gap = (cell_from_plate * pass.path_plate_mm[k] - pass.path_cell_mm[k]).norm();
    if (gap > kCellPathTolerance_mm) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.3f", gap);
      return r.fail(field + ".path_cell_mm[" + std::to_string(k) + "]",
                    std::string("differs from cell_from_plate applied to path_plate_mm[") +
                        std::to_string(k) + "] by " + buf + " mm");
    }
  }

  HF_TRY_ASSIGN(value, r.member(j, field, "speed_mm_s", true));
  const std::string speeds = field + ".speed_mm_s";
  if (!value->is_array())
    return r.fail(speeds, std::string("expected an array of numbers, found ") + json_kind(*value));
  if (value->size() + 1 != pass.path_plate_mm.size()) {
    return r.fail(speeds, "expected " + std::to_string(pass.path_plate_mm.size() - 1) +
                              " speeds (one per segment), found " + std::to_string(value->size()));
  }
  for (std::size_t k = 0; k < value->size(); ++k) {
    double v = 0.0;
    HF_TRY_ASSIGN(v, r.positive((*value)[k], speeds + "[" + std::to_string(k) + "]"));
    pass.speed_mm_s.push_back(v);
  }

  HF_TRY_ASSIGN(value, r.member(j, field, "spacing_mm", false));
  if (value != nullptr) HF_TRY_ASSIGN(pass.spacing_mm, r.number(*value, field + ".spacing_mm"));
  HF_TRY_ASSIGN(value, r.member(j, field, "capped", false));
  if (value != nullptr) {
    if (!value->is_boolean()) return r.fail(field + ".capped", "expected true or false");
    pass.capped = value->get<bool>();
  }
  HF_TRY_ASSIGN(value, r.member(j, field, "predicted_angle_deg", false));
  if (value != nullptr) {
    HF_TRY_ASSIGN(pass.predicted_angle_deg, r.number(*value, field + ".predicted_angle_deg"));
  }
  HF_TRY_ASSIGN(value, r.member(j, field, "predicted_shrink_mm", false));
  if (value != nullptr) {
    HF_TRY_ASSIGN(pass.predicted_shrink_mm, r.number(*value, field + ".predicted_shrink_mm"));
  }
  return pass;
}

Result<forming::JobPrediction> read_prediction(const Reader& r, const Json& j) {
  const std::string field = "prediction";
  if (!j.is_object())
    return r.fail(field, std::string("expected an object, found ") + json_kind(j));
  forming::JobPrediction out;
  struct Slot {
    const char* key;
    double* value;
  };
  const Slot slots[] = {
      {"rms_curvature_need_before_per_m", &out.rms_curvature_need_before_per_m},
      {"rms_curvature_need_after_per_m", &out.rms_curvature_need_after_per_m},
      {"improvement", &out.improvement},
      {"other_face_heating_s", &out.other_face_heating_s},
  };
  for (const Slot& s : slots) {
    const Json* value = nullptr;
    HF_TRY_ASSIGN(value, r.member(j, field, s.key, false));
    if (value != nullptr) HF_TRY_ASSIGN(*s.value, r.number(*value, field + "." + s.key));
  }
  const Json* passes = nullptr;
  HF_TRY_ASSIGN(passes, r.member(j, field, "other_face_passes", false));
  if (passes != nullptr) {
    if (!passes->is_number_integer() || passes->get<long long>() < 0) {
      return r.fail(field + ".other_face_passes", "expected a non-negative integer");
    }
    out.other_face_passes = static_cast<int>(passes->get<long long>());
  }
  return out;
}

// Line and column (from 1) of a byte offset, for JSON syntax errors.
std::string line_column(std::string_view text, std::size_t byte) {
  std::size_t line = 1;
  std::size_t column = 1;
  for (std::size_t k = 0; k < byte && k < text.size(); ++k) {
    if (text[k] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  return std::to_string(line) + ":" + std::to_string(column);
}

}  // namespace

nlohmann::ordered_json job_to_json(const HeatingJob& job) {
  nlohmann::ordered_json out;
  out["format"] = kFormat;
  out["version"] = kVersion;
  out["plate_id"] = job.plate_id;
  out["thickness_mm"] = job.thickness_mm;
  nlohmann::ordered_json rotation = nlohmann::ordered_json::array();
  const Eigen::Matrix3d r = job.cell_from_plate.linear();
  for (int i = 0; i < 3; ++i) rotation.push_back({r(i, 0), r(i, 1), r(i, 2)});
  out["cell_from_plate"] = {{"rotation", rotation},
                            {"translation_mm", point(job.cell_from_plate.translation())}};
  out["turn_over_after"] = job.turn_over_after;
  out["heating_time_s"] = job.heating_time_s();
  const forming::JobPrediction& p = job.prediction;
  out["prediction"] = {{"rms_curvature_need_before_per_m", p.rms_curvature_need_before_per_m},
                       {"rms_curvature_need_after_per_m", p.rms_curvature_need_after_per_m},
                       {"improvement", p.improvement},
                       {"other_face_passes", p.other_face_passes},
                       {"other_face_heating_s", p.other_face_heating_s}};
  nlohmann::ordered_json passes = nlohmann::ordered_json::array();
  for (const HeatingPass& pass : job.passes) {
    nlohmann::ordered_json j;
    j["index"] = pass.index;
    j["kind"] = forming::to_string(pass.kind);
    j["side"] = forming::to_string(pass.side);
    j["power_kw"] = pass.power_kw;
    j["speed_mm_s"] = pass.speed_mm_s;
    j["path_plate_mm"] = path(pass.path_plate_mm);
    j["path_cell_mm"] = path(pass.path_cell_mm);
    j["spacing_mm"] = pass.spacing_mm;
    j["capped"] = pass.capped;
    j["predicted_angle_deg"] = pass.predicted_angle_deg;
    j["predicted_shrink_mm"] = pass.predicted_shrink_mm;
    j["length_mm"] = pass.length_mm();
    j["heating_time_s"] = pass.heating_time_s();
    passes.push_back(std::move(j));
  }
  out["passes"] = std::move(passes);
  return out;
}

std::string job_to_json_text(const HeatingJob& job) { return job_to_json(job).dump(2) + "\n"; }

Result<HeatingJob> job_from_json(const Json& document, std::string_view source_name) {
  const Reader r(source_name);
  if (!document.is_object()) {
    return r.fail("(document)", std::string("expected an object, found ") + json_kind(document));
  }
  const Json* value = nullptr;
  HF_TRY_ASSIGN(value, r.member(document, "", "format", true));
  if (*value != kFormat) {
    return r.fail("format", "expected \"hullform-heating-job\", found " + value->dump(),
                  ErrorCode::Unsupported);
  }
  HF_TRY_ASSIGN(value, r.member(document, "", "version", true));
  if (!value->is_number_integer() || value->get<long long>() < 1) {
    return r.fail("version", "expected a positive integer, found " + value->dump());
  }
  if (value->get<long long>() > kVersion) {
    return r.fail("version", "version " + value->dump() + " is newer than this reader (1)",
                  ErrorCode::Unsupported);
  }
  HeatingJob job;
  HF_TRY_ASSIGN(value, r.member(document, "", "plate_id", false));
  if (value != nullptr) {
    if (!value->is_string()) return r.fail("plate_id", "expected a string");
    job.plate_id = value->get<std::string>();
  }
  HF_TRY_ASSIGN(value, r.member(document, "", "thickness_mm", true));
  HF_TRY_ASSIGN(job.thickness_mm, r.positive(*value, "thickness_mm"));
  HF_TRY_ASSIGN(value, r.member(document, "", "cell_from_plate", true));
  HF_TRY_ASSIGN(job.cell_from_plate, read_transform(r, *value));
  HF_TRY_ASSIGN(value, r.member(document, "", "turn_over_after", true));
  if (!value->is_boolean()) {
    return r.fail("turn_over_after",
                  std::string("expected true or false, found ") + json_kind(*value));
  }
  job.turn_over_after = value->get<bool>();
  HF_TRY_ASSIGN(value, r.member(document, "", "prediction", false));
  if (value != nullptr) HF_TRY_ASSIGN(job.prediction, read_prediction(r, *value));
  HF_TRY_ASSIGN(value, r.member(document, "", "passes", true));
  if (!value->is_array())
    return r.fail("passes", std::string("expected an array, found ") + json_kind(*value));
  for (std::size_t k = 0; k < value->size(); ++k) {
    HeatingPass pass;
    HF_TRY_ASSIGN(pass, read_pass(r, (*value)[k], k, job.cell_from_plate));
    job.passes.push_back(std::move(pass));
  }
  return job;
}

Result<HeatingJob> parse_job_json(std::string_view text, std::string_view source_name) {
  Json document;
  try {
    document = Json::parse(text.begin(), text.end());
  } catch (const Json::parse_error& e) {
    return make_error(ErrorCode::InvalidInput, std::string(source_name) + ":" +
                                                   line_column(text, e.byte > 0 ? e.byte - 1 : 0) +
                                                   ": expected valid JSON: " + e.what());
  }
  return job_from_json(document, source_name);
}

Result<HeatingJob> read_job_file(const std::filesystem::path& file) {
  auto input = detail::InputFile::open(file);
  if (!input) return tl::unexpected(input.error());
  return parse_job_json(input->bytes(), file.string());
}

Result<void> write_job_file(const HeatingJob& job, const std::filesystem::path& file) {
  return detail::write_file_atomic(file, job_to_json_text(job));
}

}  // namespace hullform::io
