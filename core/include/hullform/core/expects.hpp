#pragma once
/// \file
/// HF_EXPECTS(cond): a violated precondition is a programmer error; it throws
/// std::logic_error naming the condition and file:line (like GC_SAFETY_ASSERT).

#include <stdexcept>
#include <string>

namespace hullform::detail {
[[noreturn]] inline void expects_failed(const char* condition, const char* file, int line) {
  throw std::logic_error(std::string("precondition failed: ") + condition + " at " + file + ":" +
                         std::to_string(line));
}
}  // namespace hullform::detail

#define HF_EXPECTS(cond) \
  ((cond) ? static_cast<void>(0) : ::hullform::detail::expects_failed(#cond, __FILE__, __LINE__))
