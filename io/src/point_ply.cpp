// PLY point files: ascii, binary_little_endian, binary_big_endian.
// Reads the header, skips elements before `vertex`, reads x y z from it and stops there.

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>

#include "file_util.hpp"
#include "hullform/io/point_file.hpp"

namespace hullform::io {
namespace {

enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };
enum class PlyFormat { Ascii, BinaryLittleEndian, BinaryBigEndian };

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::UInt8;  // lists only
  PlyType type = PlyType::Float32;      // the value type (item type for lists)
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
  std::size_t line = 0;  // header line that declared it
};

struct PlyHeader {
  PlyFormat format = PlyFormat::Ascii;
  std::vector<PlyElement> elements;
  std::size_t data_offset = 0;  // first byte after end_header's newline
  std::size_t data_line = 0;    // line number of the first data line (ascii)
};

std::optional<PlyType> parse_type(std::string_view name) {
  if (name == "char" || name == "int8") return PlyType::Int8;
  if (name == "uchar" || name == "uint8") return PlyType::UInt8;
  if (name == "short" || name == "int16") return PlyType::Int16;
  if (name == "ushort" || name == "uint16") return PlyType::UInt16;
  if (name == "int" || name == "int32") return PlyType::Int32;
  if (name == "uint" || name == "uint32") return PlyType::UInt32;
  if (name == "float" || name == "float32") return PlyType::Float32;
  if (name == "double" || name == "float64") return PlyType::Float64;
  return std::nullopt;
}

std::size_t type_size(PlyType type) {
  switch (type) {
    case PlyType::Int8:
    case PlyType::UInt8:
      return 1;
    case PlyType::Int16:
    case PlyType::UInt16:
      return 2;
    case PlyType::Int32:
    case PlyType::UInt32:
    case PlyType::Float32:
      return 4;
    case PlyType::Float64:
      return 8;
  }
  return 1;
}

bool is_integer(PlyType type) { return type != PlyType::Float32 && type != PlyType::Float64; }

// Splits a header line into words separated by spaces or tabs.
std::vector<std::string_view> words(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
  return out;
}

class PlyReader {
 public:
  PlyReader(std::string_view bytes, std::string_view source) : bytes_(bytes), source_(source) {}

  Result<std::vector<geometry::Vec3>> run() {
    auto header = parse_header();
    if (!header) return tl::unexpected(header.error());
    header_ = std::move(*header);
    return header_.format == PlyFormat::Ascii ? read_ascii() : read_binary();
  }

 private:
  // === Header

  Error header_error(std::size_t line, const std::string& what,
                     ErrorCode code = ErrorCode::InvalidInput) {
    return Error{code, std::string(source_) + ":" + std::to_string(line) + ": " + what};
  }

  Result<PlyHeader> parse_header() {
    PlyHeader header;
    std::size_t pos = 0;
    std::size_t line = 0;
    bool have_format = false;
    for (;;) {
      if (pos >= bytes_.size()) {
        if (line == 0) {
          return make_error(ErrorCode::InvalidInput,
                            std::string(source_) + ": no points (the file is empty)");
        }
        return tl::unexpected(header_error(line,
                                           "expected 'end_header', found the end of "
                                           "the file"));
      }
      ++line;
      const std::size_t nl = bytes_.find('\n', pos);
      const bool last_line = nl == std::string_view::npos;
      std::string_view text = bytes_.substr(pos, (last_line ? bytes_.size() : nl) - pos);
      pos = last_line ? bytes_.size() : nl + 1;
      if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
      if (line == 1) {
        if (text != "ply") {
          return tl::unexpected(header_error(
              1, "expected 'ply' as the first line, found " + detail::quoted_excerpt(text)));
        }
        continue;
      }
      const std::vector<std::string_view> w = words(text);
      if (w.empty()) continue;  // tolerate blank header lines
      const std::string_view key = w[0];
      if (key == "comment" || key == "obj_info") continue;
      if (key == "end_header") {
        if (w.size() != 1) {
          return tl::unexpected(header_error(line, "expected nothing after 'end_header'"));
        }
        if (!have_format) return tl::unexpected(header_error(line, "expected a 'format' line"));
        header.data_offset = pos;
        header.data_line = line + 1;
        return header;
      }
      if (key == "format") {
        if (have_format) return tl::unexpected(header_error(line, "a second 'format' line"));
        if (w.size() != 3) {
          return tl::unexpected(header_error(line,
                                             "expected 'format ascii|binary_little_endian|"
                                             "binary_big_endian 1.0'"));
        }
        if (w[1] == "ascii") {
          header.format = PlyFormat::Ascii;
        } else if (w[1] == "binary_little_endian") {
          header.format = PlyFormat::BinaryLittleEndian;
        } else if (w[1] == "binary_big_endian") {
          header.format = PlyFormat::BinaryBigEndian;
        } else {
          return tl::unexpected(header_error(line,
                                             "expected format ascii, "
                                             "binary_little_endian or binary_big_endian, "
                                             "found " +
                                                 detail::quoted_excerpt(w[1])));
        }
        if (w[2] != "1.0") {
          return tl::unexpected(header_error(
              line, "PLY version " + detail::quoted_excerpt(w[2]) + " is not supported (1.0)",
              ErrorCode::Unsupported));
        }
        have_format = true;
        continue;
      }
      if (key == "element") {
        if (w.size() != 3) {
          return tl::unexpected(header_error(line, "expected 'element NAME COUNT'"));
        }
        PlyElement element;
        element.name = std::string(w[1]);
        element.line = line;
        const char* first = w[2].data();
        const char* last = first + w[2].size();
        const auto [end, ec] = std::from_chars(first, last, element.count);
        if (ec != std::errc() || end != last || element.count > (std::uint64_t{1} << 62)) {
          return tl::unexpected(header_error(
              line, "expected an element count, found " + detail::quoted_excerpt(w[2])));
        }
        header.elements.push_back(std::move(element));
        continue;
      }
      if (key == "property") {
        if (header.elements.empty()) {
          return tl::unexpected(header_error(line, "expected 'element' before 'property'"));
        }
        PlyProperty property;
        if (w.size() >= 2 && w[1] == "list") {
          if (w.size() != 5) {
            return tl::unexpected(
                header_error(line, "expected 'property list COUNT_TYPE ITEM_TYPE NAME'"));
          }
          const auto count_type = parse_type(w[2]);
          const auto item_type = parse_type(w[3]);
          if (!count_type || !item_type) {
            return tl::unexpected(
                header_error(line,
                             "expected a PLY type (char uchar short ushort int uint float double), "
                             "found " +
                                 detail::quoted_excerpt(!count_type ? w[2] : w[3])));
          }
          if (!is_integer(*count_type)) {
            return tl::unexpected(header_error(line,
                                               "expected an integer list count type, "
                                               "found " +
                                                   detail::quoted_excerpt(w[2])));
          }
          property.is_list = true;
          property.count_type = *count_type;
          property.type = *item_type;
          property.name = std::string(w[4]);
        } else {
          if (w.size() != 3) {
            return tl::unexpected(header_error(line, "expected 'property TYPE NAME'"));
          }
          const auto type = parse_type(w[1]);
          if (!type) {
            return tl::unexpected(
                header_error(line,
                             "expected a PLY type (char uchar short ushort int uint float double), "
                             "found " +
                                 detail::quoted_excerpt(w[1])));
          }
          property.type = *type;
          property.name = std::string(w[2]);
        }
        header.elements.back().properties.push_back(std::move(property));
        continue;
      }
      return tl::unexpected(
          header_error(line, "expected format, element, property, comment or end_header, found " +
                                 detail::quoted_excerpt(key)));
    }
  }

  // Finds the vertex element and the x, y, z property indices.
  Result<std::size_t> locate_vertex(int xyz[3]) {
    std::size_t index = header_.elements.size();
    for (std::size_t e = 0; e < header_.elements.size(); ++e) {
      if (header_.elements[e].name == "vertex") {
        index = e;
        break;
      }
    }
    if (index == header_.elements.size()) {
      return make_error(ErrorCode::InvalidInput,
                        std::string(source_) + ": no 'vertex' element in the PLY header");
    }
    const PlyElement& vertex = header_.elements[index];
    const char* names[3] = {"x", "y", "z"};
    for (int k = 0; k < 3; ++k) {
      xyz[k] = -1;
      for (std::size_t p = 0; p < vertex.properties.size(); ++p) {
        if (vertex.properties[p].name == names[k]) {
          xyz[k] = static_cast<int>(p);
          break;
        }
      }
      if (xyz[k] < 0) {
        return tl::unexpected(header_error(
            vertex.line, std::string("element 'vertex' has no property '") + names[k] + "'"));
      }
      if (vertex.properties[static_cast<std::size_t>(xyz[k])].is_list) {
        return tl::unexpected(
            header_error(vertex.line, std::string("vertex property '") + names[k] + "' is a list",
                         ErrorCode::Unsupported));
      }
    }
    if (vertex.count == 0) {
      return make_error(ErrorCode::InvalidInput,
                        std::string(source_) + ": no points (the vertex element is empty)");
    }
    return index;
  }

  // === Binary

  Error binary_error(std::size_t offset, const std::string& what) const {
    return Error{ErrorCode::InvalidInput,
                 std::string(source_) + ": byte offset " + std::to_string(offset) + ": " + what};
  }

  Error truncated(std::size_t offset, const PlyElement& element, std::uint64_t instance) const {
    return binary_error(offset, "truncated: the file ends inside " + element.name + " " +
                                    std::to_string(instance) + " of " +
                                    std::to_string(element.count) + " (" +
                                    std::to_string(bytes_.size() - offset) +
                                    " bytes left, element '" + element.name + "')");
  }

  template <typename T>
  T load(std::size_t offset) const {
    T value;
    std::memcpy(&value, bytes_.data() + offset, sizeof(T));
    if (swap_) {
      if constexpr (sizeof(T) == 2) {
        std::uint16_t u;
        std::memcpy(&u, &value, 2);
        u = static_cast<std::uint16_t>((u >> 8) | (u << 8));
        std::memcpy(&value, &u, 2);
      } else if constexpr (sizeof(T) == 4) {
        std::uint32_t u;
        std::memcpy(&u, &value, 4);
        u = __builtin_bswap32(u);
        std::memcpy(&value, &u, 4);
      } else if constexpr (sizeof(T) == 8) {
        std::uint64_t u;
        std::memcpy(&u, &value, 8);
        u = __builtin_bswap64(u);
        std::memcpy(&value, &u, 8);
      }
    }
    return value;
  }

  double load_as_double(std::size_t offset, PlyType type) const {
    switch (type) {
      case PlyType::Int8:
        return load<std::int8_t>(offset);
      case PlyType::UInt8:
        return load<std::uint8_t>(offset);
      case PlyType::Int16:
        return load<std::int16_t>(offset);
      case PlyType::UInt16:
        return load<std::uint16_t>(offset);
      case PlyType::Int32:
        return load<std::int32_t>(offset);
      case PlyType::UInt32:
        return load<std::uint32_t>(offset);
      case PlyType::Float32:
        return static_cast<double>(load<float>(offset));
      case PlyType::Float64:
        return load<double>(offset);
    }
    return 0.0;
  }

  // Reads a list count; false (with error) when negative.
  bool load_count(std::size_t offset, PlyType type, std::uint64_t& count) const {
    switch (type) {
      case PlyType::Int8: {
        const auto v = load<std::int8_t>(offset);
        count = static_cast<std::uint64_t>(v);
        return v >= 0;
      }
      case PlyType::Int16: {
        const auto v = load<std::int16_t>(offset);
        count = static_cast<std::uint64_t>(v);
        return v >= 0;
      }
      case PlyType::Int32: {
        const auto v = load<std::int32_t>(offset);
        count = static_cast<std::uint64_t>(v);
        return v >= 0;
      }
      case PlyType::UInt8:
        count = load<std::uint8_t>(offset);
        return true;
      case PlyType::UInt16:
        count = load<std::uint16_t>(offset);
        return true;
      case PlyType::UInt32:
        count = load<std::uint32_t>(offset);
        return true;
      case PlyType::Float32:
      case PlyType::Float64:
        break;  // rejected in the header
    }
    return false;
  }

  // Size of one instance when the element has no list properties, else nullopt.
  static std::optional<std::size_t> fixed_stride(const PlyElement& element) {
    std::size_t stride = 0;
    for (const PlyProperty& p : element.properties) {
      if (p.is_list) return std::nullopt;
      stride += type_size(p.type);
    }
    return stride;
  }

  // Walks one instance that has list properties; fills `offsets` (per property start) when
  // given. Returns false with `error` set when the data ends early.
  bool walk_instance(const PlyElement& element, std::uint64_t instance, std::size_t& pos,
                     std::size_t* offsets, Error& error) const {
    for (std::size_t k = 0; k < element.properties.size(); ++k) {
      const PlyProperty& p = element.properties[k];
      if (offsets != nullptr) offsets[k] = pos;
      if (!p.is_list) {
        if (bytes_.size() - pos < type_size(p.type)) {
          error = truncated(pos, element, instance);
          return false;
        }
        pos += type_size(p.type);
        continue;
      }
      const std::size_t count_size = type_size(p.count_type);
      if (bytes_.size() - pos < count_size) {
        error = truncated(pos, element, instance);
        return false;
      }
      std::uint64_t n = 0;
      if (!load_count(pos, p.count_type, n)) {
        error = binary_error(pos, "negative list length in property '" + p.name + "' of " +
                                      element.name + " " + std::to_string(instance));
        return false;
      }
      pos += count_size;
      const std::size_t item = type_size(p.type);
      if (n > (bytes_.size() - pos) / item) {
        error = truncated(pos, element, instance);
        return false;
      }
      pos += static_cast<std::size_t>(n) * item;
    }
    return true;
  }

  Result<std::vector<geometry::Vec3>> read_binary() {
    swap_ = (header_.format == PlyFormat::BinaryLittleEndian) !=
            (std::endian::native == std::endian::little);
    int xyz[3];
    auto vertex_index = locate_vertex(xyz);
    if (!vertex_index) return tl::unexpected(vertex_index.error());

    std::size_t pos = header_.data_offset;
    Error error;
    for (std::size_t e = 0; e < *vertex_index; ++e) {
      const PlyElement& element = header_.elements[e];
      if (element.properties.empty()) continue;
      if (const auto stride = fixed_stride(element)) {
        const std::uint64_t available = (bytes_.size() - pos) / *stride;
        if (element.count > available) {
          return tl::unexpected(
              truncated(pos + static_cast<std::size_t>(available) * *stride, element, available));
        }
        pos += static_cast<std::size_t>(element.count) * *stride;
        continue;
      }
      for (std::uint64_t i = 0; i < element.count; ++i) {
        if (!walk_instance(element, i, pos, nullptr, error)) return tl::unexpected(error);
      }
    }

    const PlyElement& vertex = header_.elements[*vertex_index];
    const PlyType types[3] = {vertex.properties[static_cast<std::size_t>(xyz[0])].type,
                              vertex.properties[static_cast<std::size_t>(xyz[1])].type,
                              vertex.properties[static_cast<std::size_t>(xyz[2])].type};
    std::vector<geometry::Vec3> points;
    const auto stride = fixed_stride(vertex);
    if (stride) {
      const std::uint64_t available = (bytes_.size() - pos) / *stride;
      if (vertex.count > available) {
        return tl::unexpected(
            truncated(pos + static_cast<std::size_t>(available) * *stride, vertex, available));
      }
      std::size_t offset[3] = {0, 0, 0};
      for (int k = 0; k < 3; ++k) {
        for (int p = 0; p < xyz[k]; ++p) {
          offset[k] += type_size(vertex.properties[static_cast<std::size_t>(p)].type);
        }
      }
      points.reserve(static_cast<std::size_t>(vertex.count));
      for (std::uint64_t i = 0; i < vertex.count; ++i, pos += *stride) {
        double v[3];
        for (int k = 0; k < 3; ++k) v[k] = load_as_double(pos + offset[k], types[k]);
        if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) {
          return tl::unexpected(non_finite(pos, i, v));
        }
        points.emplace_back(v[0], v[1], v[2]);
      }
      return points;
    }
    // Vertex element with list properties: walk each instance.
    std::vector<std::size_t> offsets(vertex.properties.size());
    points.reserve(static_cast<std::size_t>(
        std::min<std::uint64_t>(vertex.count, (bytes_.size() - pos) / 3 + 1)));
    for (std::uint64_t i = 0; i < vertex.count; ++i) {
      const std::size_t start = pos;
      if (!walk_instance(vertex, i, pos, offsets.data(), error)) return tl::unexpected(error);
      double v[3];
      for (int k = 0; k < 3; ++k) {
        v[k] = load_as_double(offsets[static_cast<std::size_t>(xyz[k])], types[k]);
      }
      if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) {
        return tl::unexpected(non_finite(start, i, v));
      }
      points.emplace_back(v[0], v[1], v[2]);
    }
    return points;
  }

  Error non_finite(std::size_t offset, std::uint64_t vertex, const double v[3]) const {
    const char* axis = !std::isfinite(v[0]) ? "x" : !std::isfinite(v[1]) ? "y" : "z";
    return binary_error(offset, "vertex " + std::to_string(vertex) + " has a non-finite " + axis +
                                    " (expected finite numbers)");
  }

  // === Ascii

  // Next whitespace-separated token of the body, counting lines; empty at the end.
  std::string_view next_token() {
    const char* const end = bytes_.data() + bytes_.size();
    while (cursor_ < end) {
      const char c = *cursor_;
      if (c == '\n') {
        ++line_;
      } else if (c != ' ' && c != '\t' && c != '\r' && c != '\v' && c != '\f') {
        break;
      }
      ++cursor_;
    }
    const char* start = cursor_;
    while (cursor_ < end) {
      const char c = *cursor_;
      if (c == '\n' || c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f') break;
      ++cursor_;
    }
    return {start, static_cast<std::size_t>(cursor_ - start)};
  }

  Error ascii_error(const std::string& what) const {
    return Error{ErrorCode::InvalidInput,
                 std::string(source_) + ":" + std::to_string(line_) + ": " + what};
  }

  Error ascii_missing(const PlyElement& element, std::uint64_t instance,
                      const PlyProperty& property) const {
    return ascii_error("expected property '" + property.name + "' of " + element.name + " " +
                       std::to_string(instance) + " of " + std::to_string(element.count) +
                       ", found the end of the file");
  }

  // Consumes one instance; for the vertex element stores x y z in `xyz_out`.
  bool ascii_instance(const PlyElement& element, std::uint64_t instance, const int* xyz,
                      double* xyz_out, Error& error) {
    for (std::size_t k = 0; k < element.properties.size(); ++k) {
      const PlyProperty& p = element.properties[k];
      std::string_view token = next_token();
      if (token.empty()) {
        error = ascii_missing(element, instance, p);
        return false;
      }
      if (p.is_list) {
        std::uint64_t n = 0;
        const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), n);
        if (ec != std::errc() || end != token.data() + token.size()) {
          error = ascii_error("expected a list length for property '" + p.name + "' of " +
                              element.name + " " + std::to_string(instance) + ", found " +
                              detail::quoted_excerpt(token));
          return false;
        }
        for (std::uint64_t j = 0; j < n; ++j) {
          if (next_token().empty()) {
            error = ascii_missing(element, instance, p);
            return false;
          }
        }
        continue;
      }
      if (xyz_out == nullptr) continue;
      for (int axis = 0; axis < 3; ++axis) {
        if (xyz[axis] != static_cast<int>(k)) continue;
        double value = 0;
        if (!detail::parse_double(token, value)) {
          error =
              ascii_error("expected a number for property '" + p.name + "' of vertex " +
                          std::to_string(instance) + ", found " + detail::quoted_excerpt(token));
          return false;
        }
        if (!std::isfinite(value)) {
          error =
              ascii_error("expected a finite number for property '" + p.name + "' of vertex " +
                          std::to_string(instance) + ", found " + detail::quoted_excerpt(token));
          return false;
        }
        xyz_out[axis] = value;
      }
    }
    return true;
  }

  Result<std::vector<geometry::Vec3>> read_ascii() {
    int xyz[3];
    auto vertex_index = locate_vertex(xyz);
    if (!vertex_index) return tl::unexpected(vertex_index.error());
    cursor_ = bytes_.data() + header_.data_offset;
    line_ = header_.data_line;
    Error error;
    for (std::size_t e = 0; e < *vertex_index; ++e) {
      const PlyElement& element = header_.elements[e];
      if (element.properties.empty()) continue;
      for (std::uint64_t i = 0; i < element.count; ++i) {
        if (!ascii_instance(element, i, nullptr, nullptr, error)) return tl::unexpected(error);
      }
    }
    const PlyElement& vertex = header_.elements[*vertex_index];
    std::vector<geometry::Vec3> points;
    const std::size_t left = bytes_.size() - header_.data_offset;
    points.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(vertex.count, left / 6 + 1)));
    for (std::uint64_t i = 0; i < vertex.count; ++i) {
      double v[3] = {0, 0, 0};
      if (!ascii_instance(vertex, i, xyz, v, error)) return tl::unexpected(error);
      points.emplace_back(v[0], v[1], v[2]);
    }
    return points;
  }

  std::string_view bytes_;
  std::string_view source_;
  PlyHeader header_;
  bool swap_ = false;
  const char* cursor_ = nullptr;
  std::size_t line_ = 0;
};

}  // namespace

Result<std::vector<geometry::Vec3>> parse_ply(std::string_view bytes,
                                              std::string_view source_name) {
  return PlyReader(bytes, source_name).run();
}

}  // namespace hullform::io
