#pragma once
// Private to hullform_io: yaml-cpp's Load reads only the first document of a stream, so the
// readers ask separately whether there is a second one (and refuse the file naming where).

#include <optional>
#include <string>

#include <yaml-cpp/yaml.h>

namespace hullform::io::detail {

/// Where the second YAML document of `text` starts, or nullopt when there is at most one.
[[nodiscard]] std::optional<YAML::Mark> second_document(const std::string& text);

}  // namespace hullform::io::detail
