// Point text files (.xyz/.txt/.csv/.asc): separators, comments, headers, extra columns,
// precise errors, exact round trips, and a million points quickly.

#include <gtest/gtest.h>

#include <chrono>
#include <random>
#include <string>

#include "hullform/io/point_file.hpp"
#include "io_test_support.hpp"

namespace hullform::io {
namespace {

using geometry::Vec3;
using test::error_of;
using test::TempDir;

TEST(PointsText, ParsesWhitespaceCommentsAndBlankLines) {
  const std::string text =
      "# scan of plate 17\n"
      "\n"
      "1 2 3\n"
      "  4\t5   6   # trailing comment\n"
      "\t\n"
      "-7.5e1 +8 9.25\r\n"
      "1e-3 2E2 -0\n";
  auto points = parse_points_text(text, "scan.xyz");
  ASSERT_TRUE(points) << error_of(points);
  ASSERT_EQ(points->size(), 4u);
  EXPECT_EQ((*points)[0], Vec3(1, 2, 3));
  EXPECT_EQ((*points)[1], Vec3(4, 5, 6));
  EXPECT_EQ((*points)[2], Vec3(-75, 8, 9.25));
  EXPECT_EQ((*points)[3], Vec3(0.001, 200, 0));
}

TEST(PointsText, CsvWithHeaderAndExtraColumns) {
  const std::string text =
      "x,y,z,intensity,label\n"
      "1.5,2.5,3.5,0.9,a\n"
      "4 , 5 , 6 , 1.0 , b\n"
      "\"7\",\"8\",\"9\",,\n";
  auto points = parse_points_text(text, "scan.csv");
  ASSERT_TRUE(points) << error_of(points);
  ASSERT_EQ(points->size(), 3u);
  EXPECT_EQ((*points)[0], Vec3(1.5, 2.5, 3.5));
  EXPECT_EQ((*points)[1], Vec3(4, 5, 6));
  EXPECT_EQ((*points)[2], Vec3(7, 8, 9));
}

TEST(PointsText, HeaderAfterCommentsIsAllowed) {
  auto points = parse_points_text("# exported\nX Y Z\n1 2 3\n", "scan.txt");
  ASSERT_TRUE(points) << error_of(points);
  EXPECT_EQ(points->size(), 1u);
}

struct BadText {
  const char* name;
  std::string text;
  const char* expected;
};

class PointsTextMalformed : public ::testing::TestWithParam<BadText> {};

TEST_P(PointsTextMalformed, NamesFileLineAndToken) {
  auto points = parse_points_text(GetParam().text, "scan.xyz");
  ASSERT_FALSE(points);
  EXPECT_EQ(points.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(points.error().message.find(GetParam().expected), std::string::npos)
      << "message: " << points.error().message << "\nexpected: " << GetParam().expected;
}

INSTANTIATE_TEST_SUITE_P(
    PointsText, PointsTextMalformed,
    ::testing::Values(
        BadText{"WordInData", "1 2 3\n4 abc 6\n",
                "scan.xyz:2: expected 3 numbers (x y z), found 'abc'"},
        BadText{"HeaderNotFirst", "1 2 3\nx y z\n4 5 6\n",
                "scan.xyz:2: expected 3 numbers (x y z), found 'x'"},
        BadText{"TwoColumns", "# c\n1 2\n",
                "scan.xyz:2: expected 3 numbers (x y z), found 2 fields '1 2'"},
        BadText{"EmptyCsvField", "1,,3\n",
                "scan.xyz:1: expected 3 numbers (x y z), found an empty field in column 2"},
        BadText{"TrailingGarbage", "1 2 3x\n",
                "scan.xyz:1: expected 3 numbers (x y z), found '3x'"},
        BadText{"NaN", "1 2 3\nnan 1 2\n", "scan.xyz:2: expected a finite number, found 'nan'"},
        BadText{"Infinity", "1 -inf 2\n", "scan.xyz:1: expected a finite number, found '-inf'"},
        BadText{"Overflow", "1 2 1e999\n", "scan.xyz:1: expected a finite number, found '1e999'"},
        BadText{"BinaryBytes", std::string("1 2 3\n\x01\x02\xff 4 5\n"),
                "scan.xyz:2: expected 3 numbers (x y z), found '\\x01\\x02\\xff'"},
        BadText{"Empty", "", "scan.xyz: no points (the file is empty)"},
        BadText{"OnlyComments", "# a\n\n# b\n",
                "scan.xyz: no points (only blank or comment lines)"},
        BadText{"OnlyHeader", "x,y,z\n", "scan.xyz: no points (only a header line)"}),
    [](const ::testing::TestParamInfo<BadText>& param_info) {
      return std::string(param_info.param.name);
    });

TEST(PointsText, RoundTripsExactlyThroughXyzFile) {
  std::mt19937_64 rng(99);  // fixed seed
  std::uniform_real_distribution<double> value(-5000.0, 5000.0);
  std::vector<Vec3> points;
  for (int k = 0; k < 1000; ++k) points.emplace_back(value(rng), value(rng), value(rng) * 1e-9);
  points.emplace_back(-0.0, 5e-324, 1.7976931348623157e308);
  TempDir dir;
  const auto file = dir / "points.xyz";
  ASSERT_TRUE(write_points_xyz(points, file));
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"points.xyz"});
  auto back = read_points(file);
  ASSERT_TRUE(back) << error_of(back);
  ASSERT_EQ(back->size(), points.size());
  for (std::size_t k = 0; k < points.size(); ++k) {
    EXPECT_EQ(std::memcmp((*back)[k].data(), points[k].data(), 24), 0) << k;
  }
}

TEST(PointsText, WriterRejectsNonFinitePoints) {
  TempDir dir;
  auto written = write_points_xyz({Vec3(1, 2, 3), Vec3(0, NAN, 0)}, dir / "bad.xyz");
  ASSERT_FALSE(written);
  EXPECT_EQ(written.error().code, ErrorCode::InvalidInput);
  EXPECT_TRUE(dir.entries().empty());
}

TEST(PointsText, ReadsEveryTextExtensionCaseInsensitively) {
  TempDir dir;
  for (const char* name : {"a.xyz", "b.TXT", "c.csv", "d.Asc"}) {
    test::write_file(dir / name, "1 2 3\n");
    auto points = read_points(dir / name);
    ASSERT_TRUE(points) << name << ": " << error_of(points);
    EXPECT_EQ(points->size(), 1u);
  }
}

TEST(PointsText, UnknownExtensionIsUnsupportedAndMissingFileIsNotFound) {
  TempDir dir;
  test::write_file(dir / "scan.las", "1 2 3\n");
  auto unknown = read_points(dir / "scan.las");
  ASSERT_FALSE(unknown);
  EXPECT_EQ(unknown.error().code, ErrorCode::Unsupported);
  auto missing = read_points(dir / "none.xyz");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::NotFound);
  EXPECT_NE(missing.error().message.find("none.xyz"), std::string::npos);
}

TEST(PointsText, EmptyFileIsAnErrorNamingTheFile) {
  TempDir dir;
  test::write_file(dir / "empty.xyz", "");
  auto points = read_points(dir / "empty.xyz");
  ASSERT_FALSE(points);
  EXPECT_EQ(points.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(points.error().message.find("empty.xyz: no points"), std::string::npos);
}

TEST(PointsText, ReadsAMillionPointsQuickly) {
  std::vector<Vec3> points;
  points.reserve(1000000);
  for (int k = 0; k < 1000000; ++k) {
    points.emplace_back(0.001 * k + 1.0 / 3.0, 1234.5678 - 0.002 * k, std::sin(k) * 50.0);
  }
  TempDir dir;
  const auto file = dir / "million.xyz";
  ASSERT_TRUE(write_points_xyz(points, file));
  const auto start = std::chrono::steady_clock::now();
  auto back = read_points(file);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(back) << error_of(back);
  ASSERT_EQ(back->size(), points.size());
  EXPECT_EQ((*back)[123456], points[123456]);
  RecordProperty("read_seconds", std::to_string(seconds));
  std::printf("read 1,000,000 points (%zu MB) in %.3f s\n",
              static_cast<std::size_t>(std::filesystem::file_size(file) >> 20), seconds);
  EXPECT_LT(seconds, 20.0);  // typically ~0.1 s in Release; generous for sanitizer builds
}

}  // namespace
}  // namespace hullform::io
