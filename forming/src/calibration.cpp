#include "hullform/forming/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>

namespace hullform::forming {
namespace {

using geometry::MappingGrid;
using geometry::Vec3;

struct Sums {
  double cross = 0.0;      // Σ w obs · pred
  double pred2 = 0.0;      // Σ w pred²
  double observed = 0.0;   // Σ w obs: the fold the scans show over the band
  double predicted = 0.0;  // Σ w pred
  double weight = 0.0;
};

constexpr double kParallelCos = 0.866;  // passes within 30° of each other are neighbours

std::string number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

struct Band {
  std::size_t pass;
  std::size_t segment;
  Vec3 direction;
  double weight;         // share of the node's strip across the pass that lies inside the band
  double offset_mm;      // of the node across the path
  double node_width_mm;  // the node's extent across the path
  bool beyond_ends;      // the node lies past the path's ends
  double from_end_mm;    // along the path, from the nearer of its ends to the node's foot
};

struct Nearest {
  double distance = std::numeric_limits<double>::infinity();
  Vec3 point = Vec3::Zero();
  Vec3 direction = Vec3::UnitX();
  std::size_t segment = 0;
  double beyond = 0.0;     // how far past the polyline's ends the foot lies
  double along_mm = 0.0;   // arc length from the path's start to the foot
  double length_mm = 0.0;  // of the whole path
};

Nearest nearest_on(const std::vector<Vec3>& path, const Vec3& q) {
  Nearest out;
  double walked = 0.0;
  for (std::size_t k = 0; k + 1 < path.size(); ++k) {
    const Vec3 ab = path[k + 1] - path[k];
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0.0 ? std::clamp((q - path[k]).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const Vec3 foot = path[k] + t * ab;
    const double d = (q - foot).norm();
    const double start = walked;
    walked += std::sqrt(len2);
    out.length_mm = walked;
    if (d >= out.distance) continue;
    out.along_mm = start + t * std::sqrt(len2);
    out.distance = d;
    out.point = foot;
    out.direction = ab.normalized();
    out.segment = k;
    out.beyond = 0.0;
    if (k == 0 && t == 0.0) out.beyond = std::max(0.0, -(q - path[0]).dot(out.direction));
    if (k + 2 == path.size() && t == 1.0) {
      out.beyond = std::max(out.beyond, (q - path[k + 1]).dot(out.direction));
    }
  }
  return out;
}

Vec3 middle(const std::vector<Vec3>& path) {
  double total = 0.0;
  for (std::size_t k = 1; k < path.size(); ++k) total += (path[k] - path[k - 1]).norm();
  double walked = 0.0;
  for (std::size_t k = 1; k < path.size(); ++k) {
    const double len = (path[k] - path[k - 1]).norm();
    if (walked + len >= 0.5 * total && len > 0.0) {
      return path[k - 1] + (0.5 * total - walked) / len * (path[k] - path[k - 1]);
    }
    walked += len;
  }
  return path.front();
}

// The strip each pass serves, as extents on either side of its path (−f and +f, with
// f = direction × up): halfway to the nearest parallel pass on a side, and whatever is left
// of its spacing on a side without one (an outer line also serves the strip to the edge).
std::vector<std::pair<double, double>> strips(const HeatingJob& job, const Vec3& up) {
  std::vector<std::pair<double, double>> out;
  for (const HeatingPass& pass : job.passes) {
    const double s = pass.spacing_mm;
    if (pass.path_plate_mm.size() < 2) {
      out.emplace_back(0.5 * s, 0.5 * s);
      continue;
    }
    const Vec3 m = middle(pass.path_plate_mm);
    const Nearest self = nearest_on(pass.path_plate_mm, m);
    const Vec3 f = self.direction.cross(up).normalized();
    double left = std::numeric_limits<double>::infinity();
    double right = std::numeric_limits<double>::infinity();
    for (const HeatingPass& other : job.passes) {
      if (&other == &pass || other.path_plate_mm.size() < 2) continue;
      const Nearest n = nearest_on(other.path_plate_mm, m);
      if (n.beyond > 0.0 || std::abs(n.direction.dot(self.direction)) < kParallelCos) continue;
      const double o = (n.point - m).dot(f);
      (o < 0.0 ? left : right) = std::min(o < 0.0 ? left : right, std::abs(o));
    }
    const bool has_left = left < 2.0 * s;
    const bool has_right = right < 2.0 * s;
    if (has_left && has_right) {
      out.emplace_back(0.5 * left, 0.5 * right);
    } else if (has_left) {
      out.emplace_back(0.5 * left, std::max(0.0, s - 0.5 * left));
    } else if (has_right) {
      out.emplace_back(std::max(0.0, s - 0.5 * right), 0.5 * right);
    } else {
      out.emplace_back(0.5 * s, 0.5 * s);
    }
  }
  return out;
}

// The passes whose strip covers the node, each with the share of the node's width across the
// pass inside the strip: the weights of the nodes across a strip then add up to its width
// whatever the node spacing, so strip means are not biased by how many node columns happen
// to fall inside. The strips of one family tile the plate, so a node on the border of two
// strips is shared between them.
std::vector<Band> bands_at(const HeatingJob& job,
                           const std::vector<std::pair<double, double>>& strip,
                           const NodeStrain& node, const Vec3& up) {
  std::vector<Band> out;
  for (std::size_t p = 0; p < job.passes.size(); ++p) {
    const HeatingPass& pass = job.passes[p];
    if (pass.path_plate_mm.size() < 2 || !(pass.spacing_mm > 0.0)) continue;
    const Nearest n = nearest_on(pass.path_plate_mm, node.position_mm);
    if (n.beyond > 0.5 * pass.spacing_mm) continue;
    const Vec3 f = n.direction.cross(up).normalized();
    const double offset = (node.position_mm - n.point).dot(f);
    const double width = std::abs(node.du_mm.dot(f)) + std::abs(node.dv_mm.dot(f));
    const auto [left, right] = strip[p];
    const double inside =
        std::min(offset + 0.5 * width, right) - std::max(offset - 0.5 * width, -left);
    if (inside <= 0.0 || width <= 0.0) continue;
    out.push_back({p, n.segment, n.direction, std::min(1.0, inside / width), offset, width,
                   n.beyond > 0.0, std::min(n.along_mm, n.length_mm - n.along_mm)});
  }
  return out;
}

// One pass's band at one node: the free plate's curvature θ/s and strain −δ/s across it, at
// the speed of the segment that heated the node, and the pass's inherent deformation where
// the heat went (a band of width b = max(w_c, 2d) on the path).
struct NodeBand {
  std::size_t pass;
  Vec3 across;  // unit, in the node's tangent plane, across the pass
  Vec3 along;
  double weight;
  double free_curvature_per_mm;
  double strain;
  double heated_share;               // of the node's width across the pass inside the heated band
  double inherent_curvature_per_mm;  // θ/b
  double inherent_strain_across;     // −δ/b
  double inherent_strain_along;      // −F/(E b h)
};

// The edge effect (research note §2.3): near a path's start and end a pass gives less.
double end_ramp(const Band& band, const CalibrationOptions& options) {
  if (!(options.end_ramp_mm > 0.0)) return 1.0;
  return options.end_start_factor +
         (1.0 - options.end_start_factor) *
             std::clamp(band.from_end_mm / options.end_ramp_mm, 0.0, 1.0);
}

NodeBand node_band(const HeatingJob& job, const Band& band, const NodeStrain& node,
                   const ProcessConstants& c, double speed_mm_s,
                   const CalibrationOptions& options) {
  const HeatingPass& pass = job.passes[band.pass];
  const double h = job.thickness_mm;
  const double sign = pass.side == PlateSide::Top ? 1.0 : -1.0;
  const double angle = sign * pass_angle_rad(c, h, pass.power_kw, speed_mm_s);
  const double shrink = pass_shrink_mm(c, h, pass.power_kw, speed_mm_s);
  const double heated_mm = std::max(c.coil_length_mm, 2.0 * heated_depth_mm(c, speed_mm_s));
  const double inside = std::min(band.offset_mm + 0.5 * band.node_width_mm, 0.5 * heated_mm) -
                        std::max(band.offset_mm - 0.5 * band.node_width_mm, -0.5 * heated_mm);
  NodeBand out;
  out.pass = band.pass;
  out.across = band.direction.cross(node.normal).normalized();
  out.along = node.normal.cross(out.across);
  out.weight = band.weight;
  out.free_curvature_per_mm = angle / pass.spacing_mm;
  out.strain = -shrink / pass.spacing_mm;
  out.heated_share = band.beyond_ends ? 0.0
                                      : std::clamp(inside / band.node_width_mm, 0.0, 1.0) *
                                            end_ramp(band, options);
  out.inherent_curvature_per_mm = angle / heated_mm;
  out.inherent_strain_across = -shrink / heated_mm;
  out.inherent_strain_along = -longitudinal_shrink_force_n(c, pass.power_kw, speed_mm_s) /
                              (c.youngs_modulus_mpa * heated_mm * h);
  return out;
}

std::vector<std::vector<NodeBand>> node_bands(const HeatingJob& job,
                                              const std::vector<std::pair<double, double>>& strip,
                                              const StrainField& before, const StrainField& after,
                                              const ProcessConstants& constants,
                                              const CalibrationOptions& options) {
  std::vector<std::vector<NodeBand>> out(before.nodes.size());
  for (std::size_t k = 0; k < before.nodes.size(); ++k) {
    const NodeStrain& b = before.nodes[k];
    if (!b.valid || !after.nodes[k].valid) continue;
    for (const Band& band : bands_at(job, strip, b, before.up_plate)) {
      const HeatingPass& pass = job.passes[band.pass];
      const double v = band.segment < pass.speed_mm_s.size() ? pass.speed_mm_s[band.segment] : 0.0;
      if (v > 0.0) out[k].push_back(node_band(job, band, b, constants, v, options));
    }
  }
  return out;
}

// The job's inherent curvature and strain per node, where the heat goes: what the model of
// the plate is loaded with. A band laid over one already heated in the same job bends the
// plate less (research note §2.3: a line near or across an earlier one gives less; 0.7 of it
// here), so passes are taken in the order they run and each node remembers how much of it
// earlier passes heated.
InherentLoad inherent_load(const HeatingJob& job, const StrainField& field,
                           const std::vector<std::vector<NodeBand>>& bands,
                           double overlap_angle_factor) {
  InherentLoad load;
  load.curvature_per_mm.assign(field.nodes.size(), Eigen::Matrix3d::Zero());
  load.strain.assign(field.nodes.size(), Eigen::Matrix3d::Zero());
  std::vector<std::size_t> order(job.passes.size());
  for (std::size_t p = 0; p < order.size(); ++p) order[p] = p;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return job.passes[a].index < job.passes[b].index;
  });
  std::vector<double> heated_before(field.nodes.size(), 0.0);
  std::vector<double> heated_now(field.nodes.size(), 0.0);
  for (const std::size_t pass : order) {
    for (std::size_t k = 0; k < bands.size(); ++k) {
      for (const NodeBand& band : bands[k]) {
        if (band.pass != pass || !(band.heated_share > 0.0)) continue;
        const Eigen::Matrix3d across = band.across * band.across.transpose();
        const Eigen::Matrix3d along = band.along * band.along.transpose();
        const double overlap = 1.0 - (1.0 - overlap_angle_factor) * std::min(1.0, heated_before[k]);
        load.curvature_per_mm[k] +=
            band.heated_share * overlap * band.inherent_curvature_per_mm * across;
        load.strain[k] += band.heated_share * (band.inherent_strain_across * across +
                                               band.inherent_strain_along * along);
        heated_now[k] = std::max(heated_now[k], band.heated_share);
      }
    }
    heated_before = heated_now;
  }
  return load;
}

struct ExpectedChange {
  std::vector<Eigen::Matrix3d> change;  // per node, plate frame
  std::string note;
  bool converged = true;
};

// The model's after-shape under `load`, analysed like a scan of the face the job was planned
// from: the curvature it expects the scans to show, filter and all.
Result<ExpectedChange> expected_change_under(const InherentLoad& load, double thickness_mm,
                                             const StrainField& before,
                                             const MappingGrid& before_grid,
                                             const CalibrationOptions& options) {
  auto response = predict_response(before, thickness_mm, load, options.response);
  if (!response) return tl::unexpected(response.error());
  MappingGrid predicted = before_grid;
  for (std::size_t k = 0; k < predicted.nodes.size(); ++k) {
    if (before.nodes[k].valid) predicted.nodes[k].measured_point = response->position_mm[k];
  }
  auto field = analyse_strain(predicted, before.up_plate, options.before);
  if (!field) return tl::unexpected(field.error());
  ExpectedChange out;
  out.change.assign(before.nodes.size(), Eigen::Matrix3d::Zero());
  for (std::size_t k = 0; k < before.nodes.size(); ++k) {
    const NodeStrain& b = before.nodes[k];
    const NodeStrain& p = field->nodes[k];
    if (b.valid && p.valid) {
      out.change[k] = b.to_plate(b.curvature_change_per_mm) - p.to_plate(p.curvature_change_per_mm);
    }
  }
  if (!response->converged) {
    out.note = "plate response did not converge; ";
    out.converged = false;
  }
  return out;
}

Result<ExpectedChange> expected_curvature_change(const HeatingJob& job, const StrainField& before,
                                                 const MappingGrid& before_grid,
                                                 const std::vector<std::vector<NodeBand>>& bands,
                                                 const CalibrationOptions& options) {
  return expected_change_under(inherent_load(job, before, bands, options.overlap_angle_factor),
                               job.thickness_mm, before, before_grid, options);
}

// The membrane part of the job's load alone: what the shrinkage (across and along the lines)
// does to the shape.
InherentLoad membrane_part(InherentLoad load) {
  for (Eigen::Matrix3d& c : load.curvature_per_mm) c.setZero();
  return load;
}

double frobenius(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return (a.array() * b.array()).sum();
}

// The shape's answer to the membrane load told apart from its answer to the bending load:
// the observed curvature change over the heated bands fitted as r_θ (bending part) + r_T
// (membrane part), both parts the plate model's, by least squares over the tensors.
struct ShapeSplit {
  double bending_ratio = 1.0;
  double membrane_ratio = 1.0;
  double membrane_sigma = 0.0;  // the 1σ of membrane_ratio from the fit's residual
  double correlation = 0.0;     // of the two parts over the bands
  double membrane_share = 0.0;  // RMS of the membrane part over the whole prediction's
  bool supported = false;
  std::string why;  // when not supported
};

ShapeSplit split_by_shape(const std::vector<std::vector<NodeBand>>& bands,
                          const std::vector<char>& valid,
                          const std::vector<Eigen::Matrix3d>& observed,
                          const std::vector<Eigen::Matrix3d>& total,
                          const std::vector<Eigen::Matrix3d>& membrane,
                          const CalibrationOptions& options) {
  Eigen::Matrix2d normal = Eigen::Matrix2d::Zero();
  Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
  double oo = 0.0, total2 = 0.0;
  int nodes = 0;
  for (std::size_t k = 0; k < bands.size(); ++k) {
    // Over every analysed node: the membrane load's answer spreads over the plate, not only
    // its bands.
    if (!valid[k]) continue;
    const double w = 1.0;
    const Eigen::Matrix3d bend = total[k] - membrane[k];
    const Eigen::Matrix3d& mem = membrane[k];
    normal(0, 0) += w * frobenius(bend, bend);
    normal(0, 1) += w * frobenius(bend, mem);
    normal(1, 1) += w * frobenius(mem, mem);
    rhs(0) += w * frobenius(bend, observed[k]);
    rhs(1) += w * frobenius(mem, observed[k]);
    oo += w * frobenius(observed[k], observed[k]);
    total2 += w * frobenius(total[k], total[k]);
    ++nodes;
  }
  normal(1, 0) = normal(0, 1);
  ShapeSplit out;
  if (nodes < 9 || !(normal(0, 0) > 0.0) || !(normal(1, 1) > 0.0)) {
    out.why = "no membrane signal over the bands";
    return out;
  }
  out.correlation = normal(0, 1) / std::sqrt(normal(0, 0) * normal(1, 1));
  out.membrane_share = std::sqrt(normal(1, 1) / total2);
  if (std::abs(out.correlation) > options.max_shape_correlation) {
    out.why = "shrinkage's effect on the shape not told from bending's (correlation " +
              number(out.correlation) + ")";
    return out;
  }
  const Eigen::Vector2d r = normal.ldlt().solve(rhs);
  // The residual after the fit, per node: the scale of what the two parts do not explain.
  const double residual = std::max(0.0, oo - r.dot(rhs));
  const Eigen::Matrix2d inverse = normal.inverse();
  out.bending_ratio = r(0);
  out.membrane_ratio = r(1);
  out.membrane_sigma =
      std::sqrt(residual / std::max(1, nodes - 2) * inverse(1, 1) * options.shape_correlated_nodes);
  if (!(out.membrane_sigma <= options.max_membrane_sigma)) {
    out.why = "shrinkage's effect uncertain (ratio " + number(out.membrane_ratio) + " +- " +
              number(out.membrane_sigma) + ")";
    return out;
  }
  if (!(out.membrane_ratio > 0.0)) {
    out.why =
        "shrinkage's effect opposite to the prediction (ratio " + number(out.membrane_ratio) + ")";
    return out;
  }
  out.supported = true;
  return out;
}

// C <- C (1 - λ + λ r), r clamped, and the step itself bounded.
double stepped(double constant, double ratio, const CalibrationOptions& options) {
  if (!std::isfinite(ratio)) return constant;
  const double r = std::clamp(ratio, 1.0 / options.max_ratio, options.max_ratio);
  const double factor = 1.0 - options.learning_rate + options.learning_rate * r;
  return constant * std::clamp(factor, 1.0 / (1.0 + options.max_step), 1.0 + options.max_step);
}

// The least-squares share of the free plate's θ/s that a predicted curvature change shows
// across the passes over their bands, Σ w pred·free / Σ w free²; 1 without bands.
double share_of_free(const std::vector<std::vector<NodeBand>>& bands,
                     const std::vector<Eigen::Matrix3d>& change) {
  double cross = 0.0, squares = 0.0;
  for (std::size_t k = 0; k < bands.size(); ++k) {
    for (const NodeBand& band : bands[k]) {
      cross += band.weight * band.across.dot(change[k] * band.across) * band.free_curvature_per_mm;
      squares += band.weight * band.free_curvature_per_mm * band.free_curvature_per_mm;
    }
  }
  return squares > 0.0 ? cross / squares : 1.0;
}

// The weighted median of the passes' observed/predicted ratios against the free plate's θ/s,
// constant across a band: each pass's ratio is Σ w obs·pred / Σ w pred², weighted by
// Σ w pred². The least-squares ratio when the passes agree, and unmoved by a few passes the
// scan sees badly (next to the plate edge, smoothing across a fold overstates it).
double median_ratio(const std::vector<Sums>& passes, const std::vector<char>& used) {
  std::vector<std::pair<double, double>> ratios;  // (ratio, weight)
  double total = 0.0;
  for (std::size_t p = 0; p < passes.size(); ++p) {
    const Sums& s = passes[p];
    if (!used[p] || !(s.pred2 > 0.0) || !(s.weight > 0.0)) continue;
    ratios.emplace_back(s.cross / s.pred2, s.pred2);
    total += s.pred2;
  }
  if (ratios.empty()) return 1.0;
  std::sort(ratios.begin(), ratios.end());
  double below = 0.0;
  for (const auto& [ratio, weight] : ratios) {
    below += weight;
    if (below >= 0.5 * total) return ratio;
  }
  return ratios.back().first;
}

// The fold the scans show over all the used passes' bands against the fold the plate model
// predicts there, Σ w obs / Σ w pred. Pooled, not per pass: two scans mapped with slightly
// different poses (the weak direction of a nearly screw-symmetric twisted plate) move fold
// from one band to its neighbour, which scatters the passes' ratios (0.42-2.7 over one job
// on the twisted plate) but leaves the total alone (1.06 there).
double pooled_fold_ratio(const std::vector<Sums>& passes, const std::vector<char>& used) {
  double observed = 0.0, predicted = 0.0;
  for (std::size_t p = 0; p < passes.size(); ++p) {
    if (!used[p]) continue;
    observed += passes[p].observed;
    predicted += passes[p].predicted;
  }
  return predicted != 0.0 ? observed / predicted : 1.0;
}

// The mid-surface area change the job's inherent strain predicts over the plate: the trace of
// the load per node times the node's area (a free plate's elastic strains average out, so the
// area follows the inherent strain).
double predicted_area_change_mm2(const InherentLoad& load, const StrainField& field) {
  double change = 0.0;
  for (std::size_t k = 0; k < field.nodes.size(); ++k) {
    const NodeStrain& node = field.nodes[k];
    if (!node.valid) continue;
    change += load.strain[k].trace() * node.du_mm.cross(node.dv_mm).norm();
  }
  return change;
}

// C_T and k_L from the change of the plate's mid-surface area: only they scale it.
void shrink_from_outline(const OutlineChange& outline, double predicted_mm2,
                         const CalibrationOptions& options, CalibrationResult& result) {
  const double observed = outline.after.area_mm2 - outline.before.area_mm2;
  // The raster's error, and the offset to the mid-surface's, which errs alike in both scans
  // (a share of RD's curvature), so by a share of its change between them.
  const double offset_change = (outline.after.area_mm2 - outline.after.face_area_mm2) -
                               (outline.before.area_mm2 - outline.before.face_area_mm2);
  const double sigma =
      std::sqrt(std::pow(outline.before.sigma_mm2, 2) + std::pow(outline.after.sigma_mm2, 2) +
                std::pow(options.outline_offset_error * offset_change, 2));
  result.observed_area_change_mm2 = observed;
  result.predicted_area_change_mm2 = predicted_mm2;
  if (!outline.same_face) {
    result.note += "outline seen on the other face after the turn-over: C_T unchanged; ";
    return;
  }
  if (!(std::abs(predicted_mm2) >= options.min_outline_sigmas * sigma) || !(sigma > 0.0)) {
    result.note += "outline change " + number(predicted_mm2) + " mm2 predicted within " +
                   number(options.min_outline_sigmas) + " sigma (" + number(sigma) +
                   " mm2) of the scans: C_T unchanged; ";
    return;
  }
  const double r = observed / predicted_mm2;
  result.shrink_ratio = r;
  result.note += "outline shrank " + number(r) + " of predicted (" + number(observed) + " / " +
                 number(predicted_mm2) + " mm2); ";
  if (!(r > 0.0)) {
    result.note += "outline did not shrink (ratio " + number(r) + "): C_T unchanged; ";
  } else if (r < 1.0 / options.max_ratio || r > options.max_ratio) {
    result.note += "outline ratio " + number(r) + " beyond [" + number(1.0 / options.max_ratio) +
                   ", " + number(options.max_ratio) + "]: C_T unchanged; ";
  } else {
    // A step in proportion to how far the scans resolve the change: λ s²/(1 + s²), s the
    // predicted change in σ.
    const double snr2 = std::pow(predicted_mm2 / sigma, 2);
    CalibrationOptions weighted = options;
    weighted.learning_rate = options.learning_rate * snr2 / (1.0 + snr2);
    const double before_c = result.constants.shrink_coefficient;
    result.constants.shrink_coefficient = stepped(before_c, r, weighted);
    result.constants.longitudinal_shrink_kn_per_j_mm *=
        result.constants.shrink_coefficient / before_c;
    result.shrink_updated = true;
  }
}

Result<CalibrationResult> calibrate_fields(const HeatingJob& job, const StrainField& before,
                                           const StrainField& after,
                                           const ProcessConstants& constants,
                                           const CalibrationOptions& options,
                                           const MappingGrid* before_grid) {
  if (auto ok = check_constants(constants); !ok) return tl::unexpected(ok.error());
  if (before.rows != after.rows || before.cols != after.cols ||
      before.nodes.size() != after.nodes.size()) {
    return make_error(ErrorCode::InvalidInput,
                      "calibration: the scans' node grids differ (" + std::to_string(before.rows) +
                          " x " + std::to_string(before.cols) + " and " +
                          std::to_string(after.rows) + " x " + std::to_string(after.cols) + ")");
  }
  if (before.up_plate.dot(after.up_plate) < 0.99) {
    return make_error(ErrorCode::InvalidInput,
                      "calibration: the two scans were analysed with different up faces");
  }
  if (!(job.thickness_mm > 0.0)) {
    return make_error(ErrorCode::InvalidInput, "calibration: the job has no thickness");
  }
  if (!(options.learning_rate >= 0.0 && options.learning_rate <= 1.0) ||
      !(options.max_ratio >= 1.0)) {
    return make_error(ErrorCode::InvalidConfig,
                      "calibration: expected learning_rate in [0, 1] and max_ratio >= 1");
  }
  CalibrationResult result;
  result.constants = constants;
  result.passes.resize(job.passes.size());
  for (std::size_t p = 0; p < job.passes.size(); ++p) {
    result.passes[p].index = job.passes[p].index;
  }
  const auto strip = strips(job, before.up_plate);
  const std::vector<std::vector<NodeBand>> bands =
      node_bands(job, strip, before, after, constants, options);
  // The plate's own answer to the job's inherent deformation, read off the predicted shape
  // with the same analysis as the scans; else the free plate's θ/s.
  std::vector<Eigen::Matrix3d> expected_change;
  std::vector<Eigen::Matrix3d> membrane_change;  // the membrane load's part of it
  bool prediction_converged = true;
  if (options.structural_prediction && before_grid != nullptr) {
    const InherentLoad load = inherent_load(job, before, bands, options.overlap_angle_factor);
    auto expected = expected_change_under(load, job.thickness_mm, before, *before_grid, options);
    if (expected) {
      expected_change = std::move(expected->change);
      result.note += expected->note;
      prediction_converged = expected->converged;
      if (options.shrink_from_shape) {
        auto membrane = expected_change_under(membrane_part(load), job.thickness_mm, before,
                                              *before_grid, options);
        if (membrane) membrane_change = std::move(membrane->change);
      }
    } else {
      result.note += expected.error().message + ": free-plate prediction; ";
    }
  }
  std::vector<Eigen::Matrix3d> observed_change(before.nodes.size(), Eigen::Matrix3d::Zero());
  std::vector<Sums> membrane_fold(job.passes.size());
  // Per pass, then over the passes that are used.
  std::vector<Sums> curvature(job.passes.size());
  std::vector<Sums> strain(job.passes.size());
  std::vector<int> band_nodes(job.passes.size(), 0);
  for (std::size_t k = 0; k < before.nodes.size(); ++k) {
    const NodeStrain& b = before.nodes[k];
    const NodeStrain& a = after.nodes[k];
    if (!b.valid || !a.valid) continue;
    const Eigen::Matrix3d curvature_made =
        b.to_plate(b.curvature_change_per_mm) - a.to_plate(a.curvature_change_per_mm);
    observed_change[k] = curvature_made;
    if (bands[k].empty()) continue;
    const Eigen::Matrix3d strain_made =
        b.to_plate(b.membrane_strain) - a.to_plate(a.membrane_strain);
    for (const NodeBand& band : bands[k]) {
      const double pred_k = expected_change.empty()
                                ? band.free_curvature_per_mm
                                : band.across.dot(expected_change[k] * band.across);
      const double pred_e = band.strain;
      const double obs_k = band.across.dot(curvature_made * band.across);
      const double obs_e = band.across.dot(strain_made * band.across);
      const double w = band.weight;
      Sums& ck = curvature[band.pass];
      Sums& ce = strain[band.pass];
      ck.cross += w * obs_k * pred_k;
      ck.pred2 += w * pred_k * pred_k;
      ck.observed += w * obs_k;
      ck.predicted += w * pred_k;
      ck.weight += w;
      ce.cross += w * obs_e * pred_e;
      ce.pred2 += w * pred_e * pred_e;
      ce.observed += w * obs_e;
      ce.predicted += w * pred_e;
      ce.weight += w;
      if (!membrane_change.empty()) {
        membrane_fold[band.pass].predicted += w * band.across.dot(membrane_change[k] * band.across);
      }
      ++band_nodes[band.pass];
    }
  }
  if (!expected_change.empty()) result.structural_share = share_of_free(bands, expected_change);

  Sums total_k;
  Sums total_e;
  std::vector<char> used(job.passes.size(), 0);
  for (std::size_t p = 0; p < job.passes.size(); ++p) {
    PassResponse& r = result.passes[p];
    r.band_nodes = band_nodes[p];
    const double w = curvature[p].weight;
    if (w > 0.0) {
      r.predicted_curvature_per_m = 1000.0 * curvature[p].predicted / w;
      r.observed_curvature_per_m = 1000.0 * curvature[p].observed / w;
      r.predicted_strain = strain[p].predicted / w;
      r.observed_strain = strain[p].observed / w;
    }
    r.used = r.band_nodes >= options.min_band_nodes;
    used[p] = r.used;
    if (!r.used) continue;
    total_k.cross += curvature[p].cross;
    total_k.pred2 += curvature[p].pred2;
    total_k.weight += curvature[p].weight;
    total_e.cross += strain[p].cross;
    total_e.pred2 += strain[p].pred2;
    total_e.weight += strain[p].weight;
  }
  if (!(total_k.weight > 0.0)) {
    result.note = "no pass had enough band nodes; constants unchanged";
    return result;
  }
  const double rms_k = 1000.0 * std::sqrt(total_k.pred2 / total_k.weight);
  // The membrane load's share of the shape change, when the scan tells it from the bending's.
  std::optional<ShapeSplit> split;
  if (!membrane_change.empty() && rms_k >= options.min_curvature_signal_per_m) {
    std::vector<char> valid(before.nodes.size(), 0);
    for (std::size_t k = 0; k < valid.size(); ++k) {
      valid[k] = before.nodes[k].valid && after.nodes[k].valid;
    }
    split =
        split_by_shape(bands, valid, observed_change, expected_change, membrane_change, options);
  }
  if (rms_k >= options.min_curvature_signal_per_m) {
    result.angle_ratio = expected_change.empty() ? median_ratio(curvature, used)
                                                 : pooled_fold_ratio(curvature, used);
    if (split && split->supported) {
      // The fold the bending part made: the observed fold less the membrane part's at the
      // ratio the shape showed, over the bending part's predicted fold.
      double observed = 0.0, predicted = 0.0, membrane = 0.0;
      for (std::size_t p = 0; p < job.passes.size(); ++p) {
        if (!used[p]) continue;
        observed += curvature[p].observed;
        predicted += curvature[p].predicted;
        membrane += membrane_fold[p].predicted;
      }
      const double bending = predicted - membrane;
      if (std::abs(bending) > 0.25 * std::abs(predicted)) {
        result.angle_ratio = (observed - split->membrane_ratio * membrane) / bending;
      }
    }
    const double r = result.angle_ratio;
    if (!prediction_converged) {
      // A prediction the plate model did not settle on says nothing about the constants (on
      // a long strip it read 0.18 of the bending and drove C_theta from 0.30 to 0.16 against
      // a plant at 0.225).
      result.note += "C_theta unchanged; ";
    } else if (r > 0.0 && (r < 1.0 / options.max_ratio || r > options.max_ratio)) {
      // Outside what a process constant off by the plant's worst can give: the scans and the
      // model disagree about something else (a fold smoothed across an edge, a pose).
      result.note += "ratio " + number(r) + " beyond [" + number(1.0 / options.max_ratio) + ", " +
                     number(options.max_ratio) + "]: C_theta unchanged; ";
    } else if (r > 0.0) {
      result.constants.angle_coefficient =
          stepped(result.constants.angle_coefficient, result.angle_ratio, options);
      result.angle_updated = true;
    } else {
      // No plant bends the wrong way, and no change at all says nothing about the constants:
      // the heater did not fire, or the scans do not describe the plate the same way round.
      result.note += "no curvature change, or one opposite to the prediction (ratio " +
                     number(result.angle_ratio) + "): C_theta unchanged; ";
    }
  } else {
    result.note += "curvature signal " + number(rms_k) + " 1/m below the floor; ";
  }
  const double rms_e = std::sqrt(total_e.pred2 / total_e.weight);
  if (options.shrink_from_outline && options.outline) {
    const InherentLoad load = inherent_load(job, before, bands, options.overlap_angle_factor);
    shrink_from_outline(*options.outline, predicted_area_change_mm2(load, before), options, result);
  } else if (split && split->supported) {
    // C_T and k_L together: the shape answers the whole membrane load.
    result.shrink_ratio = split->membrane_ratio;
    const double before_c = result.constants.shrink_coefficient;
    result.constants.shrink_coefficient = stepped(before_c, split->membrane_ratio, options);
    result.constants.longitudinal_shrink_kn_per_j_mm *=
        result.constants.shrink_coefficient / before_c;
    result.shrink_updated = true;
  } else if (split) {
    result.note += split->why + ": C_T unchanged; ";
  } else if (!options.update_shrink) {
    result.note += "shrink update off; ";
  } else if (rms_e >= options.min_strain_signal) {
    result.shrink_ratio = median_ratio(strain, used);
    const double r = result.shrink_ratio;
    if (r > 0.0 && (r < 1.0 / options.max_ratio || r > options.max_ratio)) {
      result.note += "shrink ratio " + number(r) + " beyond [" + number(1.0 / options.max_ratio) +
                     ", " + number(options.max_ratio) + "]: C_T unchanged; ";
    } else if (r > 0.0) {
      result.constants.shrink_coefficient =
          stepped(result.constants.shrink_coefficient, result.shrink_ratio, options);
      result.shrink_updated = true;
    } else {
      result.note += "no strain change, or one opposite to the prediction (ratio " +
                     number(result.shrink_ratio) + "): C_T unchanged; ";
    }
  } else {
    result.note += "strain signal " + number(rms_e) + " below the floor; ";
  }
  if (result.angle_updated || result.shrink_updated) ++result.constants.calibration_rounds;
  return result;
}

}  // namespace

InherentLoad job_inherent_load(const HeatingJob& job, const StrainField& field,
                               const ProcessConstants& constants,
                               const CalibrationOptions& options) {
  const auto strip = strips(job, field.up_plate);
  return inherent_load(job, field, node_bands(job, strip, field, field, constants, options),
                       options.overlap_angle_factor);
}

Result<double> predicted_bending_share(const HeatingJob& job, const StrainField& field,
                                       const geometry::MappingGrid& grid,
                                       const ProcessConstants& constants,
                                       const CalibrationOptions& options) {
  if (auto ok = check_constants(constants); !ok) return tl::unexpected(ok.error());
  if (!(job.thickness_mm > 0.0)) {
    return make_error(ErrorCode::InvalidInput, "bending share: the job has no thickness");
  }
  if (field.nodes.size() != grid.nodes.size()) {
    return make_error(ErrorCode::InvalidInput,
                      "bending share: the strain field has " + std::to_string(field.nodes.size()) +
                          " nodes, the grid " + std::to_string(grid.nodes.size()));
  }
  const auto strip = strips(job, field.up_plate);
  const auto bands = node_bands(job, strip, field, field, constants, options);
  auto expected = expected_curvature_change(job, field, grid, bands, options);
  if (!expected) return tl::unexpected(expected.error());
  return share_of_free(bands, expected->change);
}

namespace {

double median_of(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

struct ScanPoint {
  double x = 0.0, y = 0.0;
  double area_factor = 1.0;  // mid-surface area per unit of the cell's XY plane
  double face_factor = 1.0;  // the scanned face's
  bool reliable = true;      // RD's curvature there is a plate's, not the fit's edge
};

// The mean area factor of a run's points, over those RD describes reliably (all of them when
// none is).
double run_factor(const std::vector<ScanPoint>& profile, std::size_t first, std::size_t end,
                  double ScanPoint::*factor) {
  double sum = 0.0, all = 0.0;
  int n = 0;
  for (std::size_t j = first; j < end; ++j) {
    all += profile[j].*factor;
    if (!profile[j].reliable) continue;
    sum += profile[j].*factor;
    ++n;
  }
  return n > 0 ? sum / n : all / static_cast<double>(end - first);
}

// A plate seen from above slopes less than this cosine allows (72°), and its radius of
// curvature is more than 20 half thicknesses.
constexpr double kMinSlope = 0.3;
constexpr double kMaxOffsetCurvature = 0.05;

// Profiles: points of (nearly) the same cell Y, sorted along X.
std::vector<std::vector<ScanPoint>> profiles_of(std::vector<ScanPoint> points) {
  std::sort(points.begin(), points.end(), [](const ScanPoint& a, const ScanPoint& b) {
    return a.y < b.y || (a.y == b.y && a.x < b.x);
  });
  std::vector<std::vector<ScanPoint>> out;
  constexpr double kSameProfileMm = 0.5;
  for (const ScanPoint& p : points) {
    if (out.empty() || p.y - out.back().front().y > kSameProfileMm) out.emplace_back();
    out.back().push_back(p);
  }
  for (auto& profile : out) {
    std::sort(profile.begin(), profile.end(),
              [](const ScanPoint& a, const ScanPoint& b) { return a.x < b.x; });
  }
  return out;
}

}  // namespace

Result<PlateArea> plate_area(std::span<const geometry::Vec3> scan_cell_mm,
                             std::span<const geometry::Footpoint> on_rd,
                             const geometry::BSplineSurface& rd,
                             const Eigen::Isometry3d& rd_from_cell, double thickness_mm) {
  if (scan_cell_mm.size() != on_rd.size()) {
    return make_error(ErrorCode::InvalidInput,
                      "plate area: " + std::to_string(scan_cell_mm.size()) + " scan points but " +
                          std::to_string(on_rd.size()) + " footpoints");
  }
  if (!(thickness_mm > 0.0)) {
    return make_error(ErrorCode::InvalidInput, "plate area: the thickness must be positive");
  }
  const Vec3 up = rd_from_cell.linear().col(2);  // the cell's +Z in RD's frame
  std::vector<ScanPoint> points;
  points.reserve(scan_cell_mm.size());
  for (std::size_t i = 0; i < scan_cell_mm.size(); ++i) {
    const geometry::Footpoint& f = on_rd[i];
    const double slope = std::abs(f.normal.dot(up));
    const geometry::Curvatures c = rd.curvatures(f.u, f.v);
    // The mid-surface lies half a thickness below the scanned face, into the plate.
    const double d = (f.normal.dot(up) > 0.0 ? -0.5 : 0.5) * thickness_mm;
    // Past RD's domain (a footpoint clamped to its border) the fit's curvature can be
    // anything: such a point is counted at its run's reliable points' factor.
    const bool reliable = slope > kMinSlope && std::isfinite(c.k1_per_mm) &&
                          std::isfinite(c.k2_per_mm) &&
                          std::abs(d * c.k1_per_mm) <= kMaxOffsetCurvature &&
                          std::abs(d * c.k2_per_mm) <= kMaxOffsetCurvature;
    const double face = reliable ? 1.0 / slope : 1.0;
    const double to_mid = reliable ? (1.0 - d * c.k1_per_mm) * (1.0 - d * c.k2_per_mm) : 1.0;
    points.push_back({scan_cell_mm[i].x(), scan_cell_mm[i].y(), to_mid * face, face, reliable});
  }
  const auto profiles = profiles_of(std::move(points));
  std::vector<double> dx, dy;
  for (std::size_t r = 0; r < profiles.size(); ++r) {
    if (r > 0) dy.push_back(profiles[r].front().y - profiles[r - 1].front().y);
    for (std::size_t k = 1; k < profiles[r].size(); ++k) {
      dx.push_back(profiles[r][k].x - profiles[r][k - 1].x);
    }
  }
  const double step_x = median_of(dx);
  const double step_y = median_of(dy);
  int long_profiles = 0;
  for (const auto& profile : profiles) long_profiles += profile.size() >= 3 ? 1 : 0;
  if (long_profiles < 3 || !(step_x > 0.0) || !(step_y > 0.0)) {
    return make_error(ErrorCode::InvalidInput,
                      "plate area: the scan has fewer than three profiles of three points");
  }
  // A gap of up to a few cells inside a run is dropouts; a wider one is a gap in the plate.
  const double max_gap = 3.5 * step_x;
  const double cell = step_x * step_y;
  PlateArea out;
  // Where the outline cuts the raster each cell it crosses counts whole or not at all: 1/12
  // of a cell's variance per cut, unless the outline runs along a raster line, where the
  // cuts err alike — a block of m profiles ending at the same X errs as one (m²/12), and so
  // do the first and the last profile's runs, which lie along the outline.
  double variance_cells = 0.0;
  std::optional<double> last_left, last_right;
  int left_block = 0, right_block = 0;
  const auto close_block = [&](int& block) {
    variance_cells += static_cast<double>(block) * block / 12.0;
    block = 0;
  };
  for (std::size_t r = 0; r < profiles.size(); ++r) {
    const auto& profile = profiles[r];
    double cells_in_profile = 0.0;
    std::size_t first = 0;
    for (std::size_t k = 1; k <= profile.size(); ++k) {
      if (k < profile.size() && profile[k].x - profile[k - 1].x <= max_gap) continue;
      const double cells = std::round((profile[k - 1].x - profile[first].x) / step_x) + 1.0;
      out.area_mm2 += cells * cell * run_factor(profile, first, k, &ScanPoint::area_factor);
      out.face_area_mm2 += cells * cell * run_factor(profile, first, k, &ScanPoint::face_factor);
      // Inner ends of a profile with more than one run: cut where the plate has a gap.
      if (first > 0) variance_cells += 1.0 / 12.0;
      if (k < profile.size()) variance_cells += 1.0 / 12.0;
      cells_in_profile += cells;
      first = k;
    }
    const double left = profile.front().x, right = profile.back().x;
    if (!last_left || std::abs(left - *last_left) >= 0.5 * step_x) close_block(left_block);
    if (!last_right || std::abs(right - *last_right) >= 0.5 * step_x) close_block(right_block);
    ++left_block;
    ++right_block;
    last_left = left;
    last_right = right;
    if (r == 0 || r + 1 == profiles.size()) {
      variance_cells += cells_in_profile * cells_in_profile / 12.0;
    }
    ++out.profiles;
  }
  close_block(left_block);
  close_block(right_block);
  out.sigma_mm2 = cell * std::sqrt(variance_cells);
  return out;
}

Result<CalibrationResult> calibrate(const HeatingJob& job, const StrainField& before,
                                    const StrainField& after, const ProcessConstants& constants,
                                    const CalibrationOptions& options) {
  return calibrate_fields(job, before, after, constants, options, nullptr);
}

Result<CalibrationResult> calibrate(const HeatingJob& job, const geometry::MappingGrid& before,
                                    const geometry::MappingGrid& after,
                                    const ProcessConstants& constants,
                                    const CalibrationOptions& options) {
  const Vec3 up = up_in_plate(job.cell_from_plate);
  auto field_before = analyse_strain(before, up, options.before);
  if (!field_before) return tl::unexpected(field_before.error());
  auto field_after = analyse_strain(after, up, options.after);
  if (!field_after) return tl::unexpected(field_after.error());
  return calibrate_fields(job, *field_before, *field_after, constants, options, &before);
}

}  // namespace hullform::forming
