// The simulated cell on the wire: the real `hullform-sim serve` binary as a child process,
// driven with plain libmodbus client calls over TCP, addresses from the register maps.

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "hullform/drivers/register_map.hpp"
#include "hullform/io/job_file.hpp"
#include "hullform/sim_cell/pass_buffer.hpp"

namespace {

namespace fs = std::filesystem;
using hullform::drivers::RegisterMap;
using hullform::drivers::Table;
using Clock = std::chrono::steady_clock;

RegisterMap load_map(const std::string& name) {
  auto map = hullform::drivers::load_register_map(fs::path(HULLFORM_REGISTERS_DIR) / name);
  if (!map) throw std::runtime_error(map.error().message);
  return *map;
}

double unix_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// A libmodbus client of one device, reading and writing by the map's names.
class Client {
 public:
  Client(const std::string& host, int port, RegisterMap map) : map_(std::move(map)) {
    ctx_ = modbus_new_tcp_pi(host.c_str(), std::to_string(port).c_str());
    modbus_set_response_timeout(ctx_, 2, 0);
    modbus_set_slave(ctx_, 1);
    if (modbus_connect(ctx_) != 0) throw std::runtime_error("connect failed");
  }
  ~Client() {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  modbus_t* ctx() { return ctx_; }
  const RegisterMap& map() const { return map_; }
  const hullform::drivers::Register& reg(const char* name) const { return **map_.get(name); }

  std::vector<std::uint16_t> read_words(const char* name) {
    const auto& r = reg(name);
    std::vector<std::uint16_t> words(static_cast<std::size_t>(r.size()));
    for (int done = 0; done < r.size(); done += 125) {
      const int n = std::min(125, r.size() - done);
      const int rc =
          r.table == Table::holding
              ? modbus_read_registers(ctx_, r.address + done, n, words.data() + done)
              : modbus_read_input_registers(ctx_, r.address + done, n, words.data() + done);
      if (rc != n)
        throw std::runtime_error(std::string("read ") + name + ": " + modbus_strerror(errno));
    }
    return words;
  }
  double number(const char* name) {
    const auto& r = reg(name);
    auto w = read_words(name);
    auto values = hullform::drivers::decode_numbers(map_, r, w, r.address);
    return values->front();
  }
  std::vector<double> numbers(const char* name) {
    const auto& r = reg(name);
    auto w = read_words(name);
    return *hullform::drivers::decode_numbers(map_, r, w, r.address);
  }
  bool bit(const char* name) {
    const auto& r = reg(name);
    std::uint8_t b = 0;
    const int rc = r.table == Table::coil ? modbus_read_bits(ctx_, r.address, 1, &b)
                                          : modbus_read_input_bits(ctx_, r.address, 1, &b);
    if (rc != 1) throw std::runtime_error(std::string("read ") + name);
    return b != 0;
  }
  std::vector<std::uint16_t> encode(const char* name, std::vector<double> values) {
    return *hullform::drivers::encode_numbers(map_, reg(name), values);
  }
  void write(const char* name, std::vector<double> values) {
    write_words(name, encode(name, values));
  }
  // Registers from the entry's first, in writes of at most 123.
  void write_words(const char* name, const std::vector<std::uint16_t>& w) {
    const auto& r = reg(name);
    for (std::size_t done = 0; done < w.size(); done += 123) {
      const int n = static_cast<int>(std::min<std::size_t>(123, w.size() - done));
      if (modbus_write_registers(ctx_, r.address + static_cast<int>(done), n, w.data() + done) != n)
        throw std::runtime_error(std::string("write ") + name + ": " + modbus_strerror(errno));
    }
  }
  // A command with its arguments already written: command and command_seq in one write.
  void command(int code, std::uint16_t seq) {
    const auto& c = reg("command");
    const auto& s = reg("command_seq");
    ASSERT_EQ(s.address, c.address + 1);
    const std::uint16_t words[2] = {static_cast<std::uint16_t>(code), seq};
    ASSERT_EQ(modbus_write_registers(ctx_, c.address, 2, words), 2) << modbus_strerror(errno);
  }
  // Waits (wall time) until command_ack_seq shows seq and the result is not busy.
  int wait_result(std::uint16_t seq, double timeout_s = 20) {
    const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
    while (Clock::now() < until) {
      if (number("command_ack_seq") == seq) {
        const int result = static_cast<int>(number("command_result"));
        if (result != 1) return result;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return -1;
  }

 private:
  RegisterMap map_;
  modbus_t* ctx_ = nullptr;
};

// The server as a child process, its endpoints from its one JSON line.
class Server {
 public:
  Server(const fs::path& dir, const std::string& scenario, double time_scale,
         const std::string& faults = "", const std::vector<std::string>& extra = {})
      : dir_(dir) {
    fs::create_directories(dir);
    std::ofstream(dir / "scenario.yaml") << scenario;
    std::ofstream(dir / "faults.yaml") << faults;
    int out[2];
    if (pipe(out) != 0) throw std::runtime_error("pipe");
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out[1], 1);
      const int err = open((dir / "stderr.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(err, 2);
      close(out[0]);
      const std::string scale = std::to_string(time_scale);
      std::vector<std::string> args = {HULLFORM_SIM,
                                       "serve",
                                       (dir / "scenario.yaml").string(),
                                       "--events",
                                       (dir / "events.jsonl").string(),
                                       "--state-dir",
                                       (dir / "state").string(),
                                       "--time-scale",
                                       scale,
                                       "--faults",
                                       (dir / "faults.yaml").string()};
      args.insert(args.end(), extra.begin(), extra.end());
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(HULLFORM_SIM, argv.data());
      _exit(127);
    }
    close(out[1]);
    std::string line;
    pollfd p{out[0], POLLIN, 0};
    const auto until = Clock::now() + std::chrono::seconds(60);
    char c = 0;
    while (Clock::now() < until && poll(&p, 1, 1000) >= 0) {
      if (!(p.revents & (POLLIN | POLLHUP))) continue;
      if (read(out[0], &c, 1) != 1) break;
      if (c == '\n') break;
      line += c;
    }
    close(out[0]);
    if (line.empty()) throw std::runtime_error("no JSON line from hullform-sim serve");
    endpoints_ = nlohmann::json::parse(line);
  }
  ~Server() { stop(); }
  int port(const char* device) const { return endpoints_[device]["port"].get<int>(); }
  std::string host(const char* device) const {
    return endpoints_[device]["host"].get<std::string>();
  }
  // SIGTERM; the exit status and the seconds it took.
  std::pair<int, double> stop() {
    if (pid_ <= 0) return {status_, 0};
    const auto start = Clock::now();
    kill(pid_, SIGTERM);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return {status_, std::chrono::duration<double>(Clock::now() - start).count()};
  }
  std::vector<nlohmann::json> events() const {
    std::vector<nlohmann::json> out;
    std::ifstream in(dir_ / "events.jsonl");
    for (std::string line; std::getline(in, line);) out.push_back(nlohmann::json::parse(line));
    return out;
  }
  const fs::path& dir() const { return dir_; }

 private:
  fs::path dir_;
  pid_t pid_ = -1;
  int status_ = 0;
  nlohmann::json endpoints_;
};

std::string scenario_text(const std::string& extra = "") {
  return std::string("name: cell-test\ndesign: ") + HULLFORM_DATA_DIR +
         "/samples/plate.yaml\nthickness_mm: 29\nplant: {mesh_edge_mm: 40}\n"
         "scanner: {noise_mm: 0, dropout_fraction: 0, outlier_fraction: 0}\n"
         "placement: {x_mm: 800, y_mm: -300, yaw_deg: 25}\nseed: 5\n" +
         extra;
}

// The plate's extent in the cell frame, from the state the server wrote at start.
struct Box {
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9, z = 0;
};
Box plate_box(const fs::path& ply) {
  std::ifstream in(ply);
  std::string line;
  while (std::getline(in, line) && line != "end_header") {
  }
  Box b;
  double x, y, z;
  while (in >> x >> y >> z) {
    b.x0 = std::min(b.x0, x);
    b.x1 = std::max(b.x1, x);
    b.y0 = std::min(b.y0, y);
    b.y1 = std::max(b.y1, y);
    b.z = z;
  }
  return b;
}

class CellServe : public ::testing::Test {
 protected:
  void start(double time_scale, const std::string& extra = "", const std::string& faults = "") {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("hullform-cell-" + std::to_string(getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    server_ = std::make_unique<Server>(dir_, scenario_text(extra), time_scale, faults);
    gantry_ = std::make_unique<Client>(server_->host("gantry"), server_->port("gantry"),
                                       load_map("gantry.yaml"));
    head_ = std::make_unique<Client>(server_->host("head"), server_->port("head"), head_map_);
  }
  void TearDown() override {
    gantry_.reset();
    head_.reset();
    if (server_) server_->stop();
    if (!HasFailure()) fs::remove_all(dir_);
  }
  void beat() { head_->write("host_heartbeat", {static_cast<double>(++heartbeat_)}); }
  // A one-pass job along X through the middle of the plate.
  void upload(std::uint32_t job_id, double length_mm, double speed_mm_s, bool verify = true,
              std::uint32_t crc_error = 0) {
    const Box b = plate_box(dir_ / "state" / "plate.ply");
    const double cx = (b.x0 + b.x1) / 2, cy = (b.y0 + b.y1) / 2;
    head_->write("job_id", {static_cast<double>(job_id)});
    head_->write("job_pass_count", {1});
    head_->command(2, next_seq());
    ASSERT_EQ(head_->wait_result(seq_), 2);
    std::vector<double> path = {cx - length_mm / 2, cy, b.z, cx, cy, b.z,
                                cx + length_mm / 2, cy, b.z};
    std::vector<double> speeds = {speed_mm_s, speed_mm_s};
    path.resize(300, 0.0);
    speeds.resize(99, 0.0);
    head_->write("pass_index", {0});
    head_->write("pass_point_count", {3});
    head_->write("pass_side", {0});
    head_->write("pass_power_kw", {30});
    head_->write("pass_path_mm", path);
    head_->write("pass_speed_mm_s", speeds);
    head_->command(3, next_seq());
    ASSERT_EQ(head_->wait_result(seq_), 2);
    // The client's CRC-32 of the record, as the map's header defines it.
    std::vector<std::uint16_t> record = {0, 3, 0};
    for (auto w : head_->encode("pass_power_kw", {30})) record.push_back(w);
    auto pw = head_->encode("pass_path_mm", path);
    record.insert(record.end(), pw.begin(), pw.begin() + 18);
    auto sw = head_->encode("pass_speed_mm_s", speeds);
    record.insert(record.end(), sw.begin(), sw.begin() + 4);
    job_crc_ = hullform::drivers::crc32_registers(record);
    ASSERT_EQ(static_cast<std::uint32_t>(head_->number("last_stored_pass_crc32")), job_crc_);
    ASSERT_EQ(static_cast<std::uint32_t>(head_->number("stored_job_crc32")), job_crc_);
    if (!verify) return;
    head_->write("job_crc32", {static_cast<double>(job_crc_ ^ crc_error)});
    head_->command(4, next_seq());
    head_->wait_result(seq_);
  }
  std::uint16_t next_seq() { return ++seq_; }
  void start_job() {
    head_->write("start_pass", {0});
    head_->write("start_pass_count", {0});
    head_->command(5, next_seq());
  }
  // The new value of a read that may fail: -1 and errno on failure.
  static int read_once(modbus_t* ctx, int address) {
    std::uint16_t w = 0;
    return modbus_read_input_registers(ctx, address, 1, &w) == 1 ? w : -1;
  }
  bool wait_for(const std::function<bool()>& condition, double timeout_s = 10) {
    const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
    while (Clock::now() < until) {
      if (condition()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  int count(const char* device, const char* event) const {
    int n = 0;
    for (const auto& e : server_->events())
      if (e["device"] == device && e["event"] == event) ++n;
    return n;
  }

  fs::path dir_;
  RegisterMap head_map_ = load_map("head.yaml");
  std::unique_ptr<Server> server_;
  std::unique_ptr<Client> gantry_, head_;
  std::uint16_t seq_ = 0;
  std::uint16_t heartbeat_ = 0;
  std::uint32_t job_crc_ = 0;
};

TEST_F(CellServe, ScanReturnsThePlantsPointsWithMatchingCountAndCrc) {
  start(2000);
  const Box b = plate_box(dir_ / "state" / "plate.ply");
  std::uint16_t seq = 0;
  gantry_->command(2, ++seq);  // home
  ASSERT_EQ(gantry_->wait_result(seq), 2);
  gantry_->write("scan_x0_mm", {b.x0 - 50});
  gantry_->write("scan_y0_mm", {b.y0 - 50});
  gantry_->write("scan_x1_mm", {b.x1 + 50});
  gantry_->write("scan_y1_mm", {b.y1 + 50});
  gantry_->write("scan_line_spacing_mm", {20});
  gantry_->write("scan_point_spacing_mm", {20});
  gantry_->command(4, ++seq);
  ASSERT_EQ(gantry_->wait_result(seq), 2);
  ASSERT_TRUE(gantry_->bit("scan_ready"));
  const auto count = static_cast<std::size_t>(gantry_->number("scan_point_count"));
  const int pages = static_cast<int>(gantry_->number("scan_page_count"));
  const int per_page = static_cast<int>(gantry_->number("scan_points_per_page"));
  ASSERT_EQ(pages, static_cast<int>((count + per_page - 1) / per_page));
  // The sample plate is 949 x 799 mm: about its area / 20^2 points.
  EXPECT_NEAR(static_cast<double>(count), 949.0 * 799.0 / 400.0, 0.05 * 949.0 * 799.0 / 400.0);
  std::uint32_t crc = 0;
  std::size_t points = 0;
  int last_profile = 0;
  for (int page = 0; page < pages; ++page) {
    gantry_->write("scan_page", {static_cast<double>(page)});
    ASSERT_EQ(gantry_->number("scan_page_echo"), page);
    const int n = static_cast<int>(gantry_->number("scan_page_points"));
    const auto xyz_words = gantry_->read_words("scan_page_xyz_mm");
    const auto xyz = gantry_->numbers("scan_page_xyz_mm");
    const auto profile = gantry_->read_words("scan_page_profile");
    std::vector<std::uint16_t> record;
    for (int i = 0; i < n; ++i) {
      record.insert(record.end(), xyz_words.begin() + 6 * i, xyz_words.begin() + 6 * i + 6);
      record.push_back(profile[static_cast<std::size_t>(i)]);
      // Noise-free: on the flat plate's top face, inside the area, profiles in order.
      EXPECT_NEAR(xyz[static_cast<std::size_t>(3 * i + 2)], b.z, 1e-3);
      EXPECT_GE(xyz[static_cast<std::size_t>(3 * i)], b.x0 - 50);
      EXPECT_GE(profile[static_cast<std::size_t>(i)], last_profile);
      last_profile = profile[static_cast<std::size_t>(i)];
    }
    ASSERT_EQ(hullform::drivers::crc32_registers(record),
              static_cast<std::uint32_t>(gantry_->number("scan_page_crc32")));
    crc = hullform::drivers::crc32_registers(record, crc);
    points += static_cast<std::size_t>(n);
  }
  EXPECT_EQ(points, count);
  EXPECT_EQ(crc, static_cast<std::uint32_t>(gantry_->number("scan_crc32")));
  EXPECT_EQ(last_profile + 1, static_cast<int>(gantry_->number("scan_profile_count")));
  EXPECT_EQ(CellServe::count("gantry", "scan_done"), 1);
}

TEST_F(CellServe, JobWithAWrongCrcIsRefused) {
  start(100);
  beat();
  upload(7, 400, 10, true, 0x1);
  EXPECT_EQ(head_->number("command_result"), 3);
  EXPECT_EQ(head_->number("command_reason"), 8);
  EXPECT_FALSE(head_->bit("job_verified"));
  EXPECT_EQ(count("head", "job_refused"), 1);
  EXPECT_EQ(count("head", "job_uploaded"), 0);
}

TEST_F(CellServe, StartWithoutAVerifiedJobIsRefused) {
  start(100);
  beat();
  upload(8, 400, 10, false);
  head_->write("start_pass", {0});
  head_->write("start_pass_count", {0});
  head_->command(5, next_seq());
  EXPECT_EQ(head_->wait_result(seq_), 3);
  EXPECT_EQ(head_->number("command_reason"), 7);
  EXPECT_FALSE(head_->bit("heater_on"));
  EXPECT_EQ(count("head", "pass_started"), 0);
}

TEST_F(CellServe, AResentCommandWithTheSameSequenceNumberRunsOnce) {
  start(200);
  beat();
  upload(9, 400, 10);
  ASSERT_TRUE(head_->bit("job_verified"));
  head_->write("start_pass", {0});
  head_->write("start_pass_count", {0});
  const std::uint16_t start_seq = next_seq();
  head_->command(5, start_seq);
  head_->command(5, start_seq);  // as after a reconnect
  beat();
  ASSERT_EQ(head_->wait_result(start_seq), 2);
  head_->command(5, start_seq);  // and once more after the pass is done
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  int started = 0, done = 0, duplicates = 0;
  for (const auto& e : server_->events()) {
    if (e["event"] == "pass_started" && e["job_id"] == 9 && e["pass"] == 0) ++started;
    if (e["event"] == "pass_done" && e["job_id"] == 9 && e["pass"] == 0) ++done;
    if (e["event"] == "command" && e["seq"] == start_seq && e["outcome"] == "duplicate") {
      ++duplicates;
      EXPECT_EQ(e["name"], "start");  // the first word of head.yaml's label for code 5
    }
  }
  EXPECT_EQ(started, 1);
  EXPECT_EQ(done, 1);
  EXPECT_EQ(duplicates, 2);
  EXPECT_EQ(head_->number("passes_done"), 1);
}

TEST_F(CellServe, HeartbeatLossStopsTheHeaterWithinTheWatchdogTimeout) {
  start(5, "cell: {watchdog_timeout_ms: 300}\n");
  beat();
  upload(10, 400, 2);
  head_->write("start_pass", {0});
  head_->write("start_pass_count", {0});
  head_->command(5, next_seq());
  for (int i = 0; i < 5; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    beat();
  }
  ASSERT_TRUE(head_->bit("heater_on"));
  const double last_beat_s = unix_now();
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  EXPECT_FALSE(head_->bit("heater_on"));
  double off_s = 0;
  for (const auto& e : server_->events())
    if (e["device"] == "head" && e["event"] == "heater_off") off_s = e["wall_s"].get<double>();
  ASSERT_GT(off_s, 0);
  EXPECT_LE(off_s - last_beat_s, 0.3 + 0.1);
  EXPECT_GE(off_s - last_beat_s, 0.25);
  EXPECT_EQ(count("head", "heartbeat_lost"), 1);
  EXPECT_EQ(count("head", "pass_interrupted"), 1);
  EXPECT_EQ(static_cast<int>(head_->number("alarm_word")) & 2, 2);
  EXPECT_EQ(head_->number("interrupted_pass"), 0);
  const double fraction = head_->number("interrupted_fraction");
  EXPECT_GT(fraction, 0);
  EXPECT_LT(fraction, 1);
}

TEST_F(CellServe, ARequestOutsideTheMapGetsException02) {
  start(100);
  std::uint16_t words[4];
  // Holding 2..9 of the head lie between entries; input 2000 beyond the last one.
  EXPECT_EQ(modbus_read_registers(head_->ctx(), 2, 2, words), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_read_input_registers(head_->ctx(), 2000, 1, words), -1);
  EXPECT_EQ(errno, EMBXILADD);
  // A block that starts inside the map and runs out of it.
  const auto& last = head_->reg("pass_speed_mm_s");
  EXPECT_EQ(modbus_read_registers(head_->ctx(), last.last_address(), 2, words), -1);
  EXPECT_EQ(errno, EMBXILADD);
  // The server still answers this client and a second one.
  EXPECT_EQ(head_->number("map_version"), 1);
  Client other(server_->host("head"), server_->port("head"), load_map("head.yaml"));
  EXPECT_EQ(other.number("map_version"), 1);
}

TEST_F(CellServe, AWriteToAReadOnlyRegisterGetsAnExceptionAndChangesNothing) {
  // The shipped maps keep every holding register rw; this map adds a read-only one.
  const fs::path map_file =
      fs::temp_directory_path() / ("hullform-head-ro-" + std::to_string(getpid()) + ".yaml");
  {
    std::ifstream in(fs::path(HULLFORM_REGISTERS_DIR) / "head.yaml");
    std::stringstream text;
    text << in.rdbuf()
         << "  - name: serial_number\n    table: holding\n    address: 50\n    type: u16\n"
            "    access: r\n    description: \"read-only holding register\"\n";
    std::ofstream(map_file) << text.str();
  }
  auto map = hullform::drivers::load_register_map(map_file);
  ASSERT_TRUE(map) << map.error().message;
  head_map_ = *map;
  start(100, "cell: {head_map: " + map_file.string() + "}\n");
  const std::uint16_t value = 1234;
  EXPECT_EQ(modbus_write_register(head_->ctx(), 50, value), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_registers(head_->ctx(), 50, 1, &value), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(head_->number("serial_number"), 0);
  // The input table has no write function at all; a value out of range is exception 03.
  const auto& wd = head_->reg("watchdog_timeout_ms");
  EXPECT_EQ(modbus_write_register(head_->ctx(), wd.address, 50), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  EXPECT_EQ(head_->number("watchdog_timeout_ms"), 1000);
  fs::remove(map_file);
}

TEST_F(CellServe, SigtermStopsTheHeaterWritesTheStateAndExitsWithinASecond) {
  start(5);
  beat();
  upload(11, 400, 2);
  head_->write("start_pass", {0});
  head_->write("start_pass_count", {0});
  head_->command(5, next_seq());
  beat();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_TRUE(head_->bit("heater_on"));
  gantry_.reset();
  head_.reset();
  const auto [status, seconds] = server_->stop();
  EXPECT_EQ(status, 0);
  EXPECT_LT(seconds, 1.0);
  bool shutdown_off = false;
  for (const auto& e : server_->events())
    if (e["event"] == "heater_off" && e["reason"] == "shutdown") shutdown_off = true;
  EXPECT_TRUE(shutdown_off);
  std::ifstream in(dir_ / "state" / "state.json");
  const auto state = nlohmann::json::parse(in);
  EXPECT_EQ(state["passes_run"], 1);  // the interrupted pass, heated as far as it got
  EXPECT_GT(state["heater_on_s"].get<double>(), 0);
}

TEST_F(CellServe, AMalformedRequestIsRefusedAndTheOthersKeepBeingServed) {
  start(100);
  auto raw = [&] {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(server_->port("head")));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    EXPECT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    return fd;
  };
  // Function 0x07 (read exception status), which the devices do not serve: exception 01.
  const int fd = raw();
  const std::uint8_t fc07[] = {0x00, 0x01, 0x00, 0x00, 0x00, 0x02, 0x01, 0x07};
  ASSERT_EQ(write(fd, fc07, sizeof fc07), static_cast<ssize_t>(sizeof fc07));
  std::uint8_t reply[16] = {};
  pollfd p{fd, POLLIN, 0};
  ASSERT_EQ(poll(&p, 1, 2000), 1);
  ASSERT_EQ(read(fd, reply, sizeof reply), 9);
  EXPECT_EQ(reply[7], 0x87);
  EXPECT_EQ(reply[8], 0x01);
  // Half a frame, then silence: that connection waits alone.
  const int stalled = raw();
  const std::uint8_t half[] = {0x00, 0x02, 0x00, 0x00, 0x00, 0x06, 0x01, 0x03};
  ASSERT_EQ(write(stalled, half, sizeof half), static_cast<ssize_t>(sizeof half));
  const auto t0 = Clock::now();
  EXPECT_EQ(head_->number("map_version"), 1);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 0.25);
  close(stalled);
  close(fd);
  EXPECT_EQ(head_->number("map_version"), 1);
}

// === Faults: one test per action

// A fault on the head, fired when the test's client connects to it.
std::string on_head_connected(const std::string& action) {
  return "- at: {event: connected, device: head}\n  device: head\n  action: " + action + "\n";
}

TEST_F(CellServe, FaultDropConnectionClosesTheDevicesConnections) {
  start(100, "", on_head_connected("drop_connection"));
  const int name = head_->reg("map_version").address;
  ASSERT_TRUE(wait_for([&] { return read_once(head_->ctx(), name) < 0; }, 5));
  EXPECT_EQ(count("head", "fault"), 1);
  EXPECT_TRUE(wait_for([&] { return count("head", "disconnected") == 1; }, 5));
  // Once only: a new connection is served.
  Client again(server_->host("head"), server_->port("head"), load_map("head.yaml"));
  EXPECT_EQ(again.number("map_version"), 1);
}

TEST_F(CellServe, FaultFreezeAcceptsConnectionsButAnswersNothing) {
  start(100, "", on_head_connected("freeze\n  for_s: 1.5"));
  ASSERT_TRUE(wait_for([&] { return count("head", "fault") == 1; }, 5));
  const int address = head_->reg("map_version").address;
  modbus_set_response_timeout(head_->ctx(), 0, 300000);
  EXPECT_EQ(read_once(head_->ctx(), address), -1);
  EXPECT_EQ(errno, ETIMEDOUT);
  // Connecting still succeeds.
  modbus_t* other = modbus_new_tcp_pi(server_->host("head").c_str(),
                                      std::to_string(server_->port("head")).c_str());
  modbus_set_response_timeout(other, 0, 300000);
  EXPECT_EQ(modbus_connect(other), 0);
  EXPECT_EQ(read_once(other, address), -1);
  modbus_close(other);
  modbus_free(other);
  // And the device answers again afterwards.
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  Client again(server_->host("head"), server_->port("head"), load_map("head.yaml"));
  EXPECT_EQ(again.number("map_version"), 1);
}

TEST_F(CellServe, FaultDelayRepliesAnswersThatLate) {
  start(100, "", on_head_connected("delay_replies\n  ms: 400\n  for_s: 10"));
  ASSERT_TRUE(wait_for([&] { return count("head", "fault") == 1; }, 5));
  const int address = head_->reg("map_version").address;
  modbus_set_response_timeout(head_->ctx(), 0, 150000);
  EXPECT_EQ(read_once(head_->ctx(), address), -1);
  EXPECT_EQ(errno, ETIMEDOUT);
  Client patient(server_->host("head"), server_->port("head"), load_map("head.yaml"));
  const auto t0 = Clock::now();
  EXPECT_EQ(patient.number("map_version"), 1);
  EXPECT_GE(std::chrono::duration<double>(Clock::now() - t0).count(), 0.38);
}

TEST_F(CellServe, FaultExceptionAnswersEveryRequestWithTheCode) {
  start(100, "", on_head_connected("exception\n  code: 6\n  for_s: 10"));
  ASSERT_TRUE(wait_for([&] { return count("head", "fault") == 1; }, 5));
  EXPECT_EQ(read_once(head_->ctx(), head_->reg("map_version").address), -1);
  EXPECT_EQ(errno, EMBXSBUSY);
}

TEST_F(CellServe, FaultCorruptTransactionIdGivesBadDataThenRecovers) {
  start(100, "", on_head_connected("corrupt_transaction_id\n  count: 1"));
  ASSERT_TRUE(wait_for([&] { return count("head", "fault") == 1; }, 5));
  const int address = head_->reg("map_version").address;
  EXPECT_EQ(read_once(head_->ctx(), address), -1);
  EXPECT_EQ(errno, EMBBADDATA);
  modbus_flush(head_->ctx());
  EXPECT_EQ(read_once(head_->ctx(), address), 1);
}

TEST_F(CellServe, FaultAlarmStopsTheRunningPassAndLatchesUntilReset) {
  start(20, "",
        "- at: {event: pass_started, pass: 0}\n  device: head\n  action: alarm\n  code: 3\n");
  beat();
  upload(12, 400, 2);
  start_job();
  ASSERT_TRUE(wait_for([&] { return count("head", "pass_interrupted") == 1; }, 5));
  EXPECT_FALSE(head_->bit("heater_on"));
  EXPECT_EQ(head_->number("alarm_word"), 4);  // bit 2: heater fault
  EXPECT_EQ(head_->number("alarm_first_out"), 3);
  EXPECT_TRUE(head_->bit("alarm_active"));
  EXPECT_EQ(count("head", "alarm"), 1);
  // Start is refused while latched; a reset clears it.
  beat();
  start_job();
  EXPECT_EQ(head_->wait_result(seq_), 3);
  EXPECT_EQ(head_->number("command_reason"), 5);
  beat();
  head_->command(1, next_seq());
  EXPECT_EQ(head_->wait_result(seq_), 2);
  EXPECT_EQ(head_->number("alarm_word"), 0);
}

TEST_F(CellServe, FaultEstopOpensTheChainAndStopsHeating) {
  start(20, "",
        "- at: {event: pass_started, pass: 0}\n  device: head\n  action: estop\n  for_s: 0.6\n");
  beat();
  upload(13, 400, 2);
  start_job();
  ASSERT_TRUE(wait_for([&] { return count("head", "estop") == 1; }, 5));
  EXPECT_FALSE(head_->bit("estop_ok"));
  EXPECT_FALSE(head_->bit("heater_on"));
  EXPECT_EQ(static_cast<int>(head_->number("alarm_word")) & 1, 1);
  beat();
  start_job();
  EXPECT_EQ(head_->wait_result(seq_), 3);
  EXPECT_EQ(head_->number("command_reason"), 4);
  // The chain closes again; the alarm stays until a reset, and a reset does not restart.
  ASSERT_TRUE(wait_for([&] { return head_->bit("estop_ok"); }, 3));
  EXPECT_EQ(static_cast<int>(head_->number("alarm_word")) & 1, 1);
  beat();
  head_->command(1, next_seq());
  EXPECT_EQ(head_->wait_result(seq_), 2);
  EXPECT_EQ(head_->number("alarm_word"), 0);
  EXPECT_FALSE(head_->bit("heater_on"));
  EXPECT_EQ(count("head", "pass_started"), 1);
}

TEST_F(CellServe, FaultPowerCycleBringsBackPowerOnValues) {
  start(100, "", "- at: {event: job_uploaded}\n  device: head\n  action: power_cycle\n");
  beat();
  // Verify without waiting for its result: the power cycle it triggers drops this connection.
  upload(14, 400, 10, false);
  head_->write("job_crc32", {static_cast<double>(job_crc_)});
  head_->command(4, next_seq());
  ASSERT_TRUE(wait_for([&] { return count("head", "fault") == 1; }, 5));
  Client again(server_->host("head"), server_->port("head"), load_map("head.yaml"));
  EXPECT_FALSE(again.bit("job_verified"));
  EXPECT_EQ(again.number("stored_job_id"), 0);
  EXPECT_EQ(again.number("command_ack_seq"), 0);
  EXPECT_EQ(again.number("watchdog_timeout_ms"), 1000);
  EXPECT_EQ(again.number("last_stored_pass"), 65535);
  EXPECT_TRUE(wait_for([&] { return count("head", "disconnected") == 1; }, 5));
}

TEST_F(CellServe, FaultMovePlateMovesItOnTheBed) {
  start(100, "",
        "- at: {sim_s: 1}\n  device: crane\n  action: move_plate\n  dx_mm: 100\n  dy_mm: -40\n");
  const auto state_at_start = nlohmann::json::parse(std::ifstream(dir_ / "state" / "state.json"));
  ASSERT_TRUE(wait_for([&] { return count("crane", "fault") == 1; }, 5));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  gantry_.reset();
  head_.reset();
  ASSERT_EQ(server_->stop().first, 0);
  const auto state = nlohmann::json::parse(std::ifstream(dir_ / "state" / "state.json"));
  EXPECT_NEAR(state["cell_from_plate"][0][3].get<double>(),
              state_at_start["cell_from_plate"][0][3].get<double>() + 100, 1e-6);
  EXPECT_NEAR(state["cell_from_plate"][1][3].get<double>(),
              state_at_start["cell_from_plate"][1][3].get<double>() - 40, 1e-6);
  EXPECT_NEAR(state["cell_from_plate"][2][3].get<double>(),
              state_at_start["cell_from_plate"][2][3].get<double>(), 1e-9);
}

TEST_F(CellServe, ABadFaultScriptIsRefusedNamingTheLine) {
  const fs::path dir =
      fs::temp_directory_path() / ("hullform-cell-badfaults-" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "scenario.yaml") << scenario_text();
  std::ofstream(dir / "faults.yaml") << "- at: {sim_s: 5}\n  device: head\n  action: explode\n";
  const std::string command = std::string(HULLFORM_SIM) + " serve " +
                              (dir / "scenario.yaml").string() + " --faults " +
                              (dir / "faults.yaml").string() + " 2>" + (dir / "err.txt").string();
  const int status = std::system(command.c_str());
  EXPECT_EQ(WEXITSTATUS(status), 1);
  std::stringstream err;
  err << std::ifstream(dir / "err.txt").rdbuf();
  EXPECT_NE(err.str().find("faults.yaml:3:"), std::string::npos) << err.str();
  EXPECT_NE(err.str().find("explode"), std::string::npos) << err.str();
  fs::remove_all(dir);
}

// === RTU through a socat pty pair

TEST(CellServeRtu, TheHeadAnswersAsAnRtuUnitOverASerialLine) {
  if (std::system("command -v socat >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "socat is not installed";
  const fs::path dir =
      fs::temp_directory_path() / ("hullform-cell-rtu-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const pid_t socat = fork();
  if (socat == 0) {
    const std::string a = "pty,raw,echo=0,link=" + (dir / "ttyV0").string();
    const std::string b = "pty,raw,echo=0,link=" + (dir / "ttyV1").string();
    execlp("socat", "socat", a.c_str(), b.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  for (int i = 0; i < 200 && !(fs::exists(dir / "ttyV0") && fs::exists(dir / "ttyV1")); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(fs::exists(dir / "ttyV1"));
  std::ofstream(dir / "scenario.yaml") << scenario_text();
  int out[2];
  ASSERT_EQ(pipe(out), 0);
  const pid_t server = fork();
  if (server == 0) {
    dup2(out[1], 1);
    const int err = open((dir / "stderr.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(err, 2);
    execl(HULLFORM_SIM, HULLFORM_SIM, "serve", (dir / "scenario.yaml").c_str(), "--head-serial",
          (dir / "ttyV0").c_str(), "--baud", "115200", "--parity", "N", "--unit", "7", "--events",
          (dir / "events.jsonl").c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out[1]);
  std::string line;
  char c = 0;
  while (read(out[0], &c, 1) == 1 && c != '\n') line += c;
  close(out[0]);
  ASSERT_FALSE(line.empty());
  const auto endpoints = nlohmann::json::parse(line);
  EXPECT_EQ(endpoints["head"]["serial"], (dir / "ttyV0").string());
  EXPECT_EQ(endpoints["head"]["unit"], 7);
  EXPECT_TRUE(endpoints["gantry"].contains("port"));

  const RegisterMap map = load_map("head.yaml");
  modbus_t* ctx = modbus_new_rtu((dir / "ttyV1").c_str(), 115200, 'N', 8, 1);
  ASSERT_NE(ctx, nullptr);
  modbus_set_response_timeout(ctx, 1, 0);
  ASSERT_EQ(modbus_connect(ctx), 0);
  modbus_set_slave(ctx, 7);
  const auto& name = **map.get("device_name");
  std::vector<std::uint16_t> words(static_cast<std::size_t>(name.size()));
  ASSERT_EQ(modbus_read_input_registers(ctx, name.address, name.size(), words.data()), name.size())
      << modbus_strerror(errno);
  EXPECT_EQ(*hullform::drivers::decode_text(name, words, name.address), "heating-head");
  // Outside the map: exception 02 over RTU too.
  std::uint16_t w = 0;
  EXPECT_EQ(modbus_read_registers(ctx, 2, 1, &w), -1);
  EXPECT_EQ(errno, EMBXILADD);
  // A write, then the command handshake: a begin-job refused for its arguments (job id 0).
  const auto& cmd = **map.get("command");
  const std::uint16_t command[2] = {2, 1};
  ASSERT_EQ(modbus_write_registers(ctx, cmd.address, 2, command), 2) << modbus_strerror(errno);
  const auto& ack = **map.get("command_ack_seq");
  std::uint16_t handshake[3] = {0, 0, 0};
  ASSERT_EQ(modbus_read_input_registers(ctx, ack.address, 3, handshake), 3);
  EXPECT_EQ(handshake[0], 1);
  EXPECT_EQ(handshake[1], 3);  // refused
  EXPECT_EQ(handshake[2], 3);  // argument out of range
  // Another unit on the bus gets no answer.
  modbus_set_slave(ctx, 8);
  modbus_set_response_timeout(ctx, 0, 200000);
  EXPECT_EQ(modbus_read_input_registers(ctx, name.address, 1, &w), -1);
  EXPECT_EQ(errno, ETIMEDOUT);
  // A poll of an absent unit never costs the head its next request: on a bus the client goes
  // on to the present units after the absent one's timeout.
  int head_answers = 0;
  for (int round = 0; round < 4; ++round) {
    modbus_set_slave(ctx, 8);
    EXPECT_EQ(modbus_read_input_registers(ctx, name.address, 1, &w), -1);
    modbus_set_slave(ctx, 7);
    head_answers += modbus_read_input_registers(ctx, name.address, 1, &w) == 1 ? 1 : 0;
  }
  EXPECT_EQ(head_answers, 4);
  modbus_close(ctx);
  modbus_free(ctx);

  kill(server, SIGTERM);
  int status = 0;
  waitpid(server, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  kill(socat, SIGTERM);
  waitpid(socat, &status, 0);
  if (!::testing::Test::HasFailure()) fs::remove_all(dir);
}

// === The PLC and crane peer against a PLC server laid out by plc.yaml, as hullformd serves it

TEST(CellServePlc, ThePlcPeerBeatsGivesPermissionFollowsItsScriptAndTurnsThePlate) {
  const RegisterMap map = load_map("plc.yaml");
  auto reg = [&](const char* name) { return *map.get(name); };
  int sizes[4] = {0, 0, 0, 0};
  for (const auto& r : map.registers)
    sizes[static_cast<int>(r.table)] =
        std::max(sizes[static_cast<int>(r.table)], r.last_address() + 1);
  modbus_mapping_t* mapping = modbus_mapping_new(
      sizes[static_cast<int>(Table::coil)], sizes[static_cast<int>(Table::discrete)],
      sizes[static_cast<int>(Table::holding)], sizes[static_cast<int>(Table::input)]);
  modbus_t* listener = modbus_new_tcp_pi("127.0.0.1", "0");
  const int listen_fd = modbus_tcp_pi_listen(listener, 1);
  ASSERT_GE(listen_fd, 0);
  sockaddr_in a{};
  socklen_t size = sizeof a;
  getsockname(listen_fd, reinterpret_cast<sockaddr*>(&a), &size);
  const int port = ntohs(a.sin_port);
  std::mutex lock;
  std::atomic<bool> stop{false}, beating{true};
  std::thread plc_server([&] {
    const int fd = accept(listen_fd, nullptr, nullptr);
    modbus_t* ctx = modbus_new_tcp_pi("127.0.0.1", "0");
    modbus_set_socket(ctx, fd);
    std::vector<std::uint8_t> query(MODBUS_TCP_MAX_ADU_LENGTH);
    auto last_beat = Clock::now();
    while (!stop.load()) {
      if (beating.load() && Clock::now() - last_beat > std::chrono::milliseconds(100)) {
        std::lock_guard g(lock);
        ++mapping->tab_input_registers[reg("host_heartbeat")->address];
        last_beat = Clock::now();
      }
      pollfd p{fd, POLLIN, 0};
      if (poll(&p, 1, 20) <= 0) continue;
      const int n = modbus_receive(ctx, query.data());
      if (n < 0) break;
      std::lock_guard g(lock);
      if (n > 0) modbus_reply(ctx, query.data(), n, mapping);
    }
    modbus_close(ctx);
    modbus_free(ctx);
  });

  const fs::path dir =
      fs::temp_directory_path() / ("hullform-cell-plc-" + std::to_string(getpid()));
  fs::remove_all(dir);
  Server server(dir,
                scenario_text("crane: {turn_over_s: 20, jitter_mm: 0, jitter_deg: 0}\n"
                              "plc: {script: [{at_s: 5, command: start, plate: P-17}]}\n"),
                100, "", {"--plc", "127.0.0.1:" + std::to_string(port)});
  auto holding = [&](const char* name) {
    std::lock_guard g(lock);
    return mapping->tab_registers[reg(name)->address];
  };
  auto coil = [&](const char* name) {
    std::lock_guard g(lock);
    return mapping->tab_bits[reg(name)->address] != 0;
  };
  auto wait = [&](const std::function<bool()>& condition, double timeout_s) {
    const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
    while (Clock::now() < until && !condition())
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return condition();
  };
  // Heartbeat, permission, interlocks.
  EXPECT_TRUE(wait([&] { return holding("plc_heartbeat") > 2; }, 5));
  EXPECT_TRUE(wait([&] { return coil("heater_permission"); }, 5));
  EXPECT_TRUE(coil("estop_ok"));
  EXPECT_TRUE(coil("plate_present"));
  // The script: Start with the plate id, command and sequence number in one write.
  EXPECT_TRUE(wait([&] { return holding("command_seq") == 1; }, 5));
  EXPECT_EQ(holding("command"), 2);
  {
    std::lock_guard g(lock);
    const auto* id = reg("plate_id");
    EXPECT_EQ(*hullform::drivers::decode_text(*id,
                                              std::span(mapping->tab_registers + id->address,
                                                        static_cast<std::size_t>(id->size())),
                                              id->address),
              "P-17");
  }
  // A turn-over request is confirmed once the crane put the plate down.
  {
    std::lock_guard g(lock);
    mapping->tab_input_registers[reg("turn_over_request")->address] = 1;
  }
  EXPECT_TRUE(wait([&] { return holding("turn_over_done") == 1; }, 5));
  // The host goes silent: the PLC drops heater permission.
  beating = false;
  EXPECT_TRUE(wait([&] { return !coil("heater_permission"); }, 3));
  const auto [status, seconds] = server.stop();
  EXPECT_EQ(status, 0);
  stop = true;
  plc_server.join();
  const auto state = nlohmann::json::parse(std::ifstream(dir / "state" / "state.json"));
  EXPECT_EQ(state["turn_overs"], 1);
  int turn_over_events = 0;
  for (const auto& e : server.events())
    if (e["device"] == "crane" && e["event"] == "turn_over") ++turn_over_events;
  EXPECT_EQ(turn_over_events, 1);
  // Turned about X through its middle: the plate frame's Z now points down.
  EXPECT_NEAR(state["cell_from_plate"][2][2].get<double>(), -1.0, 1e-6);
  close(listen_fd);
  modbus_free(listener);
  modbus_mapping_free(mapping);
  if (!::testing::Test::HasFailure()) fs::remove_all(dir);
}

// === One plant, two drivers: `form` heating a job in process and `serve` running it over Modbus

std::vector<std::array<double, 3>> mesh_vertices(const fs::path& ply) {
  std::ifstream in(ply);
  std::string line;
  std::size_t count = 0;
  while (std::getline(in, line) && line != "end_header") {
    if (line.rfind("element vertex ", 0) == 0) count = std::stoul(line.substr(15));
  }
  std::vector<std::array<double, 3>> out(count);
  for (auto& v : out) in >> v[0] >> v[1] >> v[2];
  return out;
}

TEST(CellServeAndForm, TheFirstJobRunOverModbusLeavesThePlantAsFormLeavesIt) {
  const fs::path dir =
      fs::temp_directory_path() / ("hullform-cell-two-drivers-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string scenario = std::string("name: two-drivers\ndesign: ") + HULLFORM_DATA_DIR +
                               "/samples/plate.yaml\nthickness_mm: 29\n"
                               "plant: {angle_gain: 1.2, shrink_gain: 0.85, scatter: 0.07, "
                               "mesh_edge_mm: 40}\n"
                               "placement: {x_mm: 800, y_mm: -300, yaw_deg: 25}\nseed: 5\n";
  std::ofstream(dir / "scenario.yaml") << scenario;
  // `form`: scan, plan the first job, heat it, rescan; the state after that job.
  const std::string form = std::string(HULLFORM_SIM) + " form " + (dir / "scenario.yaml").string() +
                           " --iterations 1 --json --report " + (dir / "report").string() +
                           " --state-dir " + (dir / "form-state").string() + " >" +
                           (dir / "form.json").string() + " 2>" + (dir / "form.err").string();
  const int status = std::system(form.c_str());
  ASSERT_TRUE(WIFEXITED(status) && (WEXITSTATUS(status) == 0 || WEXITSTATUS(status) == 3)) << form;
  auto job = hullform::io::read_job_file(dir / "report" / "iteration-0" / "job.json");
  ASSERT_TRUE(job) << job.error().message;
  const auto passes = static_cast<int>(job->passes.size());
  ASSERT_GT(passes, 0);
  const auto form_state = nlohmann::json::parse(std::ifstream(dir / "form-state" / "state.json"));
  ASSERT_EQ(form_state["passes_run"], passes);

  // `serve`: the same job uploaded pass by pass and started with plain libmodbus calls.
  Server server(dir / "serve", scenario, 2000);
  const RegisterMap map = load_map("head.yaml");
  Client head(server.host("head"), server.port("head"), map);
  std::uint16_t seq = 0, beat = 0;
  head.write("host_heartbeat", {static_cast<double>(++beat)});
  head.write("job_id", {1});
  head.write("job_pass_count", {static_cast<double>(passes)});
  head.command(2, ++seq);
  ASSERT_EQ(head.wait_result(seq), 2);
  std::uint32_t job_crc = 0;
  for (const auto& pass : job->passes) {
    auto words = hullform::sim_cell::encode_pass(map, pass);
    ASSERT_TRUE(words) << words.error().message;
    head.write("pass_index", {static_cast<double>(words->index)});
    head.write("pass_point_count", {static_cast<double>(words->point_count)});
    head.write("pass_side", {static_cast<double>(words->side)});
    head.write_words("pass_power_kw", words->power_kw);
    head.write_words("pass_path_mm", words->path_mm);
    head.write_words("pass_speed_mm_s", words->speed_mm_s);
    head.command(3, ++seq);
    ASSERT_EQ(head.wait_result(seq), 2) << "pass " << pass.index;
    const auto record = hullform::sim_cell::pass_record(*words);
    ASSERT_EQ(static_cast<std::uint32_t>(head.number("last_stored_pass_crc32")),
              hullform::drivers::crc32_registers(record));
    job_crc = hullform::drivers::crc32_registers(record, job_crc);
  }
  head.write("job_crc32", {static_cast<double>(job_crc)});
  head.command(4, ++seq);
  ASSERT_EQ(head.wait_result(seq), 2);
  head.write("start_pass", {0});
  head.write("start_pass_count", {0});
  head.write("host_heartbeat", {static_cast<double>(++beat)});
  head.command(5, ++seq);
  // The host heartbeat goes on while the job runs (the head's watchdog is 1 s of wall time).
  const auto until = Clock::now() + std::chrono::seconds(120);
  int done = 0;
  while (Clock::now() < until && done < passes) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    head.write("host_heartbeat", {static_cast<double>(++beat)});
    done = static_cast<int>(head.number("passes_done"));
  }
  ASSERT_EQ(done, passes);
  ASSERT_EQ(server.stop().first, 0);
  int interrupted = 0;
  for (const auto& e : server.events())
    if (e["event"] == "pass_interrupted") ++interrupted;
  EXPECT_EQ(interrupted, 0);
  const auto serve_state =
      nlohmann::json::parse(std::ifstream(dir / "serve" / "state" / "state.json"));
  EXPECT_EQ(serve_state["passes_run"], passes);

  const auto a = mesh_vertices(dir / "form-state" / "mesh.ply");
  const auto b = mesh_vertices(dir / "serve" / "state" / "mesh.ply");
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 100u);
  double worst_mm = 0, z_min_mm = 1e9, z_max_mm = -1e9;
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (int k = 0; k < 3; ++k) worst_mm = std::max(worst_mm, std::abs(a[i][k] - b[i][k]));
    z_min_mm = std::min(z_min_mm, b[i][2]);
    z_max_mm = std::max(z_max_mm, b[i][2]);
  }
  EXPECT_LE(worst_mm, 1e-9);
  // The plate was delivered flat: the job bent it, so the equality says something.
  EXPECT_GT(z_max_mm - z_min_mm, 1.0);
  if (!::testing::Test::HasFailure()) fs::remove_all(dir);
}

}  // namespace
