#pragma once
/// \file
/// Text made safe inside HTML and XML (SVG) content and attribute values: the one spelling the
/// compare report, the morning report and the status page share, so that a plate id, a file
/// name or an alarm's text cannot break (or script) any of them.

#include <string>
#include <string_view>

namespace hullform {

/// `text` with & < > " ' replaced by their entities; every other byte (UTF-8 included) as is.
[[nodiscard]] inline std::string html_escaped(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace hullform
