// The typed YAML reading every reader shares: each mistake is an error naming the source, the
// line, the column and the key, never an exception.

#include "hullform/config/yaml.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>

namespace hullform::config {
namespace {

const std::vector<std::string_view> kKeys = {"name", "speed_mm_s", "count", "enabled", "table"};

Document parse_ok(const std::string& text) {
  auto doc = parse_yaml(text, "s.yaml");
  EXPECT_TRUE(doc) << doc.error().message;
  return doc ? *doc : Document{};
}

// The message of the first error reading every key of `text` as its type.
std::string read_all(const std::string& text) {
  auto doc = parse_yaml(text, "s.yaml", ErrorCode::InvalidConfig);
  if (!doc) return doc.error().message;
  const Reader reader(doc->source, ErrorCode::InvalidConfig);
  auto fields = reader.fields(doc->root, kKeys, "the file");
  if (!fields) return fields.error().message;
  if (auto n = fields->get("name")) {
    if (auto r = reader.text(*n, "name"); !r) return r.error().message;
  }
  if (auto n = fields->get("speed_mm_s")) {
    if (auto r = reader.number(*n, "speed_mm_s", 0.0, 100.0); !r) return r.error().message;
  }
  if (auto n = fields->get("count")) {
    if (auto r = reader.integer(*n, "count", 1, 125); !r) return r.error().message;
  }
  if (auto n = fields->get("enabled")) {
    if (auto r = reader.boolean(*n, "enabled"); !r) return r.error().message;
  }
  if (auto n = fields->get("table")) {
    if (auto r = reader.choice(*n, "table", {"holding", "input", "coil", "discrete"}); !r) {
      return r.error().message;
    }
  }
  return "";
}

TEST(ConfigYaml, ReadsEveryTypeOfAWellFormedFile) {
  const Document doc =
      parse_ok("name: gantry\nspeed_mm_s: 12.5\ncount: 3\nenabled: true\ntable: coil\n");
  const Reader reader(doc.source);
  auto fields = reader.fields(doc.root, kKeys, "the file");
  ASSERT_TRUE(fields) << fields.error().message;
  EXPECT_EQ(*reader.text(*fields->get("name"), "name"), "gantry");
  EXPECT_EQ(*reader.number(*fields->get("speed_mm_s"), "speed_mm_s"), 12.5);
  EXPECT_EQ(*reader.integer(*fields->get("count"), "count", 1, 10), 3);
  EXPECT_TRUE(*reader.boolean(*fields->get("enabled"), "enabled"));
  EXPECT_EQ(*reader.choice(*fields->get("table"), "table", {"holding", "coil"}), "coil");
  EXPECT_FALSE(fields->get("missing"));
  EXPECT_EQ(line_col(*fields->key_node("count")), "3:1");
}

struct Mistake {
  const char* text;
  const char* message;  // the whole message
};

TEST(ConfigYaml, EveryMistakeNamesFileLineColumnAndKey) {
  const Mistake mistakes[] = {
      {"name: [a]\n", "s.yaml:1:7: name: expected a string, found a list"},
      {"name: {first: a}\n", "s.yaml:1:7: name: expected a string, found a mapping"},
      {"speed_mm_s: fast\n", "s.yaml:1:13: speed_mm_s: expected a number, found 'fast'"},
      {"speed_mm_s: [1]\n", "s.yaml:1:13: speed_mm_s: expected a number, found a list"},
      {"speed_mm_s: ~\n", "s.yaml:1:13: speed_mm_s: expected a number, found nothing (null)"},
      {"speed_mm_s: .inf\n", "s.yaml:1:13: speed_mm_s: expected a finite number, found '.inf'"},
      {"speed_mm_s: 500\n", "s.yaml:1:13: speed_mm_s: 500 is outside [0, 100]"},
      {"count: 2.5\n", "s.yaml:1:8: count: expected an integer, found '2.5'"},
      {"count: 126\n", "s.yaml:1:8: count: 126 is outside [1, 125]"},
      {"enabled: maybe\n", "s.yaml:1:10: enabled: expected true or false, found 'maybe'"},
      {"table: holdng\n",
       "s.yaml:1:8: table: expected holding, input, coil or discrete, found 'holdng' (did you "
       "mean 'holding'?)"},
      {"nmae: x\n",
       "s.yaml:1:1: unknown key 'nmae' in the file (known: name, speed_mm_s, count, enabled, "
       "table; did you mean 'name'?)"},
      {"colour: red\n",
       "s.yaml:1:1: unknown key 'colour' in the file (known: name, speed_mm_s, count, enabled, "
       "table)"},
      {"name: a\ncount: 1\nname: b\n", "s.yaml:3:1: duplicate key 'name' (first at 1:1)"},
      {"[a, b]: 1\n", "s.yaml:1:1: expected a key name, found a list"},
      {"- 1\n- 2\n", "s.yaml:1:1: the file: expected a mapping of keys, found a list"},
      {"name: a\n---\nname: b\n", "s.yaml:2:1: expected one YAML document, found a second one"},
  };
  for (const Mistake& m : mistakes) {
    SCOPED_TRACE(m.text);
    EXPECT_EQ(read_all(m.text), m.message);
  }
}

TEST(ConfigYaml, SyntaxErrorsAreErrorsWithTheirPlace) {
  auto doc = parse_yaml("name: [a\n", "s.yaml", ErrorCode::InvalidConfig);
  ASSERT_FALSE(doc);
  EXPECT_EQ(doc.error().code, ErrorCode::InvalidConfig);
  EXPECT_EQ(doc.error().message.rfind("s.yaml:2:1: expected valid YAML: ", 0), 0u)
      << doc.error().message;
}

TEST(ConfigYaml, AnEmptyFileIsANullDocument) {
  const Document doc = parse_ok("# only a comment\n");
  EXPECT_TRUE(doc.root.IsNull());
  EXPECT_EQ(read_all(""), "s.yaml: the file: expected a mapping of keys, found nothing (null)");
}

TEST(ConfigYaml, ReadsFilesAndNamesTheMissingOnes) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("hullform_config_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "a.yaml") << "name: a\n---\n";
  auto second = read_yaml(dir / "a.yaml");
  ASSERT_FALSE(second);
  EXPECT_EQ(second.error().message,
            (dir / "a.yaml").string() + ":2:1: expected one YAML document, found a second one");
  std::ofstream(dir / "b.yaml") << "name: b\n";
  auto good = read_yaml(dir / "b.yaml");
  ASSERT_TRUE(good) << good.error().message;
  EXPECT_EQ(good->source, (dir / "b.yaml").string());
  auto missing = read_yaml(dir / "none.yaml");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::NotFound);
  EXPECT_NE(missing.error().message.find("none.yaml"), std::string::npos);
  EXPECT_EQ(read_yaml(dir).error().code, ErrorCode::IoError);
  std::filesystem::remove_all(dir);
}

TEST(ConfigYaml, GarbageNeverThrows) {
  std::mt19937 rng(11);  // fixed seed
  const std::string alphabet = "[]{},:-#&*!|>'\"%@` \n\tabc0123.e+?~";
  std::uniform_int_distribution<std::size_t> pick(0, alphabet.size() - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int round = 0; round < 1000; ++round) {
    std::string text;
    for (int k = 0; k < round % 89; ++k) {
      text.push_back(round % 2 == 0 ? static_cast<char>(byte(rng)) : alphabet[pick(rng)]);
    }
    EXPECT_NO_THROW({
      const std::string message = read_all(text);
      if (!message.empty()) {
        EXPECT_EQ(message.rfind("s.yaml", 0), 0u) << message;
      }
    });
  }
}

}  // namespace
}  // namespace hullform::config
