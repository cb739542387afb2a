// hullform device: commissioning from the command line, through the same drivers as the
// daemon: read every register of a device, run a scan, upload and run a heating job.

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "commands.hpp"
#include "hullform/config/cell.hpp"
#include "hullform/drivers/device.hpp"
#include "hullform/drivers/head_job.hpp"
#include "hullform/io/job_file.hpp"
#include "hullform/io/point_file.hpp"

namespace hullform::tools {
namespace {

using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

// Long enough for a real gantry's homing or a scan of the bed.
constexpr milliseconds kMotionTimeout{600000};
constexpr milliseconds kCommandTimeout{10000};
constexpr milliseconds kHeartbeatPeriod{200};

std::atomic<bool> g_interrupted{false};
extern "C" void on_sigint(int) { g_interrupted = true; }

int fail(const char* command, const std::string& message) {
  std::fprintf(stderr, "hullform device %s: error: %s\n", command, message.c_str());
  return kExitBadInput;
}

// A configured device with its map and its link (heartbeat running).
struct Connected {
  config::DeviceConfig device;
  drivers::RegisterMap map;
  std::unique_ptr<drivers::Link> link;
};

Result<Connected> connect(boost::asio::io_context& io, const std::string& cell_file,
                          const std::vector<std::string>& overrides, const std::string& name,
                          bool heartbeat) {
  auto cell = config::load_cell_config(cell_file, overrides);
  if (!cell) return tl::unexpected(cell.error());
  auto device = cell->device(name);
  if (!device) return tl::unexpected(device.error());
  auto map = drivers::load_register_map((*device)->map);
  if (!map) return tl::unexpected(map.error());
  Connected c{**device, std::move(*map), nullptr};
  c.link = std::make_unique<drivers::Link>(io, drivers::link_options(c.device));
  if (heartbeat) {
    if (auto h = drivers::attach_heartbeat(*c.link, c.map, c.device.unit, kHeartbeatPeriod); !h)
      return tl::unexpected(h.error());
  }
  return c;
}

template <typename T>
Result<T> on_device(boost::asio::io_context& io, Connected& c,
                    std::function<Result<T>(drivers::DeviceIo&)> f) {
  auto r = drivers::run_job<T>(io, *c.link, [&c, f](drivers::Session& s) {
    drivers::DeviceIo dev(s, c.map, c.device.unit);
    return f(dev);
  });
  if (!r && r.error().message.find(c.device.endpoint()) == std::string::npos &&
      r.error().message.find(c.link->endpoint()) == std::string::npos)
    return make_error(r.error().code,
                      c.device.name + " at " + c.device.endpoint() + ": " + r.error().message);
  return r;
}

std::string values_text(const drivers::RegisterValue& v) {
  if (v.reg->type == drivers::ValueType::ascii) return "\"" + v.text + "\"";
  std::ostringstream out;
  out.precision(10);
  const std::size_t shown = std::min<std::size_t>(v.numbers.size(), 6);
  for (std::size_t i = 0; i < shown; ++i) out << (i ? " " : "") << v.numbers[i];
  if (v.numbers.size() > shown) out << " ... (" << v.numbers.size() << " values)";
  return out.str();
}

}  // namespace

int run_device_read(const DeviceReadOptions& options) {
  boost::asio::io_context io;
  auto c = connect(io, options.cell_file, options.overrides, options.device, false);
  if (!c) return fail("read", c.error().message);
  auto values = on_device<std::vector<drivers::RegisterValue>>(
      io, *c, [](drivers::DeviceIo& d) -> Result<std::vector<drivers::RegisterValue>> {
        return d.read_all();
      });
  if (!values) return fail("read", values.error().message);
  const bool none = std::none_of(values->begin(), values->end(), [](const auto& v) {
    return v.sample.quality == drivers::Quality::good;
  });
  if (none) {
    return fail("read", c->device.name + " at " + c->device.endpoint() +
                            " does not answer: " + values->front().error);
  }
  if (options.json) {
    nlohmann::ordered_json out;
    out["device"] = c->map.device;
    out["endpoint"] = c->device.endpoint();
    auto regs = nlohmann::ordered_json::array();
    for (const auto& v : *values) {
      nlohmann::ordered_json r;
      r["name"] = v.reg->name;
      r["table"] = drivers::to_string(v.reg->table);
      r["address"] = v.reg->address;
      r["quality"] = drivers::to_string(v.sample.quality);
      if (v.reg->type == drivers::ValueType::ascii) {
        r["text"] = v.text;
      } else if (v.sample.quality == drivers::Quality::good) {
        if (v.numbers.size() == 1)
          r["value"] = v.numbers.front();
        else
          r["values"] = v.numbers;
        if (!v.text.empty()) r["label"] = v.text;
      }
      if (!v.reg->unit.empty()) r["unit"] = v.reg->unit;
      if (!v.error.empty()) r["error"] = v.error;
      regs.push_back(r);
    }
    out["registers"] = regs;
    std::printf("%s\n", out.dump(2).c_str());
    return kExitOk;
  }
  std::printf("%s at %s\n", c->map.device.c_str(), c->device.endpoint().c_str());
  for (const auto& v : *values) {
    std::string shown = v.sample.quality == drivers::Quality::good ? values_text(v) : v.error;
    if (!v.reg->unit.empty() && v.sample.quality == drivers::Quality::good)
      shown += " " + v.reg->unit;
    if (!v.text.empty() && v.reg->type != drivers::ValueType::ascii) shown += " (" + v.text + ")";
    std::printf("  %-24s %-8s %5d  %-4s  %s\n", v.reg->name.c_str(),
                drivers::to_string(v.reg->table), v.reg->address,
                drivers::to_string(v.sample.quality), shown.c_str());
  }
  return kExitOk;
}

int run_device_scan(const DeviceScanOptions& options) {
  const auto started = Clock::now();
  boost::asio::io_context io;
  auto c = connect(io, options.cell_file, options.overrides, "gantry", true);
  if (!c) return fail("scan", c.error().message);
  drivers::ScanArea area{options.area[0], options.area[1],    options.area[2],
                         options.area[3], options.spacing_mm, options.spacing_mm};
  if (!(area.x1_mm > area.x0_mm && area.y1_mm > area.y0_mm))
    return fail("scan", "--area: expected X0,Y0,X1,Y1 with X1 > X0 and Y1 > Y0");
  auto scan = on_device<drivers::ScanResult>(
      io, *c, [&](drivers::DeviceIo& d) -> Result<drivers::ScanResult> {
        if (auto h = drivers::gantry_home(d, kMotionTimeout); !h) return tl::unexpected(h.error());
        return drivers::gantry_scan(d, area, kMotionTimeout);
      });
  if (!scan) return fail("scan", scan.error().message);
  std::vector<geometry::Vec3> points;
  points.reserve(scan->points_mm.size());
  for (const auto& p : scan->points_mm) points.emplace_back(p[0], p[1], p[2]);
  if (auto w = io::write_points_ply(points, options.out_file); !w)
    return fail("scan", w.error().message);
  const double seconds = std::chrono::duration<double>(Clock::now() - started).count();
  std::printf("points %zu, profiles %d, pages %d (re-read %d), seconds %.2f -> %s\n", points.size(),
              scan->profiles, scan->pages, scan->pages_reread, seconds, options.out_file.c_str());
  return kExitOk;
}

namespace {}  // namespace

int run_device_run_job(const DeviceRunJobOptions& options) {
  if (!options.confirm) {
    std::fprintf(stderr,
                 "hullform device run-job: the job heats the plate; add --confirm to run it\n");
    return kExitUsage;
  }
  // Progress is for a person watching (or a pipe): one line at a time.
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  auto job = io::read_job_file(options.job_file);
  if (!job) return fail("run-job", job.error().message);
  boost::asio::io_context io;
  auto c = connect(io, options.cell_file, options.overrides, "head", true);
  if (!c) return fail("run-job", c.error().message);
  auto head = drivers::head_job_of(*job, c->map, options.job_id);
  if (!head) return fail("run-job", head.error().message);
  if (head->passes.empty()) return fail("run-job", options.job_file + ": the job has no passes");
  auto uploaded = on_device<bool>(io, *c, [&](drivers::DeviceIo& d) -> Result<bool> {
    if (auto r = drivers::head_upload(d, *head, kCommandTimeout); !r)
      return tl::unexpected(r.error());
    return true;
  });
  if (!uploaded) return fail("run-job", uploaded.error().message);
  std::printf("uploaded and verified job %u: %zu passes\n", head->job_id, head->passes.size());
  g_interrupted = false;
  // Ctrl-C aborts the job: a handler that only sets a flag, and SIGINT unblocked in case the
  // parent left it blocked.
  struct sigaction action {};
  action.sa_handler = on_sigint;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigset_t interrupt;
  sigemptyset(&interrupt);
  sigaddset(&interrupt, SIGINT);
  pthread_sigmask(SIG_UNBLOCK, &interrupt, nullptr);
  auto start = on_device<drivers::Command>(
      io, *c, [](drivers::DeviceIo& d) { return drivers::head_start(d, 0, 0); });
  if (!start) return fail("run-job", start.error().message);
  const int total = static_cast<int>(head->passes.size());
  std::string last_line;
  auto last_good = Clock::now();
  while (true) {
    if (g_interrupted) {
      auto aborted = on_device<drivers::CommandOutcome>(
          io, *c, [](drivers::DeviceIo& d) { return drivers::head_abort(d, kCommandTimeout); });
      if (!aborted) return fail("run-job", "abort: " + aborted.error().message);
      std::printf("interrupted: job aborted, heater off\n");
      return kExitBadInput;
    }
    auto p = on_device<drivers::HeadProgress>(
        io, *c, [](drivers::DeviceIo& d) { return drivers::head_progress(d); });
    auto outcome = on_device<std::string>(io, *c, [&](drivers::DeviceIo& d) -> Result<std::string> {
      auto r = d.numbers_of({"command_ack_seq", "command_result", "command_reason"});
      if (!r) return tl::unexpected(r.error());
      if (static_cast<std::uint16_t>(r->at("command_ack_seq").front()) != start->seq)
        return std::string("pending");
      const auto& m = d.map();
      const auto result = static_cast<long long>(r->at("command_result").front());
      std::string text = drivers::label_text(**m.get("command_result"), result);
      if (text == "refused" || text == "failed")
        return make_error(
            ErrorCode::DeviceFault,
            "start " + text + ": " +
                drivers::label_text(**m.get("command_reason"),
                                    static_cast<long long>(r->at("command_reason").front())));
      return text;
    });
    if (p) {
      char line[160];
      std::snprintf(line, sizeof line, "pass %d/%d %3.0f%%  %s%s%s", p->pass + 1, total,
                    100 * p->fraction, p->heater_on ? "heater on" : "heater off",
                    p->alarms.empty() ? "" : "  alarm: ", p->alarms.c_str());
      if (line != last_line) std::printf("%s\n", line);
      last_line = line;
      if (!p->alarms.empty()) return fail("run-job", "the head latched an alarm: " + p->alarms);
    }
    if (!outcome) {
      // A link that drops is reconnected by the driver; the start is not resent (the head
      // keeps running it or stops it by its own watchdog), only its progress is read again.
      const bool transient = outcome.error().code == ErrorCode::Unavailable ||
                             outcome.error().code == ErrorCode::Timeout;
      if (!transient || Clock::now() - last_good > kCommandTimeout)
        return fail("run-job", outcome.error().message);
      std::this_thread::sleep_for(milliseconds(200));
      continue;
    }
    last_good = Clock::now();
    if (*outcome == "done") break;
    std::this_thread::sleep_for(milliseconds(200));
  }
  auto final_progress = on_device<drivers::HeadProgress>(
      io, *c, [](drivers::DeviceIo& d) { return drivers::head_progress(d); });
  if (!final_progress) return fail("run-job", final_progress.error().message);
  std::printf("job %u done: %d of %d passes heated\n", head->job_id, final_progress->passes_done,
              total);
  return final_progress->passes_done == total ? kExitOk : kExitBadInput;
}

}  // namespace hullform::tools
