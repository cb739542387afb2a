#pragma once
/// \file
/// When a cycle stops heating, whoever runs it (`hullform-sim form`, hullformd): within
/// tolerance, the iteration budget spent, no progress for two iterations, or an operator's or
/// the PLC's stop. Each stop carries its reason into the report and the store.

#include <span>
#include <string_view>

#include "hullform/cycle/acceptance.hpp"

namespace hullform::cycle {

enum class StopReason {
  WithinTolerance,  ///< some placement puts the plate within both tolerances
  BudgetSpent,      ///< the iteration budget's last scan was judged
  NoProgress,       ///< heating no longer improves the plate: call the operator
  OperatorStop,     ///< an operator or the PLC stopped the cycle
};

/// The reason's text in reports, `hullformctl status` and the store: "within tolerance",
/// "iteration budget spent", "no progress for two iterations", "stopped by the operator".
[[nodiscard]] std::string_view to_string(StopReason reason);

struct ProgressRule {
  /// An iteration made progress when it lowered the best largest deviation or the best RMS
  /// so far by at least this share (2 %: the scatter of one rescan of an unchanged plate is
  /// well below it, a job that does its work is well above it).
  double min_relative_gain = 0.02;
  /// The cycle stops after this many iterations in a row without progress.
  int stalled_iterations = 2;
};

/// True when the last `rule.stalled_iterations` scans of `history` (oldest first, one entry
/// per scanned iteration) each failed to make progress against the best before them. False
/// while there are not enough scans to tell.
[[nodiscard]] bool no_progress(std::span<const ShapeFigures> history,
                               const ProgressRule& rule = {});

}  // namespace hullform::cycle
