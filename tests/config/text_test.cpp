#include "hullform/config/text.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace hullform::config {
namespace {

TEST(ConfigText, QuotedExcerptEscapesAndShortens) {
  EXPECT_EQ(quoted_excerpt("plate"), "'plate'");
  EXPECT_EQ(quoted_excerpt(std::string_view("a\0b'", 4)), "'a\\x00b\\x27'");
  EXPECT_EQ(quoted_excerpt(std::string(50, 'x')), "'" + std::string(40, 'x') + "...'");
}

TEST(ConfigText, YamlNumbersIncludeTheYamlSpellingsOfInfinity) {
  EXPECT_EQ(parse_yaml_number("2.5"), 2.5);
  EXPECT_EQ(parse_yaml_number("+1e3"), 1000.0);
  EXPECT_EQ(parse_yaml_number("-.inf"), -INFINITY);
  EXPECT_TRUE(std::isnan(*parse_yaml_number(".NaN")));
  EXPECT_FALSE(parse_yaml_number("loud"));
  EXPECT_FALSE(parse_yaml_number("1.5mm"));
  EXPECT_FALSE(parse_yaml_number("+-1"));
  EXPECT_FALSE(parse_yaml_number(""));
}

TEST(ConfigText, IntegersAreWholeDecimalText) {
  EXPECT_EQ(parse_integer("65535"), 65535);
  EXPECT_EQ(parse_integer("-7"), -7);
  EXPECT_EQ(parse_integer("+7"), 7);
  EXPECT_FALSE(parse_integer("2.0"));
  EXPECT_FALSE(parse_integer("1e3"));
  EXPECT_FALSE(parse_integer("0x10"));
  EXPECT_FALSE(parse_integer("99999999999999999999"));
  EXPECT_FALSE(parse_integer(""));
}

TEST(ConfigText, ClosestWordSuggestsOnlyLikelyMisspellings) {
  const std::vector<std::string_view> keys = {"angle_gain", "shrink_gain", "scatter"};
  EXPECT_EQ(closest_word("angle_gian", keys), "angle_gain");
  EXPECT_EQ(closest_word("scater", keys), "scatter");
  EXPECT_FALSE(closest_word("colour", keys));
  EXPECT_EQ(edit_distance("kitten", "sitting"), 3u);
}

}  // namespace
}  // namespace hullform::config
