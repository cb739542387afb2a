#include "hullform/daemon/reconcile.hpp"

#include <algorithm>

namespace hullform::daemon {
namespace {

std::string which(const PassRecord& pass) {
  return "pass " + std::to_string(pass.pass_index) + " of job " + std::to_string(pass.job_id);
}

}  // namespace

Result<Settlement> settle(const PassRecord& pass, const HeadProgress& head) {
  const bool same_job = head.run_job_id == pass.job_id;
  if (same_job && head.heater_on && head.run_pass_index == pass.pass_index) {
    return make_error(ErrorCode::WrongState,
                      "the head is still heating " + which(pass) + ": stop it before reconciling");
  }
  if (same_job && head.last_done_pass == pass.pass_index) {
    return Settlement{PassStatus::Done, 1.0, "the head reports it heated to its end"};
  }
  if (same_job && head.interrupted_pass == pass.pass_index) {
    return Settlement{PassStatus::Interrupted, std::clamp(head.interrupted_fraction, 0.0, 1.0),
                      "the head reports it stopped part-way"};
  }
  if (same_job && head.run_pass_index == pass.pass_index) {
    // The head's last pass, neither done nor interrupted: it never reached the line's end.
    return Settlement{PassStatus::Interrupted,
                      std::clamp(std::max(head.run_fraction, pass.fraction_done), 0.0, 1.0),
                      "the head does not report it done"};
  }
  // The head knows nothing of it (another job since, or its memory was lost in a power
  // cycle): how far it heated is unknown, so it counts as interrupted at the last fraction
  // the store saw, and only a rescan tells the rest.
  return Settlement{
      PassStatus::Interrupted, pass.fraction_done,
      "the head has no record of it (job " + std::to_string(head.run_job_id) + " is its last)"};
}

Result<std::vector<ReconciledPass>> reconcile(Store& store, const HeadProgress& head,
                                              double now_unix_s) {
  auto unsettled = store.unsettled_passes();
  if (!unsettled) return tl::unexpected(unsettled.error());
  std::vector<ReconciledPass> out;
  for (const PassRecord& pass : *unsettled) {
    auto settlement = settle(pass, head);
    if (!settlement) return tl::unexpected(settlement.error());
    auto recorded =
        settlement->status == PassStatus::Done
            ? store.mark_done(pass.job_id, pass.pass_index, now_unix_s)
            : store.mark_interrupted(pass.job_id, pass.pass_index, settlement->fraction_done,
                                     settlement->reason, now_unix_s);
    if (!recorded) return tl::unexpected(recorded.error());
    out.push_back(ReconciledPass{pass, std::move(*settlement)});
  }
  return out;
}

}  // namespace hullform::daemon
