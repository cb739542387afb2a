// Surface files: dispatch on extension.

#include "hullform/io/surface_file.hpp"

#include "file_util.hpp"
#include "surface_formats.hpp"

namespace hullform::io {
namespace {

enum class SurfaceFormat { Yaml, Iges, Step, Unknown };

SurfaceFormat format_of(const std::filesystem::path& file) {
  const std::string ext = detail::lower_extension(file);
  if (ext == ".yaml" || ext == ".yml") return SurfaceFormat::Yaml;
  if (ext == ".igs" || ext == ".iges") return SurfaceFormat::Iges;
  if (ext == ".stp" || ext == ".step") return SurfaceFormat::Step;
  return SurfaceFormat::Unknown;
}

Error unknown_format(const std::filesystem::path& file) {
  return Error{ErrorCode::Unsupported, file.string() + ": unknown surface file type '" +
                                           detail::lower_extension(file) +
                                           "' (expected .yaml, .yml, .igs, .iges, .stp or .step)"};
}

Result<LoadedSurface> read_yaml(const std::filesystem::path& file, int surface_index) {
  auto input = detail::InputFile::open(file);
  if (!input) return tl::unexpected(input.error());
  auto parsed = detail::parse_surface_yaml_with_unit(input->bytes(), file.string());
  if (!parsed) return tl::unexpected(parsed.error());
  if (surface_index != 0) return tl::unexpected(detail::index_out_of_range(file, surface_index, 1));
  LoadedSurface out{std::move(parsed->surface), 0, 1, "yaml", parsed->unit,
                    parsed->scale_to_mm,        ""};
  out.description = "surface 0 of 1 (native YAML), file unit " + out.source_unit;
  if (out.scale_to_mm != 1.0) out.description += ", converted to mm";
  return out;
}

}  // namespace

Result<LoadedSurface> read_surface(const std::filesystem::path& file, int surface_index) {
  switch (format_of(file)) {
    case SurfaceFormat::Yaml:
      return read_yaml(file, surface_index);
    case SurfaceFormat::Iges:
      return detail::read_iges(file, surface_index);
    case SurfaceFormat::Step:
      return detail::read_step(file, surface_index);
    case SurfaceFormat::Unknown:
      break;
  }
  return tl::unexpected(unknown_format(file));
}

Result<int> count_surfaces(const std::filesystem::path& file) {
  switch (format_of(file)) {
    case SurfaceFormat::Yaml: {
      auto input = detail::InputFile::open(file);
      if (!input) return tl::unexpected(input.error());
      auto parsed = detail::parse_surface_yaml_with_unit(input->bytes(), file.string());
      if (!parsed) return tl::unexpected(parsed.error());
      return 1;
    }
    case SurfaceFormat::Iges:
      return detail::count_iges(file);
    case SurfaceFormat::Step:
      return detail::count_step(file);
    case SurfaceFormat::Unknown:
      break;
  }
  return tl::unexpected(unknown_format(file));
}

}  // namespace hullform::io
