// The pose search (paper §5.1.4): corner correspondences between the scan's outline and the
// design's, each refined briefly on a few points, the best kept.

#include <algorithm>
#include <limits>
#include <tuple>

#include "planar_hull.hpp"
#include "registration_steps.hpp"

namespace hullform::geometry {
namespace detail {
namespace {

// The corner candidates need the outline, not every point of it.
constexpr std::size_t kOutlinePoints = 20000;

// Refines `start` on `points` for up to `iterations` steps of at most `attempts` damping
// trials each; returns the pose and its trimmed RMS distance (the score of a pose candidate).
std::pair<Eigen::Isometry3d, double> score_candidate(const FootpointSolver& design,
                                                     std::span<const Vec3> points,
                                                     const RegistrationOptions& brief,
                                                     const Eigen::Isometry3d& start,
                                                     int iterations, int attempts) {
  Aligner aligner(design, points, brief);
  aligner.set_max_attempts(attempts);
  aligner.set_footpoint_tolerance(kStartingPointTolerance_mm);
  const Refinement fit = aligner.refine_plane(start, iterations);
  return {fit.pose, aligner.trimmed_rms(brief.trim_fraction)};
}

}  // namespace

double Aligner::trimmed_rms(double keep) const {
  std::vector<double> d2;
  for (const Footpoint& fp : footpoints_) d2.push_back(fp.distance_mm * fp.distance_mm);
  const auto kept = std::max<std::size_t>(1, static_cast<std::size_t>(keep * static_cast<double>(d2.size())));
  std::nth_element(d2.begin(), d2.begin() + static_cast<std::ptrdiff_t>(kept - 1), d2.end());
  double sum = 0;
  for (std::size_t i = 0; i < kept; ++i) sum += d2[i];
  return std::sqrt(sum / static_cast<double>(kept));
}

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
  brief.trim_fraction = std::min(options.trim_fraction, 0.9);
  brief.edge_weight = 1.0;
  struct Round {
    std::size_t points;
    int iterations;
    int attempts;
    double keep_within;  // of the best score, for the next round
  };
  constexpr std::array<Round, 3> kRounds = {{{100, 4, 3, 3.0}, {400, 8, 6, 2.0}, {1000, 30, 12, 1.0}}};
  std::vector<std::size_t> alive;
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    if (!options.flipped || is_flipped(design.surface(), candidates[k]) == *options.flipped) {
      alive.push_back(k);
    }
  }
  std::vector<Eigen::Isometry3d> poses = candidates;
  std::vector<double> scores(candidates.size(), std::numeric_limits<double>::infinity());
  for (const Round& round : kRounds) {
    const std::vector<Vec3> points = subsample(scan, round.points);
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t k : alive) {
      std::tie(poses[k], scores[k]) =
          score_candidate(design, points, brief, poses[k], round.iterations, round.attempts);
      best = std::min(best, scores[k]);
    }
    std::vector<std::size_t> next;
    for (std::size_t k : alive) {
      if (scores[k] <= round.keep_within * best + 1e-9) next.push_back(k);
    }
    alive = std::move(next);
    if (alive.size() == 1) break;
  }
  const std::size_t chosen = *std::min_element(
      alive.begin(), alive.end(), [&](std::size_t a, std::size_t b) { return scores[a] < scores[b]; });
  return {poses[chosen], static_cast<int>(chosen)};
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
