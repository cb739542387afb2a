#pragma once
// The event log: JSON Lines, one event a line, flushed as it happens, each with the wall
// clock (Unix seconds), the simulated time, the device and the event's name.

#include <cstdio>
#include <filesystem>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>

#include "hullform/core/result.hpp"

namespace hullform::sim_cell {

class EventLog {
 public:
  EventLog() = default;
  ~EventLog();
  EventLog(const EventLog&) = delete;
  EventLog& operator=(const EventLog&) = delete;

  /// Opens (truncates) the file; IoError naming it.
  [[nodiscard]] Result<void> open(const std::filesystem::path& file);
  /// Writes one event; `fields` (a JSON object) follow the four common ones. Also logs it to
  /// stderr.
  /// Called with every event after it is written (under the log's lock: keep it short).
  void set_listener(std::function<void(const nlohmann::ordered_json&)> listener) {
    listener_ = std::move(listener);
  }
  void emit(double sim_s, const char* device, const char* event,
            const nlohmann::ordered_json& fields = nlohmann::ordered_json::object());

 private:
  std::mutex mutex_;
  std::FILE* file_ = nullptr;
  std::function<void(const nlohmann::ordered_json&)> listener_;
};

}  // namespace hullform::sim_cell
