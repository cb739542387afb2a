#pragma once
/// \file
/// Pieces of error messages and number parsing shared by every reader of text from outside
/// (YAML files, point files, register maps).

#include <optional>
#include <string>
#include <string_view>

namespace hullform::config {

/// A token for an error message: quoted, at most ~40 characters, control and non-ASCII bytes
/// as \xNN, so a binary file never puts raw bytes on the user's terminal.
[[nodiscard]] std::string quoted_excerpt(std::string_view token);

/// Parses the whole of `text` as a finite or non-finite double (std::from_chars, general
/// format, an optional leading '+'). False when `text` is not entirely a number.
[[nodiscard]] bool parse_double(std::string_view text, double& value);

/// A YAML scalar as a number: decimal text (parse_double) or YAML 1.2's spellings of infinity
/// and not-a-number (.inf, -.Inf, .NAN, ...). nullopt when it is not a number at all; the
/// caller decides whether a non-finite value is acceptable.
[[nodiscard]] std::optional<double> parse_yaml_number(std::string_view text);

/// The whole of `text` as a decimal integer (optional sign), nullopt otherwise. "2.0" and
/// "1e3" are not integers here: a count written as a fraction is a mistake worth naming.
[[nodiscard]] std::optional<long long> parse_integer(std::string_view text);

/// The closest of `candidates` to `word` by edit distance when it is close enough to be a
/// likely misspelling (at most a third of the word's length), nullopt otherwise.
template <typename Range>
[[nodiscard]] std::optional<std::string> closest_word(std::string_view word,
                                                      const Range& candidates);

/// Edit distance between two short words (insertions, deletions, substitutions and swaps of
/// neighbouring letters).
[[nodiscard]] std::size_t edit_distance(std::string_view a, std::string_view b);

template <typename Range>
std::optional<std::string> closest_word(std::string_view word, const Range& candidates) {
  std::optional<std::string> best;
  std::size_t best_distance = word.size() / 3 + 1;
  for (const auto& candidate : candidates) {
    const std::size_t d = edit_distance(word, candidate);
    if (d < best_distance) {
      best_distance = d;
      best = std::string(candidate);
    }
  }
  return best;
}

}  // namespace hullform::config
