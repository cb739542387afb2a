#pragma once
/// \file
/// Point files: scans and samples as x y z in millimetres.
///
/// Text (.xyz, .txt, .csv, .asc): one point per line, whitespace- or comma-separated; the
/// first three columns are x y z and further columns are ignored; `#` starts a comment (whole
/// line or the rest of a line); blank lines are skipped; the first non-comment line may be a
/// header of column names (its first field is not a number).
///
/// PLY (.ply): ascii, binary_little_endian or binary_big_endian; the `vertex` element's x, y
/// and z properties (float or double, or any integer type) wherever they sit among other
/// properties; other elements (faces, edges, ...) before and after are skipped.
///
/// Every reader rejects non-finite values and files without points. Errors name the file and
/// the line ("scan.xyz:12: expected 3 numbers (x y z), found 'abc'") or, in binary data, the
/// byte offset ("scan.ply: byte offset 1234: ...").

#include <filesystem>
#include <string_view>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::io {

// === Reading

/// Points from a text or PLY file, chosen by extension (case-insensitive), in file order.
/// Errors: NotFound (no such file), IoError (unreadable), Unsupported (unknown extension or
/// PLY feature), InvalidInput (malformed content, no points, non-finite values).
[[nodiscard]] Result<std::vector<geometry::Vec3>> read_points(const std::filesystem::path& file);

/// Parses point text (the .xyz/.csv format above). `source_name` names the input in errors.
[[nodiscard]] Result<std::vector<geometry::Vec3>> parse_points_text(std::string_view text,
                                                                    std::string_view source_name);

/// Parses a whole PLY file held in memory. `source_name` names the input in errors.
[[nodiscard]] Result<std::vector<geometry::Vec3>> parse_ply(std::string_view bytes,
                                                            std::string_view source_name);

// === Writing (atomic: a temporary file renamed over `file`, never a half-written file)

/// Writes "x y z" lines with full double precision (every value reads back exactly).
[[nodiscard]] Result<void> write_points_xyz(const std::vector<geometry::Vec3>& points,
                                            const std::filesystem::path& file);

/// Writes a PLY file with one `vertex` element of double x y z: binary little endian by
/// default, ascii when `binary` is false (also full precision).
[[nodiscard]] Result<void> write_points_ply(const std::vector<geometry::Vec3>& points,
                                            const std::filesystem::path& file, bool binary = true);

}  // namespace hullform::io
