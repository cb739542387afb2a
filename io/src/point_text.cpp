// Point text files (.xyz/.txt/.csv/.asc): a single pass over the bytes, no per-line copies.

#include <cmath>
#include <cstring>
#include <string>

#include "file_util.hpp"
#include "hullform/io/point_file.hpp"

namespace hullform::io {
namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// Splits one line (comment already removed) into fields. Fields are separated by runs of
// whitespace or by one comma with optional whitespace around it; two commas in a row make an
// empty field.
class FieldCursor {
 public:
  FieldCursor(const char* begin, const char* end) : p_(begin), end_(end) { skip_space(); }

  [[nodiscard]] bool at_end() const { return p_ >= end_; }

  // The next field; `empty_field` is set when it is an empty CSV field ("1,,3").
  std::string_view next(bool& empty_field) {
    empty_field = false;
    if (*p_ == ',') {
      // A comma where a field should start: empty field.
      ++p_;
      skip_space();
      empty_field = true;
      return {};
    }
    const char* start = p_;
    while (p_ < end_ && !is_space(*p_) && *p_ != ',') ++p_;
    std::string_view field(start, static_cast<std::size_t>(p_ - start));
    skip_space();
    if (p_ < end_ && *p_ == ',') {
      ++p_;
      skip_space();
    }
    return field;
  }

 private:
  void skip_space() {
    while (p_ < end_ && is_space(*p_)) ++p_;
  }

  const char* p_;
  const char* end_;
};

std::string_view strip_quotes(std::string_view field) {
  if (field.size() >= 2 && field.front() == '"' && field.back() == '"') {
    return field.substr(1, field.size() - 2);
  }
  return field;
}

std::string where(std::string_view source, std::size_t line) {
  return std::string(source) + ":" + std::to_string(line) + ": ";
}

}  // namespace

Result<std::vector<geometry::Vec3>> parse_points_text(std::string_view text,
                                                      std::string_view source_name) {
  std::vector<geometry::Vec3> points;
  points.reserve(text.size() / 32 + 16);

  const char* p = text.data();
  const char* const end = p + text.size();
  std::size_t line = 0;
  bool first_content_line = true;
  bool had_header = false;

  while (p < end) {
    ++line;
    const void* nl = std::memchr(p, '\n', static_cast<std::size_t>(end - p));
    const char* eol = nl != nullptr ? static_cast<const char*>(nl) : end;
    const char* content_end = eol;
    if (const void* hash = std::memchr(p, '#', static_cast<std::size_t>(eol - p))) {
      content_end = static_cast<const char*>(hash);
    }
    FieldCursor fields(p, content_end);
    const char* line_begin = p;
    p = eol + (eol < end ? 1 : 0);
    if (fields.at_end()) continue;  // blank or comment

    double xyz[3] = {0, 0, 0};
    int found = 0;
    for (; found < 3; ++found) {
      if (fields.at_end()) break;
      bool empty_field = false;
      const std::string_view field = strip_quotes(fields.next(empty_field));
      if (empty_field) {
        return make_error(ErrorCode::InvalidInput,
                          where(source_name, line) + "expected 3 numbers (x y z), found an " +
                              "empty field in column " + std::to_string(found + 1));
      }
      if (!detail::parse_double(field, xyz[found])) {
        if (found == 0 && first_content_line) break;  // header line: checked below
        return make_error(ErrorCode::InvalidInput, where(source_name, line) +
                                                       "expected 3 numbers (x y z), found " +
                                                       detail::quoted_excerpt(field));
      }
      if (!std::isfinite(xyz[found])) {
        return make_error(ErrorCode::InvalidInput, where(source_name, line) +
                                                       "expected a finite number, found " +
                                                       detail::quoted_excerpt(field));
      }
    }
    if (found == 0 && first_content_line) {
      // First field of the first non-comment line is not a number: a header of column names.
      first_content_line = false;
      had_header = true;
      continue;
    }
    first_content_line = false;
    if (found < 3) {
      const std::string_view shown(line_begin, static_cast<std::size_t>(content_end - line_begin));
      return make_error(ErrorCode::InvalidInput,
                        where(source_name, line) + "expected 3 numbers (x y z), found " +
                            std::to_string(found) + (found == 1 ? " field " : " fields ") +
                            detail::quoted_excerpt(shown));
    }
    points.emplace_back(xyz[0], xyz[1], xyz[2]);
  }

  if (points.empty()) {
    std::string why = text.empty() ? "the file is empty"
                      : had_header ? "only a header line"
                                   : "only blank or comment lines";
    return make_error(ErrorCode::InvalidInput,
                      std::string(source_name) + ": no points (" + why + ")");
  }
  return points;
}

}  // namespace hullform::io
