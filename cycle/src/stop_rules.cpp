#include "hullform/cycle/stop_rules.hpp"

#include <algorithm>
#include <cstddef>

namespace hullform::cycle {

std::string_view to_string(StopReason reason) {
  switch (reason) {
    case StopReason::WithinTolerance:
      return "within tolerance";
    case StopReason::BudgetSpent:
      return "iteration budget spent";
    case StopReason::NoProgress:
      return "no progress for two iterations";
    case StopReason::OperatorStop:
      return "stopped by the operator";
  }
  return "stopped";
}

bool no_progress(std::span<const ShapeFigures> history, const ProgressRule& rule) {
  const auto stalled = static_cast<std::size_t>(std::max(rule.stalled_iterations, 1));
  if (history.size() < stalled + 1) return false;
  const std::size_t first_stalled = history.size() - stalled;
  double best_max_mm = history[0].max_mm;
  double best_rms_mm = history[0].rms_mm;
  for (std::size_t i = 1; i < first_stalled; ++i) {
    best_max_mm = std::min(best_max_mm, history[i].max_mm);
    best_rms_mm = std::min(best_rms_mm, history[i].rms_mm);
  }
  const double keep = 1.0 - rule.min_relative_gain;
  for (std::size_t i = first_stalled; i < history.size(); ++i) {
    const bool progress =
        history[i].max_mm < best_max_mm * keep || history[i].rms_mm < best_rms_mm * keep;
    if (progress) return false;
    best_max_mm = std::min(best_max_mm, history[i].max_mm);
    best_rms_mm = std::min(best_rms_mm, history[i].rms_mm);
  }
  return true;
}

}  // namespace hullform::cycle
