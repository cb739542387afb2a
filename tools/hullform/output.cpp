#include "output.hpp"

#include <charconv>
#include <fstream>

namespace hullform::tools {

void append_exact(std::string& out, double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, result.ptr);
}

std::string exact(double value) {
  std::string out;
  append_exact(out, value);
  return out;
}

std::string matrix_rows(const Eigen::Isometry3d& transform) {
  const Eigen::Matrix4d m = transform.matrix();
  std::string out = "[";
  for (int r = 0; r < 4; ++r) {
    out += r == 0 ? "[" : ", [";
    for (int c = 0; c < 4; ++c) {
      if (c > 0) out += ", ";
      append_exact(out, m(r, c));
    }
    out += "]";
  }
  return out + "]";
}

std::optional<Eigen::Isometry3d> rigid_from_json(const nlohmann::json& rows) {
  if (!rows.is_array() || rows.size() != 4) return std::nullopt;
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    if (!rows[r].is_array() || rows[r].size() != 4) return std::nullopt;
    for (int c = 0; c < 4; ++c) {
      if (!rows[r][c].is_number()) return std::nullopt;
      m(r, c) = rows[r][c].get<double>();
    }
  }
  const Eigen::Matrix3d rot = m.topLeftCorner<3, 3>();
  if ((rot * rot.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      rot.determinant() < 0 ||
      (m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-12) {
    return std::nullopt;
  }
  return Eigen::Isometry3d(m);
}

Result<KeyedTransform> read_transform_file(const std::string& file,
                                           std::initializer_list<const char*> keys,
                                           const std::string& what) {
  std::ifstream in(file);
  if (!in) return make_error(ErrorCode::NotFound, file + ": cannot open " + what);
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  std::string expected;
  for (const char* key : keys) {
    expected += std::string(expected.empty() ? "" : " or ") + "\"" + key + "\"";
    if (j.is_discarded() || !j.is_object() || !j.contains(key)) continue;
    const auto t = rigid_from_json(j[key]);
    if (!t) {
      return make_error(
          ErrorCode::InvalidInput,
          file + ": " + key +
              " is not a 4x4 rigid transform (orthonormal rotation, last row 0 0 0 1)");
    }
    return KeyedTransform{key, *t};
  }
  return make_error(ErrorCode::InvalidInput, file + ": expected a JSON object with " + expected +
                                                 ": a 4x4 row-major rigid transform");
}

bool write_all(std::FILE* file, const std::string& text) {
  return std::fwrite(text.data(), 1, text.size(), file) == text.size();
}

}  // namespace hullform::tools
