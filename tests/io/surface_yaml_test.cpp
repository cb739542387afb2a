// Native YAML surface files: exact round trips, unit conversion, and one precise error per
// kind of malformed input.

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "hullform/io/surface_file.hpp"
#include "io_test_support.hpp"

namespace hullform::io {
namespace {

using test::error_of;
using test::listed_names;
using test::same_definition;
using test::sample_surface;
using test::TempDir;

// A small valid file: bilinear 2 x 3 net in the documented layout (surface_file.hpp).
std::string valid_yaml(std::string_view units = "mm") {
  return "kind: bspline-surface      # hullform surface v1\n"
         "units: " +
         std::string(units) +
         "\n"
         "degree: [1, 2]             # [p (u), q (v)]\n"
         "knots_u: [0, 0, 1, 1]\n"
         "knots_v: [0, 0, 0, 1, 1, 1]\n"
         "control_points:            # n_u rows; row i holds the n_v points of u-index i\n"
         "  - [[0, 0, 0], [0, 100, 5], [0, 200, 0]]\n"
         "  - [[300, 0, 0], [300, 100, 5.5], [300, 200, 0]]\n";
}

TEST(SurfaceYaml, ParsesTheDocumentedShape) {
  auto surface = parse_surface_yaml(valid_yaml(), "plate.yaml");
  ASSERT_TRUE(surface) << error_of(surface);
  EXPECT_EQ(surface->degree_u(), 1);
  EXPECT_EQ(surface->degree_v(), 2);
  EXPECT_EQ(surface->count_u(), 2);
  EXPECT_EQ(surface->count_v(), 3);
  EXPECT_FALSE(surface->is_rational());
  EXPECT_EQ(surface->control_point(1, 1), geometry::Vec3(300, 100, 5.5));
}

TEST(SurfaceYaml, RoundTripsExactly) {
  for (const bool rational : {false, true}) {
    const geometry::BSplineSurface original = sample_surface(rational);
    const std::string text = surface_to_yaml(original);
    auto back = parse_surface_yaml(text, "roundtrip.yaml");
    ASSERT_TRUE(back) << error_of(back) << "\n" << text;
    EXPECT_TRUE(same_definition(original, *back)) << text;
  }
}

TEST(SurfaceYaml, RoundTripsArbitraryDoublesExactly) {
  std::mt19937_64 rng(20240611);  // fixed seed
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-300, 300);
  std::vector<geometry::Vec3> points;
  for (int k = 0; k < 9; ++k) {
    geometry::Vec3 p;
    for (int c = 0; c < 3; ++c) p[c] = std::ldexp(mantissa(rng), exponent(rng) / 10);
    points.push_back(p);
  }
  points[4] = geometry::Vec3(-0.0, 5e-324, 1.7976931348623157e308);
  const geometry::BSplineSurface original(2, 2, {0, 0, 0, 1, 1, 1}, {0, 0, 0, 1, 1, 1}, 3, 3,
                                          points);
  auto back = parse_surface_yaml(surface_to_yaml(original), "random.yaml");
  ASSERT_TRUE(back) << error_of(back);
  EXPECT_TRUE(same_definition(original, *back));
}

TEST(SurfaceYaml, WritesAtomicallyAndReadsBack) {
  TempDir dir;
  const auto file = dir / "plate.yaml";
  test::write_file(file, "old contents");
  const geometry::BSplineSurface original = sample_surface(true);
  ASSERT_TRUE(write_surface_yaml(original, file));
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"plate.yaml"});  // no temporary left
  auto loaded = read_surface(file);
  ASSERT_TRUE(loaded) << error_of(loaded);
  EXPECT_TRUE(same_definition(original, loaded->surface));
  EXPECT_EQ(loaded->index, 0);
  EXPECT_EQ(loaded->available, 1);
  EXPECT_EQ(loaded->source_format, "yaml");
  EXPECT_EQ(loaded->source_unit, "mm");
  EXPECT_EQ(loaded->scale_to_mm, 1.0);
  EXPECT_EQ(loaded->description, "surface 0 of 1 (native YAML), file unit mm");
}

TEST(SurfaceYaml, WriteIntoMissingDirectoryIsIoErrorAndLeavesNothing) {
  TempDir dir;
  auto written = write_surface_yaml(sample_surface(), dir / "missing" / "plate.yaml");
  ASSERT_FALSE(written);
  EXPECT_EQ(written.error().code, ErrorCode::IoError);
  EXPECT_NE(written.error().message.find("plate.yaml"), std::string::npos);
  EXPECT_TRUE(dir.entries().empty());
}

TEST(SurfaceYaml, ConvertsDeclaredUnitsToMillimetres) {
  struct Case {
    const char* unit;
    double factor;
  };
  for (const Case c : {Case{"m", 1000.0}, Case{"cm", 10.0}, Case{"in", 25.4}, Case{"ft", 304.8},
                       Case{"mm", 1.0}}) {
    TempDir dir;
    const auto file = dir / "plate.yml";
    test::write_file(file, valid_yaml(c.unit));
    auto loaded = read_surface(file);
    ASSERT_TRUE(loaded) << error_of(loaded);
    EXPECT_EQ(loaded->source_unit, c.unit);
    EXPECT_EQ(loaded->scale_to_mm, c.factor);
    EXPECT_EQ(loaded->surface.control_point(1, 1),
              geometry::Vec3(300 * c.factor, 100 * c.factor, 5.5 * c.factor));
    if (c.factor != 1.0) {
      EXPECT_NE(loaded->description.find("converted to mm"), std::string::npos);
    }
  }
}

TEST(SurfaceYaml, UnknownUnitMessageNamesTheUnitsThatLoad) {
  auto refused = parse_surface_yaml(valid_yaml("furlong"), "bad.yaml");
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::Unsupported);
  EXPECT_EQ(refused.error().message,
            "bad.yaml:2:8: unit 'furlong' is not supported (expected mm, cm, m, in or ft)");
  const std::vector<std::string> names = listed_names(refused.error().message, "(expected ");
  ASSERT_EQ(names.size(), 5u);
  for (const std::string& name : names) {
    auto loaded = parse_surface_yaml(valid_yaml(name), "plate.yaml");
    EXPECT_TRUE(loaded) << name << ": " << error_of(loaded);
  }
  // A unit that is not a scalar names the same list.
  auto not_scalar = parse_surface_yaml(valid_yaml("[mm]"), "bad.yaml");
  ASSERT_FALSE(not_scalar);
  EXPECT_EQ(listed_names(not_scalar.error().message, "expected a length unit ("), names)
      << not_scalar.error().message;
}

TEST(SurfaceYaml, IndexOutOfRangeIsNotFound) {
  TempDir dir;
  const auto file = dir / "plate.yaml";
  test::write_file(file, valid_yaml());
  auto loaded = read_surface(file, 1);
  ASSERT_FALSE(loaded);
  EXPECT_EQ(loaded.error().code, ErrorCode::NotFound);
  EXPECT_NE(loaded.error().message.find("has 1 B-spline surface"), std::string::npos)
      << loaded.error().message;
  auto count = count_surfaces(file);
  ASSERT_TRUE(count);
  EXPECT_EQ(*count, 1);
}

TEST(SurfaceYaml, ExtensionIsCaseInsensitiveAndUnknownOnesAreUnsupported) {
  TempDir dir;
  test::write_file(dir / "PLATE.YAML", valid_yaml());
  EXPECT_TRUE(read_surface(dir / "PLATE.YAML"));
  test::write_file(dir / "plate.json", valid_yaml());
  auto other = read_surface(dir / "plate.json");
  ASSERT_FALSE(other);
  EXPECT_EQ(other.error().code, ErrorCode::Unsupported);
}

TEST(SurfaceYaml, MissingFileIsNotFound) {
  TempDir dir;
  auto loaded = read_surface(dir / "nothing.yaml");
  ASSERT_FALSE(loaded);
  EXPECT_EQ(loaded.error().code, ErrorCode::NotFound);
  EXPECT_NE(loaded.error().message.find("nothing.yaml"), std::string::npos);
}

// One malformed input per kind of mistake: the code, and the exact place in the message.
struct Malformed {
  const char* name;
  std::string text;
  ErrorCode code;
  const char* expected;  // substring of the message, starting with "bad.yaml:LINE:COL"
};

std::string replace(std::string text, std::string_view from, std::string_view to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

class SurfaceYamlMalformed : public ::testing::TestWithParam<Malformed> {};

TEST_P(SurfaceYamlMalformed, GivesTheSpecificErrorAndPlace) {
  const Malformed& c = GetParam();
  auto parsed = parse_surface_yaml(c.text, "bad.yaml");
  ASSERT_FALSE(parsed) << c.name;
  EXPECT_EQ(parsed.error().code, c.code) << parsed.error().message;
  EXPECT_NE(parsed.error().message.find(c.expected), std::string::npos)
      << "message: " << parsed.error().message << "\nexpected to contain: " << c.expected;
}

INSTANTIATE_TEST_SUITE_P(
    SurfaceYaml, SurfaceYamlMalformed,
    ::testing::Values(
        Malformed{"Empty", "", ErrorCode::InvalidInput, "bad.yaml:1:1: expected a mapping"},
        Malformed{"CommentOnly", "# nothing\n", ErrorCode::InvalidInput, "bad.yaml:1:1:"},
        Malformed{"NotAMapping", "- 1\n- 2\n", ErrorCode::InvalidInput,
                  "bad.yaml:1:1: expected a mapping"},
        Malformed{"SyntaxError", replace(valid_yaml(), "[0, 0, 1, 1]", "[0, 0, 1, 1"),
                  ErrorCode::InvalidInput, "bad.yaml:"},
        Malformed{"UnknownKey", valid_yaml() + "weight:\n  - [1, 1, 1]\n", ErrorCode::InvalidInput,
                  "bad.yaml:9:1: unknown key 'weight'"},
        Malformed{"DuplicateKey", valid_yaml() + "units: m\n", ErrorCode::InvalidInput,
                  "bad.yaml:9:1: duplicate key 'units'"},
        Malformed{"MissingKey", replace(valid_yaml(), "degree: [1, 2]", "# no degree"),
                  ErrorCode::InvalidInput, "bad.yaml:1:1: missing key 'degree'"},
        Malformed{"OtherKind", replace(valid_yaml(), "bspline-surface", "bspline-curve"),
                  ErrorCode::Unsupported, "bad.yaml:1:7: kind 'bspline-curve'"},
        Malformed{"UnknownUnit", valid_yaml("furlong"), ErrorCode::Unsupported,
                  "bad.yaml:2:8: unit 'furlong' is not supported"},
        Malformed{"OneDegree", replace(valid_yaml(), "[1, 2]", "[1]"), ErrorCode::InvalidInput,
                  "bad.yaml:3:9: expected degree: [p, q]"},
        Malformed{"DegreeNotInteger", replace(valid_yaml(), "[1, 2]", "[1, 2.5]"),
                  ErrorCode::InvalidInput,
                  "bad.yaml:3:13: expected an integer degree, found '2.5'"},
        Malformed{"DegreeZero", replace(valid_yaml(), "[1, 2]", "[0, 2]"), ErrorCode::InvalidInput,
                  "bad.yaml:3:10: expected a degree from 1 to 25"},
        Malformed{"KnotNotANumber", replace(valid_yaml(), "[0, 0, 1, 1]", "[0, 0, one, 1]"),
                  ErrorCode::InvalidInput,
                  "bad.yaml:4:17: expected a knot value (a number), found 'one'"},
        Malformed{"DecreasingKnots",
                  replace(valid_yaml(), "[0, 0, 0, 1, 1, 1]", "[0, 0, 0, 1, 0.5, 1]"),
                  ErrorCode::InvalidInput, "bad.yaml:5:23: expected non-decreasing knots"},
        Malformed{"WrongKnotCount", replace(valid_yaml(), "[0, 0, 1, 1]", "[0, 0, 0.5, 1, 1]"),
                  ErrorCode::InvalidInput, "bad.yaml:4:10: expected 4 knots in knots_u"},
        Malformed{"RaggedRows", replace(valid_yaml(), ", [300, 200, 0]]", "]"),
                  ErrorCode::InvalidInput, "bad.yaml:8:5: expected 3 points in row 1"},
        Malformed{"TwoCoordinates", replace(valid_yaml(), "[0, 100, 5]", "[0, 100]"),
                  ErrorCode::InvalidInput, "bad.yaml:7:17: expected a point [x, y, z]"},
        Malformed{"CoordinateNotANumber", replace(valid_yaml(), "[0, 100, 5]", "[0, abc, 5]"),
                  ErrorCode::InvalidInput,
                  "bad.yaml:7:21: expected a coordinate (a number), found 'abc'"},
        Malformed{"InfiniteCoordinate", replace(valid_yaml(), "[0, 100, 5]", "[0, .inf, 5]"),
                  ErrorCode::InvalidInput,
                  "bad.yaml:7:21: expected a coordinate (a finite number)"},
        Malformed{"NullCoordinate", replace(valid_yaml(), "[0, 100, 5]", "[0, ~, 5]"),
                  ErrorCode::InvalidInput,
                  "bad.yaml:7:21: expected a coordinate (a number), found nothing (null)"},
        Malformed{"NegativeWeight", valid_yaml() + "weights:\n  - [1, 1, 1]\n  - [1, -2, 1]\n",
                  ErrorCode::InvalidInput, "bad.yaml:11:9: expected a positive weight, found '-2'"},
        Malformed{"WeightsWrongShape", valid_yaml() + "weights:\n  - [1, 1, 1]\n",
                  ErrorCode::InvalidInput, "bad.yaml:10:3: expected weights: 2 rows"},
        Malformed{"TwoDocuments", valid_yaml() + "---\n" + valid_yaml(), ErrorCode::InvalidInput,
                  "bad.yaml:9:1: expected one YAML document"},
        Malformed{"ControlPointsScalar",
                  "kind: bspline-surface\nunits: mm\ndegree: [1, 1]\nknots_u: [0, 0, 1, 1]\n"
                  "knots_v: [0, 0, 1, 1]\ncontrol_points: 7\n",
                  ErrorCode::InvalidInput,
                  "bad.yaml:6:17: expected control_points: a list of rows"}),
    [](const ::testing::TestParamInfo<Malformed>& param_info) {
      return std::string(param_info.param.name);
    });

TEST(SurfaceYaml, GarbageNeverThrows) {
  std::mt19937 rng(7);  // fixed seed
  std::uniform_int_distribution<int> byte(0, 255);
  const std::string alphabet = "[]{},:-#&*!|>'\"%@` \n\tabc0123.e+";
  std::uniform_int_distribution<std::size_t> pick(0, alphabet.size() - 1);
  for (int round = 0; round < 500; ++round) {
    std::string text;
    const int length = round % 97;
    for (int k = 0; k < length; ++k) {
      text.push_back(round % 2 == 0 ? static_cast<char>(byte(rng)) : alphabet[pick(rng)]);
    }
    EXPECT_NO_THROW({
      auto parsed = parse_surface_yaml(text, "garbage.yaml");
      if (!parsed) {
        EXPECT_EQ(parsed.error().message.rfind("garbage.yaml", 0), 0u);
      }
    });
  }
}

}  // namespace
}  // namespace hullform::io
