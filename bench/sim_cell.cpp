// bench/sim_cell: one iteration of the loop against the simulated cell over loopback Modbus TCP,
// timed in wall seconds. `hullform-sim serve` runs as a child process; this program is the host:
// it homes the gantry, scans the plate's bed area (about 10 simulated minutes for the sample
// plate), reads the scan through the paged buffer, plans the first job with the cycle library,
// uploads it pass by pass to the heating head, starts it and waits until every pass is done.
//
//   build-bench/bench/sim_cell [SCENARIO] [--time-scale K]   (default the sample plate, 600)

#include <fcntl.h>
#include <modbus/modbus.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "hullform/cycle/step.hpp"
#include "hullform/drivers/register_map.hpp"
#include "hullform/sim_cell/pass_buffer.hpp"
#include "plant_setup.hpp"
#include "scenario.hpp"

namespace {

namespace fs = std::filesystem;
using hullform::drivers::Register;
using hullform::drivers::RegisterMap;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// A libmodbus client of one device, by the map's names.
class Device {
 public:
  Device(int port, RegisterMap map) : map_(std::move(map)) {
    ctx_ = modbus_new_tcp_pi("127.0.0.1", std::to_string(port).c_str());
    modbus_set_response_timeout(ctx_, 2, 0);
    if (ctx_ == nullptr || modbus_connect(ctx_) != 0)
      throw std::runtime_error("cannot connect to port " + std::to_string(port));
  }
  ~Device() {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  Device(const Device&) = delete;
  Device& operator=(const Device&) = delete;

  const RegisterMap& map() const { return map_; }
  const Register& reg(const char* name) const { return **map_.get(name); }
  std::vector<std::uint16_t> words(const char* name) {
    const Register& r = reg(name);
    std::vector<std::uint16_t> out(static_cast<std::size_t>(r.size()));
    auto blocks = hullform::drivers::split_transfer(r.table, hullform::drivers::Transfer::read,
                                                    r.address, r.size());
    for (const auto& b : *blocks) {
      std::uint16_t* at = out.data() + (b.address - r.address);
      const int n = r.table == hullform::drivers::Table::holding
                        ? modbus_read_registers(ctx_, b.address, b.count, at)
                        : modbus_read_input_registers(ctx_, b.address, b.count, at);
      if (n != b.count)
        throw std::runtime_error(std::string("read ") + name + ": " + modbus_strerror(errno));
    }
    return out;
  }
  std::vector<double> numbers(const char* name) {
    return *hullform::drivers::decode_numbers(map_, reg(name), words(name), reg(name).address);
  }
  double number(const char* name) { return numbers(name).front(); }
  void write_words(const char* name, const std::vector<std::uint16_t>& w) {
    const Register& r = reg(name);
    auto blocks = hullform::drivers::split_transfer(r.table, hullform::drivers::Transfer::write,
                                                    r.address, static_cast<int>(w.size()));
    for (const auto& b : *blocks) {
      if (modbus_write_registers(ctx_, b.address, b.count, w.data() + (b.address - r.address)) !=
          b.count)
        throw std::runtime_error(std::string("write ") + name + ": " + modbus_strerror(errno));
    }
  }
  void write(const char* name, double value) {
    const double v[1] = {value};
    write_words(name, *hullform::drivers::encode_numbers(map_, reg(name), v));
  }
  // A command: code and the next sequence number in one write; waits until it is done.
  void command(int code) {
    const std::uint16_t words[2] = {static_cast<std::uint16_t>(code), ++seq_};
    if (modbus_write_registers(ctx_, reg("command").address, 2, words) != 2)
      throw std::runtime_error(std::string("command: ") + modbus_strerror(errno));
  }
  // Heartbeat while waiting until the last command is no longer busy; its result.
  int wait_result(double timeout_s) {
    const auto t0 = Clock::now();
    while (seconds_since(t0) < timeout_s) {
      beat();
      if (number("command_ack_seq") == seq_ && number("command_result") != 1)
        return static_cast<int>(number("command_result"));
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    throw std::runtime_error("command " + std::to_string(seq_) + " still busy");
  }
  void beat() { write("host_heartbeat", ++heartbeat_); }

 private:
  RegisterMap map_;
  modbus_t* ctx_ = nullptr;
  std::uint16_t seq_ = 0;
  std::uint16_t heartbeat_ = 0;
};

// `hullform-sim serve` as a child; its endpoints from the JSON line.
struct Server {
  pid_t pid = -1;
  nlohmann::json endpoints;
  Server(const std::string& scenario, double time_scale, const fs::path& dir) {
    int out[2];
    if (pipe(out) != 0) throw std::runtime_error("pipe");
    pid = fork();
    if (pid == 0) {
      dup2(out[1], 1);
      const int err = open((dir / "serve.stderr").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(err, 2);
      const std::string scale = std::to_string(time_scale);
      execl(HULLFORM_SIM, HULLFORM_SIM, "serve", scenario.c_str(), "--time-scale", scale.c_str(),
            "--state-dir", (dir / "state").c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    close(out[1]);
    std::string line;
    char c = 0;
    while (read(out[0], &c, 1) == 1 && c != '\n') line += c;
    close(out[0]);
    if (line.empty()) throw std::runtime_error("hullform-sim serve did not start");
    endpoints = nlohmann::json::parse(line);
  }
  ~Server() {
    kill(pid, SIGTERM);
    int status = 0;
    waitpid(pid, &status, 0);
  }
};

// The plate's extent on the bed, from the face the server wrote at start.
std::array<double, 4> plate_box(const fs::path& ply) {
  std::ifstream in(ply);
  std::string line;
  while (std::getline(in, line) && line != "end_header") {
  }
  std::array<double, 4> box = {1e9, 1e9, -1e9, -1e9};
  double x = 0, y = 0, z = 0;
  while (in >> x >> y >> z) {
    box = {std::min(box[0], x), std::min(box[1], y), std::max(box[2], x), std::max(box[3], y)};
  }
  return box;
}

std::vector<hullform::geometry::Vec3> read_scan(Device& gantry) {
  std::vector<hullform::geometry::Vec3> points;
  const int pages = static_cast<int>(gantry.number("scan_page_count"));
  for (int page = 0; page < pages; ++page) {
    gantry.write("scan_page", page);
    const int n = static_cast<int>(gantry.number("scan_page_points"));
    const auto xyz = gantry.numbers("scan_page_xyz_mm");
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<std::size_t>(3 * i);
      points.emplace_back(xyz[k], xyz[k + 1], xyz[k + 2]);
    }
  }
  return points;
}

int run(const std::string& scenario_file, double time_scale) {
  auto scenario = hullform::sim::load_scenario(scenario_file);
  if (!scenario) throw std::runtime_error(scenario.error().message);
  auto design = hullform::sim::prepare_design(*scenario);
  if (!design) throw std::runtime_error(design.error().message);
  const fs::path dir =
      fs::temp_directory_path() / ("hullform-bench-sim-cell-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const auto t_launch = Clock::now();
  Server server(scenario_file, time_scale, dir);
  const double startup_s = seconds_since(t_launch);
  Device gantry(server.endpoints["gantry"]["port"].get<int>(),
                *hullform::drivers::load_register_map(scenario->gantry_map));
  Device head(server.endpoints["head"]["port"].get<int>(),
              *hullform::drivers::load_register_map(scenario->head_map));

  const auto t0 = Clock::now();
  // Scan: the plate's bed area and a margin, profiles at the scenario's spacing.
  const auto box = plate_box(dir / "state" / "plate.ply");
  gantry.command(2);  // home
  if (gantry.wait_result(60) != 2) throw std::runtime_error("home failed");
  const double margin_mm = scenario->spacing_mm;  // one profile beyond each edge
  gantry.write("scan_x0_mm", box[0] - margin_mm);
  gantry.write("scan_y0_mm", box[1] - margin_mm);
  gantry.write("scan_x1_mm", box[2] + margin_mm);
  gantry.write("scan_y1_mm", box[3] + margin_mm);
  gantry.write("scan_line_spacing_mm", scenario->spacing_mm);
  gantry.write("scan_point_spacing_mm", scenario->spacing_mm);
  // As the gantry times it: profiles along X, one every line spacing in Y.
  const double scan_sim_s =
      (std::floor((box[3] - box[1] + 2 * margin_mm) / scenario->spacing_mm) + 1) *
      (box[2] - box[0] + 2 * margin_mm) / scenario->scan_speed_mm_s;
  const auto t_scan = Clock::now();
  gantry.command(4);
  if (gantry.wait_result(600) != 2) throw std::runtime_error("scan failed");
  const double scan_s = seconds_since(t_scan);
  const auto t_read = Clock::now();
  const auto points = read_scan(gantry);
  const double read_s = seconds_since(t_read);

  // Plan the first job from the scan, as hullformd's cycle would.
  const auto t_plan = Clock::now();
  hullform::cycle::CycleState state;
  auto stepped =
      hullform::cycle::step(*design, state, points, hullform::sim::cycle_options(*scenario, 1, 0));
  if (!stepped) throw std::runtime_error(stepped.error().message);
  if (!stepped->plan || stepped->plan->job.passes.empty())
    throw std::runtime_error("the first scan planned no passes");
  const auto& job = stepped->plan->job;
  const double plan_s = seconds_since(t_plan);

  // Upload pass by pass, verify, start, wait for the last pass.
  const auto t_upload = Clock::now();
  head.write("job_id", 1);
  head.write("job_pass_count", static_cast<double>(job.passes.size()));
  head.command(2);
  if (head.wait_result(10) != 2) throw std::runtime_error("begin job refused");
  std::uint32_t crc = 0;
  for (const auto& pass : job.passes) {
    auto words = hullform::sim_cell::encode_pass(head.map(), pass);
    if (!words) throw std::runtime_error(words.error().message);
    head.write("pass_index", words->index);
    head.write("pass_point_count", words->point_count);
    head.write("pass_side", words->side);
    head.write_words("pass_power_kw", words->power_kw);
    head.write_words("pass_path_mm", words->path_mm);
    head.write_words("pass_speed_mm_s", words->speed_mm_s);
    head.command(3);
    if (head.wait_result(10) != 2) throw std::runtime_error("store pass refused");
    crc = hullform::drivers::crc32_registers(hullform::sim_cell::pass_record(*words), crc);
  }
  head.write("job_crc32", crc);
  head.command(4);
  if (head.wait_result(10) != 2) throw std::runtime_error("verify refused");
  const double upload_s = seconds_since(t_upload);
  const auto t_heat = Clock::now();
  head.write("start_pass", 0);
  head.write("start_pass_count", 0);
  head.command(5);
  if (head.wait_result(600) != 2) throw std::runtime_error("the job did not run to its end");
  const double heat_s = seconds_since(t_heat);
  const double total_s = seconds_since(t0);

  std::printf("sim_cell: %s at time scale %.0f over loopback Modbus TCP\n", scenario->name.c_str(),
              time_scale);
  std::printf("  server start      %6.2f s wall (plant setup, before the iteration)\n", startup_s);
  std::printf("  scan              %6.2f s wall (%zu points, %.0f simulated s)\n", scan_s,
              points.size(), scan_sim_s);
  std::printf("  scan read-out     %6.2f s wall (paged buffer)\n", read_s);
  std::printf("  plan (cycle step) %6.2f s wall (%zu passes, %.1f min of heating)\n", plan_s,
              job.passes.size(), job.heating_time_s() / 60);
  std::printf("  upload + verify   %6.2f s wall\n", upload_s);
  std::printf(
      "  heating           %6.2f s wall (%.0f simulated s; a plant solve after each pass)\n",
      heat_s, job.heating_time_s());
  std::printf("iteration: %.2f s wall (target <= 10 s)\n", total_s);
  fs::remove_all(dir);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario = std::string(HULLFORM_SOURCE_DIR) + "/scenarios/sample-plate.yaml";
  double time_scale = 600;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--time-scale" && i + 1 < argc) {
      time_scale = std::atof(argv[++i]);
    } else if (!arg.empty() && arg[0] != '-') {
      scenario = arg;
    } else {
      std::fprintf(stderr, "usage: sim_cell [SCENARIO] [--time-scale K]\n");
      return 2;
    }
  }
  std::signal(SIGPIPE, SIG_IGN);
  try {
    return run(scenario, time_scale);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sim_cell: error: %s\n", e.what());
    return 1;
  }
}
