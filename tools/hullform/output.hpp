#pragma once
// Text output helpers of the command line: exact numbers, buffered CSV, transforms.

#include <Eigen/Geometry>
#include <cstdio>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "hullform/core/result.hpp"

namespace hullform::tools {

/// Shortest text that reads back as exactly `value` (std::to_chars round trip).
std::string exact(double value);

/// Appends exact(value) to `out`.
void append_exact(std::string& out, double value);

/// A rigid transform as "[[r00, r01, r02, t0], ...]" rows, row-major 4x4.
std::string matrix_rows(const Eigen::Isometry3d& transform);

/// A 4x4 row-major JSON array as a rigid transform; nullopt unless it is one (orthonormal
/// rotation within 1e-6, determinant +1, last row 0 0 0 1).
std::optional<Eigen::Isometry3d> rigid_from_json(const nlohmann::json& rows);
/// A rigid transform read from a JSON file, and the key it was under.
struct KeyedTransform {
  std::string key;
  Eigen::Isometry3d transform;
};
/// The 4x4 rigid transform under the first of `keys` that the JSON object in `file` holds.
/// NotFound when the file cannot be opened (`what` names it: "the placement hint"),
/// InvalidInput naming the file and the keys expected, or the key whose value is no rigid
/// transform.
Result<KeyedTransform> read_transform_file(const std::string& file,
                                           std::initializer_list<const char*> keys,
                                           const std::string& what);
/// Writes `text` to `file`, failing loudly (a full disk must not pass silently).
bool write_all(std::FILE* file, const std::string& text);

}  // namespace hullform::tools
