// Open3D's point-to-plane ICP for bench/registration: Open3D is Python here (Debian's
// python3-open3d), so the scan and the target go to PLY files in a temporary directory and
// bench/peers/open3d_icp.py runs the ICP and answers with one JSON line.

#include <sys/wait.h>

#include <bit>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <system_error>

#include "peer_icp.hpp"

namespace hullform::bench {
namespace {

namespace fs = std::filesystem;
using geometry::Vec3;

// Binary little-endian PLY with double properties: exact, and Open3D reads it directly.
// Normals are written when given (one per point).
bool write_ply(const fs::path& file, std::span<const Vec3> points, std::span<const Vec3> normals) {
  static_assert(std::endian::native == std::endian::little, "the PLY writer assumes little endian");
  std::ofstream out(file, std::ios::binary);
  out << "ply\nformat binary_little_endian 1.0\nelement vertex " << points.size()
      << "\nproperty double x\nproperty double y\nproperty double z\n";
  if (!normals.empty()) out << "property double nx\nproperty double ny\nproperty double nz\n";
  out << "end_header\n";
  for (std::size_t i = 0; i < points.size(); ++i) {
    out.write(reinterpret_cast<const char*>(points[i].data()), 3 * sizeof(double));
    if (!normals.empty()) {
      out.write(reinterpret_cast<const char*>(normals[i].data()), 3 * sizeof(double));
    }
  }
  return static_cast<bool>(out);
}

// A fresh private directory, removed when this goes out of scope.
class TemporaryDirectory {
 public:
  TemporaryDirectory() {
    std::string pattern = (fs::temp_directory_path() / "hullform-bench-XXXXXX").string();
    if (mkdtemp(pattern.data()) != nullptr) path_ = pattern;
  }
  ~TemporaryDirectory() {
    std::error_code ignored;
    if (!path_.empty()) fs::remove_all(path_, ignored);
  }
  TemporaryDirectory(const TemporaryDirectory&) = delete;
  TemporaryDirectory& operator=(const TemporaryDirectory&) = delete;
  [[nodiscard]] const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

std::string quoted(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// The interpreter that has Debian's python3-open3d: HULLFORM_PYTHON, else the one CMake chose.
std::string python() {
  const char* chosen = std::getenv("HULLFORM_PYTHON");
  return chosen != nullptr && *chosen != '\0' ? chosen : HULLFORM_PEER_PYTHON;
}

std::string number(double value) {
  std::ostringstream out;
  out.precision(17);
  out << value;
  return out.str();
}

std::string guess_argument(const Eigen::Isometry3d& design_from_scan) {
  std::string out;
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 4; ++col)
      out += (row + col > 0 ? "," : "") + number(design_from_scan(row, col));
  return out;
}

// Runs the command and returns its stdout (stderr passes through); exit status in `status`.
std::string run_command(const std::string& command, int& status) {
  std::string output;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) {
    status = -1;
    return output;
  }
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) output += buffer;
  status = pclose(pipe);
  return output;
}

// The last line of the script's output that is a JSON object.
nlohmann::json last_json_line(const std::string& output) {
  std::istringstream lines(output);
  nlohmann::json found;
  for (std::string line; std::getline(lines, line);) {
    if (!line.empty() && line.front() == '{') {
      auto parsed = nlohmann::json::parse(line, nullptr, false);
      if (!parsed.is_discarded()) found = std::move(parsed);
    }
  }
  return found;
}

PeerIcpRun read_answer(const nlohmann::json& answer, int status) {
  PeerIcpRun run;
  constexpr int kCommandNotFound = 127;
  if (answer.is_null() && WIFEXITED(status) && WEXITSTATUS(status) == kCommandNotFound) {
    run.note = "Open3D missing (no " + python() +
               "; set HULLFORM_PYTHON, or scripts/bench "
               "installs python3-open3d)";
    return run;
  }
  if (answer.contains("missing")) {
    run.note = "Open3D missing (" + answer["missing"].get<std::string>() +
               "); scripts/bench installs python3-open3d";
    return run;
  }
  run.available = true;
  if (!answer.contains("transform") || answer["transform"].size() != 16) {
    run.note = "Open3D script failed (exit status " + std::to_string(status) + ")" +
               (answer.contains("error") ? ": " + answer["error"].get<std::string>() : "");
    return run;
  }
  for (int i = 0; i < 16; ++i) run.design_from_scan.matrix()(i / 4, i % 4) = answer["transform"][i];
  run.ok = true;
  run.iterations = answer["iterations"];
  run.converged = answer["converged"];
  run.icp_ms = 1000.0 * answer["icp_s"].get<double>();
  run.target_build_ms = 1000.0 * answer["kdtree_s"].get<double>();
  run.target_build_in_icp = true;
  char note[160];
  std::snprintf(note, sizeof note, "Open3D %s: fitness %.4f, inlier RMSE %.3f mm",
                answer["open3d"].get<std::string>().c_str(), answer["fitness"].get<double>(),
                answer["inlier_rmse_mm"].get<double>());
  run.note = note;
  return run;
}

}  // namespace

PeerIcpRun open3d_point_to_plane_icp(std::span<const Vec3> scan, const PeerTarget& target,
                                     const Eigen::Isometry3d& design_from_scan_guess,
                                     const PeerIcpSettings& settings) {
  PeerIcpRun failed;
  failed.available = true;
  const TemporaryDirectory directory;
  if (directory.path().empty()) {
    failed.note = "could not make a temporary directory";
    return failed;
  }
  const fs::path source_file = directory.path() / "scan.ply";
  const fs::path target_file = directory.path() / "design.ply";
  if (!write_ply(source_file, scan, {}) || !write_ply(target_file, target.points, target.normals)) {
    failed.note = "could not write the PLY files to " + directory.path().string();
    return failed;
  }
  const std::string command =
      quoted(python()) + " " + quoted(std::string(HULLFORM_PEERS_DIR) + "/open3d_icp.py") +
      " --source " + quoted(source_file.string()) + " --target " + quoted(target_file.string()) +
      " --guess=" + guess_argument(design_from_scan_guess) +  // "=": it starts with "-" at times
      " --max-correspondence-mm " + number(settings.max_correspondence_mm) + " --max-iterations " +
      std::to_string(settings.max_iterations) + " --fitness-change " +
      number(settings.open3d_fitness_change) + " --rmse-change-mm " +
      number(settings.open3d_rmse_change_mm);
  int status = 0;
  const std::string output = run_command(command, status);
  return read_answer(last_json_line(output), status);
}

}  // namespace hullform::bench
