#include "hullform/daemon/control_server.hpp"

#include <grp.h>
#include <pwd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <boost/asio/local/stream_protocol.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>
#include <chrono>
#include <istream>
#include <list>
#include <optional>
#include <vector>

namespace hullform::daemon {
namespace {

namespace asio = boost::asio;
using Stream = asio::local::stream_protocol;

std::optional<gid_t> group_id(const std::string& group) {
  if (group.empty()) return std::nullopt;
  std::vector<char> buffer(16 * 1024);
  struct group entry {};
  struct group* found = nullptr;
  if (::getgrnam_r(group.c_str(), &entry, buffer.data(), buffer.size(), &found) != 0 ||
      found == nullptr) {
    return std::nullopt;
  }
  return found->gr_gid;
}

bool in_group(uid_t uid, gid_t primary_gid, gid_t group) {
  if (primary_gid == group) return true;
  std::vector<char> buffer(16 * 1024);
  struct passwd entry {};
  struct passwd* found = nullptr;
  if (::getpwuid_r(uid, &entry, buffer.data(), buffer.size(), &found) != 0 || found == nullptr) {
    return false;
  }
  int count = 64;
  std::vector<gid_t> groups(static_cast<std::size_t>(count));
  if (::getgrouplist(found->pw_name, found->pw_gid, groups.data(), &count) < 0) {
    groups.resize(static_cast<std::size_t>(count));
    if (::getgrouplist(found->pw_name, found->pw_gid, groups.data(), &count) < 0) return false;
  }
  groups.resize(static_cast<std::size_t>(count));
  return std::find(groups.begin(), groups.end(), group) != groups.end();
}

nlohmann::json answer_error(const nlohmann::json& id, const std::string& message) {
  return {{"id", id}, {"ok", false}, {"error", message}};
}

std::string to_line(const nlohmann::json& message) {
  return message.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

}  // namespace

struct ControlServer::Impl : std::enable_shared_from_this<ControlServer::Impl> {
  struct Session {
    explicit Session(Stream::socket s, std::size_t max_bytes)
        : socket(std::move(s)), buffer(max_bytes) {}
    Stream::socket socket;
    asio::streambuf buffer;
    Peer peer;
    std::string reply;
  };

  Impl(asio::io_context& io, ControlServerOptions opts, ControlHandler h)
      : acceptor(io), options(std::move(opts)), handler(std::move(h)) {}

  Stream::acceptor acceptor;
  ControlServerOptions options;
  ControlHandler handler;
  std::optional<gid_t> operators_gid;
  std::list<std::shared_ptr<Session>> sessions;
  bool closed = false;

  void accept() {
    auto self = shared_from_this();
    acceptor.async_accept([self](const boost::system::error_code& error, Stream::socket socket) {
      if (self->closed) return;
      if (!error) self->start(std::move(socket));
      self->accept();
    });
  }

  Peer peer_of(int fd) const {
    struct ucred credentials {};
    socklen_t size = sizeof credentials;
    Peer peer;
    if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &credentials, &size) != 0) return peer;
    peer.pid = credentials.pid;
    peer.uid = credentials.uid;
    peer.gid = credentials.gid;
    peer.may_command =
        credentials.uid == 0 ||
        (operators_gid && in_group(credentials.uid, credentials.gid, *operators_gid));
    return peer;
  }

  void start(Stream::socket socket) {
    if (sessions.size() >= options.max_clients) {
      boost::system::error_code ignored;
      asio::write(socket,
                  asio::buffer(to_line(
                      answer_error(nullptr, "too many control connections (" +
                                                std::to_string(options.max_clients) + ")"))),
                  ignored);
      return;
    }
    auto session = std::make_shared<Session>(std::move(socket), options.max_request_bytes);
    session->peer = peer_of(session->socket.native_handle());
    sessions.push_back(session);
    read(session);
  }

  void drop(const std::shared_ptr<Session>& session) {
    boost::system::error_code ignored;
    session->socket.close(ignored);
    sessions.remove(session);
  }

  void read(const std::shared_ptr<Session>& session) {
    auto self = shared_from_this();
    asio::async_read_until(
        session->socket, session->buffer, '\n',
        [self, session](const boost::system::error_code& error, std::size_t bytes) {
          if (self->closed) return;
          if (error == asio::error::not_found) {
            // The line is longer than a request may be: say so, then hang up (what follows
            // cannot be framed).
            self->reply_and_close(
                session, answer_error(nullptr, "request longer than " +
                                                   std::to_string(self->options.max_request_bytes) +
                                                   " bytes"));
            return;
          }
          if (error) {
            self->drop(session);
            return;
          }
          std::string line(
              asio::buffers_begin(session->buffer.data()),
              asio::buffers_begin(session->buffer.data()) + static_cast<std::ptrdiff_t>(bytes));
          session->buffer.consume(bytes);
          self->write(session, self->answer(line, session->peer));
        });
  }

  void write(const std::shared_ptr<Session>& session, const nlohmann::json& message) {
    session->reply = to_line(message);
    auto self = shared_from_this();
    asio::async_write(session->socket, asio::buffer(session->reply),
                      [self, session](const boost::system::error_code& error, std::size_t) {
                        if (self->closed) return;
                        if (error) {
                          self->drop(session);
                          return;
                        }
                        self->read(session);
                      });
  }

  void reply_and_close(const std::shared_ptr<Session>& session, const nlohmann::json& message) {
    session->reply = to_line(message);
    auto self = shared_from_this();
    asio::async_write(
        session->socket, asio::buffer(session->reply),
        [self, session](const boost::system::error_code&, std::size_t) { self->drop(session); });
  }

  nlohmann::json answer(const std::string& line, const Peer& peer) const {
    nlohmann::json request;
    try {
      request = nlohmann::json::parse(line);
    } catch (const nlohmann::json::parse_error& error) {
      return answer_error(
          nullptr, "request is not JSON: byte " + std::to_string(error.byte) + ": " + error.what());
    }
    const nlohmann::json id =
        request.is_object() && request.contains("id") ? request["id"] : nlohmann::json();
    if (!request.is_object() || !request.contains("command") || !request["command"].is_string()) {
      return answer_error(id, "request needs \"command\": a string");
    }
    const std::string command = request["command"].get<std::string>();
    const nlohmann::json args = request.value("args", nlohmann::json::object());
    if (!args.is_object()) return answer_error(id, "\"args\" must be an object");
    if (!peer.may_command && options.read_commands.count(command) == 0) {
      return answer_error(
          id, "permission denied: " + command + " needs root or a member of " +
                  (options.operators_group.empty() ? std::string("no group (root only)")
                                                   : "group " + options.operators_group) +
                  "; uid " + std::to_string(peer.uid) + " may only read");
    }
    Result<nlohmann::json> result = make_error(ErrorCode::Internal, "no answer");
    try {
      result = handler(command, args, peer);
    } catch (const std::exception& error) {
      // A handler's bug must not end the daemon; the client hears of it.
      return answer_error(id, std::string("internal error: ") + error.what());
    }
    if (!result) return answer_error(id, result.error().message);
    return {{"id", id}, {"ok", true}, {"result", *result}};
  }
};

Result<std::unique_ptr<ControlServer>> ControlServer::listen(asio::io_context& io,
                                                             ControlServerOptions options,
                                                             ControlHandler handler) {
  const auto path = options.socket;
  const std::string where = "control socket " + path.string();
  if (std::filesystem::exists(path)) {
    // Someone listening there is another daemon; a file nobody answers is a crash's leftover.
    Stream::socket probe(io);
    boost::system::error_code error;
    probe.connect(Stream::endpoint(path.string()), error);
    if (!error) {
      return make_error(ErrorCode::IoError, where + ": another process answers there");
    }
    std::error_code not_removed;
    std::filesystem::remove(path, not_removed);
  }
  auto impl = std::make_shared<Impl>(io, std::move(options), std::move(handler));
  boost::system::error_code error;
  impl->acceptor.open(Stream(), error);
  if (!error) impl->acceptor.bind(Stream::endpoint(path.string()), error);
  if (!error) impl->acceptor.listen(asio::socket_base::max_listen_connections, error);
  if (error) return make_error(ErrorCode::IoError, where + ": " + error.message());
  impl->operators_gid = group_id(impl->options.operators_group);
  // Anyone on the machine may read the cell's status; commands are checked per request by the
  // peer's credentials, not by the file's mode.
  ::chmod(path.c_str(), 0666);
  impl->accept();
  return std::unique_ptr<ControlServer>(new ControlServer(std::move(impl)));
}

ControlServer::ControlServer(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}

ControlServer::~ControlServer() { close(); }

void ControlServer::close() {
  if (!impl_ || impl_->closed) return;
  impl_->closed = true;
  boost::system::error_code ignored;
  impl_->acceptor.close(ignored);
  for (const auto& session : impl_->sessions) session->socket.close(ignored);
  impl_->sessions.clear();
  std::error_code not_removed;
  std::filesystem::remove(impl_->options.socket, not_removed);
}

std::size_t ControlServer::clients() const { return impl_ ? impl_->sessions.size() : 0; }

Result<nlohmann::json> control_request(const std::filesystem::path& socket,
                                       const std::string& command, const nlohmann::json& args,
                                       int timeout_ms) {
  asio::io_context io;
  Stream::socket stream(io);
  const std::string where = "hullformd at " + socket.string();
  const std::string request = to_line({{"id", 1},
                                       {"command", command},
                                       {"args", args.is_null() ? nlohmann::json::object() : args}});
  asio::streambuf response;
  boost::system::error_code failure;
  bool answered = false;
  stream.async_connect(Stream::endpoint(socket.string()), [&](const boost::system::error_code& e) {
    if (e) {
      failure = e;
      return;
    }
    asio::async_write(
        stream, asio::buffer(request), [&](const boost::system::error_code& w, std::size_t) {
          if (w) {
            failure = w;
            return;
          }
          asio::async_read_until(stream, response, '\n',
                                 [&](const boost::system::error_code& r, std::size_t) {
                                   if (r) failure = r;
                                   answered = !r;
                                 });
        });
  });
  io.run_for(std::chrono::milliseconds(timeout_ms));
  if (failure) return make_error(ErrorCode::Unavailable, where + ": " + failure.message());
  if (!answered) {
    return make_error(ErrorCode::Timeout,
                      where + ": no answer within " + std::to_string(timeout_ms) + " ms");
  }
  std::istream lines(&response);
  std::string line;
  std::getline(lines, line);
  nlohmann::json reply = nlohmann::json::parse(line, nullptr, false);
  if (reply.is_discarded() || !reply.is_object()) {
    return make_error(ErrorCode::InvalidInput, where + ": an answer that is not JSON");
  }
  if (!reply.value("ok", false)) {
    return make_error(ErrorCode::WrongState, reply.value("error", std::string("refused")));
  }
  return reply.value("result", nlohmann::json::object());
}

}  // namespace hullform::daemon
