// The mapping CSV: exact round trip, and every malformed row named by line and column.

#include "hullform/io/mapping_file.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace hullform::io {
namespace {

using geometry::CorrespondenceCase;
using geometry::MappingGrid;
using geometry::Vec3;

MappingGrid small_grid() {
  MappingGrid g;
  g.rows = 2;
  g.cols = 3;
  g.nodes.resize(6);
  for (int k = 0; k < 6; ++k) {
    auto& n = g.nodes[static_cast<std::size_t>(k)];
    n.design_point = Vec3(k * 100.0 + 0.1, 1.0 / 3.0 + k, 77.7 - k);
    n.developed_point = Vec3(k * 99.0, 2.0 / 7.0, 0.0);
    n.measured_point = Vec3(k * 99.5 + 1e-9, 0.3, 33.3333333333333);
    n.line_distance_mm = k * 1e-7;
    n.kind = k == 5   ? CorrespondenceCase::None
             : k == 0 ? CorrespondenceCase::Margin
                      : CorrespondenceCase::Inside;
  }
  return g;
}

std::string with_row(const std::string& row) {
  std::string text(kMappingCsvHeader);
  text += '\n';
  text += row;
  text += '\n';
  return text;
}

TEST(MappingFile, RoundTripsExactly) {
  const MappingGrid g = small_grid();
  const auto file = std::filesystem::temp_directory_path() / "hullform_mapping_roundtrip.csv";
  ASSERT_TRUE(write_mapping_csv(g, file));
  const auto back = read_mapping_csv(file);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->rows, 2);
  EXPECT_EQ(back->cols, 3);
  for (std::size_t k = 0; k < g.nodes.size(); ++k) {
    EXPECT_EQ(back->nodes[k].design_point, g.nodes[k].design_point);
    EXPECT_EQ(back->nodes[k].developed_point, g.nodes[k].developed_point);
    EXPECT_EQ(back->nodes[k].measured_point, g.nodes[k].measured_point);
    EXPECT_EQ(back->nodes[k].line_distance_mm, g.nodes[k].line_distance_mm);
    EXPECT_EQ(back->nodes[k].kind, g.nodes[k].kind);
  }
  std::filesystem::remove(file);
}

TEST(MappingFile, RowsInAnyOrderMakeTheSameGrid) {
  std::string text = mapping_csv(small_grid());
  const auto header_end = text.find('\n') + 1;
  const auto first_row_end = text.find('\n', header_end) + 1;
  const std::string first = text.substr(header_end, first_row_end - header_end);
  text.erase(header_end, first.size());
  text += first;
  const auto grid = parse_mapping_csv(text, "moved.csv");
  ASSERT_TRUE(grid) << grid.error().message;
  EXPECT_EQ(grid->at(0, 0).kind, CorrespondenceCase::Margin);
}

TEST(MappingFile, NamesTheLineAndColumnOfWhatIsWrong) {
  struct Bad {
    std::string text;
    std::string expected;  // part of the message
  };
  const std::string good_row = "0,0,1,2,3,4,5,6,7,8,9,0.5,inside";
  const Bad cases[] = {
      {"i,j,x\n" + good_row + "\n", "m.csv:1:1: expected the header"},
      {with_row("0,0,1,2,3,4,5,6,7,8,9,0.5"), "m.csv:2:1: expected 13 fields, found 12"},
      {with_row("0,0,1,2,3,4,5,6,7,8,9,0.5,inside,extra"), "expected 13 fields, found 14"},
      {with_row("0,x,1,2,3,4,5,6,7,8,9,0.5,inside"), "m.csv:2:3: j: not a node index"},
      {with_row("-1,0,1,2,3,4,5,6,7,8,9,0.5,inside"), "m.csv:2:1: i: not a node index"},
      {with_row("0,0,1,2,3,4,5,6,7,8,nan,0.5,inside"), "m.csv:2:21: d_z: not a finite number"},
      {with_row("0,0,1,2,3,4,5,6,7,8,9,0.5,outside"),
       "m.csv:2:27: case: expected inside, margin or none"},
      {with_row(good_row + "\n" + good_row),
       "m.csv:3:1: node (0, 0) given twice (first on line 2)"},
      {with_row(good_row + "\n1,1,1,2,3,4,5,6,7,8,9,0.5,none"),
       "node (0, 1) missing from the 2 x 2 grid"},
      {with_row(good_row), "at least 2 x 2 nodes"},
      {"", "empty mapping file"},
  };
  for (const Bad& bad : cases) {
    SCOPED_TRACE(bad.text);
    const auto grid = parse_mapping_csv(bad.text, "m.csv");
    ASSERT_FALSE(grid);
    EXPECT_NE(grid.error().message.find(bad.expected), std::string::npos) << grid.error().message;
  }
}

TEST(MappingFile, MissingFileIsNotFound) {
  const auto grid = read_mapping_csv("/nonexistent/hullform/map.csv");
  ASSERT_FALSE(grid);
  EXPECT_EQ(grid.error().code, ErrorCode::NotFound);
}

}  // namespace
}  // namespace hullform::io
