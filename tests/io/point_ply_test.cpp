// PLY point files: the three encodings with x y z among other properties, other elements
// before and after the vertices, truncation, malformed headers, exact round trips.

#include <gtest/gtest.h>

#include <bit>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <string>

#include "hullform/io/point_file.hpp"
#include "io_test_support.hpp"

namespace hullform::io {
namespace {

using geometry::Vec3;
using test::error_of;
using test::TempDir;

enum class Encoding { Ascii, LittleEndian, BigEndian };

const char* format_name(Encoding e) {
  switch (e) {
    case Encoding::Ascii:
      return "ascii";
    case Encoding::LittleEndian:
      return "binary_little_endian";
    case Encoding::BigEndian:
      return "binary_big_endian";
  }
  return "";
}

// Writes PLY bodies value by value in one encoding.
class Body {
 public:
  explicit Body(Encoding e) : encoding_(e) {}

  template <typename T>
  void put(T value) {
    if (encoding_ == Encoding::Ascii) {
      if constexpr (std::is_floating_point_v<T>) {
        char buf[40];
        std::snprintf(buf, sizeof buf, "%.17g ", static_cast<double>(value));
        bytes_ += buf;
      } else {
        bytes_ += std::to_string(static_cast<long long>(value)) + " ";
      }
      return;
    }
    char raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));
    const bool swap =
        (encoding_ == Encoding::BigEndian) == (std::endian::native == std::endian::little);
    if (swap) std::reverse(raw, raw + sizeof(T));
    bytes_.append(raw, sizeof(T));
  }
  void end_instance() {
    if (encoding_ == Encoding::Ascii) bytes_ += "\n";
  }
  [[nodiscard]] const std::string& bytes() const { return bytes_; }

 private:
  Encoding encoding_;
  std::string bytes_;
};

const std::vector<Vec3> kRichPoints = {Vec3(1.5, 2.000000000000001, -3.25),
                                       Vec3(-1000.125, 0.1, 7.0), Vec3(0.0, -123456.789, 65504.0)};

// A camera element before the vertices, x y z scattered among other properties (a list too),
// and faces after them.
std::string rich_ply(Encoding e, std::size_t* vertex_data_begin = nullptr,
                     std::size_t* vertex_data_end = nullptr) {
  std::string header = std::string("ply\nformat ") + format_name(e) +
                       " 1.0\n"
                       "comment made by the hullform io tests\n"
                       "obj_info scanner: none\n"
                       "element camera 2\n"
                       "property float view_px\n"
                       "property uchar flag\n"
                       "element vertex 3\n"
                       "property uchar red\n"
                       "property float x\n"
                       "property short tag\n"
                       "property list uchar int neighbours\n"
                       "property double y\n"
                       "property float32 z\n"
                       "property uint extra\n"
                       "element face 2\n"
                       "property list uchar int vertex_indices\n"
                       "end_header\n";
  Body body(e);
  for (int c = 0; c < 2; ++c) {
    body.put(static_cast<float>(0.5 + c));
    body.put(static_cast<std::uint8_t>(c + 1));
    body.end_instance();
  }
  const std::size_t begin = header.size() + body.bytes().size();
  for (std::size_t k = 0; k < kRichPoints.size(); ++k) {
    body.put(static_cast<std::uint8_t>(255 - k));
    body.put(static_cast<float>(kRichPoints[k].x()));
    body.put(static_cast<std::int16_t>(-3 - static_cast<int>(k)));
    body.put(static_cast<std::uint8_t>(k));  // list of k ints
    for (std::size_t n = 0; n < k; ++n) body.put(static_cast<std::int32_t>(7 + n));
    body.put(kRichPoints[k].y());
    body.put(static_cast<float>(kRichPoints[k].z()));
    body.put(static_cast<std::uint32_t>(4000000000u));
    body.end_instance();
  }
  const std::size_t end = header.size() + body.bytes().size();
  for (int f = 0; f < 2; ++f) {
    body.put(static_cast<std::uint8_t>(3 + f));
    for (int n = 0; n < 3 + f; ++n) body.put(static_cast<std::int32_t>(n % 3));
    body.end_instance();
  }
  if (vertex_data_begin != nullptr) *vertex_data_begin = begin;
  if (vertex_data_end != nullptr) *vertex_data_end = end;
  return header + body.bytes();
}

class PointsPlyEncodings : public ::testing::TestWithParam<Encoding> {};

TEST_P(PointsPlyEncodings, ReadsXyzAmongOtherPropertiesAndElements) {
  auto points = parse_ply(rich_ply(GetParam()), "scan.ply");
  ASSERT_TRUE(points) << error_of(points);
  ASSERT_EQ(points->size(), kRichPoints.size());
  for (std::size_t k = 0; k < kRichPoints.size(); ++k) {
    // x and z are floats in the file, y a double.
    EXPECT_EQ((*points)[k].x(), static_cast<double>(static_cast<float>(kRichPoints[k].x())));
    EXPECT_EQ((*points)[k].y(), kRichPoints[k].y());
    EXPECT_EQ((*points)[k].z(), static_cast<double>(static_cast<float>(kRichPoints[k].z())));
  }
}

TEST_P(PointsPlyEncodings, TruncatedDataIsAClearError) {
  if (GetParam() == Encoding::Ascii) {
    const std::string full = rich_ply(Encoding::Ascii);
    const std::string cut = full.substr(0, full.find(" -3.25 "));  // inside vertex 0
    auto points = parse_ply(cut, "scan.ply");
    ASSERT_FALSE(points);
    EXPECT_EQ(points.error().code, ErrorCode::InvalidInput);
    EXPECT_NE(points.error().message.find("found the end of the file"), std::string::npos)
        << points.error().message;
    return;
  }
  std::size_t begin = 0, end = 0;
  const std::string full = rich_ply(GetParam(), &begin, &end);
  const std::size_t header_end = full.find("end_header\n") + 11;
  for (std::size_t length = header_end; length < end; ++length) {
    auto points = parse_ply(full.substr(0, length), "scan.ply");
    ASSERT_FALSE(points) << "cut at " << length;
    EXPECT_EQ(points.error().code, ErrorCode::InvalidInput);
    EXPECT_NE(points.error().message.find("scan.ply: byte offset "), std::string::npos)
        << points.error().message;
    EXPECT_NE(points.error().message.find("truncated"), std::string::npos)
        << points.error().message;
  }
  // Cut inside the faces: the vertices are complete, and faces are not needed.
  auto points = parse_ply(full.substr(0, end + 2), "scan.ply");
  ASSERT_TRUE(points) << error_of(points);
  EXPECT_EQ(points->size(), 3u);
}

TEST_P(PointsPlyEncodings, NonFiniteVertexIsAnError) {
  const bool ascii = GetParam() == Encoding::Ascii;
  Body body(GetParam());
  body.put(1.0);
  body.put(2.0);
  body.put(3.0);
  body.end_instance();
  body.put(1.0);
  body.put(std::numeric_limits<double>::quiet_NaN());
  body.put(3.0);
  body.end_instance();
  const std::string header = std::string("ply\nformat ") + format_name(GetParam()) +
                             " 1.0\nelement vertex 2\nproperty double x\nproperty double y\n"
                             "property double z\nend_header\n";
  const std::string ply = header + body.bytes();
  const std::string where =
      ascii ? "scan.ply:9:" : "scan.ply: byte offset " + std::to_string(header.size() + 24) + ":";
  auto points = parse_ply(ply, "scan.ply");
  ASSERT_FALSE(points);
  EXPECT_EQ(points.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(points.error().message.find(where), std::string::npos) << points.error().message;
}

INSTANTIATE_TEST_SUITE_P(PointsPly, PointsPlyEncodings,
                         ::testing::Values(Encoding::Ascii, Encoding::LittleEndian,
                                           Encoding::BigEndian),
                         [](const ::testing::TestParamInfo<Encoding>& param_info) {
                           return std::string(format_name(param_info.param));
                         });

TEST(PointsPly, CrlfHeaderAndFloatOnlyVertices) {
  const std::string ply =
      "ply\r\nformat ascii 1.0\r\nelement vertex 2\r\nproperty float x\r\n"
      "property float y\r\nproperty float z\r\nend_header\r\n1 2 3\r\n4 5 6\r\n";
  auto points = parse_ply(ply, "scan.ply");
  ASSERT_TRUE(points) << error_of(points);
  ASSERT_EQ(points->size(), 2u);
  EXPECT_EQ((*points)[1], Vec3(4, 5, 6));
}

struct BadPly {
  const char* name;
  std::string bytes;
  ErrorCode code;
  const char* expected;
};

const std::string kXyz = "property float x\nproperty float y\nproperty float z\n";

class PointsPlyMalformed : public ::testing::TestWithParam<BadPly> {};

TEST_P(PointsPlyMalformed, GivesTheSpecificError) {
  auto points = parse_ply(GetParam().bytes, "scan.ply");
  ASSERT_FALSE(points);
  EXPECT_EQ(points.error().code, GetParam().code) << points.error().message;
  EXPECT_NE(points.error().message.find(GetParam().expected), std::string::npos)
      << "message: " << points.error().message << "\nexpected: " << GetParam().expected;
}

INSTANTIATE_TEST_SUITE_P(
    PointsPly, PointsPlyMalformed,
    ::testing::Values(
        BadPly{"Empty", "", ErrorCode::InvalidInput, "scan.ply: no points (the file is empty)"},
        BadPly{"NotPly", "solid cube\n", ErrorCode::InvalidInput,
               "scan.ply:1: expected 'ply' as the first line, found 'solid cube'"},
        BadPly{"NoEndHeader", "ply\nformat ascii 1.0\nelement vertex 1\n" + kXyz,
               ErrorCode::InvalidInput, "scan.ply:6: expected 'end_header'"},
        BadPly{"NoFormat", "ply\nelement vertex 1\n" + kXyz + "end_header\n1 2 3\n",
               ErrorCode::InvalidInput, "scan.ply:6: expected a 'format' line"},
        BadPly{"BadFormat", "ply\nformat binary_middle_endian 1.0\n", ErrorCode::InvalidInput,
               "scan.ply:2: expected format ascii, binary_little_endian or binary_big_endian"},
        BadPly{"Version2", "ply\nformat ascii 2.0\n", ErrorCode::Unsupported,
               "scan.ply:2: PLY version '2.0' is not supported"},
        BadPly{"UnknownType", "ply\nformat ascii 1.0\nelement vertex 1\nproperty real x\n",
               ErrorCode::InvalidInput, "scan.ply:4: expected a PLY type"},
        BadPly{"FloatListCount",
               "ply\nformat ascii 1.0\nelement face 1\nproperty list float int idx\n",
               ErrorCode::InvalidInput, "scan.ply:4: expected an integer list count type"},
        BadPly{"PropertyFirst", "ply\nformat ascii 1.0\nproperty float x\n",
               ErrorCode::InvalidInput, "scan.ply:3: expected 'element' before 'property'"},
        BadPly{"BadCount", "ply\nformat ascii 1.0\nelement vertex -4\n", ErrorCode::InvalidInput,
               "scan.ply:3: expected an element count, found '-4'"},
        BadPly{"UnknownKeyword", "ply\nformat ascii 1.0\nvertex 3\n", ErrorCode::InvalidInput,
               "scan.ply:3: expected format, element, property, comment or end_header"},
        BadPly{"NoVertexElement",
               "ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int i\nend_header\n",
               ErrorCode::InvalidInput, "scan.ply: no 'vertex' element"},
        BadPly{"NoZ",
               "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
               "end_header\n1 2\n",
               ErrorCode::InvalidInput, "scan.ply:3: element 'vertex' has no property 'z'"},
        BadPly{"ListX",
               "ply\nformat ascii 1.0\nelement vertex 1\nproperty list uchar float x\n"
               "property float y\nproperty float z\nend_header\n1 1 2 3\n",
               ErrorCode::Unsupported, "scan.ply:3: vertex property 'x' is a list"},
        BadPly{"NoVertices", "ply\nformat ascii 1.0\nelement vertex 0\n" + kXyz + "end_header\n",
               ErrorCode::InvalidInput, "scan.ply: no points (the vertex element is empty)"},
        BadPly{"AsciiWord",
               "ply\nformat ascii 1.0\nelement vertex 2\n" + kXyz + "end_header\n1 2 3\n4 five 6\n",
               ErrorCode::InvalidInput,
               "scan.ply:9: expected a number for property 'y' of vertex 1, found 'five'"},
        BadPly{"AsciiShort",
               "ply\nformat ascii 1.0\nelement vertex 2\n" + kXyz + "end_header\n1 2 3\n4 5\n",
               ErrorCode::InvalidInput,
               "expected property 'z' of vertex 1 of 2, found the end of the file"},
        BadPly{"HugeCountFewBytes",
               "ply\nformat binary_little_endian 1.0\nelement vertex 4611686018427387904\n" + kXyz +
                   "end_header\n0123456789ab",
               ErrorCode::InvalidInput,
               "scan.ply: byte offset 145: truncated: the file ends inside vertex 1"}),
    [](const ::testing::TestParamInfo<BadPly>& param_info) {
      return std::string(param_info.param.name);
    });

TEST(PointsPly, WritersRoundTripExactly) {
  std::vector<Vec3> points;
  for (int k = 0; k < 500; ++k) points.emplace_back(k / 7.0, -k * 1e-11, 1e6 + k / 3.0);
  TempDir dir;
  for (const bool binary : {true, false}) {
    const auto file = dir / (binary ? "binary.ply" : "ascii.ply");
    ASSERT_TRUE(write_points_ply(points, file, binary));
    const std::string bytes = test::read_file(file);
    EXPECT_NE(bytes.find(binary ? "format binary_little_endian 1.0" : "format ascii 1.0"),
              std::string::npos);
    auto back = read_points(file);
    ASSERT_TRUE(back) << error_of(back);
    ASSERT_EQ(back->size(), points.size());
    for (std::size_t k = 0; k < points.size(); ++k) {
      EXPECT_EQ(std::memcmp((*back)[k].data(), points[k].data(), 24), 0) << k;
    }
  }
  EXPECT_EQ(dir.entries().size(), 2u);  // no temporaries left
}

TEST(PointsPly, ReadsAMillionBinaryPointsQuickly) {
  std::vector<Vec3> points(1000000);
  for (std::size_t k = 0; k < points.size(); ++k) {
    points[k] = Vec3(0.5 * static_cast<double>(k), 1.0, -2.0);
  }
  TempDir dir;
  const auto file = dir / "million.PLY";
  ASSERT_TRUE(write_points_ply(points, file));
  const auto start = std::chrono::steady_clock::now();
  auto back = read_points(file);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(back) << error_of(back);
  EXPECT_EQ(back->size(), points.size());
  EXPECT_EQ(back->back(), points.back());
  std::printf("read 1,000,000 binary PLY points in %.3f s\n", seconds);
  EXPECT_LT(seconds, 20.0);
}

}  // namespace
}  // namespace hullform::io
