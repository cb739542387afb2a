#pragma once
/// \file
/// The paper's dual alignment (Park, Shin & Ko 2007 §5.1.1): the rigid placement of a scan
/// between the design RA and the developed plate RB, where the correspondences between the
/// three are read. Lengths in mm.

#include <Eigen/Geometry>
#include <span>

#include "hullform/core/result.hpp"
#include "hullform/geometry/footpoint.hpp"

namespace hullform::geometry {

/// The paper's dual alignment (§5.1.1, Eq. 1 with s = 1): the rigid motion placing the scan C
/// between the design RA and the developed plate RB, minimising sum |r_Ai - c_i'|^2 +
/// |r_Bi - c_i'|^2 over the footpoints on both. Each iteration takes the footpoints on both
/// surfaces; the translation is Eq. 12 (centroids) and the rotation Horn's on the pairs
/// r_ABi = (r_Ai + r_Bi) / 2 (Eqs. 8-11) — the two sums are one sum over those midpoints.
struct DualAlignmentOptions {
  int max_iterations = 500;
  double tau_mm2 = 1e-10;  ///< stop when the mean squared distance improves by less than this
  /// ... or by less than this share of itself (a plate far between RA and RB has a mean
  /// square of thousands of mm^2: a millionth of it changes no strain the planner reads).
  double relative_tau = 1e-7;
  int threads = 0;
};

struct DualAlignmentResult {
  Eigen::Isometry3d reference_from_scan = Eigen::Isometry3d::Identity();
  int iterations = 0;
  bool converged = false;
  double mean_squares_mm2 = 0;  ///< (sum |r_A - c'|^2 + |r_B - c'|^2) / n at the answer
};

/// `design` and `developed` are solvers on RA and RB in the reference frame; `start` places
/// the scan near its answer (e.g. reference_from_design * design_from_scan from
/// register_scan). Errors: fewer than 3 points.
[[nodiscard]] Result<DualAlignmentResult> align_dual(const FootpointSolver& design,
                                                     const FootpointSolver& developed,
                                                     std::span<const Vec3> scan,
                                                     const Eigen::Isometry3d& start,
                                                     const DualAlignmentOptions& options = {});

}  // namespace hullform::geometry
