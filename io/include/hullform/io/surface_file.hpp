#pragma once
/// \file
/// Surface files: hullform's native YAML, and design surfaces in IGES (entity 128) and STEP
/// (B_SPLINE_SURFACE and its subtypes) read through OpenCASCADE. Every surface comes back in
/// millimetres, whatever unit the file declared; trimming curves are ignored.
///
/// Native YAML (hullform surface v1):
/// \code
/// kind: bspline-surface      # hullform surface v1
/// units: mm                  # mm, cm, m, in or ft (converted to mm when read)
/// degree: [3, 3]             # [p (u), q (v)]
/// knots_u: [0, 0, 0, 0, 0.5, 1, 1, 1, 1]
/// knots_v: [0, 0, 0, 0, 0.5, 1, 1, 1, 1]
/// control_points:            # n_u rows; row i holds the n_v points of u-index i
///   - [[0, 0, 0], [0, 100, 0], ...]
/// weights:                   # optional, same n_u x n_v shape; absent = non-rational
///   - [1, 1, ...]
/// \endcode
///
/// IGES and STEP: OpenCASCADE parses the file in a short-lived child process (its parsers can
/// crash on damaged files and keep static state between reads), so a bad file is an error,
/// never a crash of the caller; HULLFORM_OCCT_IN_PROCESS=1 runs it in-process for debugging.
/// No OpenCASCADE unit conversion is involved: poles are taken as the file writes them and
/// scaled once by the file's declared unit (IGES global section unit flag/name; STEP length
/// unit of the surface's representation context, mm assumed when the file declares none).
/// IGES counts type-128 entities in directory order (the U/V parameter range fields are
/// ignored; the knot vectors' domain is used); STEP counts every B_SPLINE_SURFACE subtype
/// (with knots, Bezier, uniform, quasi-uniform, rational) in file order. All functions here
/// are thread-safe; IGES/STEP reads are serialised.

#include <filesystem>
#include <string>
#include <string_view>

#include "hullform/core/result.hpp"
#include "hullform/geometry/bspline_surface.hpp"

namespace hullform::io {

/// A surface taken from a file, with where it came from, for telling the user.
struct LoadedSurface {
  geometry::BSplineSurface surface;  ///< in millimetres
  int index = 0;                     ///< which B-spline surface of the file (from 0, file order)
  int available = 0;                 ///< how many B-spline surfaces the file holds
  std::string source_format;         ///< "yaml", "iges" or "step"
  std::string source_unit;           ///< the file's length unit as declared: "mm", "m", "in", ...
  double scale_to_mm = 1.0;          ///< factor applied to the file's coordinates
  /// One line for the user, e.g. "surface 0 of 3 (IGES entity 128, DE 1), file unit m,
  /// converted to mm".
  std::string description;
};

// === Any surface file

/// Reads B-spline surface `surface_index` (from 0, in file order) of a .yaml/.yml, .igs/.iges
/// or .stp/.step file (extension is case-insensitive).
/// Errors: NotFound (no such file, or the index is out of range: the message says how many
/// B-spline surfaces the file has), Unsupported (unknown extension or unit), InvalidInput
/// (malformed file), IoError (unreadable).
[[nodiscard]] Result<LoadedSurface> read_surface(const std::filesystem::path& file,
                                                 int surface_index = 0);

/// How many B-spline surfaces the file holds (1 for a native YAML file).
[[nodiscard]] Result<int> count_surfaces(const std::filesystem::path& file);

// === Native YAML

/// Parses a native surface file held in memory; the result is in millimetres. Errors are
/// InvalidInput ("NAME:LINE:COL: expected ...") or Unsupported (unknown kind or unit).
[[nodiscard]] Result<geometry::BSplineSurface> parse_surface_yaml(std::string_view text,
                                                                  std::string_view source_name);

/// The native YAML text of `surface` (units: mm), every number written so it reads back as
/// exactly the same double.
[[nodiscard]] std::string surface_to_yaml(const geometry::BSplineSurface& surface);

/// Writes surface_to_yaml(surface) atomically: a temporary file in the same directory, renamed
/// over `file` when complete (never a half-written file). IoError when the OS refuses.
[[nodiscard]] Result<void> write_surface_yaml(const geometry::BSplineSurface& surface,
                                              const std::filesystem::path& file);

}  // namespace hullform::io
