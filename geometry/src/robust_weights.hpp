#pragma once
// Robust weights of scan residuals and the normal-noise factors of a trim or a gate (private to
// geometry): what the registration's robust losses and its reweighting step rest on.

#include <vector>

#include "hullform/geometry/registration.hpp"

namespace hullform::geometry::detail {

// The smallest share of the points RobustLoss::Trim keeps (RegistrationOptions::trim_fraction is
// refused below it): fewer leave too few points to tell a pose by.
constexpr double kMinTrimFraction = 0.1;

// Weights for residuals e under a robust loss (0 = rejected); o.trim_fraction within
// [kMinTrimFraction, 1] (register_scan checks it).
std::vector<double> robust_weights(const std::vector<double>& e, const RegistrationOptions& o);

// Variance of a unit normal variable kept only where |x| <= z, with z the quantile that keeps
// `fraction` of it: trimming the largest residuals shrinks their spread by this factor, so the
// noise estimated from the kept ones is divided by it.
double trimmed_variance_factor(double fraction);

// Share of a normal distribution within `sigmas` of its mean: what a gate at that many sigmas
// keeps of a clean scan.
double normal_share_within(double sigmas);

// The reweighting's gate is never tighter than this: a noise-free scan's residuals are rounding,
// and a gate at three times rounding would reject points that fit exactly.
constexpr double kGateFloor_mm = 1e-6;

// Weights of a gated fit: 1 within the gate, 0 beyond it.
std::vector<double> gated_weights(const std::vector<double>& heights, double gate_mm);

}  // namespace hullform::geometry::detail
