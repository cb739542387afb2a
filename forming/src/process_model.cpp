#include "hullform/forming/process_model.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace hullform::forming {
namespace {

bool positive_finite(double x) { return std::isfinite(x) && x > 0.0; }

std::string number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

Result<void> require_positive(double value, const char* name) {
  if (positive_finite(value)) return {};
  return make_error(
      ErrorCode::InvalidConfig,
      std::string("process model: ") + name + " must be a positive number, found " + number(value));
}

}  // namespace

Result<void> check_constants(const ProcessConstants& c) {
  struct Field {
    double value;
    const char* name;
  };
  const Field fields[] = {
      {c.efficiency, "efficiency"},
      {c.angle_coefficient, "angle_coefficient"},
      {c.shrink_coefficient, "shrink_coefficient"},
      {c.longitudinal_shrink_kn_per_j_mm, "longitudinal_shrink_kn_per_j_mm"},
      {c.thermal_diffusivity_mm2_s, "thermal_diffusivity_mm2_s"},
      {c.coil_length_mm, "coil_length_mm"},
      {c.expansion_per_heat_mm3_j, "expansion_per_heat_mm3_j"},
      {c.youngs_modulus_mpa, "youngs_modulus_mpa"},
  };
  for (const Field& f : fields) {
    if (auto ok = require_positive(f.value, f.name); !ok) return ok;
  }
  if (c.efficiency > 1.0) {
    return make_error(ErrorCode::InvalidConfig,
                      "process model: efficiency must be at most 1, found " + number(c.efficiency));
  }
  if (c.calibration_rounds < 0) {
    return make_error(ErrorCode::InvalidConfig,
                      "process model: calibration_rounds must not be negative");
  }
  return {};
}

Result<void> check_limits(const MachineLimits& limits) {
  if (!positive_finite(limits.min_speed_mm_s) || !positive_finite(limits.max_speed_mm_s) ||
      limits.min_speed_mm_s >= limits.max_speed_mm_s) {
    return make_error(ErrorCode::InvalidConfig,
                      "machine limits: expected 0 < min_speed_mm_s < max_speed_mm_s, found " +
                          number(limits.min_speed_mm_s) + " and " + number(limits.max_speed_mm_s));
  }
  if (!positive_finite(limits.max_power_kw)) {
    return make_error(
        ErrorCode::InvalidConfig,
        "machine limits: max_power_kw must be positive, found " + number(limits.max_power_kw));
  }
  const geometry::Box3& box = limits.bed_envelope_cell_mm;
  for (int k = 0; k < 3; ++k) {
    if (std::isnan(box.min[k]) || std::isnan(box.max[k]) || !(box.min[k] < box.max[k])) {
      return make_error(
          ErrorCode::InvalidConfig,
          "machine limits: the bed envelope is empty along axis " + std::string(1, "xyz"[k]));
    }
  }
  return {};
}

double heat_input_j_per_mm(const ProcessConstants& c, double power_kw, double speed_mm_s) {
  return c.efficiency * power_kw * 1000.0 / speed_mm_s;
}

double heated_depth_mm(const ProcessConstants& c, double speed_mm_s) {
  return 2.0 * std::sqrt(c.thermal_diffusivity_mm2_s * c.coil_length_mm / speed_mm_s);
}

double pass_angle_rad(const ProcessConstants& c, double thickness_mm, double power_kw,
                      double speed_mm_s) {
  const double q = heat_input_j_per_mm(c, power_kw, speed_mm_s);
  const double unheated = 1.0 - heated_depth_mm(c, speed_mm_s) / thickness_mm;
  if (unheated <= 0.0) return 0.0;
  return 6.0 * c.angle_coefficient * c.expansion_per_heat_mm3_j * q * unheated /
         (thickness_mm * thickness_mm);
}

double pass_shrink_mm(const ProcessConstants& c, double thickness_mm, double power_kw,
                      double speed_mm_s) {
  return c.shrink_coefficient * c.expansion_per_heat_mm3_j *
         heat_input_j_per_mm(c, power_kw, speed_mm_s) / thickness_mm;
}

double longitudinal_shrink_force_n(const ProcessConstants& c, double power_kw, double speed_mm_s) {
  return c.longitudinal_shrink_kn_per_j_mm * 1000.0 * heat_input_j_per_mm(c, power_kw, speed_mm_s);
}

double peak_angle_speed_mm_s(const ProcessConstants& c, double thickness_mm) {
  // dθ/dQ = 0 where d = 2h/3, i.e. 4 κ w_c / v = 4h²/9.
  return 9.0 * c.thermal_diffusivity_mm2_s * c.coil_length_mm / (thickness_mm * thickness_mm);
}

// === ProcessModel

Result<ProcessModel> ProcessModel::create(const ProcessConstants& constants, double thickness_mm,
                                          double power_kw, const MachineLimits& limits) {
  if (auto ok = check_constants(constants); !ok) return tl::unexpected(ok.error());
  if (auto ok = check_limits(limits); !ok) return tl::unexpected(ok.error());
  if (!positive_finite(thickness_mm)) {
    return make_error(ErrorCode::InvalidConfig,
                      "thickness must be a positive number of mm, found " + number(thickness_mm));
  }
  if (!positive_finite(power_kw) || power_kw > limits.max_power_kw) {
    return make_error(ErrorCode::InvalidConfig, "power " + number(power_kw) +
                                                    " kW is outside the machine's (0, " +
                                                    number(limits.max_power_kw) + "] kW");
  }
  const double peak = peak_angle_speed_mm_s(constants, thickness_mm);
  ProcessModel model;
  model.constants_ = constants;
  model.thickness_mm_ = thickness_mm;
  model.power_kw_ = power_kw;
  model.range_.slowest_mm_s = std::max(limits.min_speed_mm_s, peak);
  model.range_.fastest_mm_s = limits.max_speed_mm_s;
  if (model.range_.slowest_mm_s >= model.range_.fastest_mm_s) {
    return make_error(ErrorCode::Unsupported,
                      "a " + number(thickness_mm) +
                          " mm plate has no rising branch within the machine's speeds " +
                          number(limits.min_speed_mm_s) + "-" + number(limits.max_speed_mm_s) +
                          " mm/s: the angle per pass peaks at " + number(peak) +
                          " mm/s and falls with more heat below it");
  }
  return model;
}

double ProcessModel::angle_rad(double speed_mm_s) const {
  return pass_angle_rad(constants_, thickness_mm_, power_kw_, speed_mm_s);
}

double ProcessModel::shrink_mm(double speed_mm_s) const {
  return pass_shrink_mm(constants_, thickness_mm_, power_kw_, speed_mm_s);
}

SpeedChoice ProcessModel::choice(double speed_mm_s) const {
  SpeedChoice out;
  out.speed_mm_s = speed_mm_s;
  out.angle_rad = angle_rad(speed_mm_s);
  out.shrink_mm = shrink_mm(speed_mm_s);
  return out;
}

SpeedChoice ProcessModel::speed_for_angle(double wanted_rad) const {
  const double slow = range_.slowest_mm_s;
  const double fast = range_.fastest_mm_s;
  if (wanted_rad >= angle_rad(slow)) {
    SpeedChoice out = choice(slow);
    out.capped = wanted_rad > out.angle_rad * (1.0 + 1e-12);
    return out;
  }
  if (wanted_rad <= angle_rad(fast)) {
    SpeedChoice out = choice(fast);
    out.floored = wanted_rad < out.angle_rad * (1.0 - 1e-12);
    return out;
  }
  // θ falls monotonically with v on the rising branch: bisect in v.
  double lo = slow;
  double hi = fast;
  for (int k = 0; k < 80 && hi - lo > 1e-13 * hi; ++k) {
    const double mid = 0.5 * (lo + hi);
    (angle_rad(mid) > wanted_rad ? lo : hi) = mid;
  }
  return choice(0.5 * (lo + hi));
}

SpeedChoice ProcessModel::speed_for_shrink(double wanted_mm) const {
  const double slow = range_.slowest_mm_s;
  const double fast = range_.fastest_mm_s;
  if (wanted_mm >= shrink_mm(slow)) {
    SpeedChoice out = choice(slow);
    out.capped = wanted_mm > out.shrink_mm * (1.0 + 1e-12);
    return out;
  }
  if (wanted_mm <= shrink_mm(fast)) {
    SpeedChoice out = choice(fast);
    out.floored = wanted_mm < out.shrink_mm * (1.0 - 1e-12);
    return out;
  }
  // δ_T = k / v exactly.
  return choice(shrink_mm(1.0) / wanted_mm);
}

}  // namespace hullform::forming
