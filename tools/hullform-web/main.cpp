// hullform-web: the cell's status page and Prometheus metrics over HTTP (Boost.Beast). It reads
// hullformd through its control socket only, with the read commands anyone may send (status,
// history, report), and never commands the cell.

#include <sys/socket.h>
#include <sys/time.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>

#include "hullform/daemon/control_server.hpp"
#include "pages.hpp"

namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using nlohmann::json;

constexpr int kExitUsage = 2;
constexpr int kExitListen = 1;
constexpr const char* kDefaultSocket = "/run/hullform/control.sock";
constexpr int kMaxClients = 16;
constexpr int kClientTimeout_s = 10;  // a client that sends nothing for this long is closed
constexpr int kHistoryLimit = 1000;   // cycles counted by /metrics

struct Options {
  std::filesystem::path socket = kDefaultSocket;
  int timeout_ms = 2000;
};

struct Reply {
  http::status status = http::status::ok;
  std::string content_type = "text/html; charset=utf-8";
  std::string body;
};

Reply html(std::string body, http::status status = http::status::ok) {
  return {status, "text/html; charset=utf-8", std::move(body)};
}

Reply plain(http::status status, std::string body) {
  return {status, "text/plain; charset=utf-8", std::move(body) + "\n"};
}

hullform::Result<json> ask(const Options& o, const std::string& command, const json& args = {}) {
  return hullform::daemon::control_request(o.socket, command, args, o.timeout_ms);
}

std::optional<json> cycle_report(const Options& o, const json& status) {
  const json& cycle = status.contains("cycle_id") ? status["cycle_id"] : json();
  if (!cycle.is_number_integer()) return std::nullopt;
  auto report = ask(o, "report", {{"cycle", cycle}});
  if (!report) return std::nullopt;
  return *report;
}

std::string now(const Options& o) {
  auto status = ask(o, "status");
  if (!status) return hullform::web::down_fragment(status.error().message);
  return hullform::web::now_fragment(*status, cycle_report(o, *status));
}

bool all_digits(const std::string& text) {
  return !text.empty() && text.find_first_not_of("0123456789") == std::string::npos;
}

std::string content_type(const std::filesystem::path& file) {
  const std::string ext = file.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  return "text/plain; charset=utf-8";  // yaml, csv, ply: shown, never run
}

// A file of a cycle's folder, read-only: the relative path may not leave the folder the
// daemon names for that cycle (no "..", no absolute path, no link out of it).
Reply cycle_file(const std::filesystem::path& root, const std::string& relative) {
  namespace fs = std::filesystem;
  const fs::path rel(relative);
  if (rel.is_absolute() || relative.find('\0') != std::string::npos)
    return plain(http::status::bad_request, "bad path");
  for (const auto& part : rel)
    if (part == "..") return plain(http::status::bad_request, "bad path: '..'");
  std::error_code ec;
  const fs::path base = fs::canonical(root, ec);
  if (ec) return plain(http::status::not_found, "no folder for this cycle");
  const fs::path file = fs::canonical(base / rel, ec);
  if (ec || !fs::is_regular_file(file, ec)) return plain(http::status::not_found, "no such file");
  const auto [end, ignored] = std::mismatch(base.begin(), base.end(), file.begin(), file.end());
  if (end != base.end()) return plain(http::status::forbidden, "outside the cycle's folder");
  std::ifstream in(file, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return {http::status::ok, content_type(file), text.str()};
}

Reply cycles(const Options& o, const std::string& rest) {
  if (rest.empty()) {
    auto history = ask(o, "history", {{"limit", 100}});
    if (!history) return plain(http::status::service_unavailable, history.error().message);
    return html(hullform::web::history_page(*history));
  }
  const auto slash = rest.find('/');
  const std::string id = rest.substr(0, slash);
  if (!all_digits(id)) return plain(http::status::not_found, "no cycle '" + id + "'");
  auto report = ask(o, "report", {{"cycle", std::stoll(id)}});
  if (!report) {
    const bool missing = report.error().message.find("no cycle") != std::string::npos;
    return plain(missing ? http::status::not_found : http::status::service_unavailable,
                 report.error().message);
  }
  if (slash == std::string::npos)
    return html(hullform::web::report_page(*report, "/cycles/" + id + "/"));
  return cycle_file(report->value("artifacts", ""), rest.substr(slash + 1));
}

Reply route(const Options& o, const std::string& target) {
  const std::string path = target.substr(0, target.find('?'));
  if (path == "/") return html(hullform::web::index_page(now(o)));
  if (path == "/now.html") return html(now(o));
  if (path == "/status.json") {
    auto status = ask(o, "status");
    if (!status)
      return {http::status::service_unavailable, "application/json",
              json{{"error", status.error().message}}.dump() + "\n"};
    return {http::status::ok, "application/json", status->dump() + "\n"};
  }
  if (path == "/metrics") {
    auto status = ask(o, "status");
    std::optional<json> s, h;
    if (status) {
      s = *status;
      if (auto history = ask(o, "history", {{"limit", kHistoryLimit}})) h = *history;
    }
    return {http::status::ok, "text/plain; version=0.0.4; charset=utf-8",
            hullform::web::metrics_text(s, h)};
  }
  if (path == "/cycles" || path == "/cycles/") return cycles(o, "");
  if (path.rfind("/cycles/", 0) == 0) return cycles(o, path.substr(8));
  return plain(http::status::not_found, "not found: " + path);
}

void serve(const Options& o, tcp::socket socket, std::atomic<int>& clients) {
  const timeval timeout{kClientTimeout_s, 0};
  setsockopt(socket.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  setsockopt(socket.native_handle(), SOL_SOCKET, SO_SNDTIMEO, &timeout, sizeof timeout);
  beast::flat_buffer buffer;
  beast::error_code ec;
  for (;;) {
    http::request<http::string_body> request;
    http::read(socket, buffer, request, ec);
    if (ec) break;
    http::response<http::string_body> response;
    response.version(request.version());
    response.set(http::field::server, "hullform-web");
    response.set(http::field::cache_control, "no-store");
    if (request.method() != http::verb::get && request.method() != http::verb::head) {
      response.result(http::status::method_not_allowed);
      response.set(http::field::allow, "GET, HEAD");
      response.set(http::field::content_type, "text/plain");
      response.body() = "hullform-web is read-only: GET or HEAD\n";
    } else {
      Reply reply = route(o, std::string(request.target()));
      response.result(reply.status);
      response.set(http::field::content_type, reply.content_type);
      response.body() = std::move(reply.body);
    }
    response.keep_alive(request.keep_alive());
    response.prepare_payload();
    if (request.method() == http::verb::head) response.body().clear();
    http::write(socket, response, ec);
    if (ec || !response.keep_alive()) break;
  }
  socket.shutdown(tcp::socket::shutdown_both, ec);
  --clients;
}

bool parse_listen(const std::string& text, std::string& host, unsigned short& port) {
  const auto colon = text.rfind(':');
  const std::string port_text = colon == std::string::npos ? text : text.substr(colon + 1);
  host = colon == std::string::npos || colon == 0 ? "127.0.0.1" : text.substr(0, colon);
  if (!all_digits(port_text) || port_text.size() > 5 || std::stoi(port_text) > 65535) return false;
  port = static_cast<unsigned short>(std::stoi(port_text));
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hullform-web: the cell's status page and metrics, read from hullformd's socket"};
  Options options;
  std::string listen = "127.0.0.1:8080";
  std::string socket = kDefaultSocket;
  app.add_option("--socket", socket, "hullformd's control socket")->capture_default_str();
  app.add_option("--listen", listen, "HOST:PORT to serve on (port 0: pick one and print it)")
      ->capture_default_str();
  app.add_option("--timeout-ms", options.timeout_ms, "how long to wait for hullformd's answer")
      ->capture_default_str()
      ->check(CLI::Range(1, 60000));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  }
  options.socket = socket;
  std::string host;
  unsigned short port = 0;
  if (!parse_listen(listen, host, port)) {
    std::fprintf(stderr, "hullform-web: --listen '%s': expected HOST:PORT\n", listen.c_str());
    return kExitUsage;
  }
  asio::io_context io;
  tcp::acceptor acceptor(io);
  beast::error_code ec;
  const auto address = asio::ip::make_address(host, ec);
  if (ec) {
    std::fprintf(stderr, "hullform-web: --listen '%s': %s\n", listen.c_str(), ec.message().c_str());
    return kExitUsage;
  }
  const tcp::endpoint where(address, port);
  acceptor.open(where.protocol(), ec);
  if (!ec) acceptor.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) acceptor.bind(where, ec);
  if (!ec) acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) {
    std::fprintf(stderr, "hullform-web: cannot listen on %s: %s\n", listen.c_str(),
                 ec.message().c_str());
    return kExitListen;
  }
  const tcp::endpoint bound = acceptor.local_endpoint();
  std::printf("%s\n",
              json{{"listen", bound.address().to_string() + ":" + std::to_string(bound.port())}}
                  .dump()
                  .c_str());
  std::fflush(stdout);
  std::atomic<int> clients{0};
  for (;;) {
    tcp::socket peer(io);
    acceptor.accept(peer, ec);
    if (ec) continue;
    if (clients >= kMaxClients) {
      peer.close(ec);  // a flood of clients never starves the host of threads
      continue;
    }
    ++clients;
    std::thread(serve, std::cref(options), std::move(peer), std::ref(clients)).detach();
  }
}
