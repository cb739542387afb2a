#include "hullform/drivers/head_job.hpp"

namespace hullform::drivers {

Result<HeadJob> head_job_of(const forming::HeatingJob& job, const RegisterMap& map,
                            std::uint32_t job_id) {
  HeadJob out;
  out.job_id = job_id;
  for (const auto& pass : job.passes) {
    HeadPass p;
    p.index = pass.index;
    auto side = code_of(map, "pass_side", forming::to_string(pass.side));
    if (!side) return tl::unexpected(side.error());
    p.side = *side;
    p.power_kw = pass.power_kw;
    for (const auto& v : pass.path_cell_mm) p.path_mm.push_back({v.x(), v.y(), v.z()});
    p.speed_mm_s = pass.speed_mm_s;
    out.passes.push_back(std::move(p));
  }
  return out;
}

}  // namespace hullform::drivers
