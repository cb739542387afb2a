#include "parameterisation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "hullform/geometry/footpoint.hpp"
#include "parallel.hpp"

namespace hullform::geometry::detail {
namespace {

// ---------------------------------------------------------------------------------------------
// Chordal parameters

// One profile as a polyline through every `stride`-th point: chords over several points are
// long against the scanner noise, so the noise does not lengthen them.
struct ProfileChords {
  std::vector<std::size_t> nodes;  // point indices
  std::vector<double> length;      // chord length from the first node to each node, mm
};

ProfileChords profile_chords(std::span<const Vec3> points, std::size_t begin, std::size_t end) {
  constexpr std::size_t kNodesPerProfile = 64;
  const std::size_t stride = std::max<std::size_t>(1, (end - begin - 1) / kNodesPerProfile);
  ProfileChords chords;
  for (std::size_t i = begin; i < end; i += stride) chords.nodes.push_back(i);
  if (chords.nodes.back() != end - 1) chords.nodes.push_back(end - 1);
  chords.length.push_back(0);
  for (std::size_t j = 1; j < chords.nodes.size(); ++j) {
    chords.length.push_back(chords.length.back() +
                            (points[chords.nodes[j]] - points[chords.nodes[j - 1]]).norm());
  }
  return chords;
}

// The point at chord fraction f in [0, 1] along the polyline.
Vec3 point_at_fraction(std::span<const Vec3> points, const ProfileChords& chords, double f) {
  const double target = f * chords.length.back();
  const auto it = std::lower_bound(chords.length.begin(), chords.length.end(), target);
  if (it == chords.length.begin()) return points[chords.nodes.front()];
  if (it == chords.length.end()) return points[chords.nodes.back()];
  const auto j = static_cast<std::size_t>(it - chords.length.begin());
  const double span = chords.length[j] - chords.length[j - 1];
  const double t = span > 0 ? (target - chords.length[j - 1]) / span : 0.0;
  return (1 - t) * points[chords.nodes[j - 1]] + t * points[chords.nodes[j]];
}

// (s, t) of the bilinear map through corners c00, c10, c11, c01 that meets x (Newton from the
// parallelogram's answer; the map is nearly affine for a plate's outline, so a few steps).
Vec2 inverse_bilinear(const std::array<Vec2, 4>& c, const Vec2& x) {
  const Vec2 e_s = c[1] - c[0];
  const Vec2 e_t = c[3] - c[0];
  const Vec2 twist = c[0] - c[1] + c[2] - c[3];
  const auto solve = [](const Vec2& a, const Vec2& b, const Vec2& r) {  // [a b] y = r
    const double det = a.x() * b.y() - a.y() * b.x();
    return Vec2((r.x() * b.y() - r.y() * b.x()) / det, (a.x() * r.y() - a.y() * r.x()) / det);
  };
  const double scale = e_s.norm() + e_t.norm();
  Vec2 st = solve(e_s, e_t, x - c[0]);
  for (int iteration = 0; iteration < 12; ++iteration) {
    const Vec2 residual = c[0] + st.x() * e_s + st.y() * e_t + st.x() * st.y() * twist - x;
    if (!(residual.norm() > 1e-12 * scale)) break;
    st -= solve(e_s + st.y() * twist, e_t + st.x() * twist, residual);
  }
  return st;
}

// (s, t) mapped onto the domain: the range the points take is the domain.
std::vector<Vec2> onto_domain(std::vector<Vec2> st, const ParamDomain& domain) {
  Vec2 lo = Vec2::Constant(std::numeric_limits<double>::infinity());
  Vec2 hi = -lo;
  for (const Vec2& x : st) {
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  const Vec2 size = (hi - lo).cwiseMax(std::numeric_limits<double>::min());
  for (Vec2& x : st) {
    x = Vec2(domain.u_min + (x.x() - lo.x()) / size.x() * (domain.u_max - domain.u_min),
             domain.v_min + (x.y() - lo.y()) / size.y() * (domain.v_max - domain.v_min));
  }
  return st;
}

}  // namespace

std::optional<std::vector<std::size_t>> profiles_in_plane(std::span<const Vec3> points,
                                                          const PlaneFrame& frame) {
  const std::size_t n = points.size();
  if (n < 12) return std::nullopt;
  std::vector<std::size_t> starts{0};
  Vec2 origin = in_plane(frame, points[0]);
  Vec2 previous = origin;
  for (std::size_t k = 1; k < n; ++k) {
    const Vec2 current = in_plane(frame, points[k]);
    const Vec2 step = current - previous;
    const Vec2 chord = previous - origin;
    const double chord_length = chord.norm();
    const double step_length = step.norm();
    if (chord_length > 0 && step_length > 0 && step.dot(chord) < 0.5 * step_length * chord_length) {
      starts.push_back(k);
      origin = current;
    }
    previous = current;
  }
  const std::size_t profiles = starts.size();
  if (profiles < 3) return std::nullopt;
  std::vector<std::size_t> counts(profiles);
  for (std::size_t k = 0; k < profiles; ++k) {
    counts[k] = (k + 1 < profiles ? starts[k + 1] : n) - starts[k];
  }
  std::vector<std::size_t> sorted = counts;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(profiles / 2),
                   sorted.end());
  const std::size_t median = sorted[profiles / 2];
  if (median < 4) return std::nullopt;
  const auto typical =
      static_cast<std::size_t>(std::count_if(counts.begin(), counts.end(), [&](std::size_t c) {
        return 2 * c >= median && c <= 2 * median;
      }));
  if (10 * typical < 9 * profiles) return std::nullopt;

  // The profiles must follow each other across the plate: their centroids advance
  // monotonically across the mean profile direction (directions of a zigzag scan alternate).
  Vec2 first_direction = Vec2::Zero();
  Vec2 mean_direction = Vec2::Zero();
  std::vector<Vec2> centroids(profiles, Vec2::Zero());
  for (std::size_t k = 0; k < profiles; ++k) {
    const std::size_t begin = starts[k];
    const std::size_t end = begin + counts[k];
    for (std::size_t i = begin; i < end; ++i) centroids[k] += in_plane(frame, points[i]);
    centroids[k] /= static_cast<double>(counts[k]);
    const Vec2 run = in_plane(frame, points[end - 1]) - in_plane(frame, points[begin]);
    if (run.norm() == 0) continue;
    if (first_direction.isZero()) first_direction = run.normalized();
    mean_direction += run.dot(first_direction) < 0 ? Vec2(-run) : run;
  }
  if (mean_direction.isZero()) return std::nullopt;
  const Vec2 across = Vec2(-mean_direction.y(), mean_direction.x()).normalized();
  double sign = 0;
  for (std::size_t k = 1; k < profiles; ++k) {
    const double advance = (centroids[k] - centroids[k - 1]).dot(across);
    if (advance == 0 || (sign != 0 && (advance > 0) != (sign > 0))) return std::nullopt;
    sign = advance;
  }
  return starts;
}

// === Chordal parameters

Parameters chordal_parameters(std::span<const Vec3> points, const std::vector<std::size_t>& starts,
                              const PlaneFrame& frame, const ParamDomain& domain) {
  constexpr std::size_t kSamples = 9;
  constexpr std::size_t kNodeProfiles = 64;
  const std::size_t profiles = starts.size();
  const auto end_of = [&](std::size_t k) {
    return k + 1 < profiles ? starts[k + 1] : points.size();
  };
  std::vector<Vec2> params(points.size());
  std::vector<std::uint8_t> pins(points.size(), kFree);
  std::vector<std::array<Vec3, kSamples>> samples(profiles);
  std::vector<bool> reversed(profiles, false);
  const auto run = [&](std::size_t k) {
    return Vec2(in_plane(frame, points[end_of(k) - 1]) - in_plane(frame, points[starts[k]]));
  };
  for (std::size_t k = 1; k < profiles; ++k) reversed[k] = run(k).dot(run(0)) < 0;
  for (std::size_t k = 0; k < profiles; ++k) {
    const std::size_t begin = starts[k];
    const std::size_t end = end_of(k);
    const ProfileChords chords = profile_chords(points, begin, end);
    const double total = chords.length.back();
    params[begin].y() = total > 0 ? 0.0 : 0.5;
    // Points between two nodes: the chord to the first node plus their projection on the
    // segment between them.
    for (std::size_t j = 0; j + 1 < chords.nodes.size(); ++j) {
      const std::size_t a = chords.nodes[j];
      const std::size_t b = chords.nodes[j + 1];
      const Vec3 segment = points[b] - points[a];
      const double segment_length = segment.norm();
      for (std::size_t i = a + 1; i <= b; ++i) {
        double along = chords.length[j];
        if (segment_length > 0) {
          along += std::clamp((points[i] - points[a]).dot(segment) / segment_length, 0.0,
                              segment_length);
        }
        params[i].y() = total > 0 ? along / total : 0.5;
      }
    }
    for (std::size_t f = 0; f < kSamples; ++f) {
      const double fraction = static_cast<double>(f) / (kSamples - 1);
      samples[k][f] = point_at_fraction(points, chords, reversed[k] ? 1 - fraction : fraction);
    }
  }
  const auto distance = [&](std::size_t a, std::size_t b, bool planar) {
    double sum = 0;
    for (std::size_t f = 0; f < kSamples; ++f) {
      sum += planar ? (in_plane(frame, samples[a][f]) - in_plane(frame, samples[b][f])).norm()
                    : (samples[a][f] - samples[b][f]).norm();
    }
    return sum / kSamples;
  };
  std::vector<double> across(profiles, 0.0);
  const std::size_t stride = std::max<std::size_t>(1, (profiles - 1) / kNodeProfiles);
  for (std::size_t first = 0; first + 1 < profiles; first += stride) {
    const std::size_t last = std::min(profiles - 1, first + stride);
    std::vector<double> planar(last - first + 1, 0.0);
    for (std::size_t k = first + 1; k <= last; ++k) {
      planar[k - first] = planar[k - first - 1] + distance(k - 1, k, true);
    }
    const double chord = distance(first, last, false);
    for (std::size_t k = first + 1; k <= last; ++k) {
      const double share = planar.back() > 0 ? planar[k - first] / planar.back()
                                             : static_cast<double>(k - first) / (last - first);
      across[k] = across[first] + share * chord;
    }
  }
  const double width = across.back();
  for (std::size_t k = 0; k < profiles; ++k) {
    const std::size_t begin = starts[k];
    const std::size_t end = end_of(k);
    const double u = width > 0 ? across[k] / width : static_cast<double>(k) / (profiles - 1);
    for (std::size_t i = begin; i < end; ++i) {
      const double t = reversed[k] ? 1 - params[i].y() : params[i].y();
      params[i] = Vec2(domain.u_min + u * (domain.u_max - domain.u_min),
                       domain.v_min + t * (domain.v_max - domain.v_min));
      if (k == 0) pins[i] |= kUMin;
      if (k + 1 == profiles) pins[i] |= kUMax;
    }
    if (end - begin < 2) continue;  // a stray point: no ends to hold
    const std::size_t at_v_min = reversed[k] ? end - 1 : begin;
    const std::size_t at_v_max = reversed[k] ? begin : end - 1;
    pins[at_v_min] |= kVMin;
    pins[at_v_max] |= kVMax;
    params[at_v_min].y() = domain.v_min;
    params[at_v_max].y() = domain.v_max;
  }
  return {std::move(params), std::move(pins)};
}

// === Plane and base-surface parameters

Parameters plane_parameters(std::span<const Vec3> points, const PlaneFrame& frame,
                            const ParamDomain& domain, int threads) {
  std::vector<Vec2> plan(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) plan[i] = in_plane(frame, points[i]);
  const std::vector<std::size_t> hull = convex_hull_of_outline(plan);
  if (hull.size() < 4) return {onto_domain(std::move(plan), domain), {}};
  const std::array<std::size_t, 4> quad = largest_quadrilateral(plan, hull);
  const std::vector<std::size_t> corners = {hull[quad[0]], hull[quad[1]], hull[quad[2]],
                                            hull[quad[3]]};
  if (polygon_area(plan, corners) < 0.5 * polygon_area(plan, hull)) {
    return {onto_domain(std::move(plan), domain), {}};
  }
  std::size_t first = 0;
  for (std::size_t k = 1; k < 4; ++k) {
    if ((plan[corners[k]] - plan[0]).norm() < (plan[corners[first]] - plan[0]).norm()) first = k;
  }
  const auto corner = [&](std::size_t k) -> const Vec2& { return plan[corners[(first + k) % 4]]; };
  // Sides first -> first+1 and first+3 -> first+2 against first -> first+3 and first+1 -> first+2.
  const double along_next = (corner(1) - corner(0)).norm() + (corner(2) - corner(3)).norm();
  const double along_previous = (corner(3) - corner(0)).norm() + (corner(2) - corner(1)).norm();
  const std::array<Vec2, 4> unit_square =
      along_next >= along_previous
          ? std::array<Vec2, 4>{corner(0), corner(1), corner(2), corner(3)}
          : std::array<Vec2, 4>{corner(0), corner(3), corner(2), corner(1)};
  std::vector<Vec2> st(points.size());
  parallel_for_chunks(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) st[i] = inverse_bilinear(unit_square, plan[i]);
  });
  for (const Vec2& x : st) {
    if (!x.allFinite()) return {onto_domain(std::move(plan), domain), {}};
  }
  return {onto_domain(std::move(st), domain), {}};
}

Parameters base_surface_parameters(std::span<const Vec3> points, const BSplineSurface& base,
                                   const ParamDomain& domain, int threads) {
  const FootpointSolver solver(base);
  const ParamDomain from = base.domain();
  std::vector<Vec2> params(points.size());
  parallel_for_chunks(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const Footpoint fp = solver.project(points[i]);
      params[i] = Vec2(domain.u_min + (fp.u - from.u_min) / (from.u_max - from.u_min) *
                                          (domain.u_max - domain.u_min),
                       domain.v_min + (fp.v - from.v_min) / (from.v_max - from.v_min) *
                                          (domain.v_max - domain.v_min));
    }
  });
  return {std::move(params), {}};
}

}  // namespace hullform::geometry::detail
