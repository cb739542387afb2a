// The iteration's folder, whole or not at all. Every file goes into a temporary sibling of
// DIR/iteration-K (each file synced by its writer), the folder itself is synced, and only
// then does it take the name: renamed when the name is free, swapped with the old folder
// (renameat2 RENAME_EXCHANGE) when a rescan replaces it, so a reader or a crash sees the old
// folder or the new one, never a mix.

#include <fcntl.h>
#include <stdio.h>  // renameat2, RENAME_EXCHANGE (glibc)
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "hullform/cycle_report/iteration.hpp"
#include "hullform/io/compare_report.hpp"
#include "hullform/io/job_file.hpp"
#include "hullform/io/mapping_file.hpp"
#include "hullform/io/point_file.hpp"
#include "hullform/io/surface_file.hpp"

namespace hullform::cycle_report {
namespace {

namespace fs = std::filesystem;

std::string os_message(int err) { return std::generic_category().message(err); }

Error io_error(const fs::path& path, std::string_view what, int err) {
  return Error{ErrorCode::IoError,
               path.string() + ": cannot " + std::string(what) + ": " + os_message(err)};
}

// A folder removed with its contents unless released: nothing half-written stays.
class TemporaryFolder {
 public:
  explicit TemporaryFolder(fs::path path) : path_(std::move(path)) {}
  TemporaryFolder(const TemporaryFolder&) = delete;
  TemporaryFolder& operator=(const TemporaryFolder&) = delete;
  ~TemporaryFolder() {
    std::error_code ignored;
    if (!path_.empty()) fs::remove_all(path_, ignored);
  }
  [[nodiscard]] const fs::path& path() const { return path_; }
  void release() { path_.clear(); }

 private:
  fs::path path_;
};

Result<fs::path> make_temporary_sibling(const fs::path& target) {
  std::string pattern =
      (target.parent_path() / ("." + target.filename().string() + ".tmp-XXXXXX")).string();
  if (::mkdtemp(pattern.data()) == nullptr)
    return tl::unexpected(io_error(target.parent_path(), "create a folder in it", errno));
  // mkdtemp makes 0700; the iteration's folder is as readable as its parent's other folders.
  ::chmod(pattern.c_str(), 0755);
  return fs::path(pattern);
}

Result<void> sync_path(const fs::path& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return tl::unexpected(io_error(path, "open", errno));
  const bool synced = ::fsync(fd) == 0;
  const int err = errno;
  ::close(fd);
  if (!synced) return tl::unexpected(io_error(path, "sync", err));
  return {};
}

Result<void> write_synced(const fs::path& file, const std::string& text) {
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return tl::unexpected(io_error(file, "create", errno));
  const char* p = text.data();
  std::size_t left = text.size();
  while (left > 0) {
    const ssize_t put = ::write(fd, p, left);
    if (put < 0 && errno == EINTR) continue;
    if (put < 0) {
      const int err = errno;
      ::close(fd);
      return tl::unexpected(io_error(file, "write", err));
    }
    p += put;
    left -= static_cast<std::size_t>(put);
  }
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    return tl::unexpected(io_error(file, "sync", err));
  }
  if (::close(fd) != 0) return tl::unexpected(io_error(file, "close", errno));
  return {};
}

Result<void> write_files(const fs::path& into, const cycle::PreparedPlate& plate,
                         const cycle::StepResult& step,
                         std::span<const geometry::Vec3> scan_cell_mm, const IterationRow& row,
                         const ArtifactNames& names) {
  const std::vector<geometry::Vec3> scan(scan_cell_mm.begin(), scan_cell_mm.end());
  if (auto written = io::write_points_ply(scan, into / "scan.ply"); !written) return written;
  if (auto written = io::write_surface_yaml(step.comparison.measured.surface, into / "rd.yaml");
      !written) {
    return written;
  }
  io::CompareReportInput report;
  report.design = &plate.design();
  report.scan_in_design = step.comparison.scan_in_design;
  report.result = &step.comparison.registration;
  report.tolerance_mm = names.tolerance_mm;
  report.design_name = names.design_name;
  report.scan_name = names.scan_name;
  report.summary = {{"iteration", step.iteration}, {"max_mm", row.max_mm}, {"rms_mm", row.rms_mm}};
  if (auto written = io::write_compare_report(into, report); !written) return written;
  if (step.mapping) {
    if (auto written = io::write_mapping_csv(step.mapping->grid, into / "map.csv"); !written)
      return written;
  }
  if (step.plan) {
    if (auto written = io::write_job_file(step.plan->job, into / "job.json"); !written)
      return written;
  }
  return write_synced(into / "row.json", row_json(row).dump(2) + "\n");
}

// Gives `complete` the name `target`; an existing `target` ends up at `complete`'s old name.
Result<void> install(const fs::path& complete, const fs::path& target) {
  if (::rename(complete.c_str(), target.c_str()) == 0) return {};
  if (errno != EEXIST && errno != ENOTEMPTY)
    return tl::unexpected(io_error(target, "rename", errno));
  if (::renameat2(AT_FDCWD, complete.c_str(), AT_FDCWD, target.c_str(), RENAME_EXCHANGE) == 0)
    return {};
  if (errno != EINVAL && errno != ENOSYS) return tl::unexpected(io_error(target, "replace", errno));
  // A file system without the exchange: the old folder steps aside first (a crash between the
  // two renames leaves no iteration-K, and the complete one beside it).
  auto aside = make_temporary_sibling(target);
  if (!aside) return tl::unexpected(aside.error());
  if (::rename(target.c_str(), aside->c_str()) != 0) {
    const int err = errno;
    ::rmdir(aside->c_str());
    return tl::unexpected(io_error(target, "move aside", err));
  }
  if (::rename(complete.c_str(), target.c_str()) != 0) {
    const int err = errno;
    ::rename(aside->c_str(), target.c_str());
    return tl::unexpected(io_error(target, "rename", err));
  }
  std::error_code ignored;
  fs::remove_all(*aside, ignored);
  return {};
}

}  // namespace

Result<fs::path> write_iteration_artifacts(const fs::path& dir, const cycle::PreparedPlate& plate,
                                           const cycle::StepResult& step,
                                           std::span<const geometry::Vec3> scan_cell_mm,
                                           const IterationRow& row, const ArtifactNames& names) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return tl::unexpected(io_error(dir, "create the folder", ec.value()));
  const fs::path target = dir / ("iteration-" + std::to_string(step.iteration));
  auto made = make_temporary_sibling(target);
  if (!made) return tl::unexpected(made.error());
  TemporaryFolder temporary(*made);
  if (auto written = write_files(temporary.path(), plate, step, scan_cell_mm, row, names);
      !written) {
    return make_error(written.error().code, target.string() + ": " + written.error().message);
  }
  if (auto synced = sync_path(temporary.path(), O_RDONLY | O_DIRECTORY); !synced)
    return tl::unexpected(synced.error());
  if (auto installed = install(temporary.path(), target); !installed)
    return tl::unexpected(installed.error());
  // After an exchange the temporary name holds the old folder, which the guard now removes.
  if (!fs::exists(temporary.path(), ec)) temporary.release();
  if (auto synced = sync_path(dir, O_RDONLY | O_DIRECTORY); !synced)
    return tl::unexpected(synced.error());
  return target;
}

}  // namespace hullform::cycle_report
