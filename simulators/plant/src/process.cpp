#include "hullform/plant/process.hpp"

#include <algorithm>
#include <cmath>

#include "hullform/core/expects.hpp"

namespace hullform::plant {

InherentDeformation inherent_deformation(const ProcessConstants& c, double thickness_mm,
                                         double speed_mm_s, double power_kw) {
  HF_EXPECTS(thickness_mm > 0 && speed_mm_s > 0 && power_kw >= 0);
  const double h = thickness_mm;
  InherentDeformation out;
  out.heat_input_j_mm = c.efficiency * power_kw * 1000.0 / speed_mm_s;
  out.heated_depth_mm = 2.0 * std::sqrt(c.thermal_diffusivity_mm2_s * c.coil_width_mm / speed_mm_s);
  out.band_width_mm = std::max(c.coil_width_mm, 2.0 * out.heated_depth_mm);
  // Only a share C of the section's free expansion alpha Q / (rho c) is locked in as plastic
  // shrinkage; its first moment about the mid-plane gives the angle (zone of depth d under the
  // heated face), and it vanishes when the heat goes through the plate.
  const double expansion_mm2 = c.expansion_per_heat_mm3_j * out.heat_input_j_mm;
  out.transverse_shrink_mm = c.transverse_shrink_coeff * expansion_mm2 / h;
  out.angle_rad =
      6.0 * c.angle_coeff * expansion_mm2 * std::max(0.0, 1.0 - out.heated_depth_mm / h) / (h * h);
  out.longitudinal_force_n = c.longitudinal_force_kn_per_j_mm * 1000.0 * out.heat_input_j_mm;
  return out;
}

}  // namespace hullform::plant
