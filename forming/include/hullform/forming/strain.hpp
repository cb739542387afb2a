#pragma once
/// \file
/// Strain analysis on the mapping node grid (research note §5(a)2–3): what the plate still has
/// to do, per node, to go from its current shape (the measured points d) to the design (the
/// design points a).
///
/// Both point grids are smoothed by the same Gaussian-weighted local cubic fit (σ in node
/// spacings, 1.5 by default): Gaussian smoothing made exact on cubic surfaces, so it does not
/// bias the border (a plain Gaussian average makes a 5 m cylinder's border curvature 3 times
/// too large at 30 mm node spacing, the next node's 25% too small). Tangents are central
/// differences in the node indices (one-sided at borders and next to excluded nodes),
/// corrected for the stencils' truncation error on a curved surface; second derivatives are
/// three-point differences. At each node, with n the current unit normal
/// pointing to the face that is up on the bed:
///
///   current  g = [x_a·x_b], b = [x_ab·n];   design  G = [X_a·X_b], B = [X_ab·N], N·n > 0
///   frame    t1 = x_u/|x_u|, t2 = n×t1, T = [[t1·x_u, t1·x_v], [t2·x_u, t2·x_v]]
///   membrane strain E = ½ T⁻ᵀ(G − g)T⁻¹    (Green, current → design; < 0: must shrink)
///   curvature change Δκ = T⁻ᵀ(B − b)T⁻¹   (> 0: must become more concave toward the up face)
///
/// Smoothing the design with the same filter as the measurement makes the filter's own small
/// bias cancel in G − g and B − b: a current shape equal to the design gives exactly zero.
/// Nodes of case `none` take no part: they are not smoothed into their neighbours and no
/// difference uses them; a node left with no usable neighbour in a direction is not analysed.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/mapping_grid.hpp"
#include "hullform/geometry/types.hpp"

namespace hullform::forming {

struct StrainOptions {
  /// Smoothing of the point grids before differencing, σ in node spacings (0: none). The
  /// local fit passes more noise than a plain Gaussian of the same σ (curvature noise at
  /// σ = 1.5 is about a plain Gaussian's at σ = 1), hence 1.5 rather than 1.
  double smoothing_sigma_nodes = 1.5;
  /// Smooth the design grid with the same filter (see the file comment).
  bool smooth_design = true;
  /// Signed distance along the up normal from the design surface to the measured face: 0 when
  /// the scanner sees the face the design describes; ±thickness when it sees the other one
  /// (after a turn-over), so that both metrics describe the same face.
  double measured_offset_mm = 0.0;
  /// Plate thickness: when > 0 the membrane strain is taken on the mid-surface (both grids
  /// moved half a thickness along their normals from the design's face to the middle), since
  /// heating shrinks the middle and bending alone stretches one face and shortens the other
  /// by h κ / 2: on the faces, a plate that only needs bending (a 20 mm plate bent to a 3 m
  /// radius: 3e-3) would ask for shrink lines it does not need. 0: the design's face.
  double thickness_mm = 0.0;
  /// Whether the design's face is the one up (the middle lies half a thickness below it) or
  /// down (above it). Not the same as which face was measured: a scan after a turn-over is
  /// analysed with the job's up face, the face the scanner no longer sees.
  bool design_face_up = true;
};

/// A symmetric 2x2 tensor's eigen pairs, with the directions as unit vectors in the plate frame.
struct PrincipalPair {
  double major = 0.0;  ///< membrane: the larger value; curvature: the larger magnitude
  double minor = 0.0;
  geometry::Vec3 major_dir = geometry::Vec3::Zero();
  geometry::Vec3 minor_dir = geometry::Vec3::Zero();
};

struct NodeStrain {
  bool valid = false;  ///< analysed (not case `none`, and differentiable)
  geometry::Vec3 position_mm = geometry::Vec3::Zero();  ///< the measured point d, as given
  geometry::Vec3 normal = geometry::Vec3::Zero();       ///< current unit normal, toward up
  geometry::Vec3 t1 = geometry::Vec3::Zero();           ///< frame: along the node rows (i)
  geometry::Vec3 t2 = geometry::Vec3::Zero();           ///< n × t1
  /// Smoothed current tangents ∂x/∂i and ∂x/∂j, mm per node step.
  geometry::Vec3 du_mm = geometry::Vec3::Zero();
  geometry::Vec3 dv_mm = geometry::Vec3::Zero();
  Eigen::Matrix2d membrane_strain = Eigen::Matrix2d::Zero();          ///< E in (t1, t2)
  Eigen::Matrix2d curvature_change_per_mm = Eigen::Matrix2d::Zero();  ///< Δκ in (t1, t2)
  PrincipalPair membrane;   ///< ε₁ ≥ ε₂ and e₁, e₂
  PrincipalPair curvature;  ///< k_a, k_b with |k_a| ≥ |k_b|, and f_a, f_b

  /// A 2x2 tensor of this node's frame as a 3x3 tensor of the plate frame (zero along n).
  [[nodiscard]] Eigen::Matrix3d to_plate(const Eigen::Matrix2d& m) const {
    Eigen::Matrix<double, 3, 2> basis;
    basis.col(0) = t1;
    basis.col(1) = t2;
    return basis * m * basis.transpose();
  }
};

/// The per-node fields of one analysis, rows x cols like the MappingGrid.
struct StrainField {
  int rows = 0;
  int cols = 0;
  geometry::Vec3 up_plate = geometry::Vec3::UnitZ();  ///< the face that was up, plate frame
  std::vector<NodeStrain> nodes;
  int valid_count = 0;

  [[nodiscard]] const NodeStrain& at(int i, int j) const {
    return nodes[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols) +
                 static_cast<std::size_t>(j)];
  }
};

/// The up direction of the cell (its +Z) expressed in the plate frame.
[[nodiscard]] inline geometry::Vec3 up_in_plate(const Eigen::Isometry3d& cell_from_plate) {
  return cell_from_plate.linear().transpose() * geometry::Vec3::UnitZ();
}

/// Analyses `grid` with the up face given in the plate frame. Errors (InvalidInput): node
/// count not rows x cols, a grid smaller than 3 x 3, a non-finite coordinate, an up vector
/// of no length, or fewer than 9 analysable nodes.
[[nodiscard]] Result<StrainField> analyse_strain(const geometry::MappingGrid& grid,
                                                 const geometry::Vec3& up_plate,
                                                 const StrainOptions& options = {});

}  // namespace hullform::forming
