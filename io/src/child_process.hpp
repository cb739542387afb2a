#pragma once
/// \file
/// Private: run a piece of work in a forked child process and collect the bytes it returns.
/// Used to keep OpenCASCADE's file parsers, which can crash on damaged files and keep static
/// state between reads, out of the calling process.

#include <chrono>
#include <functional>
#include <string>
#include <string_view>

#include "hullform/core/result.hpp"

namespace hullform::io::detail {

/// Forks; the child runs `work` and sends its result back through a pipe, then exits. Returns
/// the child's bytes; Timeout when the child runs longer than `timeout` (it is killed);
/// InvalidInput naming `what` when the child dies without answering (a crash inside
/// `work`); IoError when no process can be started. `work` must not throw.
[[nodiscard]] Result<std::string> run_in_child(const std::function<std::string()>& work,
                                               std::chrono::seconds timeout, std::string_view what);

}  // namespace hullform::io::detail
