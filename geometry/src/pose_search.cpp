// The pose search (paper §5.1.4): corner correspondences between the scan's outline and the
// design's, each settled in its basin on a few points, the basins judged against each other and
// the choice's margin over the runner-up measured.

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <tuple>

#include "planar_hull.hpp"
#include "registration_steps.hpp"

namespace hullform::geometry {
namespace detail {
namespace {

// The corner candidates need the outline, not every point of it.
constexpr std::size_t kOutlinePoints = 20000;

// === Pose search: basins and how sure the choice is

// The pose search's stages. Every corner candidate is settled on a few points (a wrong
// correspondence and a turned plate look alike after a few steps on a long, gently curved strip;
// settled, the true pose fits to the noise and the turned one does not), the settled poses are
// grouped into basins and judged there. A basin judged clearly worse than the best, settled, is
// told apart; the best and any that could compete are settled again on more points (from where
// they stand: a few steps) and judged there, and when a second basin still competes, the best
// few once more on a larger set.
constexpr std::size_t kFirstPoints = 40;
constexpr std::size_t kSettlePoints = 96;
// A candidate has settled when its step moves the scan by less than this.
constexpr double kSettledStep_mm = 0.05;
constexpr int kSettleIterations = 25;
constexpr int kFirstIterations = 10;
// Footpoints of the search to this Newton step: a footpoint off by e along the surface changes
// its distance by about e^2 x curvature (or e^2 / 2d beyond an edge), nothing at this size.
constexpr double kSettleFootpointTolerance_mm = 1e-2;
constexpr std::size_t kJudgePoints = 400;
constexpr int kJudgeIterations = 30;
// The search's trimmed fit keeps this share: a scan with up to 20 % stray returns (spatter,
// clamps, the bed) still settles on the plate. On the first few points it keeps less: the stray
// share of two dozen points scatters widely about the scan's (10 % of the scan puts 5 or more of
// 24 astray about one time in ten; 8 or more, which a 70 % trim would keep, one in 250).
constexpr double kSearchTrim = 0.8;
constexpr double kFirstTrim = 0.8;
// Basins are judged by their points' distances in noise sigmas, capped at this many: the noise
// as the best basin's residuals show it (1.4826 MAD), never below the floor (a noise-free scan's
// residuals are rounding).
constexpr double kFitSigmas = 3.0;
constexpr double kNoiseFloor_mm = 1e-4;
// A second basin is settled on the larger set too when its misfit (Basin::misfit) is within
// this of the best one's.
constexpr double kContenderMisfit = 0.5;
constexpr std::size_t kMaxContenders = 3;

// A basin as the pose search judges it: a pose settled on a set of points, and those points'
// distances to the design there.
struct Basin {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  int candidate = -1;
  std::vector<double> distance_mm;  // of the points it was settled on, at `pose`
  double sigma_mm = 0;              // 1.4826 MAD of those distances
  // Mean over the points of min(1, (d / (k sigma))^2), sigma the common one (judge_basins): 0
  // when every point fits exactly, 1 when none is within k sigma.
  double misfit = 0;
  bool converged = false;     // its last settling converged (see settle())
  std::vector<double> terms;  // each point's min(1, (d / (k sigma))^2), the misfit's terms
};

// How much worse `other` fits than `best`, and the standard error of that over the points it
// was measured on: the same points for both (each stage settles every basin on one set), so the
// error is that of the mean of the points' paired differences.
Margin margin_between(const Basin& best, const Basin& other) {
  Margin m{other.misfit - best.misfit, 0.0};
  const std::size_t n = best.terms.size();
  if (n < 2 || other.terms.size() != n) return m;
  double sum_sq = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double z = other.terms[i] - best.terms[i] - m.value;
    sum_sq += z * z;
  }
  m.standard_error = std::sqrt(sum_sq / static_cast<double>(n - 1) / static_cast<double>(n));
  return m;
}

// The margin over a placement that fits no point (every term 1).
Margin margin_over_nothing(const Basin& best) {
  Basin nothing;
  nothing.misfit = 1.0;
  nothing.terms.assign(best.terms.size(), 1.0);
  return margin_between(best, nothing);
}

// The margin in its standard errors (infinite when it was not measured against another
// basin's points).
double in_standard_errors(const Margin& m) {
  return m.standard_error > 0 ? m.value / m.standard_error
                              : std::copysign(std::numeric_limits<double>::infinity(), m.value);
}

// Settles `basin.pose` on `points`: refined until a step moves the scan by less than
// kSettledStep_mm (or the noise's share, if smaller), or for `iterations` steps of at most
// `attempts` damping trials each; then the points' distances there and their robust sigma. A
// candidate still moving after the first stage's steps is judged where it stands only to drop it
// when even there it fits far worse than the best: one that might compete is settled on.
void settle(const FootpointSolver& design, std::span<const Vec3> points,
            const RegistrationOptions& brief, int iterations, int attempts, Basin& basin) {
  Aligner aligner(design, points, brief);
  aligner.set_max_attempts(attempts);
  aligner.set_footpoint_tolerance(kSettleFootpointTolerance_mm);
  aligner.set_converged_cap(kSettledStep_mm);
  const Refinement fit = aligner.refine_plane(basin.pose, iterations);
  basin.pose = fit.pose;
  basin.converged = fit.converged;
  basin.distance_mm.clear();
  for (const Footpoint& fp : aligner.footpoints()) basin.distance_mm.push_back(fp.distance_mm);
  std::vector<double> sorted = basin.distance_mm;
  const auto middle = sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2);
  std::nth_element(sorted.begin(), middle, sorted.end());
  basin.sigma_mm = 1.4826 * *middle;
}

// The design's corners, for telling basins apart.
std::array<Vec3, 4> design_corners(const BSplineSurface& design) {
  const ParamDomain d = design.domain();
  return {design.point(d.u_min, d.v_min), design.point(d.u_max, d.v_min),
          design.point(d.u_max, d.v_max), design.point(d.u_min, d.v_max)};
}

// Largest distance a design corner moves between two poses of the scan.
double corner_gap_mm(const std::array<Vec3, 4>& corners, const Eigen::Isometry3d& a,
                     const Eigen::Isometry3d& b) {
  const Eigen::Isometry3d between = a * b.inverse();
  double gap = 0;
  for (const Vec3& c : corners) gap = std::max(gap, (between * c - c).norm());
  return gap;
}

// Adds `basin` to `basins`, or keeps the better of it and the basin it settled on with another
// candidate (poses within `same_basin_mm` at the design's corners).
void add_basin(std::vector<Basin>& basins, Basin basin, const std::array<Vec3, 4>& corners,
               double same_basin_mm) {
  const auto same = std::find_if(basins.begin(), basins.end(), [&](const Basin& b) {
    return corner_gap_mm(corners, b.pose, basin.pose) < same_basin_mm;
  });
  if (same == basins.end()) {
    basins.push_back(std::move(basin));
  } else if (basin.sigma_mm < same->sigma_mm) {
    *same = std::move(basin);
  }
}

// The half turns of the design frame about the plate's normal and its two parameter directions
// at the middle, through the corners' centroid: a plate symmetric under one of them fits as well
// turned so.
std::array<Eigen::Isometry3d, 3> half_turns(const BSplineSurface& design) {
  const ParamDomain d = design.domain();
  const SurfaceDerivatives middle =
      design.derivatives(0.5 * (d.u_min + d.u_max), 0.5 * (d.v_min + d.v_max));
  const Vec3 normal = middle.du.cross(middle.dv).normalized();
  const Vec3 along_u = middle.du.normalized();
  const std::array<Vec3, 4> corners = design_corners(design);
  const Vec3 centre = 0.25 * (corners[0] + corners[1] + corners[2] + corners[3]);
  std::array<Eigen::Isometry3d, 3> turns;
  const std::array<Vec3, 3> axes = {normal, along_u, normal.cross(along_u)};
  for (std::size_t k = 0; k < 3; ++k) {
    turns[k].setIdentity();
    turns[k].linear() = Eigen::AngleAxisd(std::numbers::pi, axes[k]).toRotationMatrix();
    turns[k].translation() = centre - turns[k].linear() * centre;
  }
  return turns;
}

// The corner candidate nearest `pose` (at the design's corners).
int nearest_candidate(const std::vector<Eigen::Isometry3d>& candidates,
                      const std::array<Vec3, 4>& corners, const Eigen::Isometry3d& pose) {
  int nearest = -1;
  double gap = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    const double g = corner_gap_mm(corners, candidates[k], pose);
    if (g < gap) gap = g, nearest = static_cast<int>(k);
  }
  return nearest;
}

// Each basin's misfit against one noise sigma for all (the best basin's): each point adds its
// squared distance in sigmas, capped at kFitSigmas^2, so a stray return costs every basin the
// same and buys none of them anything. Sorts the basins best first.
void judge_basins(std::vector<Basin>& basins) {
  double sigma = std::numeric_limits<double>::infinity();
  for (const Basin& b : basins) sigma = std::min(sigma, b.sigma_mm);
  sigma = std::max(sigma, kNoiseFloor_mm);
  const double cap = kFitSigmas * kFitSigmas;
  for (Basin& b : basins) {
    double sum = 0;
    b.terms.clear();
    for (double d : b.distance_mm) {
      b.terms.push_back(std::min(d * d / (sigma * sigma), cap) / cap);
      sum += b.terms.back();
    }
    b.misfit = sum / static_cast<double>(b.distance_mm.size());
  }
  std::sort(basins.begin(), basins.end(),
            [](const Basin& a, const Basin& b) { return a.misfit < b.misfit; });
}

// Keeps the best basin and those within kContenderMisfit of it (at most kMaxContenders); returns
// the margin of the best one dropped (or, when none is, over a placement that fits no point).
Margin select_contenders(std::vector<Basin>& basins) {
  std::size_t contenders = 1;
  while (contenders < std::min(basins.size(), kMaxContenders) &&
         basins[contenders].misfit < basins[0].misfit + kContenderMisfit) {
    ++contenders;
  }
  const Margin margin = basins.size() > contenders ? margin_between(basins[0], basins[contenders])
                                                   : margin_over_nothing(basins[0]);
  basins.resize(contenders);
  return margin;
}

// Basins that settled on the same pose merged, then judged (best first).
void merge_and_judge(std::vector<Basin>& basins, const std::array<Vec3, 4>& corners,
                     double same_basin_mm) {
  std::vector<Basin> merged;
  for (Basin& basin : basins) add_basin(merged, std::move(basin), corners, same_basin_mm);
  basins = std::move(merged);
  judge_basins(basins);
}

}  // namespace

std::vector<Vec3> subsample(std::span<const Vec3> scan, std::size_t count) {
  std::vector<Vec3> out;
  const std::size_t stride = std::max<std::size_t>(1, scan.size() / count);
  for (std::size_t i = 0; i < scan.size(); i += stride) out.push_back(scan[i]);
  return out;
}

bool is_flipped(const BSplineSurface& design, const Eigen::Isometry3d& design_from_scan) {
  const ParamDomain d = design.domain();
  const Vec3 normal = design.normal(0.5 * (d.u_min + d.u_max), 0.5 * (d.v_min + d.v_max));
  return (design_from_scan.linear().transpose() * normal).z() < 0;
}

PoseSearch search_pose(const FootpointSolver& design, std::span<const Vec3> scan,
                       const RegistrationOptions& options) {
  const std::vector<Eigen::Isometry3d> candidates =
      corner_pose_candidates(design.surface(), subsample(scan, kOutlinePoints));
  RegistrationOptions brief = options;
  brief.robust = RobustLoss::Trim;
  brief.trim_fraction = std::min(options.trim_fraction, kSearchTrim);
  brief.edge_weight = 1.0;
  RegistrationOptions first_brief = brief;
  first_brief.trim_fraction = std::min(options.trim_fraction, kFirstTrim);
  const std::vector<Vec3> first_points = subsample(scan, kFirstPoints);
  const std::array<Vec3, 4> corners = design_corners(design.surface());
  const ParamDomain d = design.surface().domain();
  const double diagonal_mm =
      (design.surface().point(d.u_min, d.v_min) - design.surface().point(d.u_max, d.v_max)).norm();
  // Poses this close are one basin (a candidate that stopped short of the other's answer); two
  // basins of a plate are apart by a good share of its size.
  const double same_basin_mm = std::max(10.0, 0.02 * diagonal_mm);

  const auto allowed = [&](const Eigen::Isometry3d& pose) {
    return !options.flipped || is_flipped(design.surface(), pose) == *options.flipped;
  };
  std::vector<Basin> basins;
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    if (!allowed(candidates[k])) continue;
    Basin basin;
    basin.candidate = static_cast<int>(k);
    basin.pose = candidates[k];
    settle(design, first_points, first_brief, kFirstIterations, 6, basin);
    add_basin(basins, std::move(basin), corners, same_basin_mm);
  }
  PoseSearch found;
  if (basins.empty()) return found;
  judge_basins(basins);
  // The best basin's twins under the half turns that map a rectangle onto itself, where no
  // corner candidate settled: on a symmetric plate the runner-up is one of them, and a corner
  // candidate may have settled elsewhere.
  const std::size_t before = basins.size();
  for (const Eigen::Isometry3d& turn : half_turns(design.surface())) {
    Basin twin;
    twin.pose = turn * basins[0].pose;
    if (!allowed(twin.pose)) continue;
    const bool known = std::any_of(basins.begin(), basins.end(), [&](const Basin& b) {
      return corner_gap_mm(corners, b.pose, twin.pose) < same_basin_mm;
    });
    if (known) continue;
    twin.candidate = nearest_candidate(candidates, corners, twin.pose);
    settle(design, first_points, first_brief, kFirstIterations, 6, twin);
    add_basin(basins, std::move(twin), corners, same_basin_mm);
  }
  if (basins.size() > before) judge_basins(basins);
  // A basin still moving after the first steps is no basin yet: its misfit says nothing about
  // where it would settle, and dropping it on that misfit claims a margin over a placement never
  // tried (on a flat 2 x 1 m strip with 10 % gross outliers no candidate was within 40 mm, its
  // robust sigma, after them, and the search chose a mirrored placement with a margin of 0.6
  // over them). Such basins settle further on the same points before they are judged.
  bool moved_on = false;
  for (Basin& basin : basins) {
    if (basin.converged) continue;
    settle(design, first_points, first_brief, kSettleIterations, 6, basin);
    moved_on = true;
  }
  if (moved_on) merge_and_judge(basins, corners, same_basin_mm);
  // The best basin and those that could compete with it, settled again on more points; the rest
  // keep their margin over the best as the first points measured it.
  std::vector<Margin> margins{select_contenders(basins)};
  const std::vector<Vec3> settle_points = subsample(scan, kSettlePoints);
  for (Basin& basin : basins) settle(design, settle_points, brief, kSettleIterations, 6, basin);
  merge_and_judge(basins, corners, same_basin_mm);
  // Contenders: settled again on the larger set, merged where they now meet, and judged there.
  margins.push_back(select_contenders(basins));
  if (basins.size() > 1) {
    const std::vector<Vec3> judge_points = subsample(scan, kJudgePoints);
    for (Basin& basin : basins) settle(design, judge_points, brief, kJudgeIterations, 12, basin);
    merge_and_judge(basins, corners, same_basin_mm);
  }
  margins.push_back(basins.size() > 1 ? margin_between(basins[0], basins[1])
                                      : margin_over_nothing(basins[0]));
  // The margin is the smallest of the three (over the basins dropped at each stage and the
  // runner-up at the last), and how sure it is the least sure of them.
  found.margin =
      *std::min_element(margins.begin(), margins.end(),
                        [](const Margin& a, const Margin& b) { return a.value < b.value; });
  found.margin_standard_errors = std::numeric_limits<double>::infinity();
  for (const Margin& m : margins) {
    found.margin_standard_errors = std::min(found.margin_standard_errors, in_standard_errors(m));
  }
  found.design_from_scan = basins[0].pose;
  found.candidate = basins[0].candidate;
  return found;
}

}  // namespace detail

std::vector<Eigen::Isometry3d> corner_pose_candidates(const BSplineSurface& design,
                                                      std::span<const Vec3> scan) {
  if (scan.size() < 8) return {};
  const detail::PrincipalFrame frame = detail::principal_frame(scan);
  std::vector<Vec2> plan(scan.size());
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const Vec3 d = frame.axes.transpose() * (scan[i] - frame.centroid);
    plan[i] = Vec2(d.x(), d.y());
  }
  const std::array<std::size_t, 4> corner =
      detail::corner_quadrilateral(plan, detail::convex_hull(plan));
  const ParamDomain dom = design.domain();
  // The design's corners in cyclic order around its boundary.
  const std::array<Vec3, 4> design_corners = {
      design.point(dom.u_min, dom.v_min), design.point(dom.u_max, dom.v_min),
      design.point(dom.u_max, dom.v_max), design.point(dom.u_min, dom.v_max)};
  std::vector<Eigen::Isometry3d> candidates;
  for (int reversed = 0; reversed < 2; ++reversed) {
    for (int shift = 0; shift < 4; ++shift) {
      std::array<Vec3, 4> from{};
      for (int k = 0; k < 4; ++k) {
        const int index = reversed ? (shift - k + 8) % 4 : (shift + k) % 4;
        from[static_cast<std::size_t>(k)] = scan[corner[static_cast<std::size_t>(index)]];
      }
      candidates.push_back(horn_rigid_transform(from, design_corners));
    }
  }
  return candidates;
}

}  // namespace hullform::geometry
