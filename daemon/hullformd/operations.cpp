// The service as the service manager sees it: its health checks (what the watchdog rides on),
// its status line and the transactional reload of the cell file.

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <thread>

#include "hullform/io/process_model_file.hpp"
#include "service.hpp"

namespace hullform::daemon {
namespace {

using Clock = std::chrono::steady_clock;

// A link's thread writes its device's heartbeat every 200 ms and, with the device gone, tries
// to connect again at most 5 s (the backoff's cap) apart: silent for longer, the thread is
// stuck in a job that does not return, and the watchdog is withheld.
constexpr auto kLinkSilenceLimit = std::chrono::seconds(8);

bool same_device(const config::DeviceConfig* a, const config::DeviceConfig* b) {
  if (a == nullptr || b == nullptr) return a == b;
  return a->transport == b->transport && a->host == b->host && a->port == b->port &&
         a->unit == b->unit && a->serial == b->serial && a->baud == b->baud &&
         a->parity == b->parity && a->data_bits == b->data_bits && a->stop_bits == b->stop_bits &&
         a->rs485 == b->rs485 && a->map == b->map &&
         a->response_timeout_ms == b->response_timeout_ms;
}

bool same_plc(const std::optional<config::PlcServerConfig>& a,
              const std::optional<config::PlcServerConfig>& b) {
  if (!a || !b) return a.has_value() == b.has_value();
  return a->listen_host == b->listen_host && a->listen_port == b->listen_port && a->map == b->map &&
         a->heartbeat_timeout_ms == b->heartbeat_timeout_ms;
}

bool waits_for_idle(State state) { return state != State::Stopped && state != State::Idle; }

}  // namespace

Health Service::check_health() {
  const auto now = Clock::now();
  Health health;
  for (DeviceLink* device : {&gantry_, &head_}) {
    const drivers::LinkCounters c = device->link->counters();
    const std::uint64_t activity = c.requests + c.connect_attempts;
    if (activity != device->activity || device->activity_at == Clock::time_point{}) {
      device->activity = activity;
      device->activity_at = now;
    } else if (health.ok && now - device->activity_at > kLinkSilenceLimit) {
      health.ok = false;
      health.why =
          device->name + "'s link thread has not run a transaction for " +
          std::to_string(
              std::chrono::duration_cast<std::chrono::seconds>(now - device->activity_at).count()) +
          " s";
    }
  }
  return health;
}

std::string Service::status_line() const {
  std::string line(name(machine_.state()));
  if (phase_ != Phase::None) line += " " + std::string(name(phase_));
  if (run_) {
    line += " plate=" + run_->plate_id + " iteration " + std::to_string(last_iteration_);
    // Counted from 1 for people (status's "pass" is the head's 0-based index).
    if (run_->pass_count > 0)
      line += " pass " + std::to_string(std::min(run_->pass + 1, run_->pass_count)) + "/" +
              std::to_string(run_->pass_count);
  }
  line += std::string(" gantry=") + (gantry_.live ? "up" : "down");
  line += std::string(" head=") + (head_.live ? "up" : "down");
  if (plc_) line += std::string(" plc=") + (plc_fresh() ? "up" : "down");
  if (!alarm_texts_.empty()) line += " alarms=" + std::to_string(alarm_texts_.size());
  if (interrupted_cycle_) line += " interrupted=" + std::to_string(*interrupted_cycle_);
  if (pending_cell_) line += " reload-waits";
  return line;
}

void Service::reload(config::CellConfig next) {
  if (shutting_down_) {
    spdlog::info("reload of {} ignored: shutting down", next.source);
    return;
  }
  // Everything that can fail is checked before anything changes: a bad file changes nothing.
  if (!next.cycle.process_model.empty() && next.cycle.process_model != cell_.cycle.process_model) {
    if (auto model = io::read_process_model(next.cycle.process_model); !model) {
      spdlog::error("reload of {}: {}; the running configuration stays", cell_.source,
                    model.error().message);
      return;
    }
  }
  for (const DeviceLink* device : {&gantry_, &head_}) {
    auto configured = next.device(device->name);
    if (!configured) {
      spdlog::error("reload of {}: {}; the running configuration stays", cell_.source,
                    configured.error().message);
      return;
    }
    if (auto map = drivers::load_register_map((*configured)->map); !map) {
      spdlog::error("reload of {}: {}; the running configuration stays", cell_.source,
                    map.error().message);
      return;
    }
  }
  // Opened once: the store and the control socket change with a restart only.
  if (next.store.dir != cell_.store.dir)
    spdlog::warn("reload: store.dir {} takes effect when hullformd restarts",
                 next.store.dir.string());
  if (next.control.socket != cell_.control.socket ||
      next.control.operators_group != cell_.control.operators_group)
    spdlog::warn("reload: control takes effect when hullformd restarts");
  // Read at each use: they apply from the next scan or step on.
  cell_.name = next.name;
  cell_.cycle.tolerance_max_mm = next.cycle.tolerance_max_mm;
  cell_.cycle.tolerance_rms_mm = next.cycle.tolerance_rms_mm;
  cell_.cycle.max_iterations = next.cycle.max_iterations;
  cell_.cycle.hold_on_ambiguous_compare = next.cycle.hold_on_ambiguous_compare;
  cell_.scan = next.scan;
  cell_.designs_dir = next.designs_dir;
  spdlog::info("reloaded {}: tolerance max {} mm, rms {} mm, max_iterations {}", next.source,
               cell_.cycle.tolerance_max_mm, cell_.cycle.tolerance_rms_mm,
               cell_.cycle.max_iterations);

  bool waits =
      !same_plc(next.plc, cell_.plc) || next.cycle.process_model != cell_.cycle.process_model;
  for (const DeviceLink* device : {&gantry_, &head_}) {
    const config::DeviceConfig* now = next.find(device->name);
    waits = waits || !same_device(cell_.find(device->name), now) ||
            read_text(now->map) != device->map_text;
  }
  pending_cell_.reset();
  if (!waits) return;
  pending_cell_ = std::move(next);
  if (waits_for_idle(machine_.state()))
    spdlog::info("reload: link, map, PLC and process-model changes wait for Stopped or Idle ({})",
                 name(machine_.state()));
  else
    apply_pending();
}

void Service::apply_pending() {
  if (waits_for_idle(machine_.state())) return;
  config::CellConfig next = std::move(*pending_cell_);
  pending_cell_.reset();
  std::vector<config::DeviceConfig> devices = next.devices;
  for (DeviceLink* device : {&gantry_, &head_}) {
    const config::DeviceConfig* now = next.find(device->name);
    if (same_device(cell_.find(device->name), now) && read_text(now->map) == device->map_text)
      continue;
    if (auto opened = open_device(*device, next); !opened) {
      // The link stays as it was, and so does its configuration.
      spdlog::error("reload: {}: {}", device->name, opened.error().message);
      for (auto& d : devices)
        if (d.name == device->name) d = *cell_.find(device->name);
      continue;
    }
    spdlog::info("reload: {} now at {}", device->name, device->link->endpoint());
  }
  if (!same_plc(next.plc, cell_.plc)) {
    // One port: the old server closes before the new one listens; if the new one cannot, the
    // old one comes back.
    if (plc_) plc_->stop();
    plc_.reset();
    plc_ever_seen_ = false;
    for (const auto* wanted : {&next.plc, &cell_.plc}) {
      if (!*wanted) break;
      auto started = PlcInterface::start(**wanted, kSoftwareVersion);
      if (started) {
        plc_ = std::move(*started);
        spdlog::info("reload: PLC registers served on {}", plc_->endpoint());
        if (wanted == &next.plc) cell_.plc = next.plc;
        break;
      }
      spdlog::error("reload: PLC: {}", started.error().message);
    }
    if (!next.plc) cell_.plc.reset();
  }
  if (next.cycle.process_model != cell_.cycle.process_model) {
    base_model_.reset();
    if (!next.cycle.process_model.empty()) {
      auto model = io::read_process_model(next.cycle.process_model);
      if (model) base_model_ = *model;
      if (!model) spdlog::error("reload: {}", model.error().message);
    }
    cell_.cycle.process_model = next.cycle.process_model;
    spdlog::info("reload: process model {}",
                 base_model_ ? cell_.cycle.process_model.string() : std::string("built-in"));
  }
  cell_.devices = std::move(devices);
}

void Service::stall_link(const std::string& device, std::chrono::milliseconds how_long) {
  DeviceLink& link = device == "gantry" ? gantry_ : head_;
  spdlog::warn("test hook: {}'s link thread stalls for {} ms", link.name, how_long.count());
  link.link->submit<bool>(
      [how_long](drivers::Session&) -> Result<bool> {
        std::this_thread::sleep_for(how_long);
        return true;
      },
      [](Result<bool>) {});
}

}  // namespace hullform::daemon
