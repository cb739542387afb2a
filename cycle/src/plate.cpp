#include "hullform/cycle/plate.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "hullform/geometry/surface_fit.hpp"

namespace hullform::cycle {

using geometry::BSplineSurface;
using geometry::FootpointSolver;
using geometry::Vec3;

PreparedPlate::PreparedPlate(FootpointSolver design, FootpointSolver design_reference,
                             FootpointSolver developed, geometry::Development development,
                             std::vector<Vec3> design_nodes, std::vector<Vec3> developed_nodes,
                             double thickness_mm)
    : design_(std::move(design)),
      design_reference_(std::move(design_reference)),
      developed_(std::move(developed)),
      development_(std::move(development)),
      design_nodes_(std::move(design_nodes)),
      developed_nodes_(std::move(developed_nodes)),
      thickness_mm_(thickness_mm) {}

Result<PreparedPlate> prepare_plate(const BSplineSurface& design, const PlateOptions& options) {
  if (!(std::isfinite(options.thickness_mm) && options.thickness_mm > 0.0)) {
    return make_error(
        ErrorCode::InvalidInput,
        "plate thickness_mm " + std::to_string(options.thickness_mm) + " is not a positive length");
  }
  geometry::DevelopmentOptions o;
  o.rows = options.node_rows;
  o.cols = options.node_cols;
  const auto failed = [](const Error& e, const char* what) {
    return make_error(e.code, std::string(what) + ": " + e.message);
  };
  // The face's development only says which side the reference frame's Z looks to.
  auto of_face = geometry::develop(design, o);
  if (!of_face) return failed(of_face.error(), "developing the design");
  const Vec3 up_design = of_face->reference_from_design.linear().transpose() * Vec3::UnitZ();
  geometry::SurfaceFitOptions layout;
  layout.ctrl_u = std::max(design.count_u(), 12);
  layout.ctrl_v = std::max(design.count_v(), 12);
  auto mid = geometry::mid_surface(design, up_design, options.thickness_mm, layout);
  if (!mid) return failed(mid.error(), "mid-surface of the design");
  auto developed = geometry::develop(*mid, o);
  if (!developed) return failed(developed.error(), "developing the mid-surface");

  std::vector<Vec3> design_nodes, developed_nodes;
  design_nodes.reserve(developed->nodes.size());
  developed_nodes.reserve(developed->nodes.size());
  const Eigen::Matrix3d rotation = developed->reference_from_design.linear();
  for (const auto& node : developed->nodes) {
    // a on the design's face: half a thickness up from the mid-surface node.
    Vec3 n = rotation * mid->normal(node.u, node.v);
    if (n.z() < 0.0) n = -n;
    design_nodes.push_back(node.design_point_reference + 0.5 * options.thickness_mm * n);
    developed_nodes.push_back(node.developed_point);
  }
  FootpointSolver design_reference(design.transformed(developed->reference_from_design));
  FootpointSolver developed_solver(developed->developed_surface);
  return PreparedPlate(FootpointSolver(design), std::move(design_reference),
                       std::move(developed_solver), std::move(*developed), std::move(design_nodes),
                       std::move(developed_nodes), options.thickness_mm);
}

}  // namespace hullform::cycle
