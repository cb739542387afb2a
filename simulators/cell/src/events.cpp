#include "events.hpp"

#include <cerrno>
#include <chrono>
#include <cstring>

namespace hullform::sim_cell {

EventLog::~EventLog() {
  if (file_ != nullptr) std::fclose(file_);
}

Result<void> EventLog::open(const std::filesystem::path& file) {
  file_ = std::fopen(file.c_str(), "w");
  if (file_ == nullptr) {
    return make_error(ErrorCode::IoError, file.string() + ": cannot write the events file (" +
                                              std::strerror(errno) + ")");
  }
  return {};
}

void EventLog::emit(double sim_s, const char* device, const char* event,
                    const nlohmann::ordered_json& fields) {
  const double wall_s =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  nlohmann::ordered_json line;
  line["wall_s"] = wall_s;
  line["sim_s"] = sim_s;
  line["device"] = device;
  line["event"] = event;
  for (const auto& [key, value] : fields.items()) line[key] = value;
  const std::string text = line.dump();
  std::lock_guard lock(mutex_);
  std::fprintf(stderr, "hullform-sim serve: %s\n", text.c_str());
  if (file_ != nullptr) {
    std::fputs(text.c_str(), file_);
    std::fputc('\n', file_);
    std::fflush(file_);
  }
  if (listener_) listener_(line);
}

}  // namespace hullform::sim_cell
