#pragma once
/// \file
/// Private: a CAD reader's result across the process boundary. The child process that runs
/// OpenCASCADE encodes its Result into bytes; the parent decodes them, and refuses anything
/// that is not a complete, well-formed answer (a garbled answer is an Internal error).

#include <filesystem>
#include <string>
#include <string_view>

#include "hullform/core/result.hpp"
#include "hullform/io/surface_file.hpp"

namespace hullform::io::detail {

/// A surface count or its error, as bytes.
[[nodiscard]] std::string encode(const Result<int>& result);
/// A loaded surface (definition bit for bit, and where it came from) or its error, as bytes.
[[nodiscard]] std::string encode(const Result<LoadedSurface>& result);

/// What encode() wrote, back; `file` names the file the child read, for the garbled-answer
/// error.
template <typename T>
[[nodiscard]] Result<T> decode(std::string_view bytes, const std::filesystem::path& file);
template <>
[[nodiscard]] Result<int> decode<int>(std::string_view bytes, const std::filesystem::path& file);
template <>
[[nodiscard]] Result<LoadedSurface> decode<LoadedSurface>(std::string_view bytes,
                                                          const std::filesystem::path& file);

}  // namespace hullform::io::detail
