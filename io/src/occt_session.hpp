#pragma once
/// \file
/// Private: the conditions OpenCASCADE runs under in hullform_io. One thread at a time is
/// inside it, its default messenger (which prints to stdout) is silent while a file is read,
/// and whatever it throws becomes an error naming the file.

#include <Message_SequenceOfPrinters.hxx>
#include <Standard_Failure.hxx>
#include <exception>
#include <filesystem>
#include <mutex>
#include <string>

#include "hullform/core/result.hpp"

namespace hullform::io::detail {

/// The lock every use of OpenCASCADE in this process holds.
[[nodiscard]] std::mutex& occt_mutex();

/// Removes the default messenger's printers (which write to stdout) while a file is read and
/// restores them afterwards; with `lock` it also holds occt_mutex() (in-process reads; a child
/// process is alone in OpenCASCADE and its parent holds the lock).
class OcctSession {
 public:
  explicit OcctSession(bool lock);
  OcctSession(const OcctSession&) = delete;
  OcctSession& operator=(const OcctSession&) = delete;
  ~OcctSession();

 private:
  std::unique_lock<std::mutex> lock_;
  Message_SequenceOfPrinters saved_;
};

/// Runs `body` with OpenCASCADE silent, turning its exceptions into errors.
template <typename T, typename Body>
Result<T> guarded(const std::filesystem::path& file, const char* format, bool lock, Body&& body) {
  try {
    OcctSession session(lock);
    return body();
  } catch (const Standard_Failure& e) {
    return make_error(ErrorCode::InvalidInput, file.string() + ": cannot read the " + format +
                                                   " file: " + e.GetMessageString());
  } catch (const std::exception& e) {
    return make_error(ErrorCode::InvalidInput,
                      file.string() + ": cannot read the " + format + " file: " + e.what());
  } catch (...) {
    return make_error(ErrorCode::Internal,
                      file.string() + ": unknown exception reading the " + format + " file");
  }
}

}  // namespace hullform::io::detail
