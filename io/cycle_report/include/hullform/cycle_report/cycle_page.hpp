#pragma once
/// \file
/// The morning report of one cycle: DIR/index.html beside the cycle's iteration folders
/// (iteration.hpp), one self-contained page (inline CSS and SVG, no external asset) that a
/// quality engineer reads after the night:
///
///   - the cycle: plate, design, started / ended (UTC), the stop reason, the tolerances;
///   - the paper's Table 1 for this plate: max / RMS per iteration, the accepted figures,
///     passes, heating and scan minutes, the cell's wall time, and the links to each iteration's
///     compare report (iteration-K/index.html) and job (iteration-K/job.json);
///   - max and RMS against iteration drawn with the two tolerance lines;
///   - the process model's constants (C_theta, C_T) as calibration moved them;
///   - every alarm with its time;
///   - each job's heating lines drawn over their plate-frame paths (top / bottom, bending /
///     shrink told apart).
///
/// Everything per iteration comes from the iteration folders (row.json, job.json); what only
/// the cycle's owner knows (the store's record and its alarms) comes in a CycleSummary.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "hullform/core/result.hpp"

namespace hullform::cycle_report {

struct CycleSummary {
  std::int64_t cycle_id = 0;
  std::string plate_id, design, stop_reason;
  double started_unix_s = 0;
  std::optional<double> ended_unix_s;  ///< none while the cycle is open
  double tolerance_max_mm = 10, tolerance_rms_mm = 3;
  struct Alarm {
    double unix_s = 0;
    std::string text;
  };
  std::vector<Alarm> alarms;  ///< oldest first
  /// When each iteration's scan was recorded: the cell's wall time of iteration K runs from
  /// its record to the next one's (the last one's to the end). Empty: not shown.
  struct Recorded {
    int iteration = 0;
    double unix_s = 0;
  };
  std::vector<Recorded> recorded;
};

/// Reads DIR/iteration-*/row.json (and job.json where there is one) and writes DIR/index.html
/// atomically (a synced temporary file renamed over it): a reader sees the old page or the new
/// one. Returns the page. IoError naming DIR when it is not a folder or cannot be written;
/// InvalidInput naming the file when a row.json or job.json does not parse.
[[nodiscard]] Result<std::filesystem::path> write_cycle_page(const std::filesystem::path& cycle_dir,
                                                             const CycleSummary& summary);

}  // namespace hullform::cycle_report
