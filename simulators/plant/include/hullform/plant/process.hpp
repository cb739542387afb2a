#pragma once
/// \file
/// The plant's own line-heating physics: what one pass leaves in the plate per unit length of
/// its path (shared/research/line-heating.md §2.2 and §5(b)3). This is the truth the closed loop
/// is tested against. The planner in forming/ has its own model and must not call this one.
/// Millimetres, seconds, joules, kilowatts; angles in radians.

#include <cstdint>

namespace hullform::plant {

/// Nominal process constants of an induction head on steel plate.
struct ProcessConstants {
  double efficiency = 0.6;                      ///< eta: heat into the plate / head power
  double transverse_shrink_coeff = 0.3;         ///< C_T: locked-in share of the section's expansion
  double angle_coeff = 0.3;                     ///< C_theta: the same for its first moment
  double longitudinal_force_kn_per_j_mm = 0.1;  ///< k_L: shrinkage force per unit heat input
  double thermal_diffusivity_mm2_s = 8.0;       ///< kappa_th of hot steel
  double coil_width_mm = 50.0;                  ///< w_c: coil length along the path
  double expansion_per_heat_mm3_j = 2.7e-3;     ///< alpha / (rho c)
};

/// The plant's truth relative to the nominal constants, and its randomness. A scenario sets
/// these to put the plant 10-30 % off the planner's model and scatter it per pass.
struct PlantTruth {
  double angle_gain = 1.0;   ///< multiplies C_theta
  double shrink_gain = 1.0;  ///< multiplies C_T and k_L
  /// Standard deviation of ln(multiplier), drawn per pass, independently for the angle and for
  /// the shrinkage (0.05-0.1 for 5-10 % scatter; median multiplier 1).
  double scatter = 0.0;
  /// Slow drift (coil wear): the k-th pass the plant runs (k = 0, 1, ...) is scaled by
  /// (1 + drift_per_pass)^k, angle and shrinkage alike.
  double drift_per_pass = 0.0;
  std::uint64_t seed = 1;  ///< seeds the per-pass scatter
};

/// What a pass leaves per unit length at one speed: Murakawa's inherent deformation.
struct InherentDeformation {
  double heat_input_j_mm = 0.0;       ///< Q = eta P / v
  double heated_depth_mm = 0.0;       ///< d = 2 sqrt(kappa_th w_c / v)
  double band_width_mm = 0.0;         ///< b = max(w_c, 2 d): where the eigenstrain goes
  double transverse_shrink_mm = 0.0;  ///< delta_T = C_T alpha Q / (rho c h)
  /// theta = 6 C_theta alpha Q (1 - d/h)+ / (rho c h^2): fold toward the heated face, > 0.
  double angle_rad = 0.0;
  /// F = k_L Q (N): the band's longitudinal shrinkage force; the integral of eps*_x over the
  /// section is -F/E, so eps*_parallel = -F / (E b h) in the band.
  double longitudinal_force_n = 0.0;
};

/// The closed-form estimate of line-heating.md §2.2 for one pass at one speed: angle on the
/// rising branch while the heated depth d is below the thickness, none when heated through.
/// thickness_mm, speed_mm_s > 0; power_kw >= 0.
[[nodiscard]] InherentDeformation inherent_deformation(const ProcessConstants& constants,
                                                       double thickness_mm, double speed_mm_s,
                                                       double power_kw);

}  // namespace hullform::plant
