#pragma once
// hullformd's service: one io_context runs the cycle's PackML machine, the PLC registers, the
// control socket and the devices' results; libmodbus runs on each link's own thread and the
// cycle step (compare, fit, map, plan) on a worker thread, so nothing blocks the io_context.
//
// The cycle: Starting (the design prepared, the gantry homed) -> Execute, iterations of
// scanning -> comparing (cycle::step) -> planning (the job journalled and uploaded) -> heating
// (pass by pass, each checked and journalled before it is commanded, marked done only from the
// head's own progress) -> turning over (the PLC's crane) -> scanning ..., until a stop rule
// ends it (Completing -> Complete), or a command or an alarm does.

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/thread_pool.hpp>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "hullform/config/cell.hpp"
#include "hullform/core/result.hpp"
#include "hullform/cycle/plate.hpp"
#include "hullform/cycle/step.hpp"
#include "hullform/cycle/stop_rules.hpp"
#include "hullform/daemon/control_server.hpp"
#include "hullform/daemon/packml.hpp"
#include "hullform/daemon/reconcile.hpp"
#include "hullform/daemon/store.hpp"
#include "hullform/drivers/device.hpp"
#include "hullform/drivers/head_job.hpp"
#include "hullform/drivers/link.hpp"
#include "plc_interface.hpp"

namespace hullform::daemon {

/// What the PLC reads as software_version: 0.10.
inline constexpr int kSoftwareVersion = 10;

/// Latched alarms: the bits of plc.yaml's alarm_word.
enum class Alarm : int {
  Estop = 0,
  PlcHeartbeatLost = 1,
  GantryLinkLost = 2,
  HeadLinkLost = 3,
  GantryAlarm = 4,
  HeadAlarm = 5,
  PermissionLostDuringPass = 6,
  PlateMissing = 7,
  ScanFailed = 8,
  PlanningFailed = 9,
  TurnOverTimedOut = 10,
  AmbiguousCompare = 11,
};
[[nodiscard]] std::string_view name(Alarm alarm);

/// A file's bytes ("" when it cannot be read).
[[nodiscard]] std::string read_text(const std::filesystem::path& file);

/// Why a cycle ended: plc.yaml's stop_reason codes and the texts of reports and the store.
struct StopCause {
  int code = 0;  ///< 1 within tolerance ... 6 alarm or abort
  std::string text;
};
[[nodiscard]] StopCause stop_cause(cycle::StopReason reason);
[[nodiscard]] StopCause plc_stop();
[[nodiscard]] StopCause alarm_or_abort(std::string_view why);

/// Where a command came from: the PLC or an operator on the control socket.
enum class Source { Plc, Operator };

/// The head's registers hullformd watches: its progress (what settles a pass) and its state.
struct HeadReading {
  HeadProgress progress;
  std::string state;  ///< head.yaml's label of `state`: idle, ready, heating, alarm, e-stop...
  std::uint16_t alarm_word = 0;
  std::uint16_t command_ack_seq = 0;
  int command_result = 0;
  int command_reason = 0;
  std::string reason_text;  ///< the label of command_reason
};

/// A refused command: the text, and plc.yaml's command_reason code.
struct Refusal {
  int reason = 2;
  std::string message;
};

/// What the tick's health checks found: the loop ran and each link's thread answered lately.
struct Health {
  bool ok = true;
  std::string why;  ///< the first check that failed
};

struct ServiceOptions {
  std::string config_file;
  std::chrono::milliseconds tick{100};  ///< PLC registers, interlocks, host heartbeat
  std::chrono::milliseconds head_poll{100};
  std::chrono::milliseconds command_timeout{10000};
  std::chrono::seconds scan_timeout{3600};
  std::chrono::seconds turn_over_timeout{1800};
};

class Service {
 public:
  Service(boost::asio::io_context& io, config::CellConfig cell, ServiceOptions options);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  /// Opens the store, the links, the PLC server and the control socket; comes up Stopped, with
  /// an interrupted cycle (if the store holds one) waiting for an operator's decision.
  [[nodiscard]] Result<void> open();

  /// SIGHUP with the cell file read again: the cycle's tolerances and budget, the scan and the
  /// designs apply now; link, map, PLC and process-model changes wait for Stopped or Idle; the
  /// store and the control socket need a restart. Logs what it did.
  void reload(config::CellConfig next);

  /// Called at the end of every tick, after its checks (the service manager's watchdog and
  /// status line ride on the control loop itself).
  void on_tick(std::function<void(const Health&)> hook) { on_tick_ = std::move(hook); }

  /// Test hook (HULLFORMD_STALL_S): has `device`'s link thread run a job that sleeps.
  void stall_link(const std::string& device, std::chrono::milliseconds how_long);

  /// "STATE phase plate pass k/n links": what `systemctl status` shows.
  [[nodiscard]] std::string status_line() const;

  /// SIGTERM / SIGINT: heater off first, the gantry parked, the store closed; then `done`.
  void shut_down(std::function<void()> done);

 private:
  struct DeviceLink {
    std::string name;
    drivers::RegisterMap map;
    std::string map_text;  ///< the map file as loaded (a reload sees an edited map)
    int unit = 1;
    std::unique_ptr<drivers::Link> link;
    bool live = false;  ///< the last poll was answered
    int failures = 0;   ///< polls failed in a row
    bool poll_in_flight = false;
    std::uint64_t activity = 0;  ///< the link thread's transactions and connects so far
    std::chrono::steady_clock::time_point activity_at{};  ///< when `activity` last moved
  };

  struct CycleRun {
    std::int64_t cycle_id = 0;
    std::string plate_id;
    std::string design;
    double thickness_mm = 0;
    std::shared_ptr<cycle::PreparedPlate> plate;
    cycle::CycleState state;
    std::vector<cycle::ShapeFigures> history;
    std::filesystem::path dir;  ///< store.dir/cycles/CYCLE
    // The job on the head.
    std::optional<cycle::StepResult> step;
    std::uint32_t job_id = 0;
    int pass_count = 0;
    int pass = 0;
    double pass_fraction = 0;
    bool heating = false;       ///< a pass of ours may be running on the head
    bool job_complete = false;  ///< every pass of the job done
    std::optional<drivers::Command> start_command;
    bool pass_seen_running = false;
  };

  // --- commands
  Result<nlohmann::json> control(const std::string& command, const nlohmann::json& args,
                                 const Peer& peer);
  Result<nlohmann::json> on_control(const std::string& command, const nlohmann::json& args,
                                    const Peer& peer);
  std::optional<Refusal> command(Command cmd, Source source, const nlohmann::json& args);
  std::optional<Refusal> check_start(const nlohmann::json& args, Source source);
  std::optional<Refusal> resume();
  void enter(State state);
  void log_link_counters() const;
  void complete_acting();

  // --- the cycle's work, one function a step; `flow` guards against a step whose cycle was
  // interrupted meanwhile.
  void starting(nlohmann::json args, bool resuming);
  void begin_iteration();
  void after_scan(Result<drivers::ScanResult> scan);
  void after_step(Result<cycle::StepResult> step, std::vector<geometry::Vec3> scan);
  void plan_and_upload();
  void next_pass();
  void command_pass();
  void poll_pass();
  void on_pass_progress(Result<HeadReading> reading);
  void after_job();
  void turning_over();
  void wait_turn_over(std::chrono::steady_clock::time_point deadline);
  void write_morning_report(std::int64_t cycle_id, const std::string& stop_reason);
  void finish(StopCause cause);
  void holding();
  void stopping(StopCause cause);
  void aborting(StopCause cause);
  void unholding();
  void resetting();
  void reset_devices(std::function<void()> then);
  void clearing();

  // --- the head: heater off, and settling our pass from its own progress
  void heater_off(bool abort_job, std::function<void()> then);
  void settle_pass(std::function<void()> then);
  /// The store's unsettled passes settled from `reading` (the head's own progress), each logged
  /// (`when` ends the line: " after the restart") and told as a `pass_settled` event; how many.
  Result<std::size_t> settle_from_head(const HeadReading& reading, std::string_view when);

  // --- monitoring
  void tick();
  [[nodiscard]] Health check_health();
  // --- reload
  [[nodiscard]] Result<void> open_device(DeviceLink& device, const config::CellConfig& cell);
  void apply_pending();
  void poll_devices();
  void check_interlocks();
  void latch(Alarm alarm, const std::string& why);
  [[nodiscard]] std::optional<std::string> pass_interlock() const;
  [[nodiscard]] bool plc_fresh() const;
  /// A reading of the head: kept, and the heater's on-time counted from it.
  void note_head(const HeadReading& reading);
  void publish();
  [[nodiscard]] nlohmann::json status() const;
  [[nodiscard]] Result<nlohmann::json> history(const nlohmann::json& args) const;
  [[nodiscard]] Result<nlohmann::json> report(const nlohmann::json& args) const;
  void event(const std::string& kind, nlohmann::json detail);
  void save_cycle_state();
  [[nodiscard]] double now_unix_s() const;

  template <typename T>
  void on_device(DeviceLink& device, std::function<Result<T>(drivers::DeviceIo&)> op,
                 std::function<void(Result<T>)> done);
  template <typename T>
  void on_worker(std::function<Result<T>()> work, std::function<void(Result<T>)> done);
  /// Wraps a continuation of the cycle so that it runs only while the cycle it belongs to has
  /// not been interrupted since.
  template <typename F>
  auto guarded(F f);

  boost::asio::io_context& io_;
  config::CellConfig cell_;
  ServiceOptions options_;
  std::optional<Store> store_;
  DeviceLink gantry_;
  DeviceLink head_;
  std::unique_ptr<PlcInterface> plc_;
  std::unique_ptr<ControlServer> control_;
  boost::asio::thread_pool worker_{1};
  boost::asio::steady_timer tick_timer_;
  boost::asio::steady_timer flow_timer_;

  Machine machine_;
  Phase phase_ = Phase::None;
  std::uint64_t flow_ = 0;
  std::optional<CycleRun> run_;
  std::optional<std::int64_t> interrupted_cycle_;
  std::optional<StopCause> last_stop_;
  std::optional<cycle::ShapeFigures> last_figures_;
  bool last_within_ = false;
  int last_iteration_ = 0;
  std::uint32_t last_job_id_ = 0;
  bool hold_requested_ = false;
  std::optional<StopCause> stop_requested_;
  std::optional<forming::ProcessConstants> base_model_;

  // Alarms.
  std::uint16_t alarm_word_ = 0;
  int alarm_first_out_ = 0;
  std::vector<std::string> alarm_texts_;

  // The PLC.
  PlcInputs plc_in_;
  std::uint16_t host_heartbeat_ = 0;
  std::uint16_t plc_heartbeat_seen_ = 0;
  bool plc_ever_seen_ = false;
  int plc_beats_seen_ = 0;
  std::chrono::steady_clock::time_point plc_heartbeat_at_{};
  std::uint16_t command_ack_seq_ = 0;
  int command_result_ = 0;
  int command_reason_ = 0;
  std::uint16_t turn_over_request_ = 0;
  std::optional<HeadReading> head_reading_;
  // Seconds the head's heater_on was seen set since hullformd started (status heater_on_s).
  double heater_on_s_ = 0;
  bool heater_seen_on_ = false;
  std::chrono::steady_clock::time_point head_read_at_{};
  bool reconciled_ = false;
  nlohmann::json pending_start_;
  bool head_estop_ = false;
  bool gantry_estop_ = false;
  bool shutting_down_ = false;

  // Reload and the service manager.
  std::optional<config::CellConfig> pending_cell_;  ///< waits for Stopped or Idle
  std::function<void(const Health&)> on_tick_;
};

}  // namespace hullform::daemon
