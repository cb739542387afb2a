// IGES and STEP design surfaces through OpenCASCADE: what both readers share (the readers are
// surface_iges.cpp and surface_step.cpp).
//
// Units are handled by hullform, not by OpenCASCADE: nothing is "transferred" (no
// TransferRoots, so xstep.cascade.unit and the reader's unit conversion never run). IGES poles
// come straight from the type-128 entity's parameter data; STEP poles come from StepToGeom with
// its global length factor pinned to 1. The file's declared unit is then applied once, as an
// exact factor to millimetres.

#include "surface_cad.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <string_view>
#include <system_error>

namespace hullform::io::detail {

Result<void> check_readable(const std::filesystem::path& file) {
  std::error_code ec;
  const auto status = std::filesystem::status(file, ec);
  if (ec || !std::filesystem::exists(status)) {
    return make_error(ErrorCode::NotFound, file.string() + ": cannot open: no such file");
  }
  if (std::filesystem::is_directory(status)) {
    return make_error(ErrorCode::IoError, file.string() + ": is a directory, not a file");
  }
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    return make_error(ErrorCode::IoError,
                      file.string() + ": cannot open: " + std::generic_category().message(err));
  }
  ::close(fd);
  return {};
}

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

std::string conversion_note(const std::string& unit, double scale_to_mm) {
  if (scale_to_mm == 1.0) return "file unit " + unit;
  return "file unit " + unit + ", converted to mm";
}

// HULLFORM_OCCT_IN_PROCESS=1 runs OpenCASCADE in this process (for debugging it).
bool in_process() {
  const char* value = std::getenv("HULLFORM_OCCT_IN_PROCESS");
  return value != nullptr && *value != '\0' && std::string_view(value) != "0";
}

Error index_out_of_range(const std::filesystem::path& file, int index, int available) {
  std::string message = file.string() + ": no B-spline surface with index " +
                        std::to_string(index) + ": the file has " + std::to_string(available) +
                        (available == 1 ? " B-spline surface" : " B-spline surfaces");
  if (available > 0) message += " (indices 0 to " + std::to_string(available - 1) + ")";
  return Error{ErrorCode::NotFound, message};
}

}  // namespace hullform::io::detail
