#pragma once
/// \file
/// Private: what the IGES and STEP readers share. OpenCASCADE runs in a short-lived child
/// process (its IGES parser can crash on damaged files and keeps static state that makes a
/// later read crash), one read at a time; the child's Result comes back over the wire
/// (surface_wire.hpp). HULLFORM_OCCT_IN_PROCESS=1 runs it in this process, for debugging.

#include <chrono>
#include <filesystem>
#include <mutex>
#include <string>

#include "child_process.hpp"
#include "hullform/core/result.hpp"
#include "hullform/io/surface_file.hpp"
#include "occt_session.hpp"
#include "surface_formats.hpp"
#include "surface_wire.hpp"

namespace hullform::io::detail {

/// NotFound / IoError before OpenCASCADE sees the path (its own messages are vague).
[[nodiscard]] Result<void> check_readable(const std::filesystem::path& file);

/// `s` in ASCII upper case (unit names in files are matched without case).
[[nodiscard]] std::string upper(std::string s);

/// "file unit NAME" for the surface's description, with ", converted to mm" unless it is mm.
[[nodiscard]] std::string conversion_note(const std::string& unit, double scale_to_mm);

/// Whether HULLFORM_OCCT_IN_PROCESS asks for OpenCASCADE in this process.
[[nodiscard]] bool in_process();

/// How long a reader process may take before it is killed.
inline constexpr std::chrono::seconds kReaderTimeout{600};

/// Runs `body` (which uses OpenCASCADE) in a child process, or in this one when in_process().
template <typename T, typename Body>
Result<T> isolated(const std::filesystem::path& file, const char* format, Body&& body) {
  if (auto ok = check_readable(file); !ok) return tl::unexpected(ok.error());
  if (in_process()) return guarded<T>(file, format, true, body);
  std::lock_guard<std::mutex> lock(occt_mutex());  // no other io thread inside OpenCASCADE
  auto bytes = run_in_child([&]() { return encode(guarded<T>(file, format, false, body)); },
                            kReaderTimeout, file.string() + ": reading the " + format + " file");
  if (!bytes) return tl::unexpected(bytes.error());
  return decode<T>(*bytes, file);
}

/// Surface `surface_index` of a CAD file: open it with `open` (IGES or STEP), check the index,
/// convert with `convert`, all inside the OpenCASCADE guard. `open` returns a value with a
/// `surfaces` vector.
template <typename Open, typename Convert>
Result<LoadedSurface> read_cad(const std::filesystem::path& file, const char* format,
                               int surface_index, Open open, Convert convert) {
  return isolated<LoadedSurface>(file, format, [&]() -> Result<LoadedSurface> {
    auto opened = open(file);
    if (!opened) return tl::unexpected(opened.error());
    const int available = static_cast<int>(opened->surfaces.size());
    if (surface_index < 0 || surface_index >= available) {
      return tl::unexpected(index_out_of_range(file, surface_index, available));
    }
    return convert(*opened, surface_index, file);
  });
}

/// How many surfaces `open` finds in a CAD file, inside the OpenCASCADE guard.
template <typename Open>
Result<int> count_cad(const std::filesystem::path& file, const char* format, Open open) {
  return isolated<int>(file, format, [&]() -> Result<int> {
    auto opened = open(file);
    if (!opened) return tl::unexpected(opened.error());
    return static_cast<int>(opened->surfaces.size());
  });
}

}  // namespace hullform::io::detail
