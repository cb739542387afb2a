#pragma once
/// \file
/// Result<T>: value or Error, for anything the environment can cause (a file, a register,
/// a config key, a socket message). Programmer errors use HF_EXPECTS instead.

#include <string>
#include <tl/expected.hpp>
#include <utility>

namespace hullform {

/// What the caller does next decides the code (after abseil's StatusCode).
enum class ErrorCode {
  InvalidInput,   ///< the data is malformed: fix the file / message, don't retry
  NotFound,       ///< a named thing (file, surface index, key) does not exist
  Unsupported,    ///< well-formed but outside what hullform handles
  IoError,        ///< the OS refused (permissions, disk): may succeed after the operator acts
  InvalidConfig,  ///< a configuration value is out of range or inconsistent
  Unavailable,    ///< a device or service is not answering now: retry
  Timeout,        ///< no answer in time: retry or reconnect
  DeviceFault,    ///< a device reports a fault: stop, call the operator
  WrongState,     ///< the request does not fit the current state
  Internal,       ///< a bug: report it
};

/// A failed operation: a code for the program, a message for the person.
/// The message names the thing and where (file:line:col, byte offset, register, field).
struct Error {
  ErrorCode code = ErrorCode::Internal;
  std::string message;
};

template <typename T>
using Result = tl::expected<T, Error>;

/// Builds the unexpected side of a Result.
inline tl::unexpected<Error> make_error(ErrorCode code, std::string message) {
  return tl::unexpected<Error>(Error{code, std::move(message)});
}

/// Short name of a code, for messages and logs.
inline const char* to_string(ErrorCode code) {
  switch (code) {
    case ErrorCode::InvalidInput:
      return "invalid input";
    case ErrorCode::NotFound:
      return "not found";
    case ErrorCode::Unsupported:
      return "unsupported";
    case ErrorCode::IoError:
      return "I/O error";
    case ErrorCode::InvalidConfig:
      return "invalid config";
    case ErrorCode::Unavailable:
      return "unavailable";
    case ErrorCode::Timeout:
      return "timeout";
    case ErrorCode::DeviceFault:
      return "device fault";
    case ErrorCode::WrongState:
      return "wrong state";
    case ErrorCode::Internal:
      return "internal error";
  }
  return "error";
}

}  // namespace hullform
