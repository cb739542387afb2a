// libFuzzer target: the cell-file reader never crashes or throws, whatever the file and the
// --set options; an error names the file or the --set, and a cell it accepts holds only values
// within the documented ranges, its paths resolved. The input is the file, then optionally a
// NUL byte and --set texts, one a line. Its first line is also tried as a plate id: one that
// check_plate_id accepts never leads out of designs_dir.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "hullform/config/cell.hpp"

namespace {

namespace fs = std::filesystem;
using namespace hullform::config;

std::vector<std::string> lines(std::string_view text) {
  std::vector<std::string> out;
  while (!text.empty()) {
    const std::size_t end = text.find('\n');
    out.emplace_back(text.substr(0, end));
    if (end == std::string_view::npos) break;
    text.remove_prefix(end + 1);
  }
  return out;
}

bool valid(const CellConfig& cell) {
  if (cell.devices.empty()) return false;
  for (const DeviceConfig& d : cell.devices) {
    if (!d.map.is_absolute() || d.response_timeout_ms < 10) return false;
    if (d.transport == Transport::tcp && (d.host.empty() || d.port < 1 || d.port > 65535))
      return false;
  }
  if (cell.plc) {
    if (cell.plc->listen_port < 0 || cell.plc->listen_port > 65535) return false;
    if (cell.plc->heartbeat_timeout_ms < 1 || !cell.plc->map.is_absolute()) return false;
    if (cell.plc->listen_host.empty()) return false;
  }
  if (!cell.designs_dir.empty() && !cell.designs_dir.is_absolute()) return false;
  if (!cell.store.dir.is_absolute() || !cell.control.socket.is_absolute()) return false;
  if (cell.control.socket.string().size() > 107 || cell.control.operators_group.empty())
    return false;
  const CycleConfig& c = cell.cycle;
  if (!(c.tolerance_max_mm > 0.0 && c.tolerance_rms_mm > 0.0)) return false;
  if (c.max_iterations < 1) return false;
  return c.process_model.empty() || c.process_model.is_absolute();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const std::size_t nul = input.find('\0');
  const std::string_view text = input.substr(0, nul);
  const std::vector<std::string> sets =
      nul == std::string_view::npos ? std::vector<std::string>() : lines(input.substr(nul + 1));

  // An absolute base folder, where the shipped example's relative maps resolve.
  const fs::path base = fs::path(HULLFORM_CONFIG_DIR) / "examples";
  auto cell = parse_cell_config(text, "fuzz.yaml", base, sets);
  if (!cell) {
    const std::string& m = cell.error().message;
    if (m.rfind("fuzz.yaml", 0) != 0 && m.rfind("--set ", 0) != 0) __builtin_trap();
  } else if (!valid(*cell)) {
    __builtin_trap();
  }

  const std::string_view id = text.substr(0, text.find('\n'));
  if (check_plate_id(id)) {
    const fs::path dir = "/designs";
    const fs::path file = (dir / (std::string(id) + ".yaml")).lexically_normal();
    if (file.parent_path() != dir || id.size() > 32) __builtin_trap();
  }
  return 0;
}
