#pragma once
// hullformd's side of config/registers/plc.yaml: the Modbus server the cell PLC writes its
// heartbeat, interlocks and commands to, and reads the cycle's state from. The registers are
// read and written by name only; every address comes from the map.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "hullform/config/cell.hpp"
#include "hullform/core/result.hpp"
#include "hullform/drivers/modbus_server.hpp"

namespace hullform::daemon {

/// What the PLC has written, as read at one tick.
struct PlcInputs {
  std::uint16_t heartbeat = 0;
  int unit_mode = 0;
  std::string plate_id;
  std::uint16_t command = 0;
  std::uint16_t command_seq = 0;
  std::uint16_t turn_over_done = 0;
  bool heater_permission = false;
  bool estop_ok = false;
  bool plate_present = false;
};

/// What hullformd publishes (plc.yaml's input registers and discrete inputs).
struct PlcOutputs {
  std::uint16_t host_heartbeat = 0;
  std::uint16_t command_ack_seq = 0;
  int command_result = 0;
  int command_reason = 0;
  int state = 2;
  int phase = 0;
  std::uint16_t status_word = 0;
  std::uint16_t alarm_word = 0;
  int alarm_first_out = 0;
  int stop_reason = 0;
  int iteration = 0;
  int max_iterations = 0;
  double last_max_mm = 0;
  double last_rms_mm = 0;
  std::uint32_t cycle_id = 0;
  std::uint32_t job_id = 0;
  int pass_index = 0;
  int pass_count = 0;
  double pass_fraction = 0;
  std::uint16_t turn_over_request = 0;
  std::string active_plate_id;
  bool cycle_active = false;
  bool heating_active = false;
  bool alarm_active = false;
};

class PlcInterface {
 public:
  /// Loads the map and starts serving it. Errors name the map or the endpoint.
  [[nodiscard]] static Result<std::unique_ptr<PlcInterface>> start(
      const config::PlcServerConfig& config, int software_version);

  [[nodiscard]] PlcInputs read();
  void publish(const PlcOutputs& outputs);
  [[nodiscard]] std::string endpoint() const { return server_->endpoint(); }
  [[nodiscard]] drivers::ServerCounters counters() const { return server_->counters(); }
  /// Called on the server's thread after every write of the PLC.
  void on_write(std::function<void()> callback);
  void stop() { server_->stop(); }

 private:
  explicit PlcInterface(std::unique_ptr<drivers::ModbusServer> server)
      : server_(std::move(server)) {}
  std::unique_ptr<drivers::ModbusServer> server_;
};

}  // namespace hullform::daemon
