#include "plc_interface.hpp"

#include <cmath>

#include "hullform/drivers/register_bank.hpp"
#include "hullform/drivers/register_map.hpp"

namespace hullform::daemon {

namespace {

// The map must hold every register hullformd reads or writes: a map without one is refused at
// start, never found missing mid-cycle.
constexpr const char* kRegisters[] = {"plc_heartbeat",
                                      "unit_mode",
                                      "plate_id",
                                      "command",
                                      "command_seq",
                                      "turn_over_done",
                                      "device_name",
                                      "map_version",
                                      "software_version",
                                      "host_heartbeat",
                                      "command_ack_seq",
                                      "command_result",
                                      "command_reason",
                                      "state",
                                      "phase",
                                      "status_word",
                                      "alarm_word",
                                      "alarm_first_out",
                                      "stop_reason",
                                      "iteration",
                                      "max_iterations",
                                      "last_max_mm",
                                      "last_rms_mm",
                                      "cycle_id",
                                      "job_id",
                                      "pass_index",
                                      "pass_count",
                                      "pass_fraction",
                                      "turn_over_request",
                                      "active_plate_id",
                                      "heater_permission",
                                      "estop_ok",
                                      "plate_present",
                                      "cycle_active",
                                      "heating_active",
                                      "alarm_active"};

double finite_or_zero(double value) { return std::isfinite(value) ? value : 0.0; }

}  // namespace

Result<std::unique_ptr<PlcInterface>> PlcInterface::start(const config::PlcServerConfig& config,
                                                          int software_version) {
  auto map = drivers::load_register_map(config.map);
  if (!map) return tl::unexpected(map.error());
  for (const char* name : kRegisters) {
    if (auto found = map->get(name); !found) return tl::unexpected(found.error());
  }
  drivers::ServerOptions options;
  options.host = config.listen_host;
  options.port = config.listen_port;
  auto server = drivers::ModbusServer::start(std::move(*map), options);
  if (!server) return tl::unexpected(server.error());
  std::unique_ptr<PlcInterface> plc(new PlcInterface(std::move(*server)));
  plc->server_->with_bank([&](drivers::RegisterBank& bank) {
    bank.set_text("device_name", "hullformd");
    bank.set_raw("map_version", 1);
    bank.set_raw("software_version", static_cast<std::uint32_t>(software_version));
    bank.set_raw("state", 2);
    return 0;
  });
  return plc;
}

PlcInputs PlcInterface::read() {
  return server_->with_bank([](drivers::RegisterBank& bank) {
    PlcInputs in;
    in.heartbeat = static_cast<std::uint16_t>(bank.raw("plc_heartbeat"));
    in.unit_mode = static_cast<int>(bank.raw("unit_mode"));
    const auto words = bank.words("plate_id");
    const drivers::Register& plate = bank.entry("plate_id");
    if (auto text = drivers::decode_text(plate, words, plate.address)) {
      // A PLC pads with NUL (as the map says) or, often enough, with spaces.
      in.plate_id = *text;
      while (!in.plate_id.empty() && in.plate_id.back() == ' ') in.plate_id.pop_back();
    }
    in.command = static_cast<std::uint16_t>(bank.raw("command"));
    in.command_seq = static_cast<std::uint16_t>(bank.raw("command_seq"));
    in.turn_over_done = static_cast<std::uint16_t>(bank.raw("turn_over_done"));
    in.heater_permission = bank.bit("heater_permission");
    in.estop_ok = bank.bit("estop_ok");
    in.plate_present = bank.bit("plate_present");
    return in;
  });
}

void PlcInterface::publish(const PlcOutputs& out) {
  server_->with_bank([&out](drivers::RegisterBank& bank) {
    bank.set_raw("host_heartbeat", out.host_heartbeat);
    bank.set_raw("command_ack_seq", out.command_ack_seq);
    bank.set_raw("command_result", static_cast<std::uint32_t>(out.command_result));
    bank.set_raw("command_reason", static_cast<std::uint32_t>(out.command_reason));
    bank.set_raw("state", static_cast<std::uint32_t>(out.state));
    bank.set_raw("phase", static_cast<std::uint32_t>(out.phase));
    bank.set_raw("status_word", out.status_word);
    bank.set_raw("alarm_word", out.alarm_word);
    bank.set_raw("alarm_first_out", static_cast<std::uint32_t>(out.alarm_first_out));
    bank.set_raw("stop_reason", static_cast<std::uint32_t>(out.stop_reason));
    bank.set_raw("iteration", static_cast<std::uint32_t>(out.iteration));
    bank.set_raw("max_iterations", static_cast<std::uint32_t>(out.max_iterations));
    bank.set_number("last_max_mm", finite_or_zero(out.last_max_mm));
    bank.set_number("last_rms_mm", finite_or_zero(out.last_rms_mm));
    bank.set_raw("cycle_id", out.cycle_id);
    bank.set_raw("job_id", out.job_id);
    bank.set_raw("pass_index", static_cast<std::uint32_t>(out.pass_index));
    bank.set_raw("pass_count", static_cast<std::uint32_t>(out.pass_count));
    bank.set_number("pass_fraction", finite_or_zero(out.pass_fraction));
    bank.set_raw("turn_over_request", out.turn_over_request);
    bank.set_text("active_plate_id", out.active_plate_id);
    bank.set_bit("cycle_active", out.cycle_active);
    bank.set_bit("heating_active", out.heating_active);
    bank.set_bit("alarm_active", out.alarm_active);
    return 0;
  });
}

void PlcInterface::on_write(std::function<void()> callback) {
  server_->on_write([callback = std::move(callback)](const drivers::RequestRange&) { callback(); });
}

}  // namespace hullform::daemon
