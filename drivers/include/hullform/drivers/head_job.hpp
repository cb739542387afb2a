#pragma once
/// \file
/// The planner's heating job as the head's pass buffer takes it: each pass's side coded by the
/// map's `pass_side` labels, its path and speeds in the cell frame. Used by everything that
/// uploads a job (hullformd, `hullform device run-job`).

#include <cstdint>

#include "hullform/core/result.hpp"
#include "hullform/drivers/device.hpp"
#include "hullform/forming/job.hpp"

namespace hullform::drivers {

/// InvalidConfig (from code_of) when the map has no label for a pass's side.
[[nodiscard]] Result<HeadJob> head_job_of(const forming::HeatingJob& job, const RegisterMap& map,
                                          std::uint32_t job_id);

}  // namespace hullform::drivers
