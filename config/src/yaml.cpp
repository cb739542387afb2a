#include "hullform/config/yaml.hpp"

#include <yaml-cpp/eventhandler.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>

#include "hullform/config/text.hpp"

namespace hullform::config {
namespace {

// Counts documents, remembering where the second one starts; every other event is ignored.
class DocumentCounter : public YAML::EventHandler {
 public:
  void OnDocumentStart(const YAML::Mark& mark) override {
    if (++documents_ == 2) second_ = mark;
  }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}

  [[nodiscard]] int documents() const { return documents_; }
  [[nodiscard]] const YAML::Mark& second() const { return second_; }

 private:
  int documents_ = 0;
  YAML::Mark second_;
};

// Where the second document of `text` starts, or nullopt when there is at most one. Only two
// documents are parsed, whatever follows. (yaml-cpp 0.7's LoadAll loops forever, allocating, on
// some malformed streams such as a lone ",", so it is never used.)
std::optional<YAML::Mark> second_document(const std::string& text) {
  std::istringstream stream(text);
  YAML::Parser parser(stream);
  DocumentCounter counter;
  for (int k = 0; k < 2 && parser.HandleNextDocument(counter); ++k) {
  }
  if (counter.documents() < 2) return std::nullopt;
  return counter.second();
}

std::string mark_text(const YAML::Mark& mark) {
  return std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
}

std::string format_number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

}  // namespace

Result<Document> parse_yaml(std::string_view text, std::string_view source, ErrorCode code) {
  const std::string owned(text);
  try {
    Document doc{YAML::Load(owned), std::string(source)};
    if (const auto second = second_document(owned)) {
      return make_error(code, doc.source + ":" + mark_text(*second) +
                                  ": expected one YAML document, found a second one");
    }
    return doc;
  } catch (const YAML::Exception& e) {
    std::string where = std::string(source) + ":";
    if (!e.mark.is_null()) where += mark_text(e.mark) + ":";
    return make_error(code, where + " expected valid YAML: " + e.msg);
  } catch (const std::exception& e) {  // allocation failure on a hostile input
    return make_error(code, std::string(source) + ": cannot read the YAML: " + e.what());
  }
}

Result<std::string> read_text_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    const int err = errno;
    const ErrorCode open_code =
        (err == ENOENT || err == ENOTDIR) ? ErrorCode::NotFound : ErrorCode::IoError;
    return make_error(open_code, file.string() + ": cannot open: " + std::strerror(err));
  }
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec)) {
    return make_error(ErrorCode::IoError, file.string() + ": cannot read: is a directory");
  }
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return make_error(ErrorCode::IoError, file.string() + ": cannot read");
  return text;
}

Result<Document> read_yaml(const std::filesystem::path& file, ErrorCode code) {
  auto text = read_text_file(file);
  if (!text) return tl::unexpected(text.error());
  return parse_yaml(*text, file.string(), code);
}

const char* node_kind(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
      return "nothing (null)";
    case YAML::NodeType::Scalar:
      return "a scalar";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a mapping";
    case YAML::NodeType::Undefined:
      return "nothing";
  }
  return "something else";
}

std::string found(const YAML::Node& node) {
  return node.IsScalar() ? quoted_excerpt(node.Scalar()) : std::string(node_kind(node));
}

std::string line_col(const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  return mark.is_null() ? std::string() : mark_text(mark);
}

// === Fields

std::optional<YAML::Node> Fields::get(std::string_view key) const {
  for (const Entry& entry : entries_) {
    if (entry.name == key) return entry.value;
  }
  return std::nullopt;
}

std::optional<YAML::Node> Fields::key_node(std::string_view key) const {
  for (const Entry& entry : entries_) {
    if (entry.name == key) return entry.key;
  }
  return std::nullopt;
}

// === Reader

std::string Reader::at(const YAML::Node& node) const {
  const std::string place = line_col(node);
  return place.empty() ? source_ + ": " : source_ + ":" + place + ": ";
}

tl::unexpected<Error> Reader::fail(const YAML::Node& node, std::string_view what) const {
  return fail(node, what, code_);
}

tl::unexpected<Error> Reader::fail(const YAML::Node& node, std::string_view what,
                                   ErrorCode code) const {
  return make_error(code, at(node) + std::string(what));
}

Result<Fields> Reader::fields(const YAML::Node& map, const std::vector<std::string_view>& known,
                              std::string_view section) const {
  if (!map.IsMap()) {
    return fail(map, std::string(section) + ": expected a mapping of keys, found " + found(map));
  }
  Fields out;
  out.map_ = map;
  for (auto it = map.begin(); it != map.end(); ++it) {
    const YAML::Node key = it->first;  // a copy: it-> yields a temporary pair
    if (!key.IsScalar()) return fail(key, "expected a key name, found " + found(key));
    const std::string name = key.Scalar();
    if (const auto first = out.key_node(name)) {
      return fail(key, "duplicate key '" + name + "' (first at " + line_col(*first) + ")");
    }
    bool is_known = false;
    for (const std::string_view k : known) is_known = is_known || k == name;
    if (!is_known) {
      std::string list;
      for (const std::string_view k : known) {
        if (!list.empty()) list += ", ";
        list += k;
      }
      std::string message = "unknown key " + quoted_excerpt(name) + " in " + std::string(section) +
                            " (known: " + list;
      if (const auto guess = closest_word(name, known))
        message += "; did you mean '" + *guess + "'?";
      return fail(key, message + ")");
    }
    out.entries_.push_back({name, key, it->second});
  }
  return out;
}

Result<std::string> Reader::text(const YAML::Node& node, std::string_view key) const {
  if (!node.IsScalar()) {
    return fail(node, std::string(key) + ": expected a string, found " + found(node));
  }
  return node.Scalar();
}

Result<double> Reader::number(const YAML::Node& node, std::string_view key) const {
  if (!node.IsScalar()) {
    return fail(node, std::string(key) + ": expected a number, found " + found(node));
  }
  const std::optional<double> value = parse_yaml_number(node.Scalar());
  if (!value) return fail(node, std::string(key) + ": expected a number, found " + found(node));
  if (!std::isfinite(*value)) {
    return fail(node, std::string(key) + ": expected a finite number, found " + found(node));
  }
  return *value;
}

Result<double> Reader::number(const YAML::Node& node, std::string_view key, double lo,
                              double hi) const {
  auto value = number(node, key);
  if (!value) return value;
  if (*value < lo || *value > hi) {
    return fail(node, std::string(key) + ": " + format_number(*value) + " is outside [" +
                          format_number(lo) + ", " + format_number(hi) + "]");
  }
  return value;
}

Result<long long> Reader::integer(const YAML::Node& node, std::string_view key, long long lo,
                                  long long hi) const {
  const std::optional<long long> value =
      node.IsScalar() ? parse_integer(node.Scalar()) : std::nullopt;
  if (!value) return fail(node, std::string(key) + ": expected an integer, found " + found(node));
  if (*value < lo || *value > hi) {
    return fail(node, std::string(key) + ": " + std::to_string(*value) + " is outside [" +
                          std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
  return *value;
}

Result<bool> Reader::boolean(const YAML::Node& node, std::string_view key) const {
  if (node.IsScalar()) {
    const std::string& s = node.Scalar();
    if (s == "true" || s == "True" || s == "TRUE") return true;
    if (s == "false" || s == "False" || s == "FALSE") return false;
  }
  return fail(node, std::string(key) + ": expected true or false, found " + found(node));
}

Result<YAML::Node> Reader::list(const YAML::Node& node, std::string_view key) const {
  if (!node.IsSequence()) {
    return fail(node, std::string(key) + ": expected a list, found " + found(node));
  }
  return node;
}

Result<std::string> Reader::choice(const YAML::Node& node, std::string_view key,
                                   const std::vector<std::string_view>& choices) const {
  std::string names;
  for (std::size_t i = 0; i < choices.size(); ++i) {
    names += i == 0 ? "" : (i + 1 == choices.size() ? " or " : ", ");
    names += choices[i];
  }
  if (node.IsScalar()) {
    for (const std::string_view c : choices) {
      if (c == node.Scalar()) return node.Scalar();
    }
  }
  std::string message = std::string(key) + ": expected " + names + ", found " + found(node);
  if (node.IsScalar()) {
    if (const auto guess = closest_word(node.Scalar(), choices)) {
      message += " (did you mean '" + *guess + "'?)";
    }
  }
  return fail(node, message);
}

}  // namespace hullform::config
