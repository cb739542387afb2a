#pragma once
/// \file
/// Private: the per-format surface readers behind read_surface() / count_surfaces().

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "hullform/core/result.hpp"
#include "hullform/io/surface_file.hpp"

namespace hullform::io::detail {

/// A native YAML surface, converted to mm, with the unit the file declared.
struct YamlSurface {
  geometry::BSplineSurface surface;
  std::string unit;
  double scale_to_mm = 1.0;
};

/// parse_surface_yaml() that also reports the declared unit.
[[nodiscard]] Result<YamlSurface> parse_surface_yaml_with_unit(std::string_view text,
                                                               std::string_view source_name);

/// A native YAML file's length unit ("mm", "cm", "m", "in", "ft") in millimetres; nullopt for
/// any other name.
[[nodiscard]] std::optional<double> unit_to_mm(std::string_view unit);

/// Every name unit_to_mm() accepts, as a list for messages: "mm, cm, m, in or ft".
[[nodiscard]] std::string yaml_unit_names();

/// IGES: B-spline surface entity (type 128) number `surface_index` in directory order.
[[nodiscard]] Result<LoadedSurface> read_iges(const std::filesystem::path& file, int surface_index);
/// IGES count of type-128 entities.
[[nodiscard]] Result<int> count_iges(const std::filesystem::path& file);

/// STEP: B_SPLINE_SURFACE entity (any subtype) number `surface_index` in file order.
[[nodiscard]] Result<LoadedSurface> read_step(const std::filesystem::path& file, int surface_index);
/// STEP count of B_SPLINE_SURFACE entities.
[[nodiscard]] Result<int> count_step(const std::filesystem::path& file);

/// The NotFound error for an index outside [0, available).
[[nodiscard]] Error index_out_of_range(const std::filesystem::path& file, int index, int available);

}  // namespace hullform::io::detail
