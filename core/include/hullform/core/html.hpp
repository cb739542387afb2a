#pragma once
/// \file
/// Text made safe inside HTML and XML (SVG) content and attribute values: the one spelling the
/// compare report, the morning report and the status page share, so that a plate id, a file
/// name or an alarm's text cannot break (or script) any of them.

#include <string>
#include <string_view>

namespace hullform {

/// `text` with & < > " ' replaced by their entities and the control characters XML does not
/// allow (below 0x20 but tab and newline) by '?', so an SVG stays well-formed; every other byte
/// (UTF-8 included) as is.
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
        out += static_cast<unsigned char>(c) < 0x20 && c != '\n' && c != '\t' ? '?' : c;
    }
  }
  return out;
}

}  // namespace hullform
