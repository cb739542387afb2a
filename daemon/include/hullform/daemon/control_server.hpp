#pragma once
/// \file
/// hullformd's control socket: newline-delimited JSON over a Unix stream socket, one request a
/// line, `{"id": 7, "command": "hold", "args": {...}}`, answered by one line, `{"id": 7, "ok":
/// true, "result": {...}}` or `{"id": 7, "ok": false, "error": "..."}`. Who may command is
/// decided by the peer's credentials (SO_PEERCRED), never by anything the client says: root and
/// members of the operators' group may command, anyone else may only read. Runs on the
/// daemon's io_context; a slow or broken client never stalls the others.

#include <sys/types.h>

#include <boost/asio/io_context.hpp>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "hullform/core/result.hpp"

namespace hullform::daemon {

/// Who is on the other end of a connection, as the kernel says.
struct Peer {
  pid_t pid = 0;
  uid_t uid = 0;
  gid_t gid = 0;
  bool may_command = false;  ///< root, or a member of the operators' group
};

/// Answers one request: the result object, or an error whose message goes to the client.
using ControlHandler = std::function<Result<nlohmann::json>(
    const std::string& command, const nlohmann::json& args, const Peer& peer)>;

struct ControlServerOptions {
  std::filesystem::path socket;         ///< created 0666 (anyone reads); a stale file is replaced
  std::string operators_group;          ///< its members may command; "" = root only
  std::set<std::string> read_commands;  ///< commands anyone may send (status, history, ...)
  std::size_t max_request_bytes = 64 * 1024;
  std::size_t max_clients = 32;
};

class ControlServer {
 public:
  /// Listens on `options.socket`. IoError naming the path when it cannot (the directory is
  /// missing, or another daemon answers there).
  [[nodiscard]] static Result<std::unique_ptr<ControlServer>> listen(boost::asio::io_context& io,
                                                                     ControlServerOptions options,
                                                                     ControlHandler handler);

  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;
  ~ControlServer();

  /// Stops accepting, closes every connection and removes the socket file.
  void close();

  /// Connections open now.
  [[nodiscard]] std::size_t clients() const;

  struct Impl;

 private:
  explicit ControlServer(std::shared_ptr<Impl> impl);
  std::shared_ptr<Impl> impl_;
};

/// Sends one request and waits for its answer (hullformctl, tests). Unavailable when nothing
/// listens at `socket`, Timeout after `timeout_ms`; a refused request is the server's error as
/// a WrongState error.
[[nodiscard]] Result<nlohmann::json> control_request(const std::filesystem::path& socket,
                                                     const std::string& command,
                                                     const nlohmann::json& args = {},
                                                     int timeout_ms = 5000);

}  // namespace hullform::daemon
