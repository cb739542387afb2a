#include "hullform/drivers/modbus_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <list>
#include <thread>
#include <vector>

namespace hullform::drivers {
namespace {

using Clock = std::chrono::steady_clock;

constexpr std::size_t kMbapBytes = 7;  // transaction, protocol, length, unit
// A frame begun and not finished within this is broken (libmodbus's default byte timeout).
constexpr auto kFrameTimeout = std::chrono::milliseconds(500);
constexpr std::size_t kReadChunk = 1024;

std::string errno_text(int err) {
  // strerror is not thread-safe; strerror_r (GNU) is.
  char text[128] = {};
  return ::strerror_r(err, text, sizeof text);
}

std::string peer_of(const sockaddr_storage& address) {
  char text[INET6_ADDRSTRLEN] = "?";
  int port = 0;
  if (address.ss_family == AF_INET) {
    const auto* in = reinterpret_cast<const sockaddr_in*>(&address);
    ::inet_ntop(AF_INET, &in->sin_addr, text, sizeof text);
    port = ntohs(in->sin_port);
  } else if (address.ss_family == AF_INET6) {
    const auto* in = reinterpret_cast<const sockaddr_in6*>(&address);
    ::inet_ntop(AF_INET6, &in->sin6_addr, text, sizeof text);
    port = ntohs(in->sin6_port);
  }
  return std::string(text) + ":" + std::to_string(port);
}

int bound_port(int fd) {
  sockaddr_storage a{};
  socklen_t size = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &size);
  return a.ss_family == AF_INET6 ? ntohs(reinterpret_cast<sockaddr_in6*>(&a)->sin6_port)
                                 : ntohs(reinterpret_cast<sockaddr_in*>(&a)->sin_port);
}

}  // namespace

// === ServerRequest

ServerRequest::ServerRequest(modbus_t* ctx, std::uint8_t* adu, int length, const std::string& peer)
    : ctx_(ctx), adu_(adu), length_(length), header_(modbus_get_header_length(ctx)), peer_(peer) {}

std::span<const std::uint8_t> ServerRequest::pdu() const {
  if (length_ <= header_) return {};
  return {adu_ + header_, static_cast<std::size_t>(length_ - header_)};
}

bool ServerRequest::reply(modbus_mapping_t* mapping) {
  const bool sent = modbus_reply(ctx_, adu_, length_, mapping) >= 0;
  outcome_ = sent ? Outcome::normal : Outcome::failed;
  if (!sent) error_ = errno;
  return sent;
}

bool ServerRequest::reply_exception(int code) {
  const bool sent = modbus_reply_exception(ctx_, adu_, static_cast<unsigned>(code)) >= 0;
  outcome_ = sent ? Outcome::exception : Outcome::failed;
  if (!sent) error_ = errno;
  return sent;
}

// === TcpServer

struct TcpServer::Impl {
  struct Connection {
    int fd = -1;
    modbus_t* ctx = nullptr;
    std::string peer;
    std::uint64_t generation = 0;
    std::vector<std::uint8_t> received;        // not yet answered, frames first to last
    std::optional<Clock::time_point> held;     // the first frame is answered then
    std::optional<Clock::time_point> partial;  // since when an unfinished frame waits
    std::optional<std::string> closing;        // why it is being closed
    bool counted_dropped = false;
  };

  ServerOptions options;
  RequestHandler& handler;
  int listen_fd = -1;
  int wake_fd = -1;
  int port = 0;
  std::thread thread;
  std::atomic<bool> stopping{false};
  std::list<Connection> connections;
  std::mutex drop_mutex;
  std::uint64_t drop_generation = 0;  // under drop_mutex
  std::string drop_reason;
  std::atomic<std::uint64_t> accepted{0}, requests{0}, exceptions{0}, dropped{0}, refused{0};
  std::atomic<std::size_t> clients{0};

  Impl(ServerOptions o, RequestHandler& h) : options(std::move(o)), handler(h) {}
  ~Impl() {
    if (listen_fd >= 0) ::close(listen_fd);
    if (wake_fd >= 0) ::close(wake_fd);
  }

  void wake() const {
    const std::uint64_t one = 1;
    [[maybe_unused]] const auto written = ::write(wake_fd, &one, sizeof one);
  }
  void run();
  int poll_timeout_ms(Clock::time_point now) const;
  void accept_all();
  void receive(Connection& c);
  void process(Connection& c);
  void answer_first(Connection& c, std::size_t frame_bytes, bool held);
  void drop_by_generation();
  void close(Connection& c);
};

Result<std::unique_ptr<TcpServer>> TcpServer::bind(ServerOptions options, RequestHandler& handler) {
  auto impl = std::make_unique<Impl>(std::move(options), handler);
  const std::string& host = impl->options.host;
  const std::string where = host + ":" + std::to_string(impl->options.port);
  modbus_t* ctx = modbus_new_tcp_pi(host.c_str(), std::to_string(impl->options.port).c_str());
  if (ctx == nullptr) {
    return make_error(ErrorCode::InvalidConfig, "host '" + host + "': " + errno_text(errno));
  }
  const int fd = modbus_tcp_pi_listen(ctx, 16);
  const int saved = errno;
  // The listening socket outlives the context; libmodbus keeps no server state in it.
  modbus_set_socket(ctx, -1);
  modbus_free(ctx);
  if (fd < 0)
    return make_error(ErrorCode::Unavailable,
                      "cannot listen on " + where + " (" + errno_text(saved) + ")");
  impl->listen_fd = fd;
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
  ::fcntl(fd, F_SETFD, FD_CLOEXEC);
  impl->wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (impl->wake_fd < 0)
    return make_error(ErrorCode::IoError, "server " + where + ": eventfd: " + errno_text(errno));
  impl->port = bound_port(fd);
  return std::unique_ptr<TcpServer>(new TcpServer(std::move(impl)));
}

TcpServer::TcpServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

TcpServer::~TcpServer() { stop(); }

void TcpServer::serve() {
  if (impl_->thread.joinable() || impl_->stopping.load()) return;
  impl_->thread = std::thread([m = impl_.get()] { m->run(); });
}

void TcpServer::stop() {
  impl_->stopping = true;
  impl_->wake();
  if (impl_->thread.joinable()) impl_->thread.join();
  if (impl_->listen_fd >= 0) {
    ::close(impl_->listen_fd);
    impl_->listen_fd = -1;
  }
}

void TcpServer::drop_connections(const std::string& reason) {
  {
    std::lock_guard lock(impl_->drop_mutex);
    ++impl_->drop_generation;
    impl_->drop_reason = reason;
  }
  impl_->wake();
}

int TcpServer::port() const { return impl_->port; }

std::string TcpServer::endpoint() const {
  const std::string& host = impl_->options.host;
  const bool v6 = host.find(':') != std::string::npos;
  return (v6 ? "[" + host + "]" : host) + ":" + std::to_string(impl_->port);
}

ServerCounters TcpServer::counters() const {
  ServerCounters c;
  c.connections = impl_->accepted.load();
  c.requests = impl_->requests.load();
  c.exceptions = impl_->exceptions.load();
  c.dropped = impl_->dropped.load();
  c.refused = impl_->refused.load();
  c.clients = impl_->clients.load();
  return c;
}

void TcpServer::Impl::run() {
  std::vector<pollfd> fds;
  while (!stopping.load()) {
    fds.clear();
    fds.push_back({wake_fd, POLLIN, 0});
    fds.push_back({listen_fd, POLLIN, 0});
    // A connection whose first frame is held is not read: its later requests wait in the
    // socket, as they would behind a device that is slow to answer.
    for (const Connection& c : connections)
      fds.push_back({c.fd, static_cast<short>(c.held ? 0 : POLLIN), 0});
    const int ready = ::poll(fds.data(), fds.size(), poll_timeout_ms(Clock::now()));
    if (ready < 0 && errno != EINTR) break;
    if (fds[0].revents & POLLIN) {
      std::uint64_t count = 0;
      [[maybe_unused]] const auto got = ::read(wake_fd, &count, sizeof count);
    }
    std::size_t k = 2;
    for (Connection& c : connections) {
      const short events = fds[k++].revents;
      if (events & POLLIN) {
        receive(c);
      } else if (events & (POLLHUP | POLLERR)) {
        c.closing = "closed by the client";
        c.counted_dropped = true;
      }
    }
    drop_by_generation();
    for (Connection& c : connections)
      if (!c.closing) process(c);
    for (auto it = connections.begin(); it != connections.end();) {
      if (it->closing) {
        close(*it);
        it = connections.erase(it);
      } else {
        ++it;
      }
    }
    if (fds[1].revents & POLLIN) accept_all();
  }
  for (Connection& c : connections) {
    c.closing = "shutdown";
    close(c);
  }
  connections.clear();
}

int TcpServer::Impl::poll_timeout_ms(Clock::time_point now) const {
  std::optional<Clock::time_point> first;
  auto consider = [&](Clock::time_point at) {
    if (!first || at < *first) first = at;
  };
  for (const Connection& c : connections) {
    if (c.held) consider(*c.held);
    if (c.partial) consider(*c.partial + kFrameTimeout);
  }
  if (!first) return -1;
  const auto wait = std::chrono::ceil<std::chrono::milliseconds>(*first - now).count();
  return static_cast<int>(std::clamp<long long>(wait, 0, 60000));
}

void TcpServer::Impl::accept_all() {
  while (true) {
    sockaddr_storage address{};
    socklen_t size = sizeof address;
    const int fd = ::accept4(listen_fd, reinterpret_cast<sockaddr*>(&address), &size,
                             SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;  // EAGAIN: none left (or a connection gone before it was taken)
    ++accepted;
    if (connections.size() >= options.max_clients) {
      ::close(fd);
      ++refused;
      continue;
    }
    modbus_t* ctx = modbus_new_tcp_pi(options.host.c_str(), "0");
    if (ctx == nullptr) {
      ::close(fd);
      continue;
    }
    modbus_set_socket(ctx, fd);
    modbus_set_slave(ctx, options.unit);
    // modbus_reply sleeps the response timeout before flushing a refused request's remains
    // (3.1.6); no request is refused there (RegisterBank::check comes first), and if one were,
    // 1 µs keeps the other connections from waiting on it.
    modbus_set_response_timeout(ctx, 0, 1);
    Connection& c = connections.emplace_back();
    c.fd = fd;
    c.ctx = ctx;
    c.peer = peer_of(address);
    {
      std::lock_guard lock(drop_mutex);
      c.generation = drop_generation;
    }
    ++clients;
    handler.connected(c.peer);
  }
}

void TcpServer::Impl::receive(Connection& c) {
  std::array<std::uint8_t, kReadChunk> chunk{};
  const ssize_t got = ::recv(c.fd, chunk.data(), chunk.size(), 0);
  if (got > 0) {
    c.received.insert(c.received.end(), chunk.begin(), chunk.begin() + got);
    return;
  }
  if (got < 0 && (errno == EAGAIN || errno == EINTR)) return;
  c.closing =
      (got == 0 || errno == ECONNRESET) ? std::string("closed by the client") : errno_text(errno);
  c.counted_dropped = true;
}

void TcpServer::Impl::process(Connection& c) {
  const auto now = Clock::now();
  while (!c.closing) {
    if (c.held) {
      if (now < *c.held) return;
      c.held.reset();
      answer_first(c, kMbapBytes - 1 + ((c.received[4] << 8) | c.received[5]), true);
      continue;
    }
    if (c.received.empty()) {
      c.partial.reset();
      return;
    }
    if (c.received.size() >= kMbapBytes) {
      const int protocol = (c.received[2] << 8) | c.received[3];
      const int length = (c.received[4] << 8) | c.received[5];
      if (protocol != 0 || length < 2 || length > MODBUS_TCP_MAX_ADU_LENGTH - 6) {
        c.closing = "broken frame (protocol id " + std::to_string(protocol) + ", length " +
                    std::to_string(length) + ")";
        c.counted_dropped = true;
        return;
      }
      const std::size_t frame = kMbapBytes - 1 + static_cast<std::size_t>(length);
      if (c.received.size() >= frame) {
        c.partial.reset();
        answer_first(c, frame, false);
        continue;
      }
    }
    if (!c.partial) c.partial = now;
    if (now - *c.partial >= kFrameTimeout) {
      c.closing = "broken frame (unfinished for " +
                  std::to_string(std::chrono::milliseconds(kFrameTimeout).count()) + " ms)";
      c.counted_dropped = true;
    }
    return;
  }
}

// The first frame of `c` (frame_bytes long): held if the handler asks, else answered.
void TcpServer::Impl::answer_first(Connection& c, std::size_t frame_bytes, bool held) {
  // modbus_reply reads a request where its function says; the copy keeps that inside a
  // buffer of the largest frame, zero past this one.
  std::array<std::uint8_t, MODBUS_TCP_MAX_ADU_LENGTH> adu{};
  std::copy_n(c.received.begin(), frame_bytes, adu.begin());
  ServerRequest request(c.ctx, adu.data(), static_cast<int>(frame_bytes), c.peer);
  if (!held) {
    const auto wait = handler.hold(request);
    if (wait && wait->count() > 0) {
      c.held = Clock::now() + *wait;
      return;
    }
    if (!wait) {
      c.received.erase(c.received.begin(), c.received.begin() + static_cast<long>(frame_bytes));
      return;
    }
  }
  c.received.erase(c.received.begin(), c.received.begin() + static_cast<long>(frame_bytes));
  handler.answer(request);
  switch (request.outcome()) {
    case ServerRequest::Outcome::normal:
      ++requests;
      break;
    case ServerRequest::Outcome::exception:
      ++exceptions;
      break;
    case ServerRequest::Outcome::failed:
      // EAGAIN: the peer does not read its replies; a reply half sent cannot be taken back.
      c.closing = request.error() == EAGAIN ? std::string("the client does not read its replies")
                                            : errno_text(request.error());
      c.counted_dropped = true;
      break;
    case ServerRequest::Outcome::unanswered:
      break;
  }
}

void TcpServer::Impl::drop_by_generation() {
  std::lock_guard lock(drop_mutex);
  for (Connection& c : connections) {
    if (!c.closing && c.generation < drop_generation) c.closing = drop_reason;
  }
}

void TcpServer::Impl::close(Connection& c) {
  if (c.counted_dropped) ++dropped;
  handler.disconnected(c.peer, c.closing.value_or("shutdown"));
  modbus_close(c.ctx);
  modbus_free(c.ctx);
  --clients;
}

// === ModbusServer

ModbusServer::ModbusServer(RegisterMap map)
    : bank_(std::make_unique<RegisterBank>(std::move(map))) {}

Result<std::unique_ptr<ModbusServer>> ModbusServer::start(RegisterMap map, ServerOptions options) {
  std::unique_ptr<ModbusServer> server(new ModbusServer(std::move(map)));
  auto tcp = TcpServer::bind(std::move(options), *server);
  if (!tcp) return tl::unexpected(tcp.error());
  server->tcp_ = std::move(*tcp);
  server->tcp_->serve();
  return server;
}

ModbusServer::~ModbusServer() { stop(); }

void ModbusServer::stop() {
  if (tcp_) tcp_->stop();
}

int ModbusServer::port() const { return tcp_->port(); }

std::string ModbusServer::endpoint() const { return tcp_->endpoint(); }

ServerCounters ModbusServer::counters() const { return tcp_->counters(); }

void ModbusServer::on_write(std::function<void(const RequestRange&)> callback) {
  std::lock_guard lock(mutex_);
  on_write_ = std::move(callback);
}

void ModbusServer::answer(ServerRequest& request) {
  RequestRange range;
  std::function<void(const RequestRange&)> written;
  {
    std::lock_guard lock(mutex_);
    if (const auto refused = bank_->check(request.pdu(), range)) {
      request.reply_exception(*refused);
      return;
    }
    // A reply that could not be sent still leaves the write applied.
    request.reply(bank_->mapping());
    if (!range.write) return;
    written = on_write_;
  }
  if (written) written(range);
}

}  // namespace hullform::drivers
