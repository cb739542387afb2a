#pragma once
/// \file
/// Development of the design surface RA into the flat plate RB that is cut from stock (the step
/// the paper takes from its KOJEDO system), and the placement of RA above RB of paper §5.1.1.
///
/// RA is sampled on a node grid uniform in (u, v). Each grid quad is split both ways into four
/// triangles whose rest shapes have the *geodesic* distances of RA between their corners as
/// edge lengths, so a developable RA (any parameterisation of a plane, cylinder, cone, ...)
/// has an exactly isometric discrete development. The planar node positions minimise the
/// membrane energy sum(area * |E|^2) of the Green strain E of the map RA -> RB (Newton's
/// method with Eigen's sparse LDL^T, from a least-squares conformal start). Millimetres.

#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/geometry/surface_fit.hpp"

namespace hullform::geometry {

struct DevelopmentOptions {
  int rows = 30;  ///< nodes along u (uniform in u, both ends included), >= 2
  int cols = 30;  ///< nodes along v (uniform in v), >= 2
  /// Newton iterations on the strain energy.
  int max_iterations = 50;
  /// Converged when no node moves further than this in one Newton step.
  double step_tolerance_mm = 1e-9;
  /// developed_surface starts from RA's knots and has every span halved until it fits the
  /// developed nodes within this, or its net would outnumber the nodes.
  double fit_tolerance_mm = 0.01;
  int threads = 0;  ///< for the geodesic edge lengths; 0 = all cores; results do not depend on it
};

/// One node of the grid: RA(u, v), its developed point and the strain of development there.
struct DevelopmentNode {
  double u = 0.0;
  double v = 0.0;
  Vec3 design_point = Vec3::Zero();            ///< a = RA(u, v), design frame
  Vec3 design_point_reference = Vec3::Zero();  ///< a in the reference frame (RA placed above RB)
  Vec3 developed_point = Vec3::Zero();         ///< b on RB, reference frame (z = 0)
  /// Principal engineering strains (stretch - 1, dimensionless) of the development RA -> RB,
  /// strain_major >= strain_minor. Positive: RB is longer than RA there, so forming RB into RA
  /// must shrink it (by strain / (1 + strain) of RB's length).
  double strain_major = 0.0;
  double strain_minor = 0.0;
  /// Unit tangent of RA at a along strain_major (design frame); the minor direction is
  /// normal x major.
  Vec3 major_direction = Vec3::Zero();
  /// The same direction as drawn on RB (unit, reference frame, z = 0).
  Vec3 major_direction_developed = Vec3::Zero();
};

/// The developed plate RB, the node map RA <-> RB and the §5.1.1 placement.
///
/// Reference frame: origin at RB's mass centre, RB in the plane z = 0, x along the developed
/// direction of increasing u (from the nodes of row 0 to those of the last row), z = x cross y.
/// The development keeps orientation: RA's normal S_u x S_v points to +z once placed.
struct Development {
  int rows = 0;
  int cols = 0;
  /// rows x cols, row-major: node (i, j) at index i * cols + j, u_i = u_min + i * du.
  std::vector<DevelopmentNode> nodes;

  double max_strain = 0.0;       ///< largest |principal strain| over the nodes
  double mean_strain = 0.0;      ///< mean over the nodes of each node's largest |principal strain|
  double area_design_mm2 = 0.0;  ///< RA's area (exact quadrature)
  /// RB's area: RA's area times the developed-to-rest area ratio of the node mesh (the
  /// boundary chords of both meshes cancel).
  double area_developed_mm2 = 0.0;
  /// The minimised energy sum(rest area * |Green strain|^2) over the mesh, mm^2.
  double energy_mm2 = 0.0;
  int iterations = 0;      ///< Newton iterations taken
  bool converged = false;  ///< the last step moved no node further than step_tolerance_mm

  /// RB as a planar (z = 0, reference frame) polynomial B-spline with RA's degrees and
  /// parameter domain: RB(u_i, v_j) ~ developed point of node (i, j). Least-squares fit of the
  /// nodes on RA's knots, spans halved while the fit exceeds fit_tolerance_mm.
  BSplineSurface developed_surface;
  double developed_fit_max_mm = 0.0;  ///< largest |RB(u_i, v_j) - b_ij|

  /// Maps RA into the reference frame (§5.1.1): mass centres matched in plan, the rotation
  /// minimising the area-weighted squared distances between corresponding nodes (Horn), and
  /// RA lifted until its lowest point touches z = 0.
  Eigen::Isometry3d reference_from_design = Eigen::Isometry3d::Identity();
  /// RA's area centroid, design frame, from its node mesh (RB's from its own, so a plate that
  /// develops into itself is placed onto itself).
  Vec3 design_mass_centre = Vec3::Zero();

  [[nodiscard]] const DevelopmentNode& at(int i, int j) const {
    return nodes[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols) +
                 static_cast<std::size_t>(j)];
  }
};

/// Develops `design` (RA) into RB and places RA above it. Errors: InvalidInput for a grid
/// smaller than 2 x 2 or larger than 1000 x 1000, non-positive tolerances, or a degenerate
/// surface (no area, non-finite points, a node in no triangle of positive area); Unsupported
/// when the least-strain development folds over itself.
[[nodiscard]] Result<Development> develop(const BSplineSurface& design,
                                          const DevelopmentOptions& options = {});

/// The middle of a plate `thickness_mm` thick whose face is `face`, the face looking toward
/// `up`: the face moved half a thickness along its normal away from `up` (bending keeps the
/// middle's length, so this is the surface a plate is cut from the development of). Fitted
/// with `layout` (net, degrees, knots, parameterisation; the base surface is `face` and there is
/// no fairing: the points are exact) to 80 x 80 points on a grid uniform in the face's
/// parameters, in rows along v. With Parameterization::BaseSurface and knots over the face's
/// domain the face's parameterisation carries over (mid(u, v) lies below face(u, v)); automatic
/// takes the grid's rows as profiles (chordal). Errors: InvalidInput for a thickness that is not
/// positive or an `up` of no length; the fit's.
[[nodiscard]] Result<BSplineSurface> mid_surface(const BSplineSurface& face, const Vec3& up,
                                                 double thickness_mm, SurfaceFitOptions layout);

}  // namespace hullform::geometry
