#pragma once
// The two simulated devices. Each owns its registers; the cell calls them under its one mutex
// (after_write when a client wrote, tick on the clock) and runs the plant work they ask for
// (a scan, a heated pass) outside it, so the registers keep answering meanwhile.

#include <chrono>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "events.hpp"
#include "hullform/drivers/register_bank.hpp"
#include "hullform/forming/job.hpp"
#include "hullform/plant/plant.hpp"
#include "hullform/sim_cell/cell.hpp"

namespace hullform::sim_cell {

using drivers::RegisterBank;
using drivers::RequestRange;
using plant::Vec3;

using WallClock = std::chrono::steady_clock;

/// What both devices share: simulated time and the event log.
struct CellContext {
  EventLog* events = nullptr;
  double sim_s = 0.0;
  double time_scale = 1.0;
};

/// The comms watchdog on host_heartbeat, in wall time.
struct Watchdog {
  std::uint16_t last_value = 0;
  WallClock::time_point last_change{};
  bool ever_changed = false;
  bool lost_reported = false;
  [[nodiscard]] bool fresh(WallClock::time_point now, int timeout_ms) const {
    return ever_changed && now - last_change < std::chrono::milliseconds(timeout_ms);
  }
};

/// Faults on a device's link (wall time), set by the fault script.
struct LinkFaults {
  WallClock::time_point frozen_until{};
  WallClock::time_point delayed_until{};
  int delay_ms = 0;
  WallClock::time_point exception_until{};
  int exception_code = 0;
  int corrupt_left = 0;
};

class Device {
 public:
  /// Command names come from the map's labels of `command` (their first word: "reset",
  /// "begin", "scan", ...).
  Device(drivers::RegisterMap map, CellContext& context, const char* name,
         const CellOptions& options);
  virtual ~Device() = default;
  [[nodiscard]] RegisterBank& bank() { return bank_; }
  [[nodiscard]] const char* name() const { return name_; }
  /// Exception 03 for a value the device refuses (watchdog out of range), before libmodbus
  /// stores it.
  [[nodiscard]] std::optional<int> check_values(const RequestRange& range,
                                                std::span<const std::uint8_t> pdu) const;
  virtual void after_write(const RequestRange& range, WallClock::time_point now) = 0;
  virtual void tick(double dt_sim_s, WallClock::time_point now) = 0;
  /// Fault injection: latch alarm `code` (its first-out code), open the e-stop chain for
  /// for_s, power-cycle (registers back to power-on values).
  virtual void raise_alarm(int code) = 0;
  virtual void estop(double for_s, WallClock::time_point now) = 0;
  virtual void power_cycle() = 0;
  LinkFaults link;
  /// The name of a command code, for the event log; "unknown" for a code the map does not list.
  [[nodiscard]] const std::string& command_name(int code) const;
  void emit(const char* event,
            const nlohmann::ordered_json& fields = nlohmann::ordered_json::object()) {
    context_.events->emit(context_.sim_s, name_, event, fields);
  }

 protected:
  /// The command handshake: true when `command_seq` holds a new number to act on (the
  /// write covered it); a resend of the acknowledged number is logged as a duplicate.
  bool new_command(const RequestRange& range);
  void acknowledge(std::uint16_t seq, int result, int reason);
  /// Acknowledges `seq` as refused (result 3) or accepted with `result`, and logs the command.
  void refuse(int command, std::uint16_t seq, int reason);
  void accept(int command, std::uint16_t seq, int result);
  /// Power-on: every register 0, then the identity and the comms watchdog's default.
  void power_on_identity();
  /// What every tick does first: the device's own heartbeat every 100 ms of wall time, the
  /// e-stop chain closing again when its time is up (the alarm stays latched until a reset).
  /// `state` becomes `alarm_state` then.
  void tick_heartbeat_and_estop(double dt_sim_s, WallClock::time_point now, int& state,
                                int alarm_state);
  /// True once when the host heartbeat went stale (logged as heartbeat_lost).
  bool heartbeat_just_lost(WallClock::time_point now);
  [[nodiscard]] std::string reason_text(int reason) const;
  void heartbeat_written(const RequestRange& range, WallClock::time_point now);
  void latch_alarm(int bit, const std::string& text);
  /// Clears the latched alarms (reset): those whose cause is gone.
  void clear_alarms(std::uint16_t keep_mask);

  RegisterBank bank_;
  CellContext& context_;
  const char* name_;
  const CellOptions& options_;
  std::map<int, std::string> command_names_;
  Watchdog watchdog_;
  std::optional<WallClock::time_point> estop_until_;  ///< the e-stop chain is open until then
  std::uint16_t device_heartbeat_ = 0;
  double heartbeat_clock_s_ = 0.0;
};

/// A scan the gantry asked the plant for, and what it gave.
struct ScanRequest {
  double x0_mm = 0, y0_mm = 0, x1_mm = 0, y1_mm = 0;
  double line_spacing_mm = 10, point_spacing_mm = 10;
  std::uint64_t seed = 1;
};
struct ScanPoints {
  std::vector<Vec3> points;
  std::vector<int> profile;
  int profiles = 0;
};

class Gantry final : public Device {
 public:
  Gantry(drivers::RegisterMap map, CellContext& context, const CellOptions& options);
  void power_on();
  void after_write(const RequestRange& range, WallClock::time_point now) override;
  void tick(double dt_sim_s, WallClock::time_point now) override;
  void raise_alarm(int code) override;
  void estop(double for_s, WallClock::time_point now) override;
  void power_cycle() override;
  /// The scan waiting for the plant, taken once.
  std::optional<ScanRequest> take_scan_request();
  void scan_computed(ScanPoints points);

 private:
  enum State : int {
    not_homed = 0,
    idle = 1,
    homing = 2,
    moving = 3,
    scanning = 4,
    stopping = 5,
    alarm = 6,
    estopped = 7
  };
  void act(int command, std::uint16_t seq);
  void finish(int result, int reason);
  void load_page(int page);
  void publish_status();
  void stop_motion(int reason, const char* why);

  [[nodiscard]] bool busy() const {
    return state_ == homing || state_ == moving || state_ == scanning;
  }

  int state_ = not_homed;
  bool homed_ = false;
  double x_mm_ = 0, y_mm_ = 0;
  double target_x_mm_ = 0, target_y_mm_ = 0, speed_mm_s_ = 0;
  std::uint16_t running_seq_ = 0;
  // The scan.
  std::optional<ScanRequest> scan_request_;
  bool scan_waiting_for_plant_ = false;
  double scan_elapsed_s_ = 0, scan_duration_s_ = 0;
  std::optional<ScanPoints> scan_pending_;
  ScanPoints scan_;
  int scans_done_ = 0;
  int scans_started_ = 0;
  std::vector<std::uint16_t> scan_records_;  // 7 registers a point
};

/// A pass the head asked the plant to heat, as far as it got.
struct HeatRequest {
  forming::HeatingPass pass;
  double fraction = 1.0;
  std::uint32_t job_id = 0;
  bool last = true;  ///< the last pass of the run: the plant ends its job after it
};

class Head final : public Device {
 public:
  Head(drivers::RegisterMap map, CellContext& context, const CellOptions& options);
  void power_on();
  void after_write(const RequestRange& range, WallClock::time_point now) override;
  void tick(double dt_sim_s, WallClock::time_point now) override;
  void raise_alarm(int code) override;
  void estop(double for_s, WallClock::time_point now) override;
  void power_cycle() override;
  std::vector<HeatRequest> take_heat_requests();
  /// Heater off now (shutdown): the running pass is interrupted.
  void heater_off_for_shutdown();
  [[nodiscard]] double heater_on_s() const { return heater_on_s_; }
  [[nodiscard]] int passes_done_total() const { return passes_done_total_; }
  /// True once a job run ended (all its passes, or interrupted) since the last call.
  bool take_job_ended();

 private:
  enum State : int {
    idle = 0,
    loading = 1,
    ready = 2,
    heating = 3,
    stopping = 4,
    alarm = 5,
    estopped = 6
  };
  struct StoredPass {
    std::vector<std::uint16_t> record;
    std::uint32_t crc = 0;
    forming::HeatingPass pass;
  };
  void act(int command, std::uint16_t seq, WallClock::time_point now);
  void store_pass(std::uint16_t seq);
  std::uint32_t job_crc() const;
  void start_pass(int index);
  void interrupt(const char* reason, int alarm_bit, int command_reason);
  void end_run(int result, int reason);
  void publish_status(WallClock::time_point now);

  int state_ = idle;
  bool verified_ = false;
  std::uint32_t job_id_ = 0;
  int job_pass_count_ = 0;
  std::map<int, StoredPass> passes_;
  // The run.
  std::uint16_t run_seq_ = 0;
  int run_pass_ = -1;
  int run_last_ = -1;  // the last pass of the run
  double run_distance_mm_ = 0;
  double run_length_mm_ = 0;
  bool heater_on_ = false;
  double heater_on_s_ = 0;
  int passes_done_ = 0;
  int passes_done_total_ = 0;
  bool job_ended_ = false;
  std::vector<HeatRequest> heat_requests_;
};

}  // namespace hullform::sim_cell
