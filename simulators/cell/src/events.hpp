#pragma once
// The event log: JSON Lines, one event a line, flushed as it happens, each with the wall
// clock (Unix seconds), the simulated time, the device and the event's name.

#include <cstdio>
#include <filesystem>
#include <mutex>
#include <string>

#include <nlohmann/json.hpp>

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
  void emit(double sim_s, const char* device, const char* event,
            const nlohmann::ordered_json& fields = nlohmann::ordered_json::object());

 private:
  std::mutex mutex_;
  std::FILE* file_ = nullptr;
};

}  // namespace hullform::sim_cell
