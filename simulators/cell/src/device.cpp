#include <cmath>

#include "devices.hpp"

namespace hullform::sim_cell {
namespace {
constexpr int kRefused = 3;  // command_result, both maps
}  // namespace

Device::Device(drivers::RegisterMap map, CellContext& context, const char* name,
               const CellOptions& options)
    : bank_(std::move(map)), context_(context), name_(name), options_(options) {
  for (const auto& label : drivers::labels(bank_.entry("command"))) {
    const auto end = label.text.find_first_of(" (,;");
    command_names_[label.value] = label.text.substr(0, end);
  }
}

const std::string& Device::command_name(int code) const {
  static const std::string unknown = "unknown";
  const auto found = command_names_.find(code);
  return found == command_names_.end() ? unknown : found->second;
}

void Device::power_on_identity() {
  bank_.clear();
  bank_.set_text("device_name", bank_.map().device);
  bank_.set_raw("map_version", 1);
  bank_.set_raw("firmware_version", 100);
  bank_.set_raw("watchdog_timeout_ms", static_cast<std::uint32_t>(options_.watchdog_timeout_ms));
}

void Device::refuse(int command, std::uint16_t seq, int reason) {
  acknowledge(seq, kRefused, reason);
  emit("command", {{"name", command_name(command)},
                   {"seq", seq},
                   {"outcome", "refused"},
                   {"reason", reason_text(reason)}});
}

void Device::accept(int command, std::uint16_t seq, int result) {
  acknowledge(seq, result, 0);
  emit("command",
       {{"name", command_name(command)}, {"seq", seq}, {"outcome", "accepted"}, {"reason", ""}});
}

void Device::tick_heartbeat_and_estop(double dt_sim_s, WallClock::time_point now, int& state,
                                      int alarm_state) {
  heartbeat_clock_s_ += dt_sim_s / context_.time_scale;
  if (heartbeat_clock_s_ >= 0.1) {
    heartbeat_clock_s_ = 0;
    bank_.set_raw("device_heartbeat", ++device_heartbeat_);
  }
  if (estop_until_ && now >= *estop_until_) {
    estop_until_.reset();
    state = alarm_state;  // the chain is closed again; the alarm stays latched until a reset
  }
}

bool Device::heartbeat_just_lost(WallClock::time_point now) {
  const int timeout = static_cast<int>(bank_.raw("watchdog_timeout_ms"));
  if (!watchdog_.ever_changed || watchdog_.fresh(now, timeout) || watchdog_.lost_reported)
    return false;
  watchdog_.lost_reported = true;
  emit("heartbeat_lost", {{"timeout_ms", timeout}});
  return true;
}

std::optional<int> Device::check_values(const RequestRange& range,
                                        std::span<const std::uint8_t> pdu) const {
  if (range.table != drivers::Table::holding || !range.write) return std::nullopt;
  const auto& wd = bank_.entry("watchdog_timeout_ms");
  if (range.address > wd.address || range.address + range.count <= wd.address) return std::nullopt;
  // FC06: value at 3; FC16: values from 6; FC23: from 10.
  std::size_t at = 0;
  if (range.function == 0x06) {
    at = 3;
  } else if (range.function == 0x10) {
    at = 6 + 2 * static_cast<std::size_t>(wd.address - range.address);
  } else if (range.function == 0x17) {
    at = 10 + 2 * static_cast<std::size_t>(wd.address - range.address);
  }
  if (at + 1 >= pdu.size()) return std::nullopt;  // short frame: libmodbus refuses it
  const int value = (pdu[at] << 8) | pdu[at + 1];
  if (value < 100 || value > 10000) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
  return std::nullopt;
}

bool Device::new_command(const RequestRange& range) {
  if (!bank_.touches("command_seq", range.address, range.count)) return false;
  const auto seq = static_cast<std::uint16_t>(bank_.raw("command_seq"));
  if (seq == 0) return false;
  if (seq == bank_.raw("command_ack_seq")) {
    emit("command", {{"name", command_name(static_cast<int>(bank_.raw("command")))},
                     {"seq", seq},
                     {"outcome", "duplicate"},
                     {"reason", ""}});
    return false;
  }
  return true;
}

void Device::acknowledge(std::uint16_t seq, int result, int reason) {
  bank_.set_raw("command_ack_seq", seq);
  bank_.set_raw("command_result", static_cast<std::uint32_t>(result));
  bank_.set_raw("command_reason", static_cast<std::uint32_t>(reason));
}

std::string Device::reason_text(int reason) const {
  return drivers::label_text(bank_.entry("command_reason"), reason);
}

void Device::heartbeat_written(const RequestRange& range, WallClock::time_point now) {
  if (!bank_.touches("host_heartbeat", range.address, range.count)) return;
  const auto value = static_cast<std::uint16_t>(bank_.raw("host_heartbeat"));
  // The first write arms the watchdog; later ones count only when the value changes.
  if (value != watchdog_.last_value || !watchdog_.ever_changed) {
    watchdog_.last_change = now;
    watchdog_.ever_changed = true;
    watchdog_.lost_reported = false;
    watchdog_.last_value = value;
  }
}

void Device::latch_alarm(int bit, const std::string& text) {
  const auto word = static_cast<std::uint16_t>(bank_.raw("alarm_word"));
  if (word & (1u << bit)) return;
  if (word == 0) bank_.set_raw("alarm_first_out", static_cast<std::uint32_t>(bit + 1));
  bank_.set_raw("alarm_word", word | (1u << bit));
  bank_.set_bit("alarm_active", true);
  emit("alarm", {{"code", bit + 1}, {"text", text}});
}

void Device::clear_alarms(std::uint16_t keep_mask) {
  const auto word = static_cast<std::uint16_t>(bank_.raw("alarm_word") & keep_mask);
  bank_.set_raw("alarm_word", word);
  if (word == 0) bank_.set_raw("alarm_first_out", 0);
  bank_.set_bit("alarm_active", word != 0);
}

}  // namespace hullform::sim_cell
