#include "hullform/forming/planner.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "candidates.hpp"
#include "grid_math.hpp"
#include "hullform/core/units.hpp"
#include "hullform/forming/calibration.hpp"
#include "streamlines.hpp"

namespace hullform::forming {
namespace {

using geometry::Vec3;

constexpr double kUmbilicBias = 0.05;       // tie-breaker toward t1 where the need is isotropic
constexpr double kUmbilicAnisotropy = 0.2;  // (k1 − k2) / (|k1| + |k2|) beyond which it is off
constexpr double kSameTrackShare = 0.3;     // share of a pass on another's track that drops it
constexpr double kSameTrackAngleDeg = 20.0;

struct Plan {
  const FieldSampler& sampler;
  const ProcessModel& model;
  LineParams params;
  double k_min = 0.0;
  double theta_ref = 0.0;
  double shrink_ref_mm = 0.0;
  int next_family = 0;
};

Result<void> check_options(const PlanOptions& o) {
  const auto bad = [](const std::string& what) {
    return make_error(ErrorCode::InvalidConfig, "plan options: " + what);
  };
  if (!(o.gain > 0.0 && o.gain <= 1.0)) return bad("gain must be in (0, 1]");
  if (!(o.max_compensated_gain >= o.gain && o.max_compensated_gain <= 2.0)) {
    return bad("max_compensated_gain must be in [gain, 2]");
  }
  if (!(o.defer_ratio >= 0.0 && std::isfinite(o.defer_ratio))) {
    return bad("defer_ratio must be a non-negative number");
  }
  if (!(o.min_turn_over_heating_s >= 0.0 && std::isfinite(o.min_turn_over_heating_s))) {
    return bad("min_turn_over_heating_s must be a non-negative number");
  }
  if (!(o.power_kw >= 0.0 && std::isfinite(o.power_kw))) {
    return bad("power_kw must be a non-negative number (0: the machine's maximum)");
  }
  if (!o.cell_from_plate.matrix().allFinite()) return bad("cell_from_plate is not finite");
  const LineOptions& l = o.lines;
  const double values[] = {l.min_spacing_mm,          l.max_spacing_mm,
                           l.reference_speed_mm_s,    l.edge_margin_mm,
                           l.min_length_mm,           l.min_bending_length_mm,
                           l.straight_tolerance_mm,   l.min_segment_mm,
                           l.max_straight_segment_mm, l.max_turn_deg,
                           l.speed_resolution_mm_s,   l.min_shrink_strain,
                           l.separation_factor,       l.step_mm};
  for (const double v : values) {
    if (!(v >= 0.0 && std::isfinite(v))) return bad("line options must be non-negative numbers");
  }
  if (!(l.max_spacing_mm > 0.0)) return bad("max_spacing_mm must be positive");
  if (l.max_speed_runs < 1) return bad("max_speed_runs must be at least 1");
  if (!(l.min_segment_mm > 0.0) || !(l.max_straight_segment_mm >= l.min_segment_mm)) {
    return bad("expected 0 < min_segment_mm <= max_straight_segment_mm");
  }
  return {};
}

double median_node_spacing(const StrainField& field) {
  std::vector<double> spacing;
  for (const NodeStrain& n : field.nodes) {
    if (n.valid) spacing.push_back(0.5 * (n.du_mm.norm() + n.dv_mm.norm()));
  }
  std::nth_element(spacing.begin(), spacing.begin() + static_cast<long>(spacing.size() / 2),
                   spacing.end());
  return spacing[spacing.size() / 2];
}

LineParams resolve_lines(const PlanOptions& o, const StrainField& field) {
  LineParams p;
  p.lines = o.lines;
  LineOptions& l = p.lines;
  if (l.min_spacing_mm <= 0.0) l.min_spacing_mm = std::max(2.5 * o.model.coil_length_mm, 100.0);
  l.min_spacing_mm = std::min(l.min_spacing_mm, l.max_spacing_mm);
  if (l.edge_margin_mm <= 0.0) l.edge_margin_mm = std::max(30.0, 1.5 * o.thickness_mm);
  if (l.step_mm <= 0.0) l.step_mm = std::clamp(0.4 * median_node_spacing(field), 4.0, 15.0);
  p.end_allowance_mm = l.edge_margin_mm + l.step_mm;
  return p;
}

// The need of one family at a point, from a per-node tensor field (plate frame).
FamilyNeed tensor_need(const FieldSampler& sampler, const std::vector<Eigen::Matrix3d>& field,
                       const GridPoint& uv, const LocalFrame& f, double sign, bool secondary) {
  const Eigen::Matrix3d m = sampler.interpolate(field, uv);
  Eigen::Matrix2d s;
  s << f.t1.dot(m * f.t1), f.t1.dot(m * f.t2), f.t2.dot(m * f.t1), f.t2.dot(m * f.t2);
  s = sign * 0.5 * (s + s.transpose());
  // Where the need is nearly isotropic its directions are arbitrary; a small bias toward t1
  // keeps them steady. It fades out with anisotropy, so clear directions are not moved.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig;
  eig.computeDirect(s, Eigen::EigenvaluesOnly);
  const double lo = eig.eigenvalues()(0);
  const double hi = eig.eigenvalues()(1);
  const double anisotropy = (hi - lo) / (std::abs(hi) + std::abs(lo) + 1e-300);
  const double fade = std::pow(std::max(0.0, 1.0 - anisotropy / kUmbilicAnisotropy), 2);
  Eigen::Matrix2d biased = s;
  const double bias = kUmbilicBias * fade * s.norm();
  biased(0, 0) += bias;
  biased(1, 1) -= bias;
  eig.computeDirect(biased);
  const Eigen::Vector2d dir = eig.eigenvectors().col(secondary ? 0 : 1);
  FamilyNeed out;
  out.need = dir.dot(s * dir);
  out.across = (dir(0) * f.t1 + dir(1) * f.t2).normalized();
  return out;
}

std::vector<Candidate> plan_family(Plan& plan, const FamilySpec& spec, PassKind kind, int face,
                                   int priority) {
  LineParams params = plan.params;
  if (kind == PassKind::Bending) params.lines.min_length_mm = params.lines.min_bending_length_mm;
  TraceOptions trace;
  trace.step_mm = params.lines.step_mm;
  trace.edge_margin_mm = params.lines.edge_margin_mm;
  trace.min_length_mm = params.lines.min_length_mm;
  const std::vector<Streamline> lines = trace_family(plan.sampler, spec, trace);
  std::vector<Candidate> out;
  const int family = plan.next_family++;
  for (const Streamline& line : lines) {
    for (Candidate& c :
         build_candidates(line, plan.sampler, plan.model, params, kind, face, family, priority)) {
      out.push_back(std::move(c));
    }
  }
  return out;
}

FamilySpec family_spec(const Plan& plan, PassKind kind) {
  FamilySpec spec;
  const bool bending = kind == PassKind::Bending;
  spec.threshold = bending ? plan.k_min : plan.params.lines.min_shrink_strain;
  spec.reference = bending ? plan.theta_ref : plan.shrink_ref_mm;
  spec.min_spacing_mm = plan.params.lines.min_spacing_mm;
  spec.max_spacing_mm = plan.params.lines.max_spacing_mm;
  return spec;
}

// Bending lines per face (+1 up, −1 other), primary and secondary families.
std::vector<Candidate> plan_bending(Plan& plan, const std::vector<Eigen::Matrix3d>& need) {
  std::vector<Candidate> out;
  const FieldSampler& sampler = plan.sampler;
  for (const int face : {1, -1}) {
    for (const bool secondary : {false, true}) {
      FamilySpec spec = family_spec(plan, PassKind::Bending);
      spec.sample = [&sampler, &need, face, secondary](const GridPoint& uv, const LocalFrame& f) {
        return tensor_need(sampler, need, uv, f, face, secondary);
      };
      for (Candidate& c : plan_family(plan, spec, PassKind::Bending, face, secondary ? 2 : 1)) {
        out.push_back(std::move(c));
      }
    }
  }
  return out;
}

std::vector<const Candidate*> pointers(const std::vector<Candidate>& a,
                                       const std::vector<Candidate>& b = {}) {
  std::vector<const Candidate*> out;
  for (const Candidate& c : a) out.push_back(&c);
  for (const Candidate& c : b) out.push_back(&c);
  return out;
}

Eigen::Matrix3d tangent_projection(const Eigen::Matrix3d& m, const Vec3& n) {
  const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - n * n.transpose();
  return p * m * p;
}

// The shrinkage still to be done per node (positive where the plate must shrink): the
// required strain less its affine part, shifted so that nothing needs stretching, negated.
std::vector<Eigen::Matrix3d> shrink_need(const StrainField& field,
                                         const std::vector<Eigen::Matrix3d>& required) {
  const std::size_t n = field.nodes.size();
  std::vector<Eigen::Matrix3d> residual(n, Eigen::Matrix3d::Zero());
  const Vec3 a = field.up_plate.unitOrthogonal();
  const Vec3 b = field.up_plate.cross(a);
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  std::vector<Eigen::Vector3d> basis(n, Eigen::Vector3d::Zero());
  Eigen::Matrix<double, 3, 9> rhs = Eigen::Matrix<double, 3, 9>::Zero();
  for (std::size_t k = 0; k < n; ++k) {
    const NodeStrain& node = field.nodes[k];
    if (!node.valid) continue;
    const Vec3& p = node.position_mm;
    basis[k] = Eigen::Vector3d(1.0, p.dot(a) / 1000.0, p.dot(b) / 1000.0);
    normal += basis[k] * basis[k].transpose();
    rhs += basis[k] * Eigen::Map<const Eigen::Matrix<double, 1, 9>>(required[k].data());
  }
  // Uniform and linearly varying strain is compatible: it changes the outline, not the shape.
  const Eigen::Matrix<double, 3, 9> affine = normal.ldlt().solve(rhs);
  double max_stretch = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const NodeStrain& node = field.nodes[k];
    if (!node.valid) continue;
    const Eigen::Matrix<double, 1, 9> fit = basis[k].transpose() * affine;
    residual[k] = required[k] - Eigen::Map<const Eigen::Matrix3d>(fit.data());
    residual[k] = tangent_projection(0.5 * (residual[k] + residual[k].transpose()), node.normal);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(residual[k], Eigen::EigenvaluesOnly);
    max_stretch = std::max(max_stretch, eig.eigenvalues()(2));
  }
  std::vector<Eigen::Matrix3d> out(n, Eigen::Matrix3d::Zero());
  for (std::size_t k = 0; k < n; ++k) {
    const NodeStrain& node = field.nodes[k];
    if (!node.valid) continue;
    const Eigen::Matrix3d in_plane =
        Eigen::Matrix3d::Identity() - node.normal * node.normal.transpose();
    out[k] = max_stretch * in_plane - residual[k];
  }
  return out;
}

// The curvature need once the shrink passes' own bending is taken off, never turned past
// zero: bending the shrink passes overdo is left for the next iteration rather than handed
// to the other face now.
Eigen::Matrix3d remaining_need(const Eigen::Matrix3d& need, const Eigen::Matrix3d& done) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(0.5 *
                                                     (need - done + (need - done).transpose()));
  Eigen::Matrix3d out = Eigen::Matrix3d::Zero();
  for (int k = 0; k < 3; ++k) {
    const Vec3 e = eig.eigenvectors().col(k);
    const double left = eig.eigenvalues()(k);
    const double asked = e.dot(need * e);
    if (left * asked <= 0.0) continue;
    const double keep = std::abs(left) < std::abs(asked) ? left : asked;
    out += keep * e * e.transpose();
  }
  return out;
}

// Shrink lines per face: a shrink pass bends as it shrinks, so a face takes the shrinkage only
// where it also needs bending across the pass (at least k_min), and the pass's speed never
// bends more than that need.
std::vector<Candidate> plan_shrink(Plan& plan, const std::vector<Eigen::Matrix3d>& need,
                                   const std::vector<Eigen::Matrix3d>& curvature_need) {
  std::vector<Candidate> out;
  const FieldSampler& sampler = plan.sampler;
  const double k_min = plan.k_min;
  for (const int face : {1, -1}) {
    for (const bool secondary : {false, true}) {
      FamilySpec spec = family_spec(plan, PassKind::Shrink);
      spec.sample = [&sampler, &need, &curvature_need, face, secondary, k_min](
                        const GridPoint& uv, const LocalFrame& f) {
        FamilyNeed n = tensor_need(sampler, need, uv, f, 1.0, secondary);
        const Eigen::Matrix3d k = sampler.interpolate(curvature_need, uv);
        n.bending_limit = face * n.across.dot(k * n.across);
        if (n.bending_limit < k_min) n.need = 0.0;
        return n;
      };
      for (Candidate& c : plan_family(plan, spec, PassKind::Shrink, face, 0)) {
        out.push_back(std::move(c));
      }
    }
  }
  return out;
}

bool same_track(const Candidate& a, const Candidate& b, double distance_mm) {
  const auto& pa = a.pass.path_plate_mm;
  const auto& pb = b.pass.path_plate_mm;
  const double cos_limit = std::cos(deg_to_rad(kSameTrackAngleDeg));
  int on = 0;
  int total = 0;
  for (std::size_t k = 0; k + 1 < pa.size(); ++k) {
    const Vec3 dir = (pa[k + 1] - pa[k]).normalized();
    const double len = (pa[k + 1] - pa[k]).norm();
    const int n = std::max(1, static_cast<int>(len / 10.0));
    for (int s = 0; s < n; ++s) {
      const Vec3 p = pa[k] + (pa[k + 1] - pa[k]) * ((s + 0.5) / n);
      Vec3 other_dir;
      const double d = point_polyline_distance(p, pb, &other_dir);
      ++total;
      if (d < distance_mm && std::abs(dir.dot(other_dir)) > cos_limit) ++on;
    }
  }
  return total > 0 && on > kSameTrackShare * total;
}

// Keeps passes in priority order (shrink, whose bending the bending lines already count on,
// then bending primary, bending secondary), dropping any that runs on the track of a kept
// pass of the same face.
std::vector<Candidate> drop_same_track(std::vector<Candidate> all, double distance_mm,
                                       int& dropped) {
  std::stable_sort(all.begin(), all.end(),
                   [](const Candidate& a, const Candidate& b) { return a.priority < b.priority; });
  std::vector<Candidate> kept;
  for (Candidate& c : all) {
    bool clash = false;
    for (const Candidate& k : kept) {
      if (k.face == c.face && k.family != c.family && same_track(c, k, distance_mm)) {
        clash = true;
        break;
      }
    }
    if (clash) {
      ++dropped;
    } else {
      kept.push_back(std::move(c));
    }
  }
  return kept;
}

Vec3 middle_of(const Candidate& c) {
  const auto& path = c.pass.path_plate_mm;
  double total = 0.0;
  for (std::size_t k = 1; k < path.size(); ++k) total += (path[k] - path[k - 1]).norm();
  double walked = 0.0;
  for (std::size_t k = 1; k < path.size(); ++k) {
    const double len = (path[k] - path[k - 1]).norm();
    if (walked + len >= 0.5 * total) {
      const double f = len > 0.0 ? (0.5 * total - walked) / len : 0.0;
      return path[k - 1] + f * (path[k] - path[k - 1]);
    }
    walked += len;
  }
  return path.front();
}

// Middle-out within each group (bending, then shrink), each pass at least
// separation_factor spacings from the one before when any remaining pass allows it.
std::vector<const Candidate*> execution_order(const std::vector<const Candidate*>& passes,
                                              const Vec3& centre, double factor,
                                              int& close_successions) {
  std::vector<const Candidate*> out;
  const Candidate* previous = nullptr;
  for (const PassKind kind : {PassKind::Bending, PassKind::Shrink}) {
    std::vector<const Candidate*> group;
    for (const Candidate* c : passes) {
      if (c->pass.kind == kind) group.push_back(c);
    }
    std::stable_sort(group.begin(), group.end(), [&](const Candidate* a, const Candidate* b) {
      return (middle_of(*a) - centre).squaredNorm() < (middle_of(*b) - centre).squaredNorm();
    });
    while (!group.empty()) {
      std::size_t pick = 0;
      if (previous != nullptr) {
        double farthest = -1.0;
        std::size_t farthest_at = 0;
        bool found = false;
        for (std::size_t k = 0; k < group.size(); ++k) {
          const double d =
              polyline_distance(previous->pass.path_plate_mm, group[k]->pass.path_plate_mm);
          const double wanted =
              factor * std::max(previous->pass.spacing_mm, group[k]->pass.spacing_mm);
          if (d >= wanted) {
            pick = k;
            found = true;
            break;
          }
          if (d > farthest) {
            farthest = d;
            farthest_at = k;
          }
        }
        if (!found) {
          pick = farthest_at;
          ++close_successions;
        }
      }
      previous = group[pick];
      out.push_back(previous);
      group.erase(group.begin() + static_cast<long>(pick));
    }
  }
  return out;
}

double rms(const std::vector<double>& values, const StrainField& field) {
  double sum = 0.0;
  int count = 0;
  for (std::size_t k = 0; k < values.size(); ++k) {
    if (!field.nodes[k].valid) continue;
    sum += values[k] * values[k];
    ++count;
  }
  return count > 0 ? std::sqrt(sum / count) : 0.0;
}

HeatingPass finish_pass(const Candidate& c, const Eigen::Isometry3d& cell_from_plate,
                        const FieldSampler& sampler, double thickness_mm, bool on_this_face) {
  HeatingPass pass = c.pass;
  if (!on_this_face) {
    // The other face's pass, drawn where it will run: on the bottom face.
    pass.side = PlateSide::Bottom;
    for (std::size_t k = 0; k < pass.path_plate_mm.size(); ++k) {
      const auto f = sampler.frame(c.vertex_uv[k]);
      if (f) pass.path_plate_mm[k] -= thickness_mm * f->normal;
    }
  } else {
    pass.side = PlateSide::Top;
  }
  pass.path_cell_mm.clear();
  for (const Vec3& p : pass.path_plate_mm) pass.path_cell_mm.push_back(cell_from_plate * p);
  return pass;
}

StrainOptions strain_analysis_options(const PlanOptions& options) {
  StrainOptions analysis = options.strain;
  if (options.mid_surface_membrane) {
    analysis.thickness_mm = options.thickness_mm;
    // The scanner sees the face that is up: the design's face, or the other one a thickness
    // above it.
    analysis.design_face_up =
        std::abs(options.strain.measured_offset_mm) < 0.5 * options.thickness_mm;
  }
  return analysis;
}

// One plan on the analysed strain field asking for `asked_share` of the required change (the
// gain, or the gain compensated for the plate's own answer).
Result<PlanResult> plan_once(StrainField analysed, const PlanOptions& options, double asked_share) {
  const double power = options.power_kw > 0.0 ? options.power_kw : options.limits.max_power_kw;
  auto model = ProcessModel::create(options.model, options.thickness_mm, power, options.limits);
  if (!model) return tl::unexpected(model.error());

  PlanResult result;
  result.strain = std::move(analysed);
  const StrainField& field = result.strain;
  const FieldSampler sampler(field);
  Plan plan{sampler, *model, resolve_lines(options, field)};
  const SpeedRange& speeds = model->range();
  plan.theta_ref = model->angle_rad(
      std::clamp(plan.params.lines.reference_speed_mm_s, speeds.slowest_mm_s, speeds.fastest_mm_s));
  plan.k_min = model->angle_rad(speeds.fastest_mm_s) / plan.params.lines.max_spacing_mm;
  plan.shrink_ref_mm = model->shrink_mm(speeds.slowest_mm_s);

  // What this job asks for: the gain times what the plate still has to do.
  const std::size_t n = field.nodes.size();
  std::vector<Eigen::Matrix3d> curvature(n, Eigen::Matrix3d::Zero());
  std::vector<Eigen::Matrix3d> strain(n, Eigen::Matrix3d::Zero());
  std::vector<Eigen::Matrix3d> full_curvature(n, Eigen::Matrix3d::Zero());
  for (std::size_t k = 0; k < n; ++k) {
    const NodeStrain& node = field.nodes[k];
    if (!node.valid) continue;
    full_curvature[k] = node.to_plate(node.curvature_change_per_mm);
    curvature[k] = asked_share * full_curvature[k];
    strain[k] = asked_share * node.to_plate(node.membrane_strain);
  }

  // Bending lines, then the membrane correction, twice (§5(a)6e).
  std::vector<Candidate> bending;
  std::vector<Candidate> shrink;
  std::vector<Eigen::Matrix3d> bending_need = curvature;
  if (options.membrane_correction) {
    plan.next_family = 100;
    shrink = plan_shrink(plan, shrink_need(field, strain), curvature);
    const auto shrink_bending = bending_effect(pointers(shrink), field, plan.params);
    for (std::size_t k = 0; k < n; ++k) {
      if (field.nodes[k].valid) bending_need[k] = remaining_need(curvature[k], shrink_bending[k]);
    }
  }
  plan.next_family = 0;
  bending = plan_bending(plan, bending_need);

  PlanSummary& summary = result.summary;
  std::vector<Candidate> all = std::move(bending);
  for (Candidate& c : shrink) all.push_back(std::move(c));
  all = drop_same_track(std::move(all), options.model.coil_length_mm, summary.dropped_same_track);

  std::vector<const Candidate*> up_face;
  std::vector<const Candidate*> other_face;
  for (const Candidate& c : all) {
    (c.face > 0 ? up_face : other_face).push_back(&c);
    (c.face > 0 ? summary.up_face_heating_s : summary.other_face_heating_s) += c.heating_s;
  }
  summary.up_face_passes = static_cast<int>(up_face.size());
  summary.other_face_passes = static_cast<int>(other_face.size());
  const bool other_face_counts =
      !other_face.empty() && summary.other_face_heating_s >= options.min_turn_over_heating_s;
  summary.deferred = other_face_counts &&
                     summary.up_face_heating_s < options.defer_ratio * summary.other_face_heating_s;

  Vec3 centre = Vec3::Zero();
  for (const NodeStrain& node : field.nodes) {
    if (node.valid) centre += node.position_mm;
  }
  centre /= field.valid_count;

  HeatingJob& job = result.job;
  job.plate_id = options.plate_id;
  job.thickness_mm = options.thickness_mm;
  job.cell_from_plate = options.cell_from_plate;
  job.turn_over_after = other_face_counts;
  std::vector<const Candidate*> emitted;
  if (!summary.deferred) {
    emitted = execution_order(up_face, centre, plan.params.lines.separation_factor,
                              summary.close_successions);
  }
  for (const Candidate* c : emitted) {
    HeatingPass pass =
        finish_pass(*c, options.cell_from_plate, sampler, options.thickness_mm, true);
    pass.index = static_cast<int>(job.passes.size());
    if (auto ok = check_pass(pass, options.limits); !ok) {
      return make_error(ok.error().code, "pass " + std::to_string(pass.index) + " (" +
                                             to_string(pass.kind) + ", " +
                                             std::to_string(std::lround(pass.length_mm())) +
                                             " mm): " + ok.error().message);
    }
    (pass.kind == PassKind::Bending ? summary.bending_passes : summary.shrink_passes)++;
    if (pass.capped) ++summary.capped_passes;
    job.passes.push_back(std::move(pass));
  }
  if (summary.deferred) {
    for (const Candidate* c : up_face) {
      result.deferred_passes.push_back(
          finish_pass(*c, options.cell_from_plate, sampler, options.thickness_mm, true));
    }
  }
  for (const Candidate* c : other_face) {
    result.deferred_passes.push_back(
        finish_pass(*c, options.cell_from_plate, sampler, options.thickness_mm, false));
  }

  // The predicted after-shape: the curvature need left after this job's passes.
  const auto delivered = bending_effect(emitted, field, plan.params);
  result.curvature_need_before_per_mm.assign(n, 0.0);
  result.curvature_need_after_per_mm.assign(n, 0.0);
  for (std::size_t k = 0; k < n; ++k) {
    if (!field.nodes[k].valid) continue;
    result.curvature_need_before_per_mm[k] = full_curvature[k].norm();
    result.curvature_need_after_per_mm[k] = (full_curvature[k] - delivered[k]).norm();
  }
  JobPrediction& prediction = job.prediction;
  prediction.rms_curvature_need_before_per_m =
      1000.0 * rms(result.curvature_need_before_per_mm, field);
  prediction.rms_curvature_need_after_per_m =
      1000.0 * rms(result.curvature_need_after_per_mm, field);
  prediction.improvement = prediction.rms_curvature_need_before_per_m > 0.0
                               ? 1.0 - prediction.rms_curvature_need_after_per_m /
                                           prediction.rms_curvature_need_before_per_m
                               : 0.0;
  prediction.other_face_passes = summary.other_face_passes;
  prediction.other_face_heating_s = summary.other_face_heating_s;

  summary.min_spacing_mm = plan.params.lines.min_spacing_mm;
  summary.max_spacing_mm = plan.params.lines.max_spacing_mm;
  summary.edge_margin_mm = plan.params.lines.edge_margin_mm;
  summary.min_curvature_per_m = 1000.0 * plan.k_min;
  summary.reference_angle_deg = rad_to_deg(plan.theta_ref);
  summary.speeds = speeds;
  summary.asked_share = asked_share;
  return result;
}

// The plate model's share of the free plate's bending for the job, over the job's bands.
Result<double> bending_share(const PlanResult& planned, const geometry::MappingGrid& grid,
                             const PlanOptions& options) {
  CalibrationOptions analysis;
  analysis.before = analysis.after = strain_analysis_options(options);
  return predicted_bending_share(planned.job, planned.strain, grid, options.model, analysis);
}

}  // namespace

Result<PlanResult> plan_heating(const geometry::MappingGrid& grid, const PlanOptions& options) {
  if (auto ok = check_options(options); !ok) return tl::unexpected(ok.error());
  auto analysed =
      analyse_strain(grid, up_in_plate(options.cell_from_plate), strain_analysis_options(options));
  if (!analysed) return tl::unexpected(analysed.error());
  auto first = plan_once(*analysed, options, options.gain);
  if (!first || !options.structural_compensation || first->job.passes.empty()) return first;
  const auto share = bending_share(*first, grid, options);
  if (!share || !(*share > 0.0)) return first;  // no prediction: the free plate's plan stands
  first->summary.response_share = *share;
  // A plate bends less than the free plate, never more: the compensation only raises the ask.
  const double asked =
      std::clamp(options.gain / *share, options.gain, options.max_compensated_gain);
  if (asked <= options.gain * 1.01) return first;
  auto second = plan_once(std::move(*analysed), options, asked);
  if (second) second->summary.response_share = *share;
  return second;
}

// === Machine checks

Result<void> check_pass(const HeatingPass& pass, const MachineLimits& limits) {
  const auto fail = [](const std::string& why) { return make_error(ErrorCode::Unsupported, why); };
  if (pass.path_cell_mm.size() < 2 || pass.path_plate_mm.size() != pass.path_cell_mm.size()) {
    return fail("expected at least two vertices, the same in the plate and cell frames (found " +
                std::to_string(pass.path_plate_mm.size()) + " and " +
                std::to_string(pass.path_cell_mm.size()) + ")");
  }
  if (pass.speed_mm_s.size() + 1 != pass.path_cell_mm.size()) {
    return fail("expected one speed per segment: " + std::to_string(pass.path_cell_mm.size() - 1) +
                " segments, " + std::to_string(pass.speed_mm_s.size()) + " speeds");
  }
  char buf[200];
  if (!(std::isfinite(pass.power_kw) && pass.power_kw > 0.0 &&
        pass.power_kw <= limits.max_power_kw)) {
    std::snprintf(buf, sizeof buf, "power %g kW is outside the machine's (0, %g] kW", pass.power_kw,
                  limits.max_power_kw);
    return fail(buf);
  }
  for (std::size_t k = 0; k < pass.speed_mm_s.size(); ++k) {
    const double v = pass.speed_mm_s[k];
    if (!(std::isfinite(v) && v >= limits.min_speed_mm_s - 1e-9 &&
          v <= limits.max_speed_mm_s + 1e-9)) {
      std::snprintf(buf, sizeof buf,
                    "speed %g mm/s on segment %zu is outside the machine's %g-%g mm/s", v, k,
                    limits.min_speed_mm_s, limits.max_speed_mm_s);
      return fail(buf);
    }
  }
  const geometry::Box3& box = limits.bed_envelope_cell_mm;
  for (std::size_t k = 0; k < pass.path_cell_mm.size(); ++k) {
    const Vec3& p = pass.path_cell_mm[k];
    if (!p.allFinite() || !pass.path_plate_mm[k].allFinite()) {
      return fail("vertex " + std::to_string(k) + " is not a finite point");
    }
    if ((p.array() < box.min.array()).any() || (p.array() > box.max.array()).any()) {
      std::snprintf(buf, sizeof buf,
                    "vertex %zu at cell (%.1f, %.1f, %.1f) mm is outside the bed envelope "
                    "x [%g, %g], y [%g, %g], z [%g, %g] mm",
                    k, p.x(), p.y(), p.z(), box.min.x(), box.max.x(), box.min.y(), box.max.y(),
                    box.min.z(), box.max.z());
      return fail(buf);
    }
  }
  return {};
}

Result<void> check_job(const HeatingJob& job, const MachineLimits& limits) {
  for (std::size_t k = 0; k < job.passes.size(); ++k) {
    const HeatingPass& pass = job.passes[k];
    if (auto ok = check_pass(pass, limits); !ok) {
      return make_error(ok.error().code, "pass " + std::to_string(k) + " (" + to_string(pass.kind) +
                                             "): " + ok.error().message);
    }
  }
  return {};
}

}  // namespace hullform::forming
