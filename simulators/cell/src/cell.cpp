#include "hullform/sim_cell/cell.hpp"

#include <poll.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <functional>
#include <mutex>
#include <random>
#include <thread>

#include "devices.hpp"
#include "hullform/drivers/modbus_server.hpp"
#include "hullform/sim_cell/plant_state.hpp"

namespace hullform::sim_cell {
namespace {

// Connections a device serves at once: the drivers' links, the tests' clients, foreign peers.
constexpr std::size_t kMaxClients = 32;

// The pass as far as the head got: the polyline cut at `fraction` of its length.
forming::HeatingPass cut_pass(const forming::HeatingPass& pass, double fraction) {
  if (fraction >= 1.0) return pass;
  forming::HeatingPass out = pass;
  out.path_cell_mm.clear();
  out.speed_mm_s.clear();
  const double stop_mm = fraction * pass.length_mm();
  double walked = 0;
  out.path_cell_mm.push_back(pass.path_cell_mm.front());
  for (std::size_t k = 0; k + 1 < pass.path_cell_mm.size(); ++k) {
    const Vec3 a = pass.path_cell_mm[k], b = pass.path_cell_mm[k + 1];
    const double seg = (b - a).norm();
    if (walked + seg >= stop_mm) {
      out.path_cell_mm.push_back(a + (seg > 0 ? (stop_mm - walked) / seg : 0.0) * (b - a));
      out.speed_mm_s.push_back(pass.speed_mm_s[k]);
      break;
    }
    out.path_cell_mm.push_back(b);
    out.speed_mm_s.push_back(pass.speed_mm_s[k]);
    walked += seg;
  }
  out.path_plate_mm = out.path_cell_mm;
  return out;
}

}  // namespace

// How a device's link answers, shared by its TCP server and its serial line: the fault
// script's link faults, the map's checks, then libmodbus.
class DeviceRequests final : public drivers::RequestHandler {
 public:
  DeviceRequests(std::mutex& mutex, Device& device) : mutex_(mutex), device_(device) {}
  std::optional<std::chrono::milliseconds> hold(const drivers::ServerRequest& request) override;
  void answer(drivers::ServerRequest& request) override;
  void connected(const std::string& peer) override {
    std::lock_guard lock(mutex_);
    device_.emit("connected", {{"peer", peer}});
  }
  void disconnected(const std::string& peer, const std::string& reason) override {
    std::lock_guard lock(mutex_);
    device_.emit("disconnected", {{"peer", peer}, {"reason", reason}});
  }

 private:
  std::mutex& mutex_;  // the devices' state
  Device& device_;
};

std::optional<std::chrono::milliseconds> DeviceRequests::hold(
    const drivers::ServerRequest& /*request*/) {
  LinkFaults faults_now;
  {
    std::lock_guard lock(mutex_);
    faults_now = device_.link;
  }
  const auto now = WallClock::now();
  if (now < faults_now.frozen_until) return std::nullopt;  // connected, but nothing answers
  if (now < faults_now.delayed_until) return std::chrono::milliseconds(faults_now.delay_ms);
  return std::chrono::milliseconds(0);
}

void DeviceRequests::answer(drivers::ServerRequest& request) {
  std::lock_guard lock(mutex_);
  LinkFaults& link = device_.link;
  if (WallClock::now() < link.exception_until) {
    request.reply_exception(link.exception_code);
    return;
  }
  if (link.corrupt_left > 0 && request.header_length() == 7) {
    --link.corrupt_left;
    request.adu()[0] ^= 0x5A;  // the reply copies the request's transaction id
  }
  RequestRange range;
  auto refused = device_.bank().check(request.pdu(), range);
  if (!refused) refused = device_.check_values(range, request.pdu());
  if (refused) {
    request.reply_exception(*refused);
    return;
  }
  request.reply(device_.bank().mapping());
  if (range.write) device_.after_write(range, WallClock::now());
}

struct Cell::Impl {
  plant::Plant plant;
  CellOptions options;
  EventLog events;
  CellContext context;
  std::mutex mutex;  // the devices' state
  std::unique_ptr<Gantry> gantry;
  std::unique_ptr<Head> head;
  std::atomic<bool> stopping{false};
  std::thread ticker;
  std::vector<std::thread> listeners;  // the serial lines and the PLC peer
  // Each TCP server's device and handler; servers start with the clock.
  struct Served {
    Device* device;
    std::unique_ptr<DeviceRequests> requests;
    std::unique_ptr<drivers::TcpServer> server;
  };
  std::vector<Served> servers;
  int turn_overs = 0;
  bool shut_down = false;
  // The fault script: matched on events (under faults_mutex), fired by the ticker.
  std::mutex faults_mutex;
  std::vector<Fault> faults;
  std::vector<std::size_t> due;
  std::optional<Fault> plate_move;

  void match_event(const nlohmann::ordered_json& line);
  void fire(const Fault& f);
  Device* device_named(const std::string& name) {
    if (name == "gantry") return gantry.get();
    if (name == "head") return head.get();
    return nullptr;
  }

  Impl(plant::Plant p, CellOptions o) : plant(std::move(p)), options(std::move(o)) {}

  void run_ticker();
  void plant_work();
  void write_state();
  void serve_serial(Device& device, modbus_t* ctx, std::string path);
  /// Closes the device's TCP connections open now (its serial line has none to close).
  void drop_connections(const Device& device);
  std::vector<modbus_t*> serial_contexts;
  std::vector<std::function<void()>> pending;  // servers to start with the clock
  // The PLC and crane peer.
  std::optional<PlcOptions> plc;
  std::uint16_t turn_over_asked = 0;  // the request the crane works on (0 = none)
  double turn_over_ready_s = 0;       // simulated time it puts the plate down
  std::uint16_t turn_over_finished = 0;
  bool turn_over_due = false;  // for plant_work
  std::mt19937_64 crane_rng{1};
  void plc_loop();
  bool plc_session(modbus_t* ctx);
};

void Cell::Impl::drop_connections(const Device& device) {
  for (auto& served : servers)
    if (served.device == &device) served.server->drop_connections("dropped by a fault");
}

void Cell::Impl::match_event(const nlohmann::ordered_json& line) {
  if (line["event"] == "fault") return;
  std::lock_guard lock(faults_mutex);
  for (std::size_t i = 0; i < faults.size(); ++i) {
    Fault& f = faults[i];
    if (f.fired || f.at_event.empty() || line["event"] != f.at_event) continue;
    bool all = true;
    for (const auto& [key, value] : f.match.items()) {
      if (!line.contains(key) || !(line[key] == value)) all = false;
    }
    if (all && ++f.matches == f.occurrence) {
      f.fired = true;
      due.push_back(i);
    }
  }
}

// Under the devices' mutex.
void Cell::Impl::fire(const Fault& f) {
  nlohmann::ordered_json fields;
  fields["action"] = to_string(f.action);
  fields["line"] = f.line;
  Device* device = device_named(f.device);
  const auto now = WallClock::now();
  const auto lasting = [&](double s) {
    return now + std::chrono::duration_cast<WallClock::duration>(std::chrono::duration<double>(s));
  };
  switch (f.action) {
    case FaultAction::drop_connection:
      drop_connections(*device);
      break;
    case FaultAction::freeze:
      device->link.frozen_until = lasting(f.for_s);
      fields["for_s"] = f.for_s;
      break;
    case FaultAction::delay_replies:
      device->link.delay_ms = static_cast<int>(f.ms);
      device->link.delayed_until = lasting(f.for_s);
      fields["ms"] = f.ms;
      fields["for_s"] = f.for_s;
      break;
    case FaultAction::exception:
      device->link.exception_code = f.code;
      device->link.exception_until = lasting(f.for_s);
      fields["code"] = f.code;
      fields["for_s"] = f.for_s;
      break;
    case FaultAction::corrupt_transaction_id:
      device->link.corrupt_left = f.count;
      fields["count"] = f.count;
      break;
    case FaultAction::alarm:
      fields["code"] = f.code;
      break;
    case FaultAction::estop:
      fields["for_s"] = f.for_s;
      break;
    case FaultAction::power_cycle:
      break;
    case FaultAction::move_plate:
      fields["dx_mm"] = f.dx_mm;
      fields["dy_mm"] = f.dy_mm;
      fields["yaw_deg"] = f.yaw_deg;
      break;
  }
  events.emit(context.sim_s, f.device.c_str(), "fault", fields);
  // The device's own reaction follows the fault's event.
  switch (f.action) {
    case FaultAction::alarm:
      device->raise_alarm(f.code);
      break;
    case FaultAction::estop:
      device->estop(f.for_s, now);
      break;
    case FaultAction::power_cycle:
      device->power_cycle();
      drop_connections(*device);
      break;
    case FaultAction::move_plate:
      plate_move = f;
      break;
    default:
      break;
  }
}

void Cell::Impl::plant_work() {
  std::optional<ScanRequest> scan;
  std::optional<Fault> move;
  std::vector<HeatRequest> heats;
  bool job_ended = false;
  {
    std::lock_guard lock(mutex);
    scan = gantry->take_scan_request();
    heats = head->take_heat_requests();
    job_ended = head->take_job_ended();
    move.swap(plate_move);
  }
  if (move) plant.move_on_bed(move->dx_mm, move->dy_mm, move->yaw_deg);
  bool turn = false;
  {
    std::lock_guard lock(mutex);
    turn = turn_over_due;
    turn_over_due = false;
  }
  if (turn) {
    plant.turn_over();
    std::normal_distribution<double> normal(0.0, 1.0);
    const double dx = plc->placement_jitter_mm * normal(crane_rng);
    const double dy = plc->placement_jitter_mm * normal(crane_rng);
    const double yaw = plc->placement_jitter_deg * normal(crane_rng);
    plant.move_on_bed(dx, dy, yaw);
    std::lock_guard lock(mutex);
    ++turn_overs;
    turn_over_finished = turn_over_asked;
    events.emit(context.sim_s, "crane", "turn_over",
                {{"request", turn_over_asked}, {"dx_mm", dx}, {"dy_mm", dy}, {"yaw_deg", yaw}});
  }
  for (const auto& h : heats) {
    Result<void> heated;
    if (h.fraction > 0) {
      const auto response = plant.heat_pass(cut_pass(h.pass, h.fraction), h.last);
      if (!response) heated = tl::unexpected(response.error());
    }
    if (h.last) {
      const auto solve = plant.end_job();
      if (!solve && heated) heated = tl::unexpected(solve.error());
    }
    if (!heated) {
      std::lock_guard lock(mutex);
      head->emit(
          "plant_error",
          {{"job_id", h.job_id}, {"pass", h.pass.index}, {"message", heated.error().message}});
    }
  }
  if (scan) {
    plant::ScannerOptions o = options.scanner;
    o.spacing_mm = scan->line_spacing_mm;
    o.point_spacing_mm = scan->point_spacing_mm;
    ScanPoints points;
    const auto result = plant.scan(o, scan->seed);
    if (result) {
      int profile = -1;
      std::size_t row_with_points = static_cast<std::size_t>(-1);
      for (std::size_t r = 0; r < result->profile_count(); ++r) {
        bool any = false;
        for (std::size_t i = result->profile_offsets[r]; i < result->profile_offsets[r + 1]; ++i) {
          const Vec3& p = result->points_cell_mm[i];
          if (p.x() < scan->x0_mm || p.x() > scan->x1_mm || p.y() < scan->y0_mm ||
              p.y() > scan->y1_mm)
            continue;
          if (!any) {
            any = true;
            if (row_with_points != r) ++profile;
            row_with_points = r;
          }
          points.points.push_back(p);
          points.profile.push_back(profile);
        }
      }
      points.profiles = profile + 1;
    }
    std::lock_guard lock(mutex);
    if (!result) gantry->emit("plant_error", {{"message", result.error().message}});
    gantry->scan_computed(std::move(points));
  }
  if (job_ended) write_state();
}

void Cell::Impl::run_ticker() {
  auto last = WallClock::now();
  while (!stopping.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    const auto now = WallClock::now();
    const double dt_sim = std::chrono::duration<double>(now - last).count() * options.time_scale;
    last = now;
    {
      std::lock_guard lock(mutex);
      context.sim_s += dt_sim;
      gantry->tick(dt_sim, now);
      head->tick(dt_sim, now);
      std::vector<std::size_t> firing;
      {
        std::lock_guard faults_lock(faults_mutex);
        for (std::size_t i = 0; i < faults.size(); ++i) {
          if (!faults[i].fired && faults[i].at_sim_s && context.sim_s >= *faults[i].at_sim_s) {
            faults[i].fired = true;
            due.push_back(i);
          }
        }
        firing.swap(due);
      }
      for (std::size_t i : firing) fire(faults[i]);
      if (turn_over_asked != turn_over_finished && !turn_over_due &&
          context.sim_s >= turn_over_ready_s && turn_over_ready_s > 0) {
        turn_over_due = true;
        turn_over_ready_s = 0;
      }
    }
    plant_work();
  }
}

void Cell::Impl::write_state() {
  if (options.state_dir.empty()) return;
  nlohmann::ordered_json fields;
  {
    std::lock_guard lock(mutex);
    fields["passes_done"] = head->passes_done_total();
    fields["heater_on_s"] = head->heater_on_s();
    fields["sim_s"] = context.sim_s;
  }
  fields["turn_overs"] = turn_overs;
  if (auto written = write_plant_state(options.state_dir, plant, fields); !written) {
    std::lock_guard lock(mutex);
    events.emit(context.sim_s, "sim", "plant_error", {{"message", written.error().message}});
  }
}

namespace {

// How long a unit on the bus takes to start its reply at the most; a reply later than this is
// no reply (a real unit answers within a few character times).
constexpr int kOtherUnitReplyMs = 20;

// After a request for another unit, libmodbus (3.1.6) takes the next frame on the bus for that
// unit's reply and drops it. When that unit is absent no reply comes, and the dropped frame
// would be the client's next request to this device. A device's firmware frames on silence:
// when the bus stays quiet for a reply's time, the wait for the reply is ended at once (a
// receive with a 1 ms timeout, after which libmodbus expects requests again).
void let_absent_unit_go(modbus_t* ctx, int fd) {
  pollfd p{fd, POLLIN, 0};
  if (::poll(&p, 1, kOtherUnitReplyMs) > 0) return;  // its reply comes: libmodbus drops it
  std::uint32_t seconds = 0, microseconds = 0;
  modbus_get_response_timeout(ctx, &seconds, &microseconds);
  modbus_set_response_timeout(ctx, 0, 1000);
  std::vector<std::uint8_t> unused(MODBUS_MAX_ADU_LENGTH);
  modbus_receive(ctx, unused.data());
  modbus_set_response_timeout(ctx, seconds, microseconds);
}

}  // namespace

void Cell::Impl::serve_serial(Device& device, modbus_t* ctx, std::string path) {
  DeviceRequests requests(mutex, device);
  const int fd = modbus_get_socket(ctx);
  std::vector<std::uint8_t> query(MODBUS_MAX_ADU_LENGTH);
  {
    std::lock_guard lock(mutex);
    device.emit("connected", {{"serial", path}});
  }
  while (!stopping.load()) {
    pollfd p{fd, POLLIN, 0};
    const int ready = ::poll(&p, 1, 20);
    if (ready <= 0) continue;
    const int length = modbus_receive(ctx, query.data());
    if (length == 0) {  // for another unit on the bus
      let_absent_unit_go(ctx, fd);
      continue;
    }
    if (length < 0) {
      // A broken frame (CRC, length): drop what is left of it and keep listening.
      modbus_flush(ctx);
      continue;
    }
    drivers::ServerRequest request(ctx, query.data(), length, path);
    const auto wait = requests.hold(request);
    if (!wait) continue;
    std::this_thread::sleep_for(*wait);  // the bus has no one else to serve meanwhile
    requests.answer(request);
  }
  {
    std::lock_guard lock(mutex);
    device.emit("disconnected", {{"serial", path}, {"reason", "shutdown"}});
  }
}

// plc.yaml's unit_mode code for production.
constexpr std::uint16_t kUnitModeProduction = 1;

// One connection to hullformd's PLC server, until it fails or the cell stops. True when it
// ended because the cell stops.
bool Cell::Impl::plc_session(modbus_t* ctx) {
  const drivers::RegisterMap& map = plc->map;
  auto reg = [&](const char* name) { return *map.get(name); };
  const auto* heartbeat = reg("plc_heartbeat");
  const auto* host_heartbeat = reg("host_heartbeat");
  const auto* request = reg("turn_over_request");
  const auto* done = reg("turn_over_done");
  const auto* permission = reg("heater_permission");
  const auto* estop_ok = reg("estop_ok");
  const auto* plate_present = reg("plate_present");
  const auto* command = reg("command");
  const auto* command_seq = reg("command_seq");
  const auto* plate_id = reg("plate_id");
  const auto* unit_mode = reg("unit_mode");
  std::uint16_t beat = 0, seq = 0, last_host = 0;
  auto last_host_change = WallClock::now();
  bool host_fresh = false;
  std::size_t next_step = 0;
  while (!stopping.load()) {
    const std::uint16_t value = ++beat;
    if (modbus_write_register(ctx, heartbeat->address, value) != 1) return false;
    std::uint16_t host_beat = 0;
    if (modbus_read_input_registers(ctx, host_heartbeat->address, 1, &host_beat) != 1) return false;
    const auto now = WallClock::now();
    if (host_beat != last_host) {
      last_host = host_beat;
      last_host_change = now;
      if (!host_fresh) {
        std::lock_guard lock(mutex);
        events.emit(context.sim_s, "plc", "heartbeat_fresh");
      }
      host_fresh = true;
    } else if (host_fresh &&
               now - last_host_change > std::chrono::milliseconds(plc->host_heartbeat_timeout_ms)) {
      host_fresh = false;
      std::lock_guard lock(mutex);
      events.emit(context.sim_s, "plc", "heartbeat_lost");
    }
    // The PLC's hard-wired outputs: permission only while the host is alive.
    const bool allow = plc->heater_permission && host_fresh;
    {
      std::lock_guard lock(mutex);
      if (head->bank().bit("heater_permission") != allow) {
        head->bank().set_bit("heater_permission", allow);
        events.emit(context.sim_s, "plc", allow ? "heater_permission_on" : "heater_permission_off");
      }
    }
    if (modbus_write_bit(ctx, permission->address, allow ? 1 : 0) != 1) return false;
    if (modbus_write_bit(ctx, estop_ok->address, 1) != 1) return false;
    // The PLC's mode switch stands at production: hullformd runs cycles in no other mode.
    if (modbus_write_register(ctx, unit_mode->address, kUnitModeProduction) != 1) return false;
    if (modbus_write_bit(ctx, plate_present->address, 1) != 1) return false;
    // The script.
    double sim_s = 0;
    {
      std::lock_guard lock(mutex);
      sim_s = context.sim_s;
    }
    while (next_step < plc->script.size() && plc->script[next_step].at_sim_s <= sim_s) {
      const PlcStep& step = plc->script[next_step++];
      if (!step.plate_id.empty()) {
        auto words = drivers::encode_text(*plate_id, step.plate_id);
        if (words && modbus_write_registers(ctx, plate_id->address, static_cast<int>(words->size()),
                                            words->data()) < 0)
          return false;
      }
      if (++seq == 0) seq = 1;
      const std::uint16_t words[2] = {static_cast<std::uint16_t>(step.command), seq};
      if (command_seq->address != command->address + 1 ||
          modbus_write_registers(ctx, command->address, 2, words) != 2)
        return false;
      std::lock_guard lock(mutex);
      events.emit(context.sim_s, "plc", "command",
                  {{"code", step.command}, {"seq", seq}, {"plate_id", step.plate_id}});
    }
    // The crane: a new turn-over request is worked on, then confirmed.
    std::uint16_t asked = 0, confirmed = 0;
    if (modbus_read_input_registers(ctx, request->address, 1, &asked) != 1) return false;
    if (modbus_read_registers(ctx, done->address, 1, &confirmed) != 1) return false;
    {
      std::lock_guard lock(mutex);
      if (asked != 0 && asked != confirmed && asked != turn_over_asked) {
        turn_over_asked = asked;
        turn_over_ready_s = context.sim_s + plc->turn_over_s;
        events.emit(context.sim_s, "crane", "turn_over_started", {{"request", asked}});
      }
      confirmed = turn_over_finished;
    }
    if (confirmed != 0 && modbus_write_register(ctx, done->address, confirmed) != 1) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return true;
}

void Cell::Impl::plc_loop() {
  const std::string port = std::to_string(plc->port);
  auto backoff = std::chrono::milliseconds(200);
  while (!stopping.load()) {
    modbus_t* ctx = modbus_new_tcp_pi(plc->host.c_str(), port.c_str());
    if (ctx == nullptr) return;
    modbus_set_response_timeout(ctx, 0, 500000);
    if (modbus_connect(ctx) == 0) {
      backoff = std::chrono::milliseconds(200);
      {
        std::lock_guard lock(mutex);
        events.emit(context.sim_s, "plc", "connected", {{"peer", plc->host + ":" + port}});
      }
      const bool done = plc_session(ctx);
      const int saved = errno;
      std::lock_guard lock(mutex);
      events.emit(context.sim_s, "plc", "disconnected",
                  {{"peer", plc->host + ":" + port},
                   {"reason", done ? "shutdown" : modbus_strerror(saved)}});
    }
    modbus_close(ctx);
    modbus_free(ctx);
    for (auto waited = std::chrono::milliseconds(0); waited < backoff && !stopping.load();
         waited += std::chrono::milliseconds(20))
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    backoff = std::min(backoff * 2, std::chrono::milliseconds(2000));
  }
}

Result<void> Cell::run_plc(PlcOptions options) {
  for (const char* name : {"plc_heartbeat", "host_heartbeat", "turn_over_request", "turn_over_done",
                           "heater_permission", "estop_ok", "plate_present", "command",
                           "command_seq", "plate_id", "unit_mode"}) {
    if (auto r = options.map.get(name); !r) return tl::unexpected(r.error());
  }
  Impl& m = *impl_;
  m.plc = std::move(options);
  m.crane_rng.seed(m.options.seed * 104729 + 3);
  m.pending.push_back([&m] { m.listeners.emplace_back([&m] { m.plc_loop(); }); });
  return {};
}

Cell::Cell(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Cell::~Cell() { shutdown(); }

Result<std::unique_ptr<Cell>> Cell::create(plant::Plant plant, CellOptions options) {
  auto impl = std::make_unique<Impl>(std::move(plant), std::move(options));
  if (!impl->options.events_file.empty()) {
    if (auto r = impl->events.open(impl->options.events_file); !r) return tl::unexpected(r.error());
  }
  impl->context.events = &impl->events;
  impl->faults = impl->options.faults;
  impl->events.set_listener(
      [m = impl.get()](const nlohmann::ordered_json& line) { m->match_event(line); });
  impl->context.time_scale = impl->options.time_scale;
  // The devices read their registers by name: a map without one is refused here.
  try {
    impl->gantry = std::make_unique<Gantry>(impl->options.gantry_map, impl->context, impl->options);
    impl->head = std::make_unique<Head>(impl->options.head_map, impl->context, impl->options);
  } catch (const std::exception& e) {
    return make_error(ErrorCode::InvalidConfig, e.what());
  }
  return std::unique_ptr<Cell>(new Cell(std::move(impl)));
}

Result<Endpoint> Cell::listen_tcp(CellDevice which, const std::string& host, int port) {
  Impl& m = *impl_;
  Device* device = which == CellDevice::gantry ? static_cast<Device*>(m.gantry.get())
                                               : static_cast<Device*>(m.head.get());
  auto requests = std::make_unique<DeviceRequests>(m.mutex, *device);
  drivers::ServerOptions options;
  options.host = host;
  options.port = port;
  options.max_clients = kMaxClients;
  auto server = drivers::TcpServer::bind(options, *requests);
  if (!server) return tl::unexpected(server.error());
  const int bound = (*server)->port();
  m.servers.push_back({device, std::move(requests), std::move(*server)});
  return Endpoint{host, bound, "", 1};
}

Result<Endpoint> Cell::open_serial(CellDevice which, const SerialLine& line) {
  Impl& m = *impl_;
  modbus_t* ctx = modbus_new_rtu(line.path.c_str(), line.baud, line.parity, 8, 1);
  if (ctx == nullptr) {
    return make_error(ErrorCode::InvalidConfig,
                      "serial line " + line.path + ": " + modbus_strerror(errno));
  }
  modbus_set_slave(ctx, line.unit);
  if (modbus_connect(ctx) != 0) {
    const int saved = errno;
    modbus_free(ctx);
    return make_error(ErrorCode::Unavailable,
                      "cannot open serial line " + line.path + " (" + std::strerror(saved) + ")");
  }
  m.serial_contexts.push_back(ctx);
  Device* device = which == CellDevice::gantry ? static_cast<Device*>(m.gantry.get())
                                               : static_cast<Device*>(m.head.get());
  m.pending.push_back([&m, device, ctx, path = line.path] {
    m.listeners.emplace_back([&m, device, ctx, path] { m.serve_serial(*device, ctx, path); });
  });
  return Endpoint{"", 0, line.path, line.unit};
}

void Cell::start() {
  Impl& m = *impl_;
  m.write_state();  // the plate as delivered, before anyone heats it
  m.ticker = std::thread([&m] { m.run_ticker(); });
  for (auto& served : m.servers) served.server->serve();
  for (auto& launch : m.pending) launch();
  m.pending.clear();
}

void Cell::shutdown() {
  Impl& m = *impl_;
  if (m.shut_down) return;
  m.shut_down = true;
  {
    std::lock_guard lock(m.mutex);
    m.head->heater_off_for_shutdown();
  }
  m.stopping = true;
  if (m.ticker.joinable()) m.ticker.join();
  for (auto& t : m.listeners) t.join();
  for (auto& served : m.servers) served.server->stop();
  for (modbus_t* ctx : m.serial_contexts) {
    modbus_close(ctx);
    modbus_free(ctx);
  }
  m.plant_work();  // the interrupted pass, as far as it got
  m.write_state();
  m.events.emit(m.context.sim_s, "sim", "stopped");
}

}  // namespace hullform::sim_cell
