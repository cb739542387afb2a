#pragma once
/// \file
/// Scanners that write files: the point file a scanner drops into a watched folder, taken only
/// once it is complete — closed after writing (inotify IN_CLOSE_WRITE) or renamed into place
/// (IN_MOVED_TO), and its size unchanged over a settle time. A file still being written is
/// never handed out; files already in the folder when it is opened are not either.

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "hullform/core/result.hpp"

namespace hullform::drivers {

class DropFolder {
 public:
  /// Watches `folder` for files whose names end in one of `extensions` (names starting with
  /// '.' are ignored: temporary files). NotFound / IoError naming the folder.
  [[nodiscard]] static Result<DropFolder> open(
      const std::filesystem::path& folder,
      std::vector<std::string> extensions = {".ply", ".xyz", ".csv", ".txt", ".asc"},
      std::chrono::milliseconds settle = std::chrono::milliseconds(100));
  DropFolder(DropFolder&& other) noexcept;
  DropFolder& operator=(DropFolder&& other) noexcept;
  DropFolder(const DropFolder&) = delete;
  DropFolder& operator=(const DropFolder&) = delete;
  ~DropFolder();

  /// The next complete file, waiting at most `timeout`: Timeout when none came.
  [[nodiscard]] Result<std::filesystem::path> next(std::chrono::milliseconds timeout);

 private:
  DropFolder() = default;
  bool wanted(const std::string& name) const;
  std::filesystem::path folder_;
  std::vector<std::string> extensions_;
  std::chrono::milliseconds settle_{100};
  int fd_ = -1;
  std::vector<std::filesystem::path> ready_;
};

}  // namespace hullform::drivers
