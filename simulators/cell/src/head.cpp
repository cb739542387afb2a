#include <algorithm>
#include <cmath>

#include "devices.hpp"
#include "hullform/sim_cell/pass_buffer.hpp"

namespace hullform::sim_cell {
namespace {

// Command, result and reason codes of head.yaml.
constexpr int kReset = 1, kBegin = 2, kStore = 3, kVerify = 4, kStart = 5, kStop = 6, kAbort = 7;
constexpr int kBusy = 1, kDone = 2, kFailed = 4;
constexpr int kUnknown = 1, kNotAllowed = 2, kOutOfRange = 3, kAlarmLatched = 5, kNotVerified = 7,
              kCrcMismatch = 8, kNoPermission = 9, kIncomplete = 10, kStoppedByCommand = 11,
              kHeartbeatLost = 12;
constexpr int kAlarmHeartbeat = 1, kAlarmPermission = 6;
constexpr std::uint32_t kNone16 = 65535;

}  // namespace

Head::Head(drivers::RegisterMap map, CellContext& context, const CellOptions& options)
    : Device(std::move(map), context, "head", options) {
  power_on();
}

void Head::power_on() {
  power_on_identity();
  bank_.set_raw("last_stored_pass", kNone16);
  bank_.set_raw("last_done_pass", kNone16);
  bank_.set_raw("interrupted_pass", kNone16);
  bank_.set_number("coil_temperature_c", 25.0);
  bank_.set_bit("heater_permission", options_.heater_permission);
  state_ = idle;
  verified_ = false;
  job_id_ = 0;
  passes_.clear();
  watchdog_ = {};
  heater_on_ = false;
  publish_status(WallClock::now());
}

void Head::publish_status(WallClock::time_point now) {
  const bool alarm_on = bank_.raw("alarm_word") != 0;
  const bool fresh = watchdog_.fresh(now, static_cast<int>(bank_.raw("watchdog_timeout_ms")));
  const bool permission = bank_.bit("heater_permission");
  std::uint32_t status = 0;
  if (verified_) status |= 1u << 0;
  if (heater_on_) status |= 1u << 1;
  if (run_pass_ >= 0) status |= 1u << 2;
  if (permission) status |= 1u << 3;
  if (!estop_until_) status |= 1u << 4;
  if (alarm_on) status |= 1u << 5;
  if (fresh) status |= 1u << 6;
  bank_.set_raw("state", static_cast<std::uint32_t>(state_));
  bank_.set_raw("status_word", status);
  bank_.set_bit("heater_on", heater_on_);
  bank_.set_bit("estop_ok", !estop_until_);
  bank_.set_bit("job_verified", verified_);
  bank_.set_bit("alarm_active", alarm_on);
  bank_.set_number("heater_power_kw",
                   heater_on_ && run_pass_ >= 0 ? passes_[run_pass_].pass.power_kw : 0.0);
  bank_.set_raw("stored_job_id", job_id_);
  bank_.set_raw("stored_pass_count", static_cast<std::uint32_t>(passes_.size()));
  bank_.set_raw("stored_job_crc32", job_crc());
}

std::uint32_t Head::job_crc() const {
  std::uint32_t crc = 0;
  for (const auto& [index, stored] : passes_) crc = drivers::crc32_registers(stored.record, crc);
  return crc;
}

void Head::after_write(const RequestRange& range, WallClock::time_point now) {
  heartbeat_written(range, now);
  if (new_command(range))
    act(static_cast<int>(bank_.raw("command")),
        static_cast<std::uint16_t>(bank_.raw("command_seq")), now);
  publish_status(now);
}

void Head::act(int command, std::uint16_t seq, WallClock::time_point now) {
  const bool running = run_pass_ >= 0;
  const int timeout = static_cast<int>(bank_.raw("watchdog_timeout_ms"));
  switch (command) {
    case kReset: {
      std::uint16_t keep = 0;
      if (!watchdog_.fresh(now, timeout)) keep |= 1u << kAlarmHeartbeat;
      if (estop_until_) keep |= 1u;
      clear_alarms(keep);
      if (bank_.raw("alarm_word") == 0 && state_ == alarm)
        state_ = verified_ ? ready : (job_id_ ? loading : idle);
      return accept(command, seq, kDone);
    }
    case kStop:
      if (running) interrupt("stopped by command", -1, kStoppedByCommand);
      return accept(command, seq, kDone);
    case kAbort:
      if (running) interrupt("aborted", -1, kStoppedByCommand);
      passes_.clear();
      job_id_ = 0;
      verified_ = false;
      if (state_ != alarm) state_ = idle;
      return accept(command, seq, kDone);
    case kBegin: {
      if (running) return refuse(command, seq, kNotAllowed);
      if (bank_.raw("alarm_word") != 0) return refuse(command, seq, kAlarmLatched);
      const std::uint32_t id = bank_.raw("job_id");
      const int count = static_cast<int>(bank_.raw("job_pass_count"));
      if (id == 0 || count < 1 || count > 500) return refuse(command, seq, kOutOfRange);
      job_id_ = id;
      job_pass_count_ = count;
      passes_.clear();
      verified_ = false;
      passes_done_ = 0;
      bank_.set_raw("last_stored_pass", kNone16);
      bank_.set_raw("last_stored_pass_crc32", 0);
      state_ = loading;
      return accept(command, seq, kDone);
    }
    case kStore: {
      if (running || job_id_ == 0) return refuse(command, seq, kNotAllowed);
      const auto& path_entry = bank_.entry("pass_path_mm");
      const int index = static_cast<int>(bank_.raw("pass_index"));
      const int points = static_cast<int>(bank_.raw("pass_point_count"));
      const int side = static_cast<int>(bank_.raw("pass_side"));
      const double power = bank_.number("pass_power_kw");
      if (index >= job_pass_count_ || points < 2 || points > path_entry.count / 3 || side > 1 ||
          !(power >= 0 && power <= 1000))
        return refuse(command, seq, kOutOfRange);
      // The buffer as the map's header describes it, decoded by the map's codec.
      PassRegisters words;
      words.index = static_cast<std::uint16_t>(index);
      words.point_count = static_cast<std::uint16_t>(points);
      words.side = static_cast<std::uint16_t>(side);
      words.power_kw = bank_.words("pass_power_kw");
      const auto path_words = bank_.words("pass_path_mm");
      words.path_mm.assign(path_words.begin(), path_words.begin() + points * 6);
      const auto speed_words = bank_.words("pass_speed_mm_s");
      words.speed_mm_s.assign(speed_words.begin(), speed_words.begin() + (points - 1) * 2);
      auto pass = decode_pass(bank_.map(), words);
      if (!pass) return refuse(command, seq, kOutOfRange);
      for (const Vec3& p : pass->path_cell_mm)
        if (!p.allFinite()) return refuse(command, seq, kOutOfRange);
      for (const double v : pass->speed_mm_s)
        if (!(v > 0 && v < 1000)) return refuse(command, seq, kOutOfRange);
      StoredPass stored;
      stored.record = pass_record(words);
      stored.crc = drivers::crc32_registers(stored.record);
      stored.pass = std::move(*pass);
      bank_.set_raw("last_stored_pass", static_cast<std::uint32_t>(index));
      bank_.set_raw("last_stored_pass_crc32", stored.crc);
      passes_[index] = std::move(stored);
      verified_ = false;
      state_ = loading;
      return accept(command, seq, kDone);
    }
    case kVerify: {
      if (running || job_id_ == 0) return refuse(command, seq, kNotAllowed);
      if (static_cast<int>(passes_.size()) != job_pass_count_) {
        emit("job_refused", {{"job_id", job_id_}, {"reason", reason_text(kIncomplete)}});
        return refuse(command, seq, kIncomplete);
      }
      if (bank_.raw("job_crc32") != job_crc()) {
        emit("job_refused", {{"job_id", job_id_}, {"reason", reason_text(kCrcMismatch)}});
        return refuse(command, seq, kCrcMismatch);
      }
      verified_ = true;
      state_ = ready;
      accept(command, seq, kDone);
      emit("job_uploaded", {{"job_id", job_id_}, {"passes", job_pass_count_}});
      return;
    }
    case kStart: {
      if (running) return refuse(command, seq, kNotAllowed);
      if (estop_until_) return refuse(command, seq, 4);
      if (bank_.raw("alarm_word") != 0) return refuse(command, seq, kAlarmLatched);
      if (!verified_) return refuse(command, seq, kNotVerified);
      if (!bank_.bit("heater_permission")) return refuse(command, seq, kNoPermission);
      if (!watchdog_.fresh(now, timeout)) return refuse(command, seq, kHeartbeatLost);
      const int first = static_cast<int>(bank_.raw("start_pass"));
      const int count = static_cast<int>(bank_.raw("start_pass_count"));
      if (first >= job_pass_count_ || first + count > job_pass_count_)
        return refuse(command, seq, kOutOfRange);
      run_seq_ = seq;
      run_last_ = count == 0 ? job_pass_count_ - 1 : first + count - 1;
      bank_.set_raw("run_job_id", job_id_);
      passes_done_ = passes_done_;
      accept(command, seq, kBusy);
      start_pass(first);
      return;
    }
    default:
      return refuse(command, seq, kUnknown);
  }
}

void Head::start_pass(int index) {
  run_pass_ = index;
  run_distance_mm_ = 0;
  run_length_mm_ = passes_[index].pass.length_mm();
  state_ = heating;
  bank_.set_raw("run_pass_index", static_cast<std::uint32_t>(index));
  bank_.set_number("run_fraction", 0.0);
  emit("pass_started", {{"job_id", job_id_}, {"pass", index}});
  heater_on_ = true;
  emit("heater_on", {{"job_id", job_id_}, {"pass", index}});
}

void Head::interrupt(const char* reason, int alarm_bit, int command_reason) {
  const double fraction =
      run_length_mm_ > 0 ? std::min(1.0, run_distance_mm_ / run_length_mm_) : 0.0;
  heater_on_ = false;
  emit("heater_off", {{"reason", reason}});
  emit("pass_interrupted",
       {{"job_id", job_id_}, {"pass", run_pass_}, {"fraction", fraction}, {"reason", reason}});
  // The run ends here: the plant ends its job even when nothing of this pass was heated.
  heat_requests_.push_back({passes_[run_pass_].pass, fraction, job_id_, true});
  bank_.set_raw("interrupted_pass", static_cast<std::uint32_t>(run_pass_));
  bank_.set_number("interrupted_fraction", fraction);
  run_pass_ = -1;
  state_ = verified_ ? ready : idle;
  if (alarm_bit >= 0) {
    latch_alarm(alarm_bit, reason);
    state_ = alarm;
  }
  end_run(kFailed, command_reason);
}

void Head::end_run(int result, int reason) {
  if (bank_.raw("command_ack_seq") == run_seq_) {
    bank_.set_raw("command_result", static_cast<std::uint32_t>(result));
    bank_.set_raw("command_reason", static_cast<std::uint32_t>(reason));
  }
  job_ended_ = true;
}

void Head::raise_alarm(int code) {
  const std::string text = drivers::label_text(bank_.entry("alarm_first_out"), code);
  if (run_pass_ >= 0) {
    interrupt(("alarm: " + text).c_str(), code - 1, kAlarmLatched);
  } else {
    latch_alarm(code - 1, text);
  }
  if (state_ != estopped) state_ = alarm;
  publish_status(WallClock::now());
}

void Head::estop(double for_s, WallClock::time_point now) {
  emit("estop", {{"for_s", for_s}});
  if (run_pass_ >= 0) {
    interrupt("e-stop", 0, 4);
  } else {
    latch_alarm(0, "e-stop");
  }
  state_ = estopped;
  estop_until_ =
      now + std::chrono::duration_cast<WallClock::duration>(std::chrono::duration<double>(for_s));
  publish_status(now);
}

void Head::power_cycle() {
  if (run_pass_ >= 0) interrupt("power cycle", -1, 0);
  estop_until_.reset();
  power_on();
}

void Head::heater_off_for_shutdown() {
  if (run_pass_ >= 0) interrupt("shutdown", -1, kStoppedByCommand);
}

bool Head::take_job_ended() {
  const bool ended = job_ended_;
  job_ended_ = false;
  return ended;
}

std::vector<HeatRequest> Head::take_heat_requests() {
  std::vector<HeatRequest> out;
  out.swap(heat_requests_);
  return out;
}

void Head::tick(double dt_sim_s, WallClock::time_point now) {
  tick_heartbeat_and_estop(dt_sim_s, now, state_, alarm);
  if (heartbeat_just_lost(now) && run_pass_ >= 0)
    interrupt("host heartbeat lost", kAlarmHeartbeat, kHeartbeatLost);
  if (run_pass_ >= 0 && !bank_.bit("heater_permission"))
    interrupt("heater permission lost", kAlarmPermission, kNoPermission);
  if (run_pass_ >= 0) {
    heater_on_s_ += dt_sim_s;
    // Along the polyline at each segment's speed.
    const auto& pass = passes_[run_pass_].pass;
    double time_left = dt_sim_s;
    double walked = 0;
    for (std::size_t k = 0; k + 1 < pass.path_cell_mm.size() && time_left > 0; ++k) {
      const double seg = (pass.path_cell_mm[k + 1] - pass.path_cell_mm[k]).norm();
      const double seg_start = walked;
      walked += seg;
      if (run_distance_mm_ >= walked) continue;
      const double left_in_segment = walked - std::max(run_distance_mm_, seg_start);
      const double can = pass.speed_mm_s[k] * time_left;
      if (can >= left_in_segment) {
        run_distance_mm_ = walked;
        time_left -= left_in_segment / pass.speed_mm_s[k];
      } else {
        run_distance_mm_ += can;
        time_left = 0;
      }
    }
    const double fraction =
        run_length_mm_ > 0 ? std::min(1.0, run_distance_mm_ / run_length_mm_) : 1.0;
    bank_.set_number("run_fraction", fraction);
    const auto& path = pass.path_cell_mm;
    const double along = run_distance_mm_;
    double acc = 0;
    Vec3 at = path.back();
    for (std::size_t k = 0; k + 1 < path.size(); ++k) {
      const double seg = (path[k + 1] - path[k]).norm();
      if (acc + seg >= along) {
        at = path[k] + (seg > 0 ? (along - acc) / seg : 0.0) * (path[k + 1] - path[k]);
        break;
      }
      acc += seg;
    }
    bank_.set_number("head_x_mm", at.x());
    bank_.set_number("head_y_mm", at.y());
    if (fraction >= 1.0) {
      const int done = run_pass_;
      heater_on_ = false;
      emit("heater_off", {{"reason", "pass done"}});
      heat_requests_.push_back({pass, 1.0, job_id_, done >= run_last_});
      emit("pass_done", {{"job_id", job_id_}, {"pass", done}});
      ++passes_done_;
      ++passes_done_total_;
      bank_.set_raw("last_done_pass", static_cast<std::uint32_t>(done));
      bank_.set_raw("passes_done", static_cast<std::uint32_t>(passes_done_));
      run_pass_ = -1;
      if (done < run_last_) {
        start_pass(done + 1);
      } else {
        state_ = ready;
        end_run(kDone, 0);
      }
    }
  }
  publish_status(now);
}

}  // namespace hullform::sim_cell
