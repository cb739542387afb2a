#include "plant_setup.hpp"

#include "hullform/core/units.hpp"
#include "hullform/io/surface_file.hpp"

namespace hullform::sim {
namespace {

using geometry::Vec3;

plant::PlantOptions plant_options(const Scenario& s) {
  plant::PlantOptions o;
  o.thickness_mm = s.thickness_mm;
  o.target_edge_mm = s.mesh_edge_mm;
  o.truth.angle_gain = s.angle_gain;
  o.truth.shrink_gain = s.shrink_gain;
  o.truth.scatter = s.scatter;
  o.truth.drift_per_pass = s.drift_per_pass;
  o.truth.seed = s.seed * 7919 + 17;
  return o;
}

Eigen::Isometry3d bed_placement(const Scenario& s) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(deg_to_rad(s.placement_yaw_deg), Vec3::UnitZ()).toRotationMatrix();
  t.translation() = Vec3(s.placement_x_mm, s.placement_y_mm, 0.0);
  return t;
}

}  // namespace

Result<cycle::PreparedPlate> prepare_design(const Scenario& s) {
  auto loaded = io::read_surface(s.design_file, s.surface_index);
  if (!loaded) return tl::unexpected(loaded.error());
  return prepare_design(s, loaded->surface);
}

Result<cycle::PreparedPlate> prepare_design(const Scenario& s,
                                            const geometry::BSplineSurface& design) {
  cycle::PlateOptions plate_options;
  plate_options.thickness_mm = s.thickness_mm;
  plate_options.node_rows = s.nodes_rows;
  plate_options.node_cols = s.nodes_cols;
  auto prepared = cycle::prepare_plate(design, plate_options);
  if (!prepared) {
    return make_error(prepared.error().code,
                      s.design_file.string() + ": " + prepared.error().message);
  }
  return prepared;
}

Result<plant::Plant> make_plant(const Scenario& s, const cycle::PreparedPlate& design) {
  auto made = plant::Plant::create(design.development().developed_surface, bed_placement(s),
                                   plant_options(s));
  if (!made) return make_error(made.error().code, "building the plant: " + made.error().message);
  return made;
}

cycle::CycleOptions cycle_options(const Scenario& s, int iterations, int threads) {
  cycle::CycleOptions o;
  o.tolerance.max_mm = s.tolerance_max_mm;
  o.tolerance.rms_mm = s.tolerance_rms_mm;
  o.max_iterations = iterations;
  o.scanner_noise_mm = s.noise_mm;
  o.fit_ctrl = s.fit_ctrl;
  o.plate_id = s.name;
  o.threads = threads;
  return o;
}

}  // namespace hullform::sim
