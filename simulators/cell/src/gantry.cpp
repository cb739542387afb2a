#include <algorithm>
#include <bit>
#include <cmath>

#include "devices.hpp"

namespace hullform::sim_cell {
namespace {

// Command and result codes of gantry.yaml.
constexpr int kReset = 1, kHome = 2, kMove = 3, kScan = 4, kStop = 5, kPark = 6;
constexpr int kBusy = 1, kDone = 2, kFailed = 4;
constexpr int kUnknown = 1, kNotAllowed = 2, kOutOfRange = 3, kAlarmLatched = 5, kNotHomed = 6,
              kStoppedByCommand = 11, kHeartbeatLost = 12;
constexpr int kAlarmHeartbeat = 1;
// The bed's travel (cell frame) and the park position clear of it.
constexpr double kTravelMinMm = -1000, kTravelMaxMm = 7000;
constexpr double kTravelYMinMm = -3000, kTravelYMaxMm = 3000;
constexpr double kParkXMm = -900, kParkYMm = 0;

void float_words(drivers::WordOrder order, float value, std::uint16_t* out) {
  const auto bits = std::bit_cast<std::uint32_t>(value);
  const auto high = static_cast<std::uint16_t>(bits >> 16);
  const auto low = static_cast<std::uint16_t>(bits & 0xFFFF);
  out[0] = order == drivers::WordOrder::big ? high : low;
  out[1] = order == drivers::WordOrder::big ? low : high;
}

bool in_travel(double x, double y) {
  return x >= kTravelMinMm && x <= kTravelMaxMm && y >= kTravelYMinMm && y <= kTravelYMaxMm;
}

}  // namespace

Gantry::Gantry(drivers::RegisterMap map, CellContext& context, const CellOptions& options)
    : Device(std::move(map), context, "gantry", options) {
  power_on();
}

void Gantry::power_on() {
  power_on_identity();
  bank_.set_raw("scan_points_per_page",
                static_cast<std::uint32_t>(bank_.entry("scan_page_profile").count));
  state_ = not_homed;
  homed_ = false;
  scan_ = {};
  scan_records_.clear();
  scans_done_ = 0;
  watchdog_ = {};
  publish_status();
}

void Gantry::publish_status() {
  bank_.set_raw("state", static_cast<std::uint32_t>(state_));
  const bool ready = scans_done_ > 0 && state_ != scanning;
  const bool alarm_on = bank_.raw("alarm_word") != 0;
  const bool fresh =
      watchdog_.fresh(WallClock::now(), static_cast<int>(bank_.raw("watchdog_timeout_ms")));
  std::uint32_t status = 0;
  if (homed_) status |= 1u << 0;
  if (busy()) status |= 1u << 1;
  if (ready) status |= 1u << 2;
  if (!estop_until_) status |= 1u << 3;  // e-stop chain closed
  if (alarm_on) status |= 1u << 4;
  if (fresh) status |= 1u << 5;
  bank_.set_raw("status_word", status);
  bank_.set_bit("estop_ok", !estop_until_);
  bank_.set_bit("homed", homed_);
  bank_.set_bit("busy", busy());
  bank_.set_bit("scan_ready", ready);
  bank_.set_bit("alarm_active", alarm_on);
  bank_.set_number("position_x_mm", x_mm_);
  bank_.set_number("position_y_mm", y_mm_);
}

void Gantry::after_write(const RequestRange& range, WallClock::time_point now) {
  heartbeat_written(range, now);
  if (bank_.touches("scan_page", range.address, range.count))
    load_page(static_cast<int>(bank_.raw("scan_page")));
  if (new_command(range))
    act(static_cast<int>(bank_.raw("command")),
        static_cast<std::uint16_t>(bank_.raw("command_seq")));
  publish_status();
}

void Gantry::act(int command, std::uint16_t seq) {
  if (command < kReset || command > kPark) return refuse(command, seq, kUnknown);
  if (command == kReset) {
    const int timeout = static_cast<int>(bank_.raw("watchdog_timeout_ms"));
    std::uint16_t keep = watchdog_.fresh(WallClock::now(), timeout) ? 0 : (1u << kAlarmHeartbeat);
    if (estop_until_) keep |= 1u;
    clear_alarms(keep);
    if (bank_.raw("alarm_word") == 0 && state_ == alarm) state_ = homed_ ? idle : not_homed;
    return accept(command, seq, kDone);
  }
  if (command == kStop) {
    if (busy()) stop_motion(kStoppedByCommand, "stopped by command");
    return accept(command, seq, kDone);
  }
  if (estop_until_) return refuse(command, seq, 4);
  if (bank_.raw("alarm_word") != 0) return refuse(command, seq, kAlarmLatched);
  if (busy()) return refuse(command, seq, kNotAllowed);
  running_seq_ = seq;
  if (command == kHome) {
    target_x_mm_ = 0;
    target_y_mm_ = 0;
    speed_mm_s_ = options_.rapid_speed_mm_s;
    state_ = homing;
    return accept(command, seq, kBusy);
  }
  if (!homed_) return refuse(command, seq, kNotHomed);
  if (command == kMove || command == kPark) {
    const double x = command == kMove ? bank_.number("move_x_mm") : kParkXMm;
    const double y = command == kMove ? bank_.number("move_y_mm") : kParkYMm;
    const double speed = command == kMove ? bank_.number("move_speed_mm_s") : 0.0;
    if (!std::isfinite(x) || !std::isfinite(y) || !in_travel(x, y) || !(speed >= 0))
      return refuse(command, seq, kOutOfRange);
    target_x_mm_ = x;
    target_y_mm_ = y;
    speed_mm_s_ =
        speed > 0 ? std::min(speed, options_.rapid_speed_mm_s) : options_.rapid_speed_mm_s;
    state_ = moving;
    return accept(command, seq, kBusy);
  }
  // Scan.
  ScanRequest r;
  r.x0_mm = bank_.number("scan_x0_mm");
  r.y0_mm = bank_.number("scan_y0_mm");
  r.x1_mm = bank_.number("scan_x1_mm");
  r.y1_mm = bank_.number("scan_y1_mm");
  r.line_spacing_mm = bank_.number("scan_line_spacing_mm");
  r.point_spacing_mm = bank_.number("scan_point_spacing_mm");
  const bool ok = std::isfinite(r.x0_mm) && std::isfinite(r.x1_mm) && std::isfinite(r.y0_mm) &&
                  std::isfinite(r.y1_mm) && r.x1_mm > r.x0_mm && r.y1_mm > r.y0_mm &&
                  in_travel(r.x0_mm, r.y0_mm) && in_travel(r.x1_mm, r.y1_mm) &&
                  r.line_spacing_mm >= 1 && r.line_spacing_mm <= 200 && r.point_spacing_mm >= 1 &&
                  r.point_spacing_mm <= 200;
  if (!ok) return refuse(command, seq, kOutOfRange);
  r.seed = options_.seed * 1000 + static_cast<std::uint64_t>(scans_started_);
  ++scans_started_;
  // Profiles run along X, one every line spacing in Y.
  const double profiles = std::floor((r.y1_mm - r.y0_mm) / r.line_spacing_mm) + 1;
  scan_duration_s_ = profiles * (r.x1_mm - r.x0_mm) / options_.scan_speed_mm_s;
  scan_elapsed_s_ = 0;
  scan_request_ = r;
  scan_pending_.reset();
  state_ = scanning;
  bank_.set_number("scan_progress", 0.0);
  accept(command, seq, kBusy);
  emit("scan_started", {{"x0_mm", r.x0_mm},
                        {"y0_mm", r.y0_mm},
                        {"x1_mm", r.x1_mm},
                        {"y1_mm", r.y1_mm},
                        {"line_spacing_mm", r.line_spacing_mm},
                        {"point_spacing_mm", r.point_spacing_mm},
                        {"duration_sim_s", scan_duration_s_}});
}

void Gantry::raise_alarm(int code) {
  const std::string text = drivers::label_text(bank_.entry("alarm_first_out"), code);
  if (busy()) stop_motion(kAlarmLatched, text.c_str());
  latch_alarm(code - 1, text);
  if (state_ != estopped) state_ = alarm;
  publish_status();
}

void Gantry::estop(double for_s, WallClock::time_point now) {
  emit("estop", {{"for_s", for_s}});
  if (busy()) stop_motion(4, "e-stop");
  latch_alarm(0, "e-stop");
  state_ = estopped;
  estop_until_ =
      now + std::chrono::duration_cast<WallClock::duration>(std::chrono::duration<double>(for_s));
  publish_status();
}

void Gantry::power_cycle() {
  stop_motion(0, "power cycle");
  x_mm_ = y_mm_ = 0;
  scans_started_ = 0;
  estop_until_.reset();
  power_on();
}

void Gantry::finish(int result, int reason) {
  if (bank_.raw("command_ack_seq") == running_seq_) {
    bank_.set_raw("command_result", static_cast<std::uint32_t>(result));
    bank_.set_raw("command_reason", static_cast<std::uint32_t>(reason));
  }
}

void Gantry::stop_motion(int reason, const char* why) {
  if (state_ == scanning) emit("scan_interrupted", {{"reason", why}});
  scan_request_.reset();
  scan_pending_.reset();
  state_ = homed_ ? idle : not_homed;
  finish(kFailed, reason);
}

std::optional<ScanRequest> Gantry::take_scan_request() {
  auto r = scan_request_;
  scan_request_.reset();
  return r;
}

void Gantry::scan_computed(ScanPoints points) {
  if (state_ == scanning) scan_pending_ = std::move(points);
}

void Gantry::tick(double dt_sim_s, WallClock::time_point now) {
  tick_heartbeat_and_estop(dt_sim_s, now, state_, alarm);
  if (heartbeat_just_lost(now)) {
    if (busy()) {
      stop_motion(kHeartbeatLost, "host heartbeat lost");
      latch_alarm(kAlarmHeartbeat, "host heartbeat lost");
      state_ = alarm;
    }
  }
  if (state_ == homing || state_ == moving) {
    const double dx = target_x_mm_ - x_mm_, dy = target_y_mm_ - y_mm_;
    const double left = std::hypot(dx, dy), step = speed_mm_s_ * dt_sim_s;
    if (step >= left) {
      x_mm_ = target_x_mm_;
      y_mm_ = target_y_mm_;
      if (state_ == homing) homed_ = true;
      state_ = idle;
      finish(kDone, 0);
    } else {
      x_mm_ += dx / left * step;
      y_mm_ += dy / left * step;
    }
  } else if (state_ == scanning) {
    scan_elapsed_s_ += dt_sim_s;
    const double progress = std::min(1.0, scan_elapsed_s_ / std::max(scan_duration_s_, 1e-9));
    bank_.set_number("scan_progress", progress);
    if (progress >= 1.0 && scan_pending_) {
      scan_ = std::move(*scan_pending_);
      scan_pending_.reset();
      const auto order = bank_.map().word_order;
      scan_records_.assign(scan_.points.size() * 7, 0);
      for (std::size_t i = 0; i < scan_.points.size(); ++i) {
        std::uint16_t* rec = &scan_records_[i * 7];
        for (int k = 0; k < 3; ++k)
          float_words(order, static_cast<float>(scan_.points[i][k]), rec + 2 * k);
        rec[6] = static_cast<std::uint16_t>(scan_.profile[i]);
      }
      ++scans_done_;
      const int per_page = static_cast<int>(bank_.raw("scan_points_per_page"));
      const auto count = static_cast<std::uint32_t>(scan_.points.size());
      bank_.set_raw("scan_id", static_cast<std::uint32_t>(scans_done_ & 0xFFFF));
      bank_.set_raw("scan_point_count", count);
      bank_.set_raw("scan_profile_count", static_cast<std::uint32_t>(scan_.profiles));
      bank_.set_raw("scan_page_count", (count + static_cast<std::uint32_t>(per_page) - 1) /
                                           static_cast<std::uint32_t>(per_page));
      bank_.set_raw("scan_crc32", drivers::crc32_registers(scan_records_));
      load_page(static_cast<int>(bank_.raw("scan_page")));
      state_ = idle;
      finish(kDone, 0);
      emit("scan_done", {{"points", count}, {"profiles", scan_.profiles}});
    }
  }
  publish_status();
}

void Gantry::load_page(int page) {
  const auto& xyz = bank_.entry("scan_page_xyz_mm");
  const auto& profile = bank_.entry("scan_page_profile");
  const int per_page = profile.count;
  const int total = static_cast<int>(scan_.points.size());
  const int first = page * per_page;
  const int n = std::clamp(total - first, 0, per_page);
  std::vector<std::uint16_t> coords(static_cast<std::size_t>(xyz.size()), 0);
  std::vector<std::uint16_t> profiles(static_cast<std::size_t>(profile.size()), 0);
  for (int i = 0; i < n; ++i) {
    const std::uint16_t* rec = &scan_records_[static_cast<std::size_t>(first + i) * 7];
    std::copy_n(rec, 6, &coords[static_cast<std::size_t>(i) * 6]);
    profiles[static_cast<std::size_t>(i)] = rec[6];
  }
  bank_.set_words("scan_page_xyz_mm", coords);
  bank_.set_words("scan_page_profile", profiles);
  bank_.set_raw("scan_page_points", static_cast<std::uint32_t>(n));
  bank_.set_raw("scan_page_crc32", n == 0 ? 0u
                                          : drivers::crc32_registers(std::span(
                                                &scan_records_[static_cast<std::size_t>(first) * 7],
                                                static_cast<std::size_t>(n) * 7)));
  bank_.set_raw("scan_page_echo", static_cast<std::uint32_t>(page));
}

}  // namespace hullform::sim_cell
