#include "child_process.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <system_error>

namespace hullform::io::detail {
namespace {

void write_all(int fd, std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t put = ::write(fd, bytes.data(), bytes.size());
    if (put < 0) {
      if (errno == EINTR) continue;
      return;
    }
    bytes.remove_prefix(static_cast<std::size_t>(put));
  }
}

}  // namespace

Result<std::string> run_in_child(const std::function<std::string()>& work,
                                 std::chrono::seconds timeout, std::string_view what) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) {
    const int err = errno;
    return make_error(ErrorCode::IoError, std::string(what) + ": cannot create a pipe: " +
                                              std::generic_category().message(err));
  }
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int err = errno;
    ::close(fds[0]);
    ::close(fds[1]);
    return make_error(ErrorCode::IoError, std::string(what) + ": cannot start a reader process: " +
                                              std::generic_category().message(err));
  }
  if (pid == 0) {
    // Child: never returns into the caller's code; _exit skips atexit handlers and static
    // destructors that belong to the parent.
    ::close(fds[0]);
    const std::string result = work();
    write_all(fds[1], result);
    ::close(fds[1]);
    ::_exit(0);
  }

  ::close(fds[1]);
  std::string bytes;
  bool timed_out = false;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  char buffer[1 << 16];
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int ready = ::poll(&p, 1, static_cast<int>(std::min<long long>(left.count(), 1000)));
    if (ready < 0) {
      if (errno == EINTR) continue;
      break;
    }
    if (ready == 0) continue;
    const ssize_t got = ::read(fds[0], buffer, sizeof buffer);
    if (got < 0) {
      if (errno == EINTR || errno == EAGAIN) continue;
      break;
    }
    if (got == 0) break;  // the child closed its end: done or dead
    bytes.append(buffer, static_cast<std::size_t>(got));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);

  int status = 0;
  pid_t waited = -1;
  do {
    waited = ::waitpid(pid, &status, 0);
  } while (waited < 0 && errno == EINTR);

  if (timed_out) {
    return make_error(ErrorCode::Timeout, std::string(what) + ": gave up after " +
                                              std::to_string(timeout.count()) + " s");
  }
  if (waited == pid && WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    return make_error(ErrorCode::InvalidInput, std::string(what) + ": the reader crashed (signal " +
                                                   std::to_string(sig) + ", " + ::strsignal(sig) +
                                                   "); the file is damaged or not supported");
  }
  if (bytes.empty()) {
    return make_error(ErrorCode::InvalidInput,
                      std::string(what) +
                          ": the reader stopped without an answer; the file is "
                          "damaged or not supported");
  }
  return bytes;
}

}  // namespace hullform::io::detail
