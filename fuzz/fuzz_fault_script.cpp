// libFuzzer target: the fault-script reader of `hullform-sim serve --faults` never crashes or
// throws; an error names the file, and a script it accepts holds only faults the cell can fire:
// a known device (link actions on the gantry or the head), `at` either a simulated time or an
// event, parameters within their documented ranges.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "hullform/sim_cell/faults.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using hullform::sim_cell::FaultAction;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto faults = hullform::sim_cell::parse_faults(text, "fuzz.yaml");
  if (!faults) {
    if (faults.error().message.rfind("fuzz.yaml", 0) != 0) __builtin_trap();  // names the file
    return 0;
  }
  for (const auto& f : *faults) {
    if (f.at_sim_s.has_value() == !f.at_event.empty()) __builtin_trap();
    if (f.at_sim_s && !(*f.at_sim_s >= 0 && *f.at_sim_s <= 1e9)) __builtin_trap();
    if (f.occurrence < 1 || f.line < 1) __builtin_trap();
    const bool on_link = f.action != FaultAction::move_plate;
    if (on_link && f.device != "gantry" && f.device != "head") __builtin_trap();
    if (!on_link && f.device != "gantry" && f.device != "head" && f.device != "plc" &&
        f.device != "crane" && f.device != "sim") {
      __builtin_trap();
    }
    if (!(f.for_s >= 0 && f.for_s <= 3600) || !(f.ms >= 0 && f.ms <= 60000)) __builtin_trap();
    if (f.action == FaultAction::exception && (f.code < 1 || f.code > 11)) __builtin_trap();
    if (f.action == FaultAction::alarm && (f.code < 1 || f.code > 16)) __builtin_trap();
    if (f.count < 1) __builtin_trap();
    if (!std::isfinite(f.dx_mm) || !std::isfinite(f.dy_mm) || !std::isfinite(f.yaw_deg))
      __builtin_trap();
  }
  return 0;
}
