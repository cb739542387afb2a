#pragma once
/// \file
/// The planner's own estimate of how the plate answers a job: the current shape (the mapping
/// grid's measured points) as a discrete elastic shell on the node grid, loaded with the
/// inherent curvature and inherent strain the job's passes leave, and relaxed to equilibrium.
///
/// Why: a pass's fold angle θ spread over its strip s is the curvature θ/s only where the
/// plate may bend freely, which a flat plate does for one family of parallel lines (it stays
/// developable). Two crossing families (a pillow), or bending across lines on a plate curved
/// along them, change the Gaussian curvature, which a plate far thinner than its deflection
/// cannot do without stretching its middle: it answers with less curvature than θ/s. In the
/// offline loop the pillow's first job, on a flat plate, gave 0.63 of θ/s at the plant's true
/// constants (12 mm plate 0.53, 60 mm 0.79), and a calibration that compares the scan with θ/s
/// learns a constant well below the plant's. Comparing with this model's answer instead
/// separates the process constants from the plate's stiffness.
///
/// The model is deliberately not the plant's (simulators/plant): a structured-grid shell of
/// the planner's own, with the planner's idea of the material.
///
///   membrane   springs along the grid lines and both cell diagonals, rest length = current
///              length × (1 + inherent strain along the spring); energy ½ (12/h²) ε² A
///   bending    normal curvatures from second differences along the grid lines and the
///              cross difference (twist), rest value = current + inherent; energy
///              ½ [(1+ν)/2 (Δκ_uu + Δκ_vv)² + (1−ν)/2 (Δκ_uu − Δκ_vv)² + 2(1−ν) Δκ_uv²] A
///   (both in units of the bending stiffness D; A the area a spring or node stands for)
///
/// solved for the node positions by Levenberg-Marquardt (normals held per step), so large
/// deflection — the cause of the coupling — is in the model.

#include <Eigen/Core>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/forming/strain.hpp"

namespace hullform::forming {

/// What the job leaves in the plate, per node of the strain field's grid, as symmetric 3x3
/// tensors of the plate frame (zero along the normal): curvature in 1/mm (positive: concave
/// toward the up face, as StrainField's Δκ), strain dimensionless (negative: shrinkage).
struct InherentLoad {
  std::vector<Eigen::Matrix3d> curvature_per_mm;
  std::vector<Eigen::Matrix3d> strain;
};

struct ResponseOptions {
  double poisson_ratio = 0.3;
  int max_iterations = 60;
  /// Stop when no node moves more than this in a step.
  double step_tolerance_mm = 1e-5;
};

struct PlateResponse {
  /// κ_after − κ_before per node (plate frame, toward the up face, 1/mm); zero at nodes the
  /// model did not analyse (invalid nodes).
  std::vector<Eigen::Matrix3d> curvature_change_per_mm;
  /// The predicted positions of the nodes (plate frame), as the current shape moved to its
  /// new equilibrium; invalid nodes keep their position.
  std::vector<geometry::Vec3> position_mm;
  int iterations = 0;
  bool converged = false;
};

/// Relaxes the current shape (the valid nodes of `current`, at `position_mm`) under `load`.
/// InvalidInput when the load's size differs from the grid's, the thickness is not positive,
/// or fewer than 9 nodes are valid.
[[nodiscard]] Result<PlateResponse> predict_response(const StrainField& current,
                                                     double thickness_mm, const InherentLoad& load,
                                                     const ResponseOptions& options = {});

}  // namespace hullform::forming
