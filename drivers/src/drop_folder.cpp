#include "hullform/drivers/drop_folder.hpp"

#include <poll.h>
#include <sys/inotify.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <thread>

namespace hullform::drivers {

Result<DropFolder> DropFolder::open(const std::filesystem::path& folder,
                                    std::vector<std::string> extensions,
                                    std::chrono::milliseconds settle) {
  std::error_code ec;
  if (!std::filesystem::is_directory(folder, ec))
    return make_error(ErrorCode::NotFound, folder.string() + ": no such folder to watch");
  DropFolder d;
  d.folder_ = folder;
  d.extensions_ = std::move(extensions);
  d.settle_ = settle;
  d.fd_ = inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
  if (d.fd_ < 0 || inotify_add_watch(d.fd_, folder.c_str(), IN_CLOSE_WRITE | IN_MOVED_TO) < 0) {
    char buffer[128];
    return make_error(ErrorCode::IoError, folder.string() + ": cannot watch: " +
                                              strerror_r(errno, buffer, sizeof buffer));
  }
  return d;
}

DropFolder::DropFolder(DropFolder&& other) noexcept { *this = std::move(other); }

DropFolder& DropFolder::operator=(DropFolder&& other) noexcept {
  std::swap(folder_, other.folder_);
  std::swap(extensions_, other.extensions_);
  std::swap(settle_, other.settle_);
  std::swap(fd_, other.fd_);
  std::swap(ready_, other.ready_);
  return *this;
}

DropFolder::~DropFolder() {
  if (fd_ >= 0) ::close(fd_);
}

bool DropFolder::wanted(const std::string& name) const {
  if (name.empty() || name[0] == '.') return false;
  for (const std::string& ext : extensions_) {
    if (name.size() > ext.size() && name.compare(name.size() - ext.size(), ext.size(), ext) == 0)
      return true;
  }
  return false;
}

Result<std::filesystem::path> DropFolder::next(std::chrono::milliseconds timeout) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (true) {
    while (!ready_.empty()) {
      const std::filesystem::path file = ready_.front();
      ready_.erase(ready_.begin());
      // Closed is not enough when a writer reopens to append: the size must also hold still.
      std::error_code ec;
      const auto before = std::filesystem::file_size(file, ec);
      if (ec) continue;  // gone again
      std::this_thread::sleep_for(settle_);
      const auto after = std::filesystem::file_size(file, ec);
      if (!ec && after == before && after > 0) return file;
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        until - std::chrono::steady_clock::now());
    if (left.count() <= 0)
      return make_error(ErrorCode::Timeout, folder_.string() + ": no complete point file in " +
                                                std::to_string(timeout.count()) + " ms");
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) continue;
    alignas(inotify_event) char buffer[4096];
    const ssize_t n = ::read(fd_, buffer, sizeof buffer);
    for (ssize_t at = 0; at < n;) {
      const auto* e = reinterpret_cast<const inotify_event*>(buffer + at);
      if (e->len > 0 && wanted(e->name)) ready_.push_back(folder_ / e->name);
      at += static_cast<ssize_t>(sizeof(inotify_event) + e->len);
    }
  }
}

}  // namespace hullform::drivers
