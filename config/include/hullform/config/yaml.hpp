#pragma once
/// \file
/// Typed YAML reading with FILE:LINE:COL errors, the one copy every YAML reader of hullform
/// uses (surfaces, process models, scenarios, register maps, cell configurations).
///
/// A file from outside never ends the program: parse_yaml() turns yaml-cpp's exceptions into
/// errors, refuses a second document, and a Reader reads values only through checks that name
/// the file, the line, the column and the key:
///
/// \code
/// auto doc = config::read_yaml(path, ErrorCode::InvalidConfig);
/// if (!doc) return tl::unexpected(doc.error());
/// const config::Reader reader(doc->source, ErrorCode::InvalidConfig);
/// auto fields = reader.fields(doc->root, kKnownKeys, "the scenario");
/// if (!fields) return tl::unexpected(fields.error());
/// if (auto name = fields->get("name")) {
///   auto text = reader.text(*name, "name");  // "s.yaml:2:7: name: expected a string, found a
///   list"
/// }
/// \endcode

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hullform/core/result.hpp"

namespace hullform::config {

/// One parsed YAML document and the name its errors carry (usually the file's path).
struct Document {
  YAML::Node root;  ///< Null for an empty file (or one holding only comments)
  std::string source;
};

/// Parses `text` as at most one YAML document. Errors (with `code`): "SOURCE:LINE:COL:
/// expected valid YAML: ..." for a syntax error, "SOURCE:LINE:COL: expected one YAML document,
/// found a second one" (where the second starts). Never throws.
[[nodiscard]] Result<Document> parse_yaml(std::string_view text, std::string_view source,
                                          ErrorCode code = ErrorCode::InvalidInput);

/// The whole of a file. NotFound when it does not exist, IoError when it cannot be read (a
/// directory, permissions); the message names the file.
[[nodiscard]] Result<std::string> read_text_file(const std::filesystem::path& file);

/// Reads and parses a file, its path as the source. NotFound when it does not exist, IoError
/// when it cannot be read, otherwise as parse_yaml.
[[nodiscard]] Result<Document> read_yaml(const std::filesystem::path& file,
                                         ErrorCode code = ErrorCode::InvalidInput);

/// What a node is, for "found ..." in messages: "a list", "a mapping", "nothing (null)",
/// "a scalar" (use quoted_excerpt(node.Scalar()) to show a scalar's text).
[[nodiscard]] const char* node_kind(const YAML::Node& node);

/// What was found at a node: a scalar's quoted text, otherwise node_kind().
[[nodiscard]] std::string found(const YAML::Node& node);

/// "LINE:COL" (1-based) of a node, or "" when it has no place (a node that is absent).
[[nodiscard]] std::string line_col(const YAML::Node& node);

/// The entries of a YAML mapping, read once through Reader::fields(): every key a scalar,
/// none twice, each known.
class Fields {
 public:
  /// The value at `key`, or nullopt when the mapping has no such key.
  [[nodiscard]] std::optional<YAML::Node> get(std::string_view key) const;
  /// The node of the key itself (for errors about the key), or nullopt.
  [[nodiscard]] std::optional<YAML::Node> key_node(std::string_view key) const;
  [[nodiscard]] bool has(std::string_view key) const { return get(key).has_value(); }
  /// The mapping node (for errors about the whole mapping: a missing key).
  [[nodiscard]] const YAML::Node& node() const { return map_; }

 private:
  friend class Reader;
  struct Entry {
    std::string name;
    YAML::Node key;
    YAML::Node value;
  };
  YAML::Node map_;
  std::vector<Entry> entries_;
};

/// Reads values out of a parsed document; every failure is an Error with the reader's code and
/// a message "SOURCE:LINE:COL: ...". Values come in as nodes; the typed reads check the node's
/// kind before converting, so a list where a number belongs is an error, never an exception.
class Reader {
 public:
  explicit Reader(std::string source, ErrorCode code = ErrorCode::InvalidInput)
      : source_(std::move(source)), code_(code) {}

  [[nodiscard]] const std::string& source() const { return source_; }
  [[nodiscard]] ErrorCode code() const { return code_; }

  /// "SOURCE:LINE:COL: " for a node (or "SOURCE: " when it has no place).
  [[nodiscard]] std::string at(const YAML::Node& node) const;

  /// The error "SOURCE:LINE:COL: what" with the reader's code (or `code`).
  [[nodiscard]] tl::unexpected<Error> fail(const YAML::Node& node, std::string_view what) const;
  [[nodiscard]] tl::unexpected<Error> fail(const YAML::Node& node, std::string_view what,
                                           ErrorCode code) const;

  /// The entries of the mapping `map`, `section` naming it in messages ("plant", "the
  /// scenario"). Errors: "SECTION: expected a mapping of keys, found a list", "expected a key
  /// name, found a mapping", "duplicate key 'k' (first at L:C)", "unknown key 'k' in SECTION
  /// (known: a, b, c; did you mean 'b'?)".
  [[nodiscard]] Result<Fields> fields(const YAML::Node& map,
                                      const std::vector<std::string_view>& known,
                                      std::string_view section) const;

  /// A scalar's text: "KEY: expected a string, found a list".
  [[nodiscard]] Result<std::string> text(const YAML::Node& node, std::string_view key) const;
  /// A finite number: "KEY: expected a number, found 'loud'" / "found a list" /
  /// "KEY: expected a finite number, found '.inf'".
  [[nodiscard]] Result<double> number(const YAML::Node& node, std::string_view key) const;
  /// A number within [lo, hi]: also "KEY: 500 is outside [4, 80]".
  [[nodiscard]] Result<double> number(const YAML::Node& node, std::string_view key, double lo,
                                      double hi) const;
  /// A decimal integer within [lo, hi]: "KEY: expected an integer, found '2.5'",
  /// "KEY: 70000 is outside [0, 65535]".
  [[nodiscard]] Result<long long> integer(const YAML::Node& node, std::string_view key,
                                          long long lo, long long hi) const;
  /// true/false (YAML 1.2 spellings true, false, True, FALSE, ...): "KEY: expected true or
  /// false, found 'maybe'".
  [[nodiscard]] Result<bool> boolean(const YAML::Node& node, std::string_view key) const;
  /// A list: "KEY: expected a list, found a mapping".
  [[nodiscard]] Result<YAML::Node> list(const YAML::Node& node, std::string_view key) const;
  /// One of `choices`: "KEY: expected a, b or c, found 'd' (did you mean 'b'?)".
  [[nodiscard]] Result<std::string> choice(const YAML::Node& node, std::string_view key,
                                           const std::vector<std::string_view>& choices) const;

 private:
  std::string source_;
  ErrorCode code_;
};

}  // namespace hullform::config
