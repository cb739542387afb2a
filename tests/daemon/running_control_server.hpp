#pragma once
// A control server on an io_context of its own thread, as the daemon runs it, for the tests that
// talk to it from outside (raw sockets, control_request, the hullformctl binary).

#include <gtest/gtest.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/post.hpp>
#include <memory>
#include <thread>

#include "hullform/daemon/control_server.hpp"

namespace hullform::daemon::test {

class RunningControlServer {
 public:
  /// Listens at once; a failure to listen fails the test that made it.
  RunningControlServer(const ControlServerOptions& options, ControlHandler handler) {
    auto server = ControlServer::listen(io_, options, std::move(handler));
    EXPECT_TRUE(server) << server.error().message;
    if (server) server_ = std::move(*server);
    thread_ = std::thread([this] { io_.run(); });
  }
  RunningControlServer(const RunningControlServer&) = delete;
  RunningControlServer& operator=(const RunningControlServer&) = delete;
  ~RunningControlServer() {
    boost::asio::post(io_, [this] {
      if (server_) server_->close();
    });
    work_.reset();
    thread_.join();
  }

  [[nodiscard]] bool listening() const { return server_ != nullptr; }

 private:
  boost::asio::io_context io_;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work_ =
      boost::asio::make_work_guard(io_);
  std::unique_ptr<ControlServer> server_;
  std::thread thread_;
};

}  // namespace hullform::daemon::test
