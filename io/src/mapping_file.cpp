#include "hullform/io/mapping_file.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <map>
#include <optional>
#include <sstream>
#include <utility>
#include <vector>

#include "file_util.hpp"

namespace hullform::io {
namespace {

using geometry::CorrespondenceCase;
using geometry::MappingGrid;
using geometry::MappingNode;

constexpr std::size_t kColumns = 13;

tl::unexpected<Error> csv_error(std::string_view source, std::size_t line, std::size_t column,
                                const std::string& what) {
  std::ostringstream message;
  message << source << ":" << line << ":" << column << ": " << what;
  return make_error(ErrorCode::InvalidInput, message.str());
}

std::optional<CorrespondenceCase> parse_case(std::string_view text) {
  for (auto kind :
       {CorrespondenceCase::Inside, CorrespondenceCase::Margin, CorrespondenceCase::None}) {
    if (text == geometry::to_string(kind)) return kind;
  }
  return std::nullopt;
}

bool parse_index(std::string_view text, int& value) {
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  return ec == std::errc() && end == text.data() + text.size() && value >= 0;
}

// One data row: its fields and the column (1-based) where each starts.
struct Row {
  std::vector<std::string_view> fields;
  std::vector<std::size_t> columns;
};

Row split(std::string_view line) {
  Row row;
  std::size_t start = 0;
  for (std::size_t k = 0; k <= line.size(); ++k) {
    if (k == line.size() || line[k] == ',') {
      std::string_view field = line.substr(start, k - start);
      while (!field.empty() && (field.front() == ' ' || field.front() == '\t'))
        field.remove_prefix(1);
      while (!field.empty() &&
             (field.back() == ' ' || field.back() == '\t' || field.back() == '\r'))
        field.remove_suffix(1);
      row.fields.push_back(field);
      row.columns.push_back(start + 1);
      start = k + 1;
    }
  }
  return row;
}

}  // namespace

std::string mapping_csv(const MappingGrid& grid) {
  std::string out(kMappingCsvHeader);
  out += '\n';
  for (int i = 0; i < grid.rows; ++i) {
    for (int j = 0; j < grid.cols; ++j) {
      const MappingNode& n = grid.at(i, j);
      out += std::to_string(i);
      out += ',';
      out += std::to_string(j);
      for (const geometry::Vec3* p : {&n.design_point, &n.developed_point, &n.measured_point}) {
        for (int k = 0; k < 3; ++k) {
          out += ',';
          detail::append_double(out, (*p)(k));
        }
      }
      out += ',';
      detail::append_double(out, n.line_distance_mm);
      out += ',';
      out += geometry::to_string(n.kind);
      out += '\n';
    }
  }
  return out;
}

Result<void> write_mapping_csv(const MappingGrid& grid, const std::filesystem::path& file) {
  return detail::write_file_atomic(file, mapping_csv(grid));
}

Result<MappingGrid> parse_mapping_csv(std::string_view text, std::string_view source) {
  std::map<std::pair<int, int>, std::pair<MappingNode, std::size_t>> nodes;  // -> node, line
  std::size_t line_number = 0;
  bool header_seen = false;
  std::size_t start = 0;
  int max_i = -1, max_j = -1;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    start = end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty() || line.front() == '#') continue;
    if (!header_seen) {
      if (line != kMappingCsvHeader) {
        return csv_error(source, line_number, 1,
                         "expected the header \"" + std::string(kMappingCsvHeader) + "\", found " +
                             detail::quoted_excerpt(line));
      }
      header_seen = true;
      continue;
    }
    const Row row = split(line);
    if (row.fields.size() != kColumns) {
      return csv_error(source, line_number, 1,
                       "expected " + std::to_string(kColumns) + " fields, found " +
                           std::to_string(row.fields.size()));
    }
    int i = 0, j = 0;
    if (!parse_index(row.fields[0], i)) {
      return csv_error(source, line_number, row.columns[0],
                       "i: not a node index: " + detail::quoted_excerpt(row.fields[0]));
    }
    if (!parse_index(row.fields[1], j)) {
      return csv_error(source, line_number, row.columns[1],
                       "j: not a node index: " + detail::quoted_excerpt(row.fields[1]));
    }
    std::array<double, 10> values{};
    for (std::size_t k = 0; k < values.size(); ++k) {
      if (!detail::parse_double(row.fields[k + 2], values[k]) || !std::isfinite(values[k])) {
        static constexpr std::array<const char*, 10> kNames = {
            "a_x", "a_y", "a_z", "b_x", "b_y", "b_z", "d_x", "d_y", "d_z", "line_distance_mm"};
        return csv_error(source, line_number, row.columns[k + 2],
                         std::string(kNames[k]) +
                             ": not a finite number: " + detail::quoted_excerpt(row.fields[k + 2]));
      }
    }
    const auto kind = parse_case(row.fields[12]);
    if (!kind) {
      return csv_error(
          source, line_number, row.columns[12],
          "case: expected inside, margin or none, found " + detail::quoted_excerpt(row.fields[12]));
    }
    MappingNode node;
    node.design_point = geometry::Vec3(values[0], values[1], values[2]);
    node.developed_point = geometry::Vec3(values[3], values[4], values[5]);
    node.measured_point = geometry::Vec3(values[6], values[7], values[8]);
    node.line_distance_mm = values[9];
    node.kind = *kind;
    const auto [it, inserted] =
        nodes.emplace(std::make_pair(i, j), std::make_pair(node, line_number));
    if (!inserted) {
      return csv_error(source, line_number, 1,
                       "node (" + std::to_string(i) + ", " + std::to_string(j) +
                           ") given twice (first on line " + std::to_string(it->second.second) +
                           ")");
    }
    max_i = std::max(max_i, i);
    max_j = std::max(max_j, j);
  }
  if (!header_seen) return csv_error(source, 1, 1, "empty mapping file: no header");
  MappingGrid grid;
  grid.rows = max_i + 1;
  grid.cols = max_j + 1;
  if (grid.rows < 2 || grid.cols < 2) {
    return csv_error(source, line_number, 1,
                     "a mapping grid needs at least 2 x 2 nodes, found " +
                         std::to_string(grid.rows) + " x " + std::to_string(grid.cols));
  }
  grid.nodes.resize(static_cast<std::size_t>(grid.rows) * static_cast<std::size_t>(grid.cols));
  for (int i = 0; i < grid.rows; ++i)
    for (int j = 0; j < grid.cols; ++j) {
      const auto it = nodes.find({i, j});
      if (it == nodes.end()) {
        return csv_error(source, line_number, 1,
                         "node (" + std::to_string(i) + ", " + std::to_string(j) +
                             ") missing from the " + std::to_string(grid.rows) + " x " +
                             std::to_string(grid.cols) + " grid");
      }
      grid.at(i, j) = it->second.first;
    }
  return grid;
}

Result<MappingGrid> read_mapping_csv(const std::filesystem::path& file) {
  auto input = detail::InputFile::open(file);
  if (!input) return tl::unexpected(input.error());
  return parse_mapping_csv(input->bytes(), file.string());
}

}  // namespace hullform::io
