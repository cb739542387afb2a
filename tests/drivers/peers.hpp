#pragma once
// Peers for the driver tests: the real `hullform-sim serve` as a child process (endpoints from
// its JSON line, what it saw from its --events log), a socat pty pair, and a Debian
// python3-pymodbus server as a foreign device.

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace hullform::test {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

inline bool wait_until(const std::function<bool()>& condition, double timeout_s) {
  const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return condition();
}

// A child process; stdout's first line is read when asked.
class Child {
 public:
  Child() = default;
  Child(const std::vector<std::string>& args, const fs::path& stderr_file, bool pipe_stdout) {
    int out[2] = {-1, -1};
    if (pipe_stdout && pipe(out) != 0) throw std::runtime_error("pipe");
    pid_ = fork();
    if (pid_ == 0) {
      if (pipe_stdout) {
        dup2(out[1], 1);
        close(out[0]);
      }
      const int err = open(stderr_file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      dup2(err, 2);
      if (!pipe_stdout) dup2(err, 1);
      std::vector<std::string> copy = args;
      std::vector<char*> argv;
      for (auto& a : copy) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    if (pipe_stdout) {
      close(out[1]);
      out_ = out[0];
    }
  }
  Child(Child&& o) noexcept { *this = std::move(o); }
  Child& operator=(Child&& o) noexcept {
    std::swap(pid_, o.pid_);
    std::swap(out_, o.out_);
    return *this;
  }
  ~Child() { stop(SIGTERM); }
  std::string first_line(double timeout_s = 60) {
    std::string line;
    pollfd p{out_, POLLIN, 0};
    const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
    char c = 0;
    while (Clock::now() < until && poll(&p, 1, 200) >= 0) {
      if (!(p.revents & (POLLIN | POLLHUP))) continue;
      if (read(out_, &c, 1) != 1 || c == '\n') break;
      line += c;
    }
    return line;
  }
  void signal(int sig) const {
    if (pid_ > 0) kill(pid_, sig);
  }
  // Signals (unless sig is 0) and waits; the pipe is closed after the exit, so a last line
  // written on the way out does not meet a closed pipe.
  int stop(int sig) {
    int status = 0;
    if (pid_ > 0) {
      if (sig != 0) kill(pid_, sig);
      waitpid(pid_, &status, 0);
      pid_ = -1;
    }
    if (out_ >= 0) close(out_);
    out_ = -1;
    return status;
  }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
};

inline std::string scenario_text(const std::string& scanner = "") {
  return std::string("name: driver-test\ndesign: ") + HULLFORM_DATA_DIR +
         "/samples/plate.yaml\nthickness_mm: 29\nplant: {mesh_edge_mm: 60}\n" +
         (scanner.empty() ? "scanner: {noise_mm: 0, dropout_fraction: 0, outlier_fraction: 0}\n"
                          : scanner) +
         "placement: {x_mm: 800, y_mm: -300, yaw_deg: 25}\nseed: 5\n";
}

// `hullform-sim serve` with a fault script; restartable on the same ports.
class Sim {
 public:
  Sim(fs::path dir, double time_scale, const std::string& faults = "",
      std::vector<std::string> extra = {}, const std::string& scanner = "")
      : dir_(std::move(dir)), time_scale_(time_scale), extra_(std::move(extra)) {
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "scenario.yaml") << scenario_text(scanner);
    std::ofstream(dir_ / "faults.yaml") << faults;
    start();
  }
  void start(const std::string& events_name = "events.jsonl") {
    events_name_ = events_name;
    std::vector<std::string> args = {HULLFORM_SIM,
                                     "serve",
                                     (dir_ / "scenario.yaml").string(),
                                     "--events",
                                     (dir_ / events_name).string(),
                                     "--state-dir",
                                     (dir_ / "state").string(),
                                     "--time-scale",
                                     std::to_string(time_scale_),
                                     "--faults",
                                     (dir_ / "faults.yaml").string()};
    args.insert(args.end(), extra_.begin(), extra_.end());
    if (gantry_port_ > 0) {
      args.insert(args.end(), {"--gantry-port", std::to_string(gantry_port_), "--head-port",
                               std::to_string(head_port_)});
    }
    child_ = Child(args, dir_ / "stderr.txt", true);
    const std::string line = child_.first_line();
    if (line.empty()) throw std::runtime_error("no JSON line from hullform-sim serve");
    endpoints_ = nlohmann::json::parse(line);
    if (endpoints_["gantry"].contains("port")) gantry_port_ = endpoints_["gantry"]["port"];
    if (endpoints_["head"].contains("port")) head_port_ = endpoints_["head"]["port"];
  }
  void kill_hard() { child_.stop(SIGKILL); }
  void stop() { child_.stop(SIGTERM); }
  int port(const char* device) const { return device[0] == 'g' ? gantry_port_ : head_port_; }
  const nlohmann::json& endpoints() const { return endpoints_; }
  std::vector<nlohmann::json> events(const std::string& name = "") const {
    std::vector<nlohmann::json> out;
    std::ifstream in(dir_ / (name.empty() ? events_name_ : name));
    for (std::string line; std::getline(in, line);) {
      if (!line.empty()) out.push_back(nlohmann::json::parse(line));
    }
    return out;
  }
  int count(const char* device, const char* event,
            const std::function<bool(const nlohmann::json&)>& also = {}) const {
    int n = 0;
    for (const auto& e : events())
      if (e["device"] == device && e["event"] == event && (!also || also(e))) ++n;
    return n;
  }
  const fs::path& dir() const { return dir_; }

 private:
  fs::path dir_;
  double time_scale_;
  std::vector<std::string> extra_;
  std::string events_name_;
  int gantry_port_ = 0, head_port_ = 0;
  Child child_;
  nlohmann::json endpoints_;
};

inline fs::path test_dir(const std::string& what) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return fs::temp_directory_path() /
         ("hullform-drivers-" + std::to_string(getpid()) + "-" + info->name() + what);
}

}  // namespace hullform::test
