#include "service.hpp"

#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <boost/asio/post.hpp>
#include <cmath>
#include <cstdlib>
#include <fstream>

#include "hullform/cycle_report/cycle_page.hpp"
#include "hullform/cycle_report/iteration.hpp"
#include "hullform/io/process_model_file.hpp"
#include "hullform/io/surface_file.hpp"

namespace hullform::daemon {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

// A device counts as lost after this many polls in a row went unanswered (about 1.5 s at the
// monitor's pace): one dropped reply is a link's ordinary life, not an alarm.
constexpr int kPollsBeforeLost = 6;
constexpr auto kMonitorPeriod = std::chrono::milliseconds(250);
constexpr auto kHeartbeatPeriod = std::chrono::milliseconds(200);
// The longest gap between two head readings over which a heater seen on counts as on.
constexpr auto kHeaterGapMax = kPollsBeforeLost * kMonitorPeriod;

// plc.yaml's command_result and command_reason codes.
constexpr int kResultDone = 2, kResultRefused = 3;
constexpr int kReasonUnknown = 1, kReasonState = 2, kReasonNoDesign = 3, kReasonInterlock = 4,
              kReasonDevice = 5, kReasonMode = 6, kReasonInterrupted = 7;
// head.yaml's command_result codes.
constexpr int kHeadRefused = 3, kHeadFailed = 4;

constexpr const char* kAlarmNames[] = {"e-stop",
                                       "plc heartbeat lost",
                                       "gantry link lost",
                                       "heating head link lost",
                                       "gantry alarm",
                                       "heating head alarm",
                                       "heater permission lost during a pass",
                                       "plate missing",
                                       "scan failed",
                                       "planning failed",
                                       "turn-over timed out",
                                       "compare ambiguous"};

int phase_code(Phase phase) { return static_cast<int>(phase); }

bool cycle_active(State s) {
  return s == State::Starting || s == State::Execute || s == State::Completing ||
         s == State::Holding || s == State::Held || s == State::Unholding;
}

// A map's label ("idle, no job") begins with `word`.
bool starts_with_word(std::string_view label, std::string_view word) {
  return label.substr(0, word.size()) == word &&
         (label.size() == word.size() || label[word.size()] == ',' || label[word.size()] == ' ');
}

// The head's progress and state, read in as few requests as the map allows.
Result<HeadReading> read_head(drivers::DeviceIo& io) {
  auto p = io.numbers_of({"state", "alarm_word", "command_ack_seq", "command_result",
                          "command_reason", "run_job_id", "run_pass_index", "run_fraction",
                          "last_done_pass", "interrupted_pass", "interrupted_fraction"});
  if (!p) return tl::unexpected(p.error());
  auto heater = io.bit("heater_on");
  if (!heater) return tl::unexpected(heater.error());
  const auto value = [&](const char* name) { return p->at(name).front(); };
  const auto pass_or_none = [&](const char* name) -> std::optional<int> {
    const int v = static_cast<int>(value(name));
    return v == 65535 ? std::nullopt : std::optional<int>(v);
  };
  HeadReading r;
  r.progress.run_job_id = static_cast<std::uint32_t>(value("run_job_id"));
  r.progress.run_pass_index = static_cast<int>(value("run_pass_index"));
  r.progress.run_fraction = value("run_fraction");
  r.progress.last_done_pass = pass_or_none("last_done_pass");
  r.progress.interrupted_pass = pass_or_none("interrupted_pass");
  r.progress.interrupted_fraction = value("interrupted_fraction");
  r.progress.heater_on = *heater;
  const drivers::RegisterMap& map = io.map();
  r.state = drivers::label_text(**map.get("state"), static_cast<long long>(value("state")));
  r.alarm_word = static_cast<std::uint16_t>(value("alarm_word"));
  r.command_ack_seq = static_cast<std::uint16_t>(value("command_ack_seq"));
  r.command_result = static_cast<int>(value("command_result"));
  r.command_reason = static_cast<int>(value("command_reason"));
  r.reason_text = drivers::label_text(**map.get("command_reason"), r.command_reason);
  return r;
}

// A file replaced whole or not at all: written beside, flushed, renamed.
Result<void> write_atomically(const std::filesystem::path& file, const std::string& text) {
  const auto temporary = file.string() + ".tmp";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) return make_error(ErrorCode::IoError, temporary + ": cannot write");
  }
  std::error_code ec;
  std::filesystem::rename(temporary, file, ec);
  if (ec) return make_error(ErrorCode::IoError, file.string() + ": " + ec.message());
  return {};
}

// Crash testing: HULLFORMD_KILL_AT=journalled|commanded|running|done makes the daemon kill
// itself with SIGKILL at that point of the first pass it reaches it on (the scenario tests'
// kill -9 at each pass phase, which no outside timing can hit reliably).
void kill_at(const char* point) {
  static const char* wanted = std::getenv("HULLFORMD_KILL_AT");
  if (wanted != nullptr && std::string_view(wanted) == point) {
    spdlog::default_logger()->flush();
    ::kill(::getpid(), SIGKILL);
  }
}

}  // namespace

std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

namespace {

std::vector<geometry::Vec3> points_of(const drivers::ScanResult& scan) {
  std::vector<geometry::Vec3> out;
  out.reserve(scan.points_mm.size());
  for (const auto& p : scan.points_mm) out.emplace_back(p[0], p[1], p[2]);
  return out;
}

}  // namespace

std::string_view name(Alarm alarm) { return kAlarmNames[static_cast<int>(alarm)]; }

StopCause stop_cause(cycle::StopReason reason) {
  switch (reason) {
    case cycle::StopReason::WithinTolerance:
      return {1, std::string(cycle::to_string(reason))};
    case cycle::StopReason::BudgetSpent:
      return {2, std::string(cycle::to_string(reason))};
    case cycle::StopReason::NoProgress:
      return {3, std::string(cycle::to_string(reason))};
    case cycle::StopReason::OperatorStop:
      return {4, std::string(cycle::to_string(reason))};
  }
  return {0, ""};
}
StopCause plc_stop() { return {5, "stopped by the PLC"}; }
StopCause alarm_or_abort(std::string_view why) { return {6, "aborted: " + std::string(why)}; }

// === Set-up

Service::Service(boost::asio::io_context& io, config::CellConfig cell, ServiceOptions options)
    : io_(io),
      cell_(std::move(cell)),
      options_(std::move(options)),
      tick_timer_(io),
      flow_timer_(io) {}

Service::~Service() {
  worker_.join();
  if (plc_) plc_->stop();
}

double Service::now_unix_s() const {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

template <typename T>
void Service::on_device(DeviceLink& device, std::function<Result<T>(drivers::DeviceIo&)> op,
                        std::function<void(Result<T>)> done) {
  const drivers::RegisterMap* map = &device.map;
  const int unit = device.unit;
  device.link->submit<T>(
      [map, unit, op = std::move(op)](drivers::Session& session) {
        drivers::DeviceIo io(session, *map, unit);
        return op(io);
      },
      std::move(done));
}

template <typename T>
void Service::on_worker(std::function<Result<T>()> work, std::function<void(Result<T>)> done) {
  boost::asio::post(worker_, [this, work = std::move(work), done = std::move(done)] {
    Result<T> result = work();
    boost::asio::post(io_, [done, r = std::move(result)]() mutable { done(std::move(r)); });
  });
}

template <typename F>
auto Service::guarded(F f) {
  return [this, flow = flow_, f = std::move(f)](auto&&... args) mutable {
    if (flow != flow_ || shutting_down_) return;
    f(std::forward<decltype(args)>(args)...);
  };
}

Result<void> Service::open() {
  auto store = Store::open(cell_.store.dir);
  if (!store) return tl::unexpected(store.error());
  store_.emplace(std::move(*store));
  auto open_cycle = store_->open_cycle();
  if (!open_cycle) return tl::unexpected(open_cycle.error());
  if (*open_cycle) {
    interrupted_cycle_ = (*open_cycle)->id;
    spdlog::warn("cycle {} of plate {} was interrupted: it waits for an operator (resume, or stop)",
                 (*open_cycle)->id, (*open_cycle)->plate_id);
  }
  if (!cell_.cycle.process_model.empty()) {
    auto model = io::read_process_model(cell_.cycle.process_model);
    if (!model) return tl::unexpected(model.error());
    base_model_ = *model;
  }

  for (auto* device : {&gantry_, &head_}) {
    device->name = device == &gantry_ ? "gantry" : "head";
    if (auto opened = open_device(*device, cell_); !opened) return opened;
  }
  if (cell_.plc) {
    auto plc = PlcInterface::start(*cell_.plc, kSoftwareVersion);
    if (!plc) return tl::unexpected(plc.error());
    plc_ = std::move(*plc);
    spdlog::info("PLC registers served on {}", plc_->endpoint());
  }
  ControlServerOptions control;
  control.socket = cell_.control.socket;
  control.operators_group = cell_.control.operators_group;
  control.read_commands = {"status", "history", "report"};
  auto server = ControlServer::listen(
      io_, control, [this](const std::string& command, const json& args, const Peer& peer) {
        return on_control(command, args, peer);
      });
  if (!server) return tl::unexpected(server.error());
  control_ = std::move(*server);
  spdlog::info("control socket {}; store {}; state {}", cell_.control.socket.string(),
               store_->file().string(), name(machine_.state()));
  event("started", {{"state", name(machine_.state())}});
  tick();
  poll_devices();
  return {};
}

Result<void> Service::open_device(DeviceLink& device, const config::CellConfig& cell) {
  auto configured = cell.device(device.name);
  if (!configured) return tl::unexpected(configured.error());
  auto map = drivers::load_register_map((*configured)->map);
  if (!map) return tl::unexpected(map.error());
  // The old link's thread joins before its map goes: its jobs read the map by address.
  if (device.link) device.link->stop();
  device.map = std::move(*map);
  device.map_text = read_text((*configured)->map);
  device.unit = (*configured)->unit;
  device.link = std::make_unique<drivers::Link>(io_, drivers::link_options(**configured));
  device.live = false;
  device.failures = 0;
  device.activity_at = {};
  return drivers::attach_heartbeat(*device.link, device.map, device.unit, kHeartbeatPeriod);
}

// === Commands

Result<json> Service::on_control(const std::string& command_name, const json& args,
                                 const Peer& peer) {
  // A request's arguments of the wrong JSON type are the client's error, not the daemon's.
  try {
    return control(command_name, args, peer);
  } catch (const json::exception& e) {
    return make_error(ErrorCode::InvalidInput, command_name + ": bad arguments: " + e.what());
  }
}

Result<json> Service::control(const std::string& command_name, const json& args, const Peer& peer) {
  if (command_name == "status") return status();
  if (command_name == "history") return history(args);
  if (command_name == "report") return report(args);
  std::optional<Refusal> refused;
  if (command_name == "resume") {
    refused = resume();
  } else {
    const auto cmd = command_from_name(command_name);
    if (!cmd) return make_error(ErrorCode::InvalidInput, "unknown command '" + command_name + "'");
    refused = command(*cmd, Source::Operator, args);
  }
  if (refused) return make_error(ErrorCode::WrongState, refused->message);
  spdlog::info("{} by uid {} (pid {})", command_name, peer.uid, peer.pid);
  return status();
}

std::optional<Refusal> Service::command(Command cmd, Source source, const json& args) {
  const State from = machine_.state();
  if (!target(from, cmd)) return Refusal{kReasonState, refusal(from, cmd)};
  if (cmd == Command::Start) {
    if (auto refused = check_start(args, source)) return refused;
  }
  if (cmd == Command::Reset || cmd == Command::Clear) {
    if (plc_ && plc_ever_seen_ && !plc_in_.estop_ok)
      return Refusal{kReasonInterlock, "the e-stop chain is open: close it before a reset"};
    if (plc_ && !plc_fresh()) return Refusal{kReasonInterlock, "the PLC's heartbeat is not fresh"};
  }
  if (cmd == Command::Stop)
    stop_requested_ =
        source == Source::Plc ? plc_stop() : stop_cause(cycle::StopReason::OperatorStop);
  if (cmd == Command::Abort)
    stop_requested_ = alarm_or_abort(source == Source::Plc ? "by the PLC" : "by the operator");
  auto moved = machine_.apply(cmd);
  if (!moved) return Refusal{kReasonState, moved.error().message};
  event("command",
        {{"command", name(cmd)}, {"source", source == Source::Plc ? "plc" : "operator"}});
  enter(*moved);
  return std::nullopt;
}

std::optional<Refusal> Service::check_start(const json& args, Source source) {
  if (interrupted_cycle_)
    return Refusal{kReasonInterrupted,
                   "cycle " + std::to_string(*interrupted_cycle_) +
                       " was interrupted: resume it or stop it before a new start"};
  json start = args;
  if (source == Source::Plc) {
    if (plc_ever_seen_ && plc_in_.unit_mode != 1)
      return Refusal{kReasonMode, "the PLC's unit mode is not production"};
    auto plate = config::load_plate_design(cell_.designs_dir, plc_in_.plate_id);
    if (!plate) return Refusal{kReasonNoDesign, plate.error().message};
    start = {{"plate_id", plate->plate_id}, {"design", plate->design.string()}};
    if (plate->thickness_mm) start["thickness_mm"] = *plate->thickness_mm;
  }
  const std::string plate_id = start.value("plate_id", std::string());
  if (auto ok = config::check_plate_id(plate_id); !ok)
    return Refusal{kReasonNoDesign, ok.error().message};
  if (start.value("design", std::string()).empty())
    return Refusal{kReasonNoDesign, "start needs a design file"};
  if (!gantry_.live || !head_.live)
    return Refusal{kReasonDevice, std::string(!gantry_.live ? "the gantry" : "the heating head") +
                                      " does not answer"};
  if (plc_) {
    if (!plc_fresh()) return Refusal{kReasonInterlock, "the PLC's heartbeat is not fresh"};
    if (!plc_in_.estop_ok) return Refusal{kReasonInterlock, "the e-stop chain is open"};
    if (!plc_in_.plate_present) return Refusal{kReasonInterlock, "no plate on the bed"};
  }
  pending_start_ = std::move(start);
  return std::nullopt;
}

std::optional<Refusal> Service::resume() {
  if (!interrupted_cycle_) return Refusal{kReasonState, "no interrupted cycle waits"};
  if (machine_.state() != State::Idle)
    return Refusal{kReasonState, "resume is accepted in Idle only (now " +
                                     std::string(name(machine_.state())) + "): reset first"};
  if (!reconciled_)
    return Refusal{kReasonDevice,
                   "the heating head has not been reached yet to settle the interrupted passes"};
  if (!gantry_.live || !head_.live) return Refusal{kReasonDevice, "a device does not answer"};
  auto record = store_->cycle(*interrupted_cycle_);
  if (!record || !*record)
    return Refusal{kReasonState, "the interrupted cycle is not in the store"};
  pending_start_ = {{"plate_id", (*record)->plate_id},
                    {"design", (*record)->design},
                    {"thickness_mm", (*record)->thickness_mm},
                    {"resume_cycle", (*record)->id}};
  auto moved = machine_.apply(Command::Start);
  if (!moved) return Refusal{kReasonState, moved.error().message};
  event("command", {{"command", "resume"}, {"cycle_id", (*record)->id}});
  enter(*moved);
  return std::nullopt;
}

void Service::enter(State state) {
  spdlog::info("state {}", name(state));
  event("state", {{"state", name(state)}});
  publish();
  if (state == State::Complete || state == State::Stopped || state == State::Aborted)
    log_link_counters();
  switch (state) {
    case State::Starting:
      starting(pending_start_, pending_start_.contains("resume_cycle"));
      break;
    case State::Holding:
      holding();
      break;
    case State::Unholding:
      unholding();
      break;
    case State::Stopping:
      stopping(stop_requested_.value_or(stop_cause(cycle::StopReason::OperatorStop)));
      break;
    case State::Aborting:
      aborting(stop_requested_.value_or(alarm_or_abort("an alarm")));
      break;
    case State::Resetting:
      resetting();
      break;
    case State::Clearing:
      clearing();
      break;
    case State::Execute:
      // From Starting or Unholding: an iteration begins with a fresh scan.
      begin_iteration();
      break;
    default:
      break;
  }
}

void Service::log_link_counters() const {
  for (const DeviceLink* d : {&gantry_, &head_}) {
    const drivers::LinkCounters c = d->link->counters();
    spdlog::info(
        "{} link {}: {} requests, {} answered, {} timeouts, {} transport / {} protocol / {} "
        "device errors, {} reconnects, p99 {:.1f} ms",
        d->name, d->link->endpoint(), c.requests, c.good, c.timeouts, c.transport_errors,
        c.protocol_errors, c.device_errors, c.reconnects, c.latency_p99_ms);
  }
  if (plc_) {
    const drivers::ServerCounters c = plc_->counters();
    spdlog::info("PLC server {}: {} connections, {} requests, {} exceptions", plc_->endpoint(),
                 c.connections, c.requests, c.exceptions);
  }
}

void Service::complete_acting() {
  auto moved = machine_.complete_acting();
  if (!moved) {
    spdlog::error("{}", moved.error().message);
    return;
  }
  enter(*moved);
}

// === The cycle

void Service::starting(json args, bool resuming) {
  const std::string design = args.value("design", std::string());
  const double thickness_mm = args.value("thickness_mm", 0.0);
  ++flow_;
  auto prepared = [design, thickness_mm]() -> Result<std::shared_ptr<cycle::PreparedPlate>> {
    auto surface = io::read_surface(design);
    if (!surface) return tl::unexpected(surface.error());
    cycle::PlateOptions options;
    if (thickness_mm > 0) options.thickness_mm = thickness_mm;
    auto plate = cycle::prepare_plate(surface->surface, options);
    if (!plate) return tl::unexpected(plate.error());
    return std::make_shared<cycle::PreparedPlate>(std::move(*plate));
  };
  on_worker<std::shared_ptr<cycle::PreparedPlate>>(
      prepared,
      guarded([this, args, resuming](Result<std::shared_ptr<cycle::PreparedPlate>> plate) {
        if (!plate) {
          latch(Alarm::PlanningFailed, "preparing the design: " + plate.error().message);
          stop_requested_ = alarm_or_abort("the design could not be prepared");
          enter(machine_.abort_on_fault());
          return;
        }
        CycleRun run;
        run.plate_id = args.value("plate_id", std::string());
        run.design = args.value("design", std::string());
        run.thickness_mm = (*plate)->thickness_mm();
        run.plate = *plate;
        if (base_model_) run.state.model = *base_model_;
        if (resuming) {
          run.cycle_id = args.at("resume_cycle").get<std::int64_t>();
        } else {
          auto id = store_->begin_cycle(run.plate_id, run.design, run.thickness_mm, now_unix_s());
          if (!id) {
            spdlog::error("{}", id.error().message);
            enter(machine_.abort_on_fault());
            return;
          }
          run.cycle_id = *id;
        }
        run.dir = cell_.store.dir / "cycles" / std::to_string(run.cycle_id);
        std::error_code ec;
        std::filesystem::create_directories(run.dir, ec);
        if (resuming) {
          // The state the cycle saved after its last step: the model as calibrated, the side
          // up, the next scan's index; the interrupted job is never calibrated on.
          std::ifstream in(run.dir / "state.json");
          const json saved = json::parse(in, nullptr, false);
          if (saved.is_object()) {
            run.state.iteration = saved.value("iteration", 0);
            run.state.flipped = saved.value("flipped", false);
          }
          if (auto model = io::read_process_model(run.dir / "model.yaml")) run.state.model = *model;
          auto iterations = store_->iterations(run.cycle_id);
          if (iterations) {
            for (const auto& it : *iterations) run.history.push_back({it.max_mm, it.rms_mm, 0});
          }
          interrupted_cycle_.reset();
        }
        run_ = std::move(run);
        last_stop_.reset();
        last_figures_.reset();
        last_within_ = false;
        // A new cycle's cycle_started is the store's, in the transaction that begins it.
        if (resuming)
          event("cycle_resumed", {{"cycle_id", run_->cycle_id},
                                  {"plate_id", run_->plate_id},
                                  {"design", run_->design}});
        on_device<drivers::CommandOutcome>(
            gantry_,
            [timeout = options_.command_timeout](drivers::DeviceIo& io) {
              return drivers::gantry_home(io, timeout);
            },
            guarded([this](Result<drivers::CommandOutcome> homed) {
              if (!homed) {
                latch(Alarm::GantryAlarm, "homing: " + homed.error().message);
                stop_requested_ = alarm_or_abort("the gantry did not home");
                enter(machine_.abort_on_fault());
                return;
              }
              complete_acting();  // Starting -> Execute
            }));
      }));
}

void Service::begin_iteration() {
  if (!run_) return;
  if (plc_ && !plc_in_.plate_present) {
    latch(Alarm::PlateMissing, "no plate on the bed before the scan");
    enter(*machine_.apply(Command::Hold));
    return;
  }
  phase_ = Phase::Scanning;
  publish();
  spdlog::info("cycle {} iteration {}: scanning", run_->cycle_id, run_->state.iteration);
  const config::ScanConfig& s = cell_.scan;
  const drivers::ScanArea area{s.area_mm[0], s.area_mm[1],      s.area_mm[2],
                               s.area_mm[3], s.line_spacing_mm, s.point_spacing_mm};
  on_device<drivers::ScanResult>(
      gantry_,
      [area, timeout = std::chrono::duration_cast<std::chrono::milliseconds>(options_.scan_timeout),
       home_timeout =
           options_.command_timeout](drivers::DeviceIo& io) -> Result<drivers::ScanResult> {
        // A gantry that lost its reference (a power cycle) is homed again before it scans.
        auto homed = io.bit("homed");
        if (!homed) return tl::unexpected(homed.error());
        if (!*homed) {
          if (auto h = drivers::gantry_home(io, home_timeout); !h) return tl::unexpected(h.error());
        }
        return drivers::gantry_scan(io, area, timeout);
      },
      guarded([this](Result<drivers::ScanResult> scan) { after_scan(std::move(scan)); }));
}

void Service::after_scan(Result<drivers::ScanResult> scan) {
  if (!scan) {
    latch(Alarm::ScanFailed, scan.error().message);
    enter(*machine_.apply(Command::Hold));
    return;
  }
  phase_ = Phase::Comparing;
  publish();
  auto points = std::make_shared<std::vector<geometry::Vec3>>(points_of(*scan));
  spdlog::info("cycle {} iteration {}: {} points in {} profiles ({} pages re-read); comparing",
               run_->cycle_id, run_->state.iteration, points->size(), scan->profiles,
               scan->pages_reread);
  cycle::CycleOptions options;
  options.tolerance = {cell_.cycle.tolerance_max_mm, cell_.cycle.tolerance_rms_mm};
  options.max_iterations = cell_.cycle.max_iterations;
  options.scanner_noise_mm = cell_.scan.noise_mm;
  options.plate_id = run_->plate_id;
  auto plate = run_->plate;
  const cycle::CycleState state = run_->state;
  on_worker<cycle::StepResult>(
      [plate, state, points, options] { return cycle::step(*plate, state, *points, options); },
      guarded([this, points](Result<cycle::StepResult> step) {
        after_step(std::move(step), *points);
      }));
}

void Service::after_step(Result<cycle::StepResult> stepped, std::vector<geometry::Vec3> scan) {
  if (!stepped) {
    latch(Alarm::PlanningFailed, stepped.error().message);
    enter(*machine_.apply(Command::Hold));
    return;
  }
  auto step = std::make_shared<cycle::StepResult>(std::move(*stepped));
  const cycle::ShapeFigures& figures = step->comparison.acceptance.least_squares;
  const cycle::ShapeFigures judged = step->comparison.acceptance.accepted.value_or(figures);
  last_figures_ = judged;
  last_within_ = step->within_tolerance();
  last_iteration_ = step->iteration;
  run_->history.push_back(figures);
  if (auto recorded = store_->record_iteration(
          {run_->cycle_id, step->iteration, judged.max_mm, judged.rms_mm, now_unix_s()});
      !recorded)
    spdlog::error("{}", recorded.error().message);
  // The artifacts are written on the worker, in iteration order, while the cell goes on.
  auto row = cycle_report::row_of(*run_->plate, *step, scan.size(), cell_.cycle.tolerance_max_mm);
  spdlog::info("{}", cycle_report::table_row(row));
  event("iteration", json::parse(cycle_report::row_json(row).dump()));
  {
    auto plate = run_->plate;
    auto points = std::make_shared<std::vector<geometry::Vec3>>(std::move(scan));
    cycle_report::ArtifactNames names{std::filesystem::path(run_->design).filename().string(),
                                      run_->plate_id + " scan " + std::to_string(step->iteration),
                                      cell_.cycle.tolerance_max_mm};
    const auto dir = run_->dir;
    on_worker<std::filesystem::path>(
        [dir, plate, step, points, row, names] {
          return cycle_report::write_iteration_artifacts(dir, *plate, *step, *points, row, names);
        },
        [](Result<std::filesystem::path> written) {
          if (!written) spdlog::error("iteration artifacts: {}", written.error().message);
        });
  }
  if (step->outcome == cycle::StepOutcome::WithinTolerance) {
    finish(stop_cause(cycle::StopReason::WithinTolerance));
    return;
  }
  if (step->outcome == cycle::StepOutcome::BudgetSpent) {
    finish(stop_cause(cycle::StopReason::BudgetSpent));
    return;
  }
  if (cycle::no_progress(run_->history)) {
    finish(stop_cause(cycle::StopReason::NoProgress));
    return;
  }
  if (cell_.cycle.hold_on_ambiguous_compare && step->comparison.registration.ambiguous) {
    const auto margin = step->comparison.registration.basin_margin;
    latch(Alarm::AmbiguousCompare, "iteration " + std::to_string(step->iteration) +
                                       ": a second placement fits about as well (basin margin " +
                                       (margin ? std::to_string(*margin) : std::string("unknown")) +
                                       "); confirm the plate's placement, then unhold");
    enter(*machine_.apply(Command::Hold));
    return;
  }
  run_->step = *step;
  // Should the job not run to its end, the next scan starts from the state at this scan, with
  // the calibrated model and nothing to calibrate on.
  cycle::CycleState interrupted = run_->state;
  interrupted.iteration = step->iteration + 1;
  interrupted.model = step->model;
  interrupted.last.reset();
  run_->state = interrupted;
  save_cycle_state();
  plan_and_upload();
}

void Service::plan_and_upload() {
  phase_ = Phase::Planning;
  const forming::HeatingJob& job = run_->step->plan->job;
  if (job.passes.empty()) {
    after_job();
    return;
  }
  auto job_id = store_->next_job_id();
  if (!job_id) {
    spdlog::error("{}", job_id.error().message);
    enter(machine_.abort_on_fault());
    return;
  }
  auto head_job = drivers::head_job_of(job, head_.map, *job_id);
  if (!head_job) {
    latch(Alarm::PlanningFailed, head_job.error().message);
    enter(*machine_.apply(Command::Hold));
    return;
  }
  if (auto planned = store_->plan_job(run_->cycle_id, run_->step->iteration, *job_id,
                                      static_cast<int>(job.passes.size()), now_unix_s());
      !planned) {
    spdlog::error("{}", planned.error().message);
    enter(machine_.abort_on_fault());
    return;
  }
  run_->job_id = *job_id;
  last_job_id_ = *job_id;
  run_->pass_count = static_cast<int>(job.passes.size());
  run_->pass = 0;
  run_->job_complete = false;
  publish();
  spdlog::info("cycle {}: job {} of {} passes ({:.1f} min of heating) uploading", run_->cycle_id,
               *job_id, run_->pass_count, job.heating_time_s() / 60.0);
  on_device<bool>(
      head_,
      [job = std::move(*head_job),
       timeout = options_.command_timeout](drivers::DeviceIo& io) -> Result<bool> {
        if (auto r = drivers::head_upload(io, job, timeout); !r) return tl::unexpected(r.error());
        return true;
      },
      guarded([this](Result<bool> uploaded) {
        if (!uploaded) {
          latch(Alarm::HeadAlarm, "upload: " + uploaded.error().message);
          enter(*machine_.apply(Command::Hold));
          return;
        }
        phase_ = Phase::Heating;
        next_pass();
      }));
}

void Service::next_pass() {
  if (run_->pass >= run_->pass_count) {
    run_->job_complete = true;
    after_job();
    return;
  }
  if (auto why = pass_interlock()) {
    spdlog::warn("pass {} of job {} not started: {}", run_->pass, run_->job_id, *why);
    enter(*machine_.apply(Command::Hold));
    return;
  }
  command_pass();
}

void Service::command_pass() {
  publish();
  const int pass = run_->pass;
  // The start command's sequence number is chosen first and journalled with the pass; only then
  // is it written, so a crash in between leaves a Commanded pass the head has no record of.
  on_device<drivers::Command>(
      head_,
      [pass](drivers::DeviceIo& io) -> Result<drivers::Command> {
        auto ack = io.number("command_ack_seq");
        if (!ack) return tl::unexpected(ack.error());
        auto code = drivers::code_of(io.map(), "command", "start");
        if (!code) return tl::unexpected(code.error());
        drivers::Command c;
        c.name = "start";
        c.code = *code;
        c.seq = static_cast<std::uint16_t>(static_cast<int>(*ack) % 65535 + 1);
        c.arguments = {{"start_pass", {double(pass)}}, {"start_pass_count", {1.0}}};
        return c;
      },
      guarded([this](Result<drivers::Command> prepared) {
        if (!prepared) {
          latch(Alarm::HeadLinkLost, prepared.error().message);
          enter(*machine_.apply(Command::Hold));
          return;
        }
        if (auto journalled =
                store_->mark_commanded(run_->job_id, run_->pass, prepared->seq, now_unix_s());
            !journalled) {
          spdlog::error("{}", journalled.error().message);
          enter(machine_.abort_on_fault());
          return;
        }
        kill_at("journalled");
        run_->start_command = *prepared;
        run_->heating = true;
        run_->pass_seen_running = false;
        run_->pass_fraction = 0;
        on_device<drivers::CommandOutcome>(
            head_,
            [command = *prepared](drivers::DeviceIo& io) { return drivers::resend(io, command); },
            guarded([this](Result<drivers::CommandOutcome> sent) {
              if (!sent) spdlog::warn("start of pass {}: {}", run_->pass, sent.error().message);
              kill_at("commanded");
              poll_pass();
            }));
      }));
}

void Service::poll_pass() {
  flow_timer_.expires_after(options_.head_poll);
  flow_timer_.async_wait(guarded([this](const boost::system::error_code& ec) {
    if (ec) return;
    on_device<HeadReading>(head_, read_head, guarded([this](Result<HeadReading> r) {
                             on_pass_progress(std::move(r));
                           }));
  }));
}

void Service::on_pass_progress(Result<HeadReading> reading) {
  if (!reading) {
    // The monitor decides when the head counts as lost; until then the pass is polled on.
    poll_pass();
    return;
  }
  note_head(*reading);
  const HeadProgress& p = reading->progress;
  const std::uint16_t seq = run_->start_command->seq;
  const bool ours = p.run_job_id == run_->job_id;
  if (reading->command_ack_seq == seq &&
      (reading->command_result == kHeadRefused || reading->command_result == kHeadFailed) &&
      !(ours && p.heater_on)) {
    settle_pass([this, why = reading->reason_text] {
      latch(why.find("e-stop") != std::string::npos       ? Alarm::Estop
            : why.find("permission") != std::string::npos ? Alarm::PermissionLostDuringPass
                                                          : Alarm::HeadAlarm,
            "pass " + std::to_string(run_->pass) + ": " + why);
      if (head_estop_ || why.find("e-stop") != std::string::npos) {
        stop_requested_ = alarm_or_abort("e-stop");
        enter(machine_.abort_on_fault());
      } else {
        enter(*machine_.apply(Command::Hold));
      }
    });
    return;
  }
  if (ours && p.run_pass_index == run_->pass) {
    run_->pass_fraction = p.run_fraction;
    if (p.heater_on && !run_->pass_seen_running) {
      run_->pass_seen_running = true;
      if (auto r = store_->mark_running(run_->job_id, run_->pass, p.run_fraction, now_unix_s()); !r)
        spdlog::error("{}", r.error().message);
      kill_at("running");
    }
  }
  if (ours && p.last_done_pass == run_->pass && !(p.heater_on && p.run_pass_index == run_->pass)) {
    if (auto r = store_->mark_done(run_->job_id, run_->pass, now_unix_s()); !r)
      spdlog::error("{}", r.error().message);
    kill_at("done");
    run_->heating = false;
    run_->pass_fraction = 1.0;
    ++run_->pass;
    next_pass();
    return;
  }
  // The head forgot the job (a power cycle, a reset by someone else): whatever it heated of
  // the pass is unknown to it now, so the pass is settled as the head reports it, and held.
  const bool job_lost =
      !ours && !p.heater_on &&
      (reading->command_ack_seq == seq || starts_with_word(reading->state, "idle"));
  if (job_lost || (ours && p.interrupted_pass == run_->pass && !p.heater_on)) {
    settle_pass([this, state = reading->state] {
      const bool estop = starts_with_word(state, "e-stop");
      latch(estop ? Alarm::Estop : Alarm::HeadAlarm,
            "pass " + std::to_string(run_->pass) + " stopped part-way (head " + state + ")");
      if (estop) {
        stop_requested_ = alarm_or_abort("e-stop");
        enter(machine_.abort_on_fault());
      } else {
        enter(*machine_.apply(Command::Hold));
      }
    });
    return;
  }
  publish();
  poll_pass();
}

void Service::after_job() {
  const forming::HeatingJob& job = run_->step->plan->job;
  if (!job.passes.empty()) {
    spdlog::info("cycle {}: job {} done ({} passes)", run_->cycle_id, run_->job_id,
                 run_->pass_count);
  }
  // The job ran as planned: the next step calibrates on it.
  run_->state = run_->step->next;
  if (job.turn_over_after) {
    turning_over();
    return;
  }
  save_cycle_state();
  begin_iteration();
}

void Service::turning_over() {
  phase_ = Phase::TurningOver;
  if (++turn_over_request_ == 0) turn_over_request_ = 1;
  spdlog::info("cycle {}: turn-over {} asked of the crane", run_->cycle_id, turn_over_request_);
  event("turn_over_requested", {{"request", turn_over_request_}});
  publish();
  wait_turn_over(Clock::now() + options_.turn_over_timeout);
}

void Service::wait_turn_over(Clock::time_point deadline) {
  if (plc_ && plc_in_.turn_over_done == turn_over_request_) {
    event("turn_over_done", {{"request", turn_over_request_}});
    save_cycle_state();
    begin_iteration();
    return;
  }
  if (Clock::now() > deadline) {
    latch(Alarm::TurnOverTimedOut,
          "the crane did not confirm turn-over " + std::to_string(turn_over_request_));
    enter(*machine_.apply(Command::Hold));
    return;
  }
  flow_timer_.expires_after(options_.tick);
  flow_timer_.async_wait(guarded([this, deadline](const boost::system::error_code& ec) {
    if (!ec) wait_turn_over(deadline);
  }));
}

// The cycle's morning report, beside its iteration folders: written on the worker after them
// (the worker runs its work in order), with the cycle's alarms from the store's events.
void Service::write_morning_report(std::int64_t cycle_id, const std::string& stop_reason) {
  auto record = store_->cycle(cycle_id);
  if (!record || !*record) {
    spdlog::warn("morning report of cycle {}: no such cycle in the store", cycle_id);
    return;
  }
  cycle_report::CycleSummary summary{cycle_id,
                                     (*record)->plate_id,
                                     (*record)->design,
                                     stop_reason,
                                     (*record)->started_unix_s,
                                     (*record)->ended_unix_s,
                                     cell_.cycle.tolerance_max_mm,
                                     cell_.cycle.tolerance_rms_mm,
                                     {},
                                     {}};
  constexpr int kEventsRead = 100000;  // a night's events, passes included, with room to spare
  if (auto events = store_->events(kEventsRead); events) {
    for (const EventRecord& e : *events) {
      if (e.kind != "alarm" || e.cycle_id != cycle_id) continue;
      const json detail = json::parse(e.detail, nullptr, false);
      std::string text = e.detail;
      if (detail.is_object())
        text = detail.value("alarm", std::string()) + ": " + detail.value("detail", std::string());
      summary.alarms.push_back({e.unix_s, std::move(text)});
    }
  } else {
    spdlog::warn("morning report of cycle {}: {}", cycle_id, events.error().message);
  }
  if (auto iterations = store_->iterations(cycle_id); iterations) {
    for (const IterationRecord& it : *iterations)
      summary.recorded.push_back({it.number, it.recorded_unix_s});
  }
  const auto dir = cell_.store.dir / "cycles" / std::to_string(cycle_id);
  on_worker<std::filesystem::path>(
      [dir, summary = std::move(summary)]() -> Result<std::filesystem::path> {
        std::error_code ec;
        std::filesystem::create_directories(dir, ec);  // a cycle stopped before its first scan
        return cycle_report::write_cycle_page(dir, summary);
      },
      [](Result<std::filesystem::path> written) {
        if (!written) spdlog::error("morning report: {}", written.error().message);
      });
}

void Service::finish(StopCause cause) {
  phase_ = Phase::None;
  auto completing = machine_.execute_done();
  if (!completing) return;
  spdlog::info("cycle {} ends: {}", run_->cycle_id, cause.text);
  if (auto ended = store_->end_cycle(run_->cycle_id, cause.text, now_unix_s()); !ended)
    spdlog::error("{}", ended.error().message);
  write_morning_report(run_->cycle_id, cause.text);
  last_stop_ = cause;
  enter(*completing);
  on_device<drivers::CommandOutcome>(
      gantry_,
      [timeout = options_.command_timeout](drivers::DeviceIo& io) {
        return drivers::run_command(io, "park", {}, timeout);
      },
      guarded([this](Result<drivers::CommandOutcome> parked) {
        if (!parked) spdlog::warn("park: {}", parked.error().message);
        complete_acting();  // Completing -> Complete
      }));
}

void Service::holding() {
  ++flow_;
  phase_ = Phase::None;
  const bool heating = run_ && run_->heating;
  heater_off(false, guarded([this, heating] {
               auto held = [this] {
                 if (machine_.state() == State::Holding) complete_acting();
               };
               if (heating) {
                 settle_pass(held);
               } else {
                 held();
               }
             }));
}

void Service::stopping(StopCause cause) {
  ++flow_;
  phase_ = Phase::None;
  heater_off(
      false, guarded([this, cause] {
        settle_pass([this, cause] {
          if (run_) {
            if (auto ended = store_->end_cycle(run_->cycle_id, cause.text, now_unix_s()); !ended)
              spdlog::warn("{}", ended.error().message);
            write_morning_report(run_->cycle_id, cause.text);
            run_.reset();
          } else if (interrupted_cycle_) {
            // A stop in Idle ends the interrupted cycle: the operator decided not to resume it.
            if (auto ended = store_->end_cycle(*interrupted_cycle_, cause.text, now_unix_s());
                !ended)
              spdlog::warn("{}", ended.error().message);
            write_morning_report(*interrupted_cycle_, cause.text);
            interrupted_cycle_.reset();
          }
          last_stop_ = cause;
          stop_requested_.reset();
          on_device<drivers::CommandOutcome>(
              gantry_,
              [timeout = options_.command_timeout](drivers::DeviceIo& io) {
                return drivers::run_command(io, "park", {}, timeout);
              },
              [this](Result<drivers::CommandOutcome> parked) {
                if (!parked) spdlog::warn("park: {}", parked.error().message);
                if (machine_.state() == State::Stopping) complete_acting();
              });
        });
      }));
}

void Service::aborting(StopCause cause) {
  ++flow_;
  phase_ = Phase::None;
  heater_off(true, [this, cause] {
    settle_pass([this, cause] {
      if (run_) {
        if (auto ended = store_->end_cycle(run_->cycle_id, cause.text, now_unix_s()); !ended)
          spdlog::warn("{}", ended.error().message);
        write_morning_report(run_->cycle_id, cause.text);
        run_.reset();
      }
      last_stop_ = cause;
      stop_requested_.reset();
      if (machine_.state() == State::Aborting) complete_acting();
    });
  });
}

void Service::unholding() {
  // The operator decided to go on: the devices' latched alarms whose cause is gone (a lost
  // heartbeat while a link was down) are reset, so the rescan can run; hullformd's own alarms
  // stay latched until a Reset, as plc.yaml says.
  // A pass left unsettled by the hold (the head did not answer then) is settled first, from the
  // head's own progress.
  settle_pass([this] {
    reset_devices([this] {
      if (machine_.state() == State::Unholding) complete_acting();
    });
  });
}

void Service::resetting() {
  alarm_word_ = 0;
  alarm_first_out_ = 0;
  alarm_texts_.clear();
  reset_devices([this] {
    if (machine_.state() == State::Resetting) complete_acting();
  });
}

void Service::reset_devices(std::function<void()> then) {
  on_device<drivers::CommandOutcome>(
      head_,
      [timeout = options_.command_timeout](drivers::DeviceIo& io) {
        return drivers::run_command(io, "reset", {}, timeout);
      },
      [this, then = std::move(then)](Result<drivers::CommandOutcome> reset) {
        if (!reset) spdlog::warn("head reset: {}", reset.error().message);
        on_device<drivers::CommandOutcome>(
            gantry_,
            [timeout = options_.command_timeout](drivers::DeviceIo& io) {
              return drivers::run_command(io, "reset", {}, timeout);
            },
            [then](Result<drivers::CommandOutcome> gantry_reset) {
              if (!gantry_reset) spdlog::warn("gantry reset: {}", gantry_reset.error().message);
              then();
            });
      });
}

void Service::clearing() {
  alarm_word_ = 0;
  alarm_first_out_ = 0;
  alarm_texts_.clear();
  complete_acting();
}

// === The head

void Service::heater_off(bool abort_job, std::function<void()> then) {
  on_device<drivers::CommandOutcome>(
      head_,
      [abort_job, timeout = std::chrono::milliseconds(3000)](drivers::DeviceIo& io) {
        return drivers::run_command(io, abort_job ? "abort" : "stop", {}, timeout);
      },
      [then = std::move(then)](Result<drivers::CommandOutcome> off) {
        // Refused when nothing heats, lost when the link is down: the head's own watchdog then
        // turns the heater off, since its heartbeat stops with the link.
        if (!off) spdlog::info("heater off: {}", off.error().message);
        then();
      });
}

void Service::settle_pass(std::function<void()> then) {
  on_device<HeadReading>(head_, read_head, [this, then = std::move(then)](Result<HeadReading> r) {
    if (r) {
      head_reading_ = *r;
      if (auto settled = settle_from_head(*r, "")) {
        if (run_) run_->heating = false;
      } else {
        spdlog::warn("settling the pass: {}", settled.error().message);
      }
    } else {
      spdlog::warn("settling the pass: the head does not answer ({}); it stays unsettled",
                   r.error().message);
    }
    then();
  });
}

Result<std::size_t> Service::settle_from_head(const HeadReading& reading, std::string_view when) {
  auto settled = reconcile(*store_, reading.progress, now_unix_s());
  if (!settled) return tl::unexpected(settled.error());
  for (const auto& s : *settled) {
    spdlog::info("pass {} of job {} settled{}: {} ({:.2f} heated): {}", s.before.pass_index,
                 s.before.job_id, when, name(s.after.status), s.after.fraction_done,
                 s.after.reason);
    event("pass_settled", {{"job_id", s.before.job_id},
                           {"pass", s.before.pass_index},
                           {"status", name(s.after.status)},
                           {"fraction", s.after.fraction_done},
                           {"reason", s.after.reason}});
  }
  reconciled_ = true;
  return settled->size();
}

// === Monitoring

bool Service::plc_fresh() const {
  if (!plc_) return true;
  const auto timeout = std::chrono::milliseconds(cell_.plc->heartbeat_timeout_ms);
  return plc_ever_seen_ && Clock::now() - plc_heartbeat_at_ <= timeout;
}

std::optional<std::string> Service::pass_interlock() const {
  if (!gantry_.live) return "the gantry does not answer";
  if (!head_.live) return "the heating head does not answer";
  if (plc_) {
    if (!plc_fresh()) return "the PLC's heartbeat is not fresh";
    if (!plc_in_.estop_ok) return "the e-stop chain is open";
    if (!plc_in_.heater_permission) return "no heater permission";
    if (!plc_in_.plate_present) return "no plate on the bed";
  }
  if (head_estop_) return "the head reports e-stop";
  return std::nullopt;
}

void Service::latch(Alarm alarm, const std::string& why) {
  const auto bit = static_cast<std::uint16_t>(1u << static_cast<int>(alarm));
  if ((alarm_word_ & bit) == 0) {
    alarm_word_ |= bit;
    if (alarm_first_out_ == 0) alarm_first_out_ = static_cast<int>(alarm) + 1;
    alarm_texts_.push_back(std::string(name(alarm)) + ": " + why);
    spdlog::error("alarm {}: {}", name(alarm), why);
    event("alarm", {{"alarm", name(alarm)}, {"detail", why}});
  }
  publish();
}

void Service::check_interlocks() {
  const State s = machine_.state();
  const bool running = s == State::Execute || s == State::Starting || s == State::Unholding;
  if (plc_ && plc_ever_seen_ && !plc_in_.estop_ok) {
    latch(Alarm::Estop, "the PLC reports the e-stop chain open");
    if (s != State::Aborting && s != State::Aborted && s != State::Stopped && s != State::Idle &&
        s != State::Clearing) {
      stop_requested_ = alarm_or_abort("e-stop");
      enter(machine_.abort_on_fault());
      return;
    }
  }
  if ((head_estop_ || gantry_estop_) && cycle_active(s)) {
    latch(Alarm::Estop,
          head_estop_ ? "the heating head reports e-stop" : "the gantry reports e-stop");
    stop_requested_ = alarm_or_abort("e-stop");
    enter(machine_.abort_on_fault());
    return;
  }
  if (!running) return;
  if (plc_ && plc_ever_seen_ && !plc_fresh()) {
    latch(Alarm::PlcHeartbeatLost,
          "no change for " + std::to_string(cell_.plc->heartbeat_timeout_ms) + " ms");
    enter(*machine_.apply(Command::Hold));
    return;
  }
  if (!head_.live || !gantry_.live) {
    latch(!head_.live ? Alarm::HeadLinkLost : Alarm::GantryLinkLost,
          (!head_.live ? head_ : gantry_).link->endpoint() + " does not answer");
    enter(*machine_.apply(Command::Hold));
    return;
  }
  if (run_ && run_->heating && plc_ && !plc_in_.heater_permission) {
    latch(Alarm::PermissionLostDuringPass, "the PLC withdrew heater permission");
    enter(*machine_.apply(Command::Hold));
  }
}

void Service::tick() {
  if (plc_) {
    plc_in_ = plc_->read();
    const auto now = Clock::now();
    if (plc_in_.heartbeat != plc_heartbeat_seen_) {
      plc_heartbeat_seen_ = plc_in_.heartbeat;
      plc_heartbeat_at_ = now;
      // The PLC's other inputs (e-stop, permission, plate) count from its second heartbeat
      // on: the first may land before the same scan of the PLC writes them.
      if (plc_beats_seen_ < 2 && ++plc_beats_seen_ == 2) {
        spdlog::info("PLC heartbeat seen");
        plc_ever_seen_ = true;
      }
    }
    if (plc_in_.command_seq != 0 && plc_in_.command_seq != command_ack_seq_) {
      const auto cmd = command_from_code(plc_in_.command);
      std::optional<Refusal> refused;
      if (!cmd) {
        refused = Refusal{kReasonUnknown, "unknown command " + std::to_string(plc_in_.command)};
      } else {
        refused = command(*cmd, Source::Plc, json::object());
      }
      command_ack_seq_ = plc_in_.command_seq;
      command_result_ = refused ? kResultRefused : kResultDone;
      command_reason_ = refused ? refused->reason : 0;
      if (refused) spdlog::warn("PLC command {} refused: {}", plc_in_.command, refused->message);
    }
  }
  check_interlocks();
  ++host_heartbeat_;
  publish();
  if (shutting_down_) return;
  if (pending_cell_) apply_pending();
  if (on_tick_) on_tick_(check_health());
  tick_timer_.expires_after(options_.tick);
  tick_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (!ec) tick();
  });
}

void Service::poll_devices() {
  if (shutting_down_) return;
  const auto record = [this](DeviceLink& device, bool answered, const std::string& why) {
    device.poll_in_flight = false;
    if (answered) {
      // One line down, one line back with the count: a night's outage is two lines.
      if (!device.live)
        spdlog::info("{} live at {} ({} polls failed before)", device.name, device.link->endpoint(),
                     device.failures);
      device.live = true;
      device.failures = 0;
    } else if (++device.failures >= kPollsBeforeLost && device.live) {
      device.live = false;
      spdlog::warn("{} lost: {}", device.name, why);
    }
  };
  if (!head_.poll_in_flight) {
    head_.poll_in_flight = true;
    on_device<HeadReading>(head_, read_head, [this, record](Result<HeadReading> r) {
      record(head_, r.has_value(), r ? "" : r.error().message);
      if (!r) return;
      note_head(*r);
      // The e-stop chain as the head sees it: open now, or opened since the last reset.
      head_estop_ = starts_with_word(r->state, "e-stop") || (r->alarm_word & 1u) != 0;
      // Until the store's passes are settled after a restart, each poll tries again (a failed
      // try is not logged: the next poll's reading may settle them).
      if (!reconciled_) (void)settle_from_head(*r, " after the restart");
    });
  }
  if (!gantry_.poll_in_flight) {
    gantry_.poll_in_flight = true;
    on_device<double>(
        gantry_, [](drivers::DeviceIo& io) { return io.number("alarm_word"); },
        [this, record](Result<double> r) {
          record(gantry_, r.has_value(), r ? "" : r.error().message);
          // Bit 0 of the gantry's alarm_word: its e-stop chain opened since its last reset.
          if (r) gantry_estop_ = (static_cast<unsigned>(*r) & 1u) != 0;
        });
  }
  auto timer = std::make_shared<boost::asio::steady_timer>(io_, kMonitorPeriod);
  timer->async_wait([this, timer](const boost::system::error_code& ec) {
    if (!ec) poll_devices();
  });
}

void Service::note_head(const HeadReading& reading) {
  const auto now = Clock::now();
  // The heater counts as on from a reading that saw it on to the next reading, for at most a
  // lost link's span (past that, hullformd does not know).
  if (heater_seen_on_)
    heater_on_s_ +=
        std::chrono::duration<double>(std::min<Clock::duration>(now - head_read_at_, kHeaterGapMax))
            .count();
  heater_seen_on_ = reading.progress.heater_on;
  head_read_at_ = now;
  head_reading_ = reading;
}

void Service::publish() {
  if (!plc_) return;
  PlcOutputs out;
  out.host_heartbeat = host_heartbeat_;
  out.command_ack_seq = command_ack_seq_;
  out.command_result = command_result_;
  out.command_reason = command_reason_;
  out.state = static_cast<int>(machine_.state());
  out.phase = phase_code(phase_);
  const bool within = last_within_;
  out.status_word = static_cast<std::uint16_t>(
      (within ? 1 : 0) | (gantry_.live ? 2 : 0) | (head_.live ? 4 : 0) |
      (head_reading_ && head_reading_->progress.heater_on ? 8 : 0) | (plc_fresh() ? 16 : 0) |
      (interrupted_cycle_ ? 32 : 0) | (alarm_word_ != 0 ? 64 : 0));
  out.alarm_word = alarm_word_;
  out.alarm_first_out = alarm_first_out_;
  out.stop_reason = last_stop_ ? last_stop_->code : 0;
  out.iteration = last_iteration_;
  out.max_iterations = cell_.cycle.max_iterations;
  if (last_figures_) {
    out.last_max_mm = last_figures_->max_mm;
    out.last_rms_mm = last_figures_->rms_mm;
  }
  if (run_) {
    out.cycle_id = static_cast<std::uint32_t>(run_->cycle_id);
    out.active_plate_id = run_->plate_id;
    out.pass_index = run_->pass;
    out.pass_count = run_->pass_count;
    out.pass_fraction = run_->pass_fraction;
    out.heating_active = run_->heating;
  }
  out.job_id = last_job_id_;
  out.turn_over_request = turn_over_request_;
  out.cycle_active = cycle_active(machine_.state());
  out.alarm_active = alarm_word_ != 0;
  plc_->publish(out);
}

json Service::status() const {
  json out;
  out["state"] = name(machine_.state());
  out["phase"] = name(phase_);
  out["plate_id"] = run_ ? run_->plate_id : "";
  out["cycle_id"] = run_ ? json(run_->cycle_id) : json(nullptr);
  out["iteration"] = last_iteration_;
  out["job_id"] = last_job_id_ == 0 ? json(nullptr) : json(last_job_id_);
  out["pass"] = run_ ? run_->pass : 0;
  out["passes"] = run_ ? run_->pass_count : 0;
  out["pass_fraction"] = run_ ? run_->pass_fraction : 0.0;
  out["last_max_mm"] = last_figures_ ? json(last_figures_->max_mm) : json(nullptr);
  out["last_rms_mm"] = last_figures_ ? json(last_figures_->rms_mm) : json(nullptr);
  out["within_tolerance"] = last_within_;
  out["stop_reason"] = last_stop_ ? json(last_stop_->text) : json(nullptr);
  out["alarms"] = alarm_texts_;
  out["alarm_word"] = alarm_word_;
  out["interrupted_cycle"] = interrupted_cycle_ ? json(*interrupted_cycle_) : json(nullptr);
  out["max_iterations"] = cell_.cycle.max_iterations;
  out["tolerance"] = {{"max_mm", cell_.cycle.tolerance_max_mm},
                      {"rms_mm", cell_.cycle.tolerance_rms_mm}};
  json links = json::object();
  for (const DeviceLink* d : {&gantry_, &head_}) {
    const drivers::LinkCounters c = d->link->counters();
    links[d->name] = {{"state", d->live ? "up" : "down"},
                      {"endpoint", d->link->endpoint()},
                      {"requests", c.requests},
                      {"good", c.good},
                      {"timeouts", c.timeouts},
                      {"transport_errors", c.transport_errors},
                      {"protocol_errors", c.protocol_errors},
                      {"device_errors", c.device_errors},
                      {"reconnects", c.reconnects},
                      {"latency_p99_ms", c.latency_p99_ms}};
  }
  if (plc_) {
    const drivers::ServerCounters c = plc_->counters();
    links["plc"] = {{"state", plc_fresh() ? "up" : "down"},
                    {"endpoint", plc_->endpoint()},
                    {"heartbeat_fresh", plc_fresh()},
                    {"clients", c.clients},
                    {"connections", c.connections},
                    {"requests", c.requests},
                    {"exceptions", c.exceptions}};
  }
  out["links"] = links;
  out["heater_on_s"] = heater_on_s_;
  out["store_writes"] = store_ ? store_->writes() : 0;
  return out;
}

Result<json> Service::history(const json& args) const {
  auto cycles = store_->cycles(args.value("limit", 20));
  if (!cycles) return tl::unexpected(cycles.error());
  json out = json::array();
  for (const auto& c : *cycles) {
    out.push_back({{"cycle_id", c.id},
                   {"plate_id", c.plate_id},
                   {"design", c.design},
                   {"started_unix_s", c.started_unix_s},
                   {"ended_unix_s", c.ended_unix_s ? json(*c.ended_unix_s) : json(nullptr)},
                   {"stop_reason", c.stop_reason}});
  }
  return json{{"cycles", out}};
}

Result<json> Service::report(const json& args) const {
  std::int64_t id = 0;
  const json cycle_arg = args.is_object() && args.contains("cycle") ? args["cycle"] : json();
  if (cycle_arg.is_number_integer()) {
    id = cycle_arg.get<std::int64_t>();
  } else if (cycle_arg.is_string()) {
    const std::string text = cycle_arg.get<std::string>();
    char* end = nullptr;
    id = std::strtoll(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0')
      return make_error(ErrorCode::InvalidInput, "report: '" + text + "' is not a cycle id");
  } else {
    return make_error(ErrorCode::InvalidInput, "report needs a cycle id");
  }
  auto record = store_->cycle(id);
  if (!record) return tl::unexpected(record.error());
  if (!*record) return make_error(ErrorCode::NotFound, "no cycle " + std::to_string(id));
  auto iterations = store_->iterations(id);
  if (!iterations) return tl::unexpected(iterations.error());
  json rows = json::array();
  const auto dir = cell_.store.dir / "cycles" / std::to_string(id);
  for (const auto& it : *iterations) {
    const auto folder = dir / ("iteration-" + std::to_string(it.number));
    json row = {{"iteration", it.number},
                {"max_mm", it.max_mm},
                {"rms_mm", it.rms_mm},
                {"artifacts", std::filesystem::exists(folder) ? folder.string() : ""}};
    std::ifstream row_file(folder / "row.json");
    if (row_file) {
      json detail = json::parse(row_file, nullptr, false);
      if (!detail.is_discarded()) row["row"] = std::move(detail);
    }
    rows.push_back(std::move(row));
  }
  const CycleRecord& c = **record;
  const std::string page =
      std::filesystem::exists(dir / "index.html") ? (dir / "index.html").string() : "";
  return json{{"cycle_id", c.id},
              {"plate_id", c.plate_id},
              {"design", c.design},
              {"thickness_mm", c.thickness_mm},
              {"started_unix_s", c.started_unix_s},
              {"ended_unix_s", c.ended_unix_s ? json(*c.ended_unix_s) : json(nullptr)},
              {"stop_reason", c.stop_reason},
              {"artifacts", dir.string()},
              {"report_page", page},
              {"iterations", rows}};
}

void Service::event(const std::string& kind, json detail) {
  if (!store_) return;
  std::optional<std::int64_t> cycle;
  if (run_) cycle = run_->cycle_id;
  if (auto r = store_->append_event(kind, detail.dump(), now_unix_s(), cycle); !r)
    spdlog::error("event log: {}", r.error().message);
}

void Service::save_cycle_state() {
  if (!run_) return;
  const json state = {{"iteration", run_->state.iteration}, {"flipped", run_->state.flipped}};
  if (auto r = write_atomically(run_->dir / "state.json", state.dump(2)); !r)
    spdlog::error("{}", r.error().message);
  if (auto r = io::write_process_model(run_->state.model, run_->dir / "model.yaml"); !r)
    spdlog::error("{}", r.error().message);
}

// === Shut-down

void Service::shut_down(std::function<void()> done) {
  if (shutting_down_) return;
  spdlog::info("shutting down: heater off, gantry parked, store closed");
  // No command, tick or step continues from here: only the chain below runs.
  shutting_down_ = true;
  ++flow_;
  tick_timer_.cancel();
  flow_timer_.cancel();
  // Heater off first, then the pass settled from the head's own progress, then the gantry.
  heater_off(false, [this, done = std::move(done)] {
    settle_pass([this, done] {
      on_device<drivers::CommandOutcome>(
          gantry_,
          [](drivers::DeviceIo& io) {
            return drivers::run_command(io, "park", {}, std::chrono::milliseconds(4000));
          },
          [this, done](Result<drivers::CommandOutcome> parked) {
            if (!parked) spdlog::warn("park: {}", parked.error().message);
            event("shutdown", json::object());
            if (control_) control_->close();
            if (plc_) plc_->stop();
            gantry_.link->stop();
            head_.link->stop();
            store_.reset();
            done();
          });
    });
  });
}

}  // namespace hullform::daemon
