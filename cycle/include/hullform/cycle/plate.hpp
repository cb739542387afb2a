#pragma once
/// \file
/// The design side of one plate, prepared once before its first scan: the design RA, the
/// developed plate RB that the shop cuts, the node pairs (a on RA, b on RB) the mapping
/// follows, and the footpoint solvers every step of the cycle projects onto.
///
/// Frames: `design` (RA as the CAD file has it) and the reference frame of paper §5.1.1
/// (origin at RB's mass centre, RB in the plane z = 0, RA placed above it). Millimetres.

#include <span>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/geometry/development.hpp"
#include "hullform/geometry/footpoint.hpp"

namespace hullform::cycle {

struct PlateOptions {
  double thickness_mm = 29.0;
  int node_rows = 30;  ///< the mapping grid's nodes along u (the development's)
  int node_cols = 30;  ///< ... along v
};

/// RA, RB and the node pairs of one plate. Move-only (it owns three footpoint solvers); made
/// by prepare_plate().
class PreparedPlate {
 public:
  PreparedPlate(PreparedPlate&&) noexcept = default;
  PreparedPlate& operator=(PreparedPlate&&) noexcept = default;
  PreparedPlate(const PreparedPlate&) = delete;
  PreparedPlate& operator=(const PreparedPlate&) = delete;

  /// RA in the design frame: the face that is up when the plate is delivered.
  [[nodiscard]] const geometry::BSplineSurface& design() const { return design_.surface(); }
  /// The development of RA's mid-surface: `developed_surface` is RB, the flat plate to cut
  /// (reference frame), `reference_from_design` places RA above it, `rows` x `cols` nodes.
  [[nodiscard]] const geometry::Development& development() const { return development_; }
  [[nodiscard]] double thickness_mm() const { return thickness_mm_; }

  /// The node pairs, row-major over development().rows x cols, reference frame: a_i on RA's
  /// face (half a thickness up from the mid-surface's node) and b_i on RB.
  [[nodiscard]] std::span<const geometry::Vec3> design_nodes() const { return design_nodes_; }
  [[nodiscard]] std::span<const geometry::Vec3> developed_nodes() const { return developed_nodes_; }

  /// Footpoints on RA in the design frame (the compare), on RA in the reference frame and on
  /// RB (the dual alignment).
  [[nodiscard]] const geometry::FootpointSolver& design_solver() const { return design_; }
  [[nodiscard]] const geometry::FootpointSolver& design_reference_solver() const {
    return design_reference_;
  }
  [[nodiscard]] const geometry::FootpointSolver& developed_solver() const { return developed_; }

 private:
  friend Result<PreparedPlate> prepare_plate(const geometry::BSplineSurface& design,
                                             const PlateOptions& options);
  PreparedPlate(geometry::FootpointSolver design, geometry::FootpointSolver design_reference,
                geometry::FootpointSolver developed, geometry::Development development,
                std::vector<geometry::Vec3> design_nodes,
                std::vector<geometry::Vec3> developed_nodes, double thickness_mm);

  geometry::FootpointSolver design_;
  geometry::FootpointSolver design_reference_;
  geometry::FootpointSolver developed_;
  geometry::Development development_;
  std::vector<geometry::Vec3> design_nodes_;
  std::vector<geometry::Vec3> developed_nodes_;
  double thickness_mm_ = 0.0;
};

/// Prepares `design` (RA) for its cycle. The plate is cut from flat stock so that its middle,
/// which bending does not stretch, develops onto the mid-surface of the design: developing the
/// face itself would leave h κ / 2 of membrane strain for line heating to make (3e-3 on a
/// 20 mm plate bent to a 3 m radius). So RA is developed once to find which side its reference
/// frame looks to, its mid-surface (RA moved half a thickness away from that side, fitted in
/// RA's parameterisation on a net of at least 12 x 12) is developed into RB, and each node
/// pair's a is put back on RA's face.
///
/// Errors (the geometry's code, the message saying which step: "developing the design",
/// "mid-surface of the design", "developing the mid-surface"): a node grid the development
/// refuses, a thickness that is not positive, a degenerate surface, a development that folds.
[[nodiscard]] Result<PreparedPlate> prepare_plate(const geometry::BSplineSurface& design,
                                                  const PlateOptions& options);

}  // namespace hullform::cycle
