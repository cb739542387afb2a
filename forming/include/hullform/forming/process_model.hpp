#pragma once
/// \file
/// The planner's process model: angular distortion and transverse shrinkage of one heating
/// pass from its heat input Q = ηP/v and the plate thickness h (research note line-heating.md
/// §2.2), the machine's limits, and the inversion from a required angle or shrinkage to a
/// travel speed on the rising branch of the angle curve.
///
///   heated depth      d   = 2 √(κ_th w_c / v)
///   shrinkage         δ_T = C_T α Q / (ρc h)
///   angle             θ   = 6 C_θ α Q (1 − d/h)₊ / (ρc h²)
///
/// At a fixed power θ rises with Q (falls with v) while d < 2h/3, i.e. for speeds above
/// v_peak = 9 κ_th w_c / h²; beyond the peak a slower pass gives less angle and more
/// shrinkage. The planner only uses speeds on the rising branch.
///
/// η and C_θ (and η and C_T) enter the model only as products, so a scan cannot tell them
/// apart: calibration updates C_θ and C_T and leaves η as configured.

#include <Eigen/Core>

#include "hullform/core/result.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::forming {

/// The constants of one cell's process response: what calibration learns and the caller
/// persists (io/process_model_file.hpp). Defaults are the research note's starting values.
struct ProcessConstants {
  double efficiency = 0.6;          ///< η: share of the head's power that enters the plate
  double angle_coefficient = 0.3;   ///< C_θ: share of the thermal expansion locked in as bending
  double shrink_coefficient = 0.3;  ///< C_T: share locked in as transverse shrinkage
  /// k_L: longitudinal shrinkage (tendon) force per unit heat input, kN per J/mm.
  double longitudinal_shrink_kn_per_j_mm = 0.1;
  double thermal_diffusivity_mm2_s = 8.0;  ///< κ_th of hot steel
  double coil_length_mm = 50.0;  ///< w_c: heated length of the coil along the path (and its width)
  double expansion_per_heat_mm3_j = 1.4e-5 / 5.1e-3;  ///< α / (ρc), mm³/J
  double youngs_modulus_mpa = 206000.0;               ///< E, N/mm²
  int calibration_rounds = 0;  ///< how many calibration updates these constants carry
};

/// What the machine can do. Speeds and power as the head takes them; the envelope bounds the
/// head's path in the cell frame (X along gantry travel, Z up).
struct MachineLimits {
  double min_speed_mm_s = 5.0;
  double max_speed_mm_s = 30.0;
  double max_power_kw = 90.0;
  /// A 12 m x 5 m bed centred on the cell origin, 0.5 m below to 1.5 m above it by default.
  geometry::Box3 bed_envelope_cell_mm{geometry::Vec3(-6000.0, -2500.0, -500.0),
                                      geometry::Vec3(6000.0, 2500.0, 1500.0)};
};

/// InvalidConfig naming the first constant that is not positive and finite (efficiency must
/// also be at most 1).
[[nodiscard]] Result<void> check_constants(const ProcessConstants& constants);
/// InvalidConfig when a limit is not finite, a speed or the power is not positive, the speed
/// range is empty or the envelope is empty.
[[nodiscard]] Result<void> check_limits(const MachineLimits& limits);

// === The forward model (no limits applied)

/// Q = η P / v in J/mm.
[[nodiscard]] double heat_input_j_per_mm(const ProcessConstants& c, double power_kw,
                                         double speed_mm_s);
/// d = 2 √(κ_th w_c / v) in mm.
[[nodiscard]] double heated_depth_mm(const ProcessConstants& c, double speed_mm_s);
/// θ in radians: the fold angle one pass gives (positive: the heated face ends concave).
[[nodiscard]] double pass_angle_rad(const ProcessConstants& c, double thickness_mm, double power_kw,
                                    double speed_mm_s);
/// δ_T in mm: the width one pass takes out across its path.
[[nodiscard]] double pass_shrink_mm(const ProcessConstants& c, double thickness_mm, double power_kw,
                                    double speed_mm_s);
/// Longitudinal shrinkage force k_L Q along the path, in newtons.
[[nodiscard]] double longitudinal_shrink_force_n(const ProcessConstants& c, double power_kw,
                                                 double speed_mm_s);
/// The speed of the angle's peak, 9 κ_th w_c / h²: the rising branch is every faster speed.
[[nodiscard]] double peak_angle_speed_mm_s(const ProcessConstants& c, double thickness_mm);

/// The speeds the planner may use: inside the machine's range and on the rising branch.
struct SpeedRange {
  double slowest_mm_s = 0.0;  ///< most angle and shrinkage per pass
  double fastest_mm_s = 0.0;  ///< least
};

/// One pass's speed for a required angle or shrinkage.
struct SpeedChoice {
  double speed_mm_s = 0.0;
  double angle_rad = 0.0;  ///< what the pass gives at that speed
  double shrink_mm = 0.0;
  bool capped = false;   ///< the request exceeded what the slowest speed gives
  bool floored = false;  ///< the request was below what the fastest speed gives
};

/// The process model bound to one plate and one power: the forward model, the usable speed
/// range, and its inversion. A value type, cheap to copy.
class ProcessModel {
 public:
  /// Errors: InvalidConfig (bad constants or limits, power outside (0, max_power_kw], a
  /// thickness that is not positive), Unsupported (the angle falls with heat input over the
  /// whole speed range: the plate is too thin for this head, no rising branch).
  [[nodiscard]] static Result<ProcessModel> create(const ProcessConstants& constants,
                                                   double thickness_mm, double power_kw,
                                                   const MachineLimits& limits);

  [[nodiscard]] const ProcessConstants& constants() const { return constants_; }
  [[nodiscard]] double thickness_mm() const { return thickness_mm_; }
  [[nodiscard]] double power_kw() const { return power_kw_; }
  [[nodiscard]] const SpeedRange& range() const { return range_; }

  [[nodiscard]] double angle_rad(double speed_mm_s) const;
  [[nodiscard]] double shrink_mm(double speed_mm_s) const;

  /// The speed in range() whose angle is `angle_rad` (bisection on the rising branch, where
  /// the angle falls monotonically with speed); clamped and flagged outside what the range
  /// gives.
  [[nodiscard]] SpeedChoice speed_for_angle(double angle_rad) const;
  /// The speed in range() whose shrinkage is `shrink_mm` (δ_T ∝ 1/v), clamped and flagged.
  [[nodiscard]] SpeedChoice speed_for_shrink(double shrink_mm) const;

 private:
  ProcessModel() = default;
  [[nodiscard]] SpeedChoice choice(double speed_mm_s) const;

  ProcessConstants constants_;
  double thickness_mm_ = 0.0;
  double power_kw_ = 0.0;
  SpeedRange range_;
};

}  // namespace hullform::forming
