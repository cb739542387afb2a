// hullform registers: a register map as a table (plain text, Markdown for the README, JSON
// for tests and foreign tools).

#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "hullform/drivers/register_map.hpp"

namespace hullform::tools {
namespace {

using drivers::Register;

std::string addresses(const Register& reg, const char* dash) {
  std::string out = std::to_string(reg.address);
  if (reg.size() > 1) out += dash + std::to_string(reg.last_address());
  return out;
}

// Shortest text of a scale: "1", "0.1".
std::string scale_text(double scale) {
  std::ostringstream out;
  out << scale;
  return out.str();
}

std::string markdown_cell(const std::string& text) {
  std::string out;
  for (const char c : text) {
    if (c == '|')
      out += "\\|";
    else if (c == '\n')
      out += ' ';
    else
      out.push_back(c);
  }
  return out;
}

std::string markdown(const drivers::RegisterMap& map) {
  std::string out = "`" + map.device + "`, 32-bit word order " +
                    drivers::to_string(map.word_order) +
                    (map.word_order == drivers::WordOrder::big ? " (ABCD)" : " (CDAB)") + ":\n\n";
  out += "| name | table | address | type | count | scale | unit | access | description |\n";
  out += "|---|---|---|---|---|---|---|---|---|\n";
  for (const Register& reg : map.registers) {
    out += "| `" + reg.name + "` | " + drivers::to_string(reg.table) + " | " + addresses(reg, "–") +
           " | " + drivers::to_string(reg.type) + " | " + std::to_string(reg.count) + " | " +
           scale_text(reg.scale) + " | " + markdown_cell(reg.unit) + " | " +
           drivers::to_string(reg.access) + " | " + markdown_cell(reg.description) + " |\n";
  }
  return out + "\n";  // a blank line ends the table before whatever follows
}

std::string json(const drivers::RegisterMap& map) {
  nlohmann::ordered_json out;
  out["device"] = map.device;
  out["word_order"] = drivers::to_string(map.word_order);
  out["registers"] = nlohmann::ordered_json::array();
  for (const Register& reg : map.registers) {
    out["registers"].push_back({{"name", reg.name},
                                {"table", drivers::to_string(reg.table)},
                                {"address", reg.address},
                                {"size", reg.size()},
                                {"type", drivers::to_string(reg.type)},
                                {"count", reg.count},
                                {"scale", reg.scale},
                                {"unit", reg.unit},
                                {"access", drivers::to_string(reg.access)},
                                {"description", reg.description}});
  }
  return out.dump(2) + "\n";
}

std::string plain(const drivers::RegisterMap& map) {
  const std::vector<std::string> header = {"name",  "table", "address", "type",       "count",
                                           "scale", "unit",  "access",  "description"};
  std::vector<std::vector<std::string>> rows = {header};
  for (const Register& reg : map.registers) {
    rows.push_back({reg.name, drivers::to_string(reg.table), addresses(reg, ".."),
                    drivers::to_string(reg.type), std::to_string(reg.count), scale_text(reg.scale),
                    reg.unit, drivers::to_string(reg.access), reg.description});
  }
  std::vector<std::size_t> width(header.size(), 0);
  for (const auto& row : rows) {
    for (std::size_t c = 0; c + 1 < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
  }
  std::string out =
      map.device + " (" + map.source + "), word order " + drivers::to_string(map.word_order) + "\n";
  for (const auto& row : rows) {
    for (std::size_t c = 0; c < row.size(); ++c) {
      out += row[c];
      if (c + 1 < row.size()) out += std::string(width[c] - row[c].size() + 2, ' ');
    }
    out += "\n";
  }
  return out;
}

}  // namespace

int run_registers(const RegistersOptions& options) {
  auto map = drivers::load_register_map(options.map_file);
  if (!map) {
    std::fprintf(stderr, "hullform registers: error: %s\n", map.error().message.c_str());
    return kExitBadInput;
  }
  const std::string text = options.json       ? json(*map)
                           : options.markdown ? markdown(*map)
                                              : plain(*map);
  std::fwrite(text.data(), 1, text.size(), stdout);
  return kExitOk;
}

}  // namespace hullform::tools
