#pragma once
/// \file
/// Modbus TCP servers. TcpServer is the connections side: one thread polls the listening socket
/// and every connection, each connection has its own libmodbus context, and a RequestHandler
/// answers the requests through it. ModbusServer is a TcpServer over a RegisterBank shared with
/// its owner: what hullformd serves to the cell PLC. The simulated cell's devices are
/// TcpServers with handlers of their own (their fault actions).
///
/// Requests are framed by their MBAP header from what has arrived, never by a blocking read:
/// libmodbus's modbus_receive waits for the rest of a frame (up to its byte timeout), which on
/// one thread for every connection would stall the others behind a half frame. Replies go out
/// through modbus_reply / modbus_reply_exception on non-blocking sockets; a peer that does not
/// read them is closed, never waited for.

#include <modbus/modbus.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>

#include "hullform/core/result.hpp"
#include "hullform/drivers/register_bank.hpp"
#include "hullform/drivers/register_map.hpp"

namespace hullform::drivers {

struct ServerOptions {
  std::string host = "127.0.0.1";
  int port = 0;                 // 0 = a free port
  std::size_t max_clients = 8;  // more connections are accepted and closed at once
  int unit = 1;                 // informational; TCP servers answer any unit id (as libmodbus does)
};

struct ServerCounters {
  std::uint64_t connections = 0;  // accepted since start (those refused for max_clients too)
  std::uint64_t requests = 0;     // answered normally
  std::uint64_t exceptions = 0;   // answered with an exception
  std::uint64_t dropped = 0;      // connections closed on a broken frame or by the peer
  std::uint64_t refused = 0;      // connections closed at once: max_clients were open
  std::size_t clients = 0;        // open now
};

/// One request as received (the MBAP header, then the PDU) and the connection's libmodbus
/// context that answers it. A serial server that receives for itself builds one too, so one
/// handler serves both.
class ServerRequest {
 public:
  ServerRequest(modbus_t* ctx, std::uint8_t* adu, int length, const std::string& peer);

  /// The whole frame, writable (a fault may garble what the reply copies).
  [[nodiscard]] std::span<std::uint8_t> adu() { return {adu_, static_cast<std::size_t>(length_)}; }
  /// The function code and its data, without the transport header.
  [[nodiscard]] std::span<const std::uint8_t> pdu() const;
  [[nodiscard]] int header_length() const { return header_; }
  [[nodiscard]] const std::string& peer() const { return peer_; }

  /// Answers from `mapping` (modbus_reply). False when the reply could not be sent.
  bool reply(modbus_mapping_t* mapping);
  /// Answers with exception `code` (modbus_reply_exception).
  bool reply_exception(int code);

  enum class Outcome { unanswered, normal, exception, failed };
  [[nodiscard]] Outcome outcome() const { return outcome_; }
  /// errno of a failed reply.
  [[nodiscard]] int error() const { return error_; }

 private:
  modbus_t* ctx_;
  std::uint8_t* adu_;
  int length_;
  int header_;
  const std::string& peer_;
  Outcome outcome_ = Outcome::unanswered;
  int error_ = 0;
};

/// What a TcpServer asks of whoever owns the registers; called on the server thread only.
class RequestHandler {
 public:
  virtual ~RequestHandler() = default;
  /// When a request arrives: how long to hold it before answer() (the connection's later
  /// requests wait behind it; the other connections do not). nullopt: it is never answered and
  /// the connection stays open, as with a device that has frozen.
  virtual std::optional<std::chrono::milliseconds> hold(const ServerRequest& /*request*/) {
    return std::chrono::milliseconds(0);
  }
  /// Answers through request.reply or request.reply_exception (or leaves it unanswered).
  virtual void answer(ServerRequest& request) = 0;
  virtual void connected(const std::string& /*peer*/) {}
  virtual void disconnected(const std::string& /*peer*/, const std::string& /*reason*/) {}
};

/// The connections side of a Modbus TCP server, on its own thread.
class TcpServer {
 public:
  /// Binds and listens; connections queue until serve(). Unavailable naming host:port when it
  /// cannot bind, InvalidConfig for a host libmodbus cannot use. `handler` outlives the server.
  [[nodiscard]] static Result<std::unique_ptr<TcpServer>> bind(ServerOptions options,
                                                               RequestHandler& handler);
  ~TcpServer();  // stop()
  TcpServer(const TcpServer&) = delete;
  TcpServer& operator=(const TcpServer&) = delete;

  /// Starts the server thread (once).
  void serve();
  /// Closes every connection (reason "shutdown") and the listening socket, joins.
  void stop();
  /// Closes the connections open now, from any thread; returns at once. `reason` goes to
  /// RequestHandler::disconnected.
  void drop_connections(const std::string& reason);

  [[nodiscard]] int port() const;
  [[nodiscard]] std::string endpoint() const;
  [[nodiscard]] ServerCounters counters() const;

 private:
  struct Impl;
  explicit TcpServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// A Modbus TCP server over a RegisterBank, on its own thread (poll over the listening socket and
/// every connection, one libmodbus context per connection; a slow or broken client never stalls
/// the others). The bank is shared with the owner under one mutex.
class ModbusServer final : private RequestHandler {
 public:
  /// Binds and starts serving. Unavailable naming host:port when it cannot bind.
  [[nodiscard]] static Result<std::unique_ptr<ModbusServer>> start(RegisterMap map,
                                                                   ServerOptions options);
  ~ModbusServer() override;  // stop()
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  /// Closes every connection and the listening socket, joins.
  void stop();
  [[nodiscard]] int port() const;              // as bound
  [[nodiscard]] std::string endpoint() const;  // "127.0.0.1:1503"
  /// Runs f(bank) under the bank's lock (the owner's reads and writes of its registers).
  template <typename F>
  auto with_bank(F&& f) {
    std::lock_guard lock(mutex_);
    return f(*bank_);
  }
  /// Called on the server thread after a client's write has been applied (outside the lock),
  /// with the request's range: the owner posts it to its io_context. Set before traffic matters.
  void on_write(std::function<void(const RequestRange&)> callback);
  [[nodiscard]] ServerCounters counters() const;

 private:
  explicit ModbusServer(RegisterMap map);
  void answer(ServerRequest& request) override;

  std::mutex mutex_;  // the bank and on_write_
  std::unique_ptr<RegisterBank> bank_;
  std::function<void(const RequestRange&)> on_write_;
  std::unique_ptr<TcpServer> tcp_;
};

}  // namespace hullform::drivers
