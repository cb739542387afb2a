#pragma once
/// \file
/// After a crash or a power loss: what the store's unsettled passes (Commanded or Running) are,
/// judged only by what the heating head itself reports. A pass is Done only when the head says
/// it heated that pass of that job to its end; anything else is Interrupted, and an interrupted
/// pass is never reheated without a fresh scan or an operator's decision (a partly heated line
/// heated again overheats the steel).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/daemon/store.hpp"

namespace hullform::daemon {

/// The head's progress registers (config/registers/head.yaml, "Progress"), decoded.
struct HeadProgress {
  std::uint32_t run_job_id = 0;  ///< the job running or last run; 0 = none
  int run_pass_index = 0;
  double run_fraction = 0.0;
  std::optional<int> last_done_pass;    ///< of run_job_id; none = 65535 on the wire
  std::optional<int> interrupted_pass;  ///< of run_job_id; none = 65535 on the wire
  double interrupted_fraction = 0.0;
  bool heater_on = false;
};

/// What one unsettled pass becomes.
struct Settlement {
  PassStatus status = PassStatus::Interrupted;  ///< Done or Interrupted
  double fraction_done = 0.0;                   ///< how far the plate was heated along it
  std::string reason;                           ///< why, for the event log and the operator
};

/// The settlement of `pass` by `head`. The head must have stopped heating first (WrongState
/// when it still heats this pass: the caller stops it or waits for its watchdog).
[[nodiscard]] Result<Settlement> settle(const PassRecord& pass, const HeadProgress& head);

struct ReconciledPass {
  PassRecord before;
  Settlement after;
};

/// Settles every unsettled pass of `store` by `head` and records each in the store.
[[nodiscard]] Result<std::vector<ReconciledPass>> reconcile(Store& store, const HeadProgress& head,
                                                            double now_unix_s);

}  // namespace hullform::daemon
