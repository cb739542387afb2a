#include "hullform/geometry/surface_fit.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>

#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>

#include "bspline_basis.hpp"
#include "hullform/geometry/footpoint.hpp"

namespace hullform::geometry {
namespace {

// Scans up to twice this size (or twice kSubsetPerControlPoint points per control point) are
// corrected whole; larger ones on a subset of that size.
constexpr std::size_t kMinSubset = 20000;
constexpr std::size_t kSubsetPerControlPoint = 64;
// Footpoint precision of the correction steps (see project()).
constexpr double kStepToleranceMm = 1e-5;

template <typename... Parts>
tl::unexpected<Error> fit_error(const Parts&... parts) {
  std::ostringstream out;
  out << "fit: ";
  (out << ... << parts);
  return make_error(ErrorCode::InvalidInput, out.str());
}

std::size_t to_index(int i) { return static_cast<std::size_t>(i); }

// Runs fn(block) for every block in [0, blocks) on up to `threads` threads (0 = all cores).
// Each block is one unit of work with its own output, so the results are the same for any
// thread count as long as the caller combines them in block order.
void for_each_block(std::size_t blocks, int threads, const std::function<void(std::size_t)>& fn) {
  const std::size_t cores = std::max(1U, std::thread::hardware_concurrency());
  const std::size_t workers =
      std::min(blocks, threads > 0 ? static_cast<std::size_t>(threads) : cores);
  if (workers <= 1) {
    for (std::size_t b = 0; b < blocks; ++b) fn(b);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(workers - 1);
  for (std::size_t w = 1; w < workers; ++w) {
    pool.emplace_back([&fn, w, workers, blocks] {
      for (std::size_t b = w; b < blocks; b += workers) fn(b);
    });
  }
  for (std::size_t b = 0; b < blocks; b += workers) fn(b);
  for (std::thread& t : pool) t.join();
}

// ---------------------------------------------------------------------------------------------
// C's best-fit plane

struct PlaneFrame {
  Vec3 centroid = Vec3::Zero();
  Vec3 axis_u = Vec3::UnitX();  // largest spread
  Vec3 axis_v = Vec3::UnitY();
  Vec3 normal = Vec3::UnitZ();
};

// The principal axes of the points (nothing downstream depends on the in-plane axes' turn or
// sign: profiles and the outline are found by rules that are invariant in the plane).
Result<PlaneFrame> best_fit_plane(std::span<const Vec3> points) {
  PlaneFrame frame;
  for (const Vec3& p : points) frame.centroid += p;
  frame.centroid /= static_cast<double>(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Vec3& p : points) {
    const Vec3 d = p - frame.centroid;
    covariance.noalias() += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
  const Vec3 spread = eigen.eigenvalues().cwiseMax(0.0);  // ascending
  if (!(spread.z() > 0)) return fit_error("all ", points.size(), " points coincide");
  if (spread.y() <= 1e-12 * spread.z()) return fit_error("all points lie on one line");
  frame.axis_u = eigen.eigenvectors().col(2);
  frame.axis_v = eigen.eigenvectors().col(1);
  frame.normal = frame.axis_u.cross(frame.axis_v);
  return frame;
}

Vec2 in_plane(const PlaneFrame& frame, const Vec3& p) {
  const Vec3 d = p - frame.centroid;
  return {d.dot(frame.axis_u), d.dot(frame.axis_v)};
}

// Each point's (u, v), and which domain edges it is held on during parameter correction:
// points that lie on the scan's outline keep the fit's boundary on the outline (left free,
// the boundary of a least-squares fit drifts outwards over the iterations, where no data hold
// it back).
enum Pin : std::uint8_t { kFree = 0, kUMin = 1, kUMax = 2, kVMin = 4, kVMax = 8 };
struct Parameters {
  std::vector<Vec2> uv;
  std::vector<std::uint8_t> pins;  // empty: none held

  [[nodiscard]] std::uint8_t pin(std::size_t i) const {
    return pins.empty() ? std::uint8_t{kFree} : pins[i];
  }
};

// ---------------------------------------------------------------------------------------------
// Profiles (the rule is documented at find_profiles)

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

// Chordal parameters of profiles as rows: v is each point's chord fraction along its profile,
// u the fraction of the chord across the profiles, both scaled to the fit's domain. Across,
// neighbouring profiles of a dense scan lie closer together than the scanner's noise, so the
// chord is taken between every s-th profile (about 64 of them, sampled at nine matching
// fractions along each) and shared out among the profiles between in proportion to their
// distances in C's best-fit plane, where the noise along the normal hardly shows. Profiles that
// run against the first one (a zigzag scan) count v from their other end. The ends of every
// profile and the first and last profiles are the outline.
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

// ---------------------------------------------------------------------------------------------
// Base-surface parameters (Ma & Kruth)

// Indices of the convex hull of 2D points, counter-clockwise (Andrew's monotone chain), after
// discarding the points inside the octagon of the extreme points in eight directions
// (Akl-Toussaint), which leaves only a thin band along the outline of a plate to sort.
std::vector<std::size_t> convex_hull(const std::vector<Vec2>& q) {
  const auto cross = [](const Vec2& o, const Vec2& a, const Vec2& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  std::array<std::size_t, 8> extreme{};
  const std::array<Vec2, 8> directions = {Vec2(1, 0),  Vec2(1, 1),   Vec2(0, 1),  Vec2(-1, 1),
                                          Vec2(-1, 0), Vec2(-1, -1), Vec2(0, -1), Vec2(1, -1)};
  std::array<double, 8> reach{};  // the extremes' dot products
  for (std::size_t d = 0; d < 8; ++d) reach[d] = q[0].dot(directions[d]);
  for (std::size_t i = 1; i < q.size(); ++i) {
    for (std::size_t d = 0; d < 8; ++d) {
      const double along = q[i].dot(directions[d]);
      if (along > reach[d]) {
        reach[d] = along;
        extreme[d] = i;
      }
    }
  }
  std::vector<std::size_t> candidates;
  for (std::size_t i = 0; i < q.size(); ++i) {
    bool inside = true;
    for (std::size_t d = 0; d < 8 && inside; ++d) {
      const Vec2& a = q[extreme[d]];
      const Vec2& b = q[extreme[(d + 1) % 8]];
      // Strictly left of every edge a -> b of the (counter-clockwise) octagon; a degenerate
      // edge (a == b) decides nothing.
      if (a != b && !(cross(a, b, q[i]) > 0)) inside = false;
    }
    if (!inside) candidates.push_back(i);
  }
  std::sort(candidates.begin(), candidates.end(), [&](std::size_t a, std::size_t b) {
    return q[a].x() < q[b].x() || (q[a].x() == q[b].x() && q[a].y() < q[b].y());
  });
  if (candidates.size() < 3) return candidates;
  std::vector<std::size_t> hull(2 * candidates.size() + 1);
  std::size_t k = 0;
  for (const std::size_t i : candidates) {
    while (k >= 2 && cross(q[hull[k - 2]], q[hull[k - 1]], q[i]) <= 0) --k;
    hull[k++] = i;
  }
  for (std::size_t c = candidates.size() - 1, lower = k + 1; c-- > 0;) {
    const std::size_t i = candidates[c];
    while (k >= lower && cross(q[hull[k - 2]], q[hull[k - 1]], q[i]) <= 0) --k;
    hull[k++] = i;
  }
  hull.resize(k > 1 ? k - 1 : k);
  return hull;
}

double polygon_area(const std::vector<Vec2>& q, const std::vector<std::size_t>& polygon) {
  double twice = 0;
  for (std::size_t k = 0; k < polygon.size(); ++k) {
    const Vec2& a = q[polygon[k]];
    const Vec2& b = q[polygon[(k + 1) % polygon.size()]];
    twice += a.x() * b.y() - a.y() * b.x();
  }
  return 0.5 * std::abs(twice);
}

// Positions in `hull` (at least 4 vertices) of the four vertices spanning the largest
// quadrilateral, in hull order: for each diagonal (i, k) the farthest vertex on either side,
// found by pointers that only move forward.
std::array<std::size_t, 4> largest_quadrilateral(const std::vector<Vec2>& q,
                                                 const std::vector<std::size_t>& hull) {
  const std::size_t h = hull.size();
  const auto at = [&](std::size_t i) -> const Vec2& { return q[hull[i % h]]; };
  const auto area2 = [&](std::size_t a, std::size_t b, std::size_t c) {
    return std::abs((at(b) - at(a)).x() * (at(c) - at(a)).y() -
                    (at(b) - at(a)).y() * (at(c) - at(a)).x());
  };
  std::array<std::size_t, 4> best{0, 1, 2, 3};
  double best_area = -1;
  for (std::size_t i = 0; i < h; ++i) {
    std::size_t j = i + 1;
    std::size_t l = i + 3;
    for (std::size_t k = i + 2; k + 1 < i + h; ++k) {
      while (j + 1 < k && area2(i, j + 1, k) >= area2(i, j, k)) ++j;
      l = std::max(l, k + 1);
      while (l + 1 < i + h && area2(k, l + 1, i) >= area2(k, l, i)) ++l;
      const double area = area2(i, j, k) + area2(k, l, i);
      if (area > best_area) {
        best_area = area;
        best = {i % h, j % h, k % h, l % h};
      }
    }
  }
  return best;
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

// Footpoints on the best-fit plane, mapped onto the domain through the scan's outline: the
// four corners of the largest quadrilateral in the outline's convex hull go to the domain's
// corners (bilinearly), so a four-sided plate fills the domain whatever its size, shape or
// turn in the plane. (The plane's own axes would not do: for a near-square plate they turn
// with the sampling.) Those corners are sample points, a little inside the true ones, so the
// range of (s, t) the points take is what maps onto the domain. The corner nearest the first
// point becomes (u_min, v_min), and u runs along the longer pair of opposite sides. No point
// is held on the outline: a sparse scan's outline is known only to about its point spacing.
// An outline that is no quadrilateral (less than half its area in the largest one, e.g. a
// triangle) falls back on the plane's axes.
Parameters plane_parameters(std::span<const Vec3> points, const PlaneFrame& frame,
                            const ParamDomain& domain, int threads) {
  std::vector<Vec2> plan(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) plan[i] = in_plane(frame, points[i]);
  const std::vector<std::size_t> hull = convex_hull(plan);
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

// Footpoints on the base surface, its domain mapped affinely onto the fit's.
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

// ---------------------------------------------------------------------------------------------
// Least squares with smoothing

// Gauss-Legendre nodes and weights on [-1, 1] (Newton on the Legendre polynomial).
void gauss_legendre(int n, std::vector<double>& nodes, std::vector<double>& weights) {
  nodes.assign(to_index(n), 0.0);
  weights.assign(to_index(n), 0.0);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5));
    double derivative = 1;
    for (int iteration = 0; iteration < 100; ++iteration) {
      double p0 = 1;
      double p1 = z;
      for (int j = 2; j <= n; ++j) {
        const double p2 = ((2 * j - 1) * z * p1 - (j - 1) * p0) / j;
        p0 = p1;
        p1 = p2;
      }
      derivative = n * (z * p1 - p0) / (z * z - 1);
      const double step = p1 / derivative;
      z -= step;
      if (std::abs(step) < 1e-16) break;
    }
    nodes[to_index(i)] = z;
    weights[to_index(i)] = 2 / ((1 - z * z) * derivative * derivative);
  }
}

// One direction of the tensor product: its knot spans and, per span, the Gram matrices
// G_r[a][b] = integral over the span of N_a^(r) N_b^(r) for r = 0..3 (exact: Gauss with
// p + 1 nodes integrates the degree-2p products exactly).
struct Direction {
  int degree = 3;
  int count = 0;
  std::vector<double> knots;
  std::vector<double> breaks;    // span ends: breaks[e] .. breaks[e + 1] is span e
  std::vector<int> first_basis;  // per span: index of its first non-zero basis function
  std::vector<std::array<std::vector<double>, 4>> gram;  // per span, (p+1)^2 each
  // Per span, the reciprocals of the knot differences the Cox-de Boor recursion divides by
  // (p (p + 1) / 2 of them): the fit evaluates the basis once per point and fit.
  std::vector<std::vector<double>> reciprocals;

  [[nodiscard]] int spans() const { return static_cast<int>(first_basis.size()); }
  [[nodiscard]] int width() const { return degree + 1; }

  // The span holding t (clamped into the domain; the last parameter belongs to the last span):
  // the count of interior breaks <= t, by a binary search without branches (for scattered
  // points the branches of std::upper_bound are coin flips).
  [[nodiscard]] int span_at(double t) const {
    std::size_t n = breaks.size() - 2;  // interior breaks, from breaks[1]
    if (n == 0) return 0;
    const double* base = breaks.data() + 1;
    while (n > 1) {
      const std::size_t half = n / 2;
      base = base[half] <= t ? base + half : base;
      n -= half;
    }
    return static_cast<int>(base - (breaks.data() + 1)) + (*base <= t ? 1 : 0);
  }

  // The p + 1 basis functions that are not zero on span e, at t (The NURBS Book A2.2).
  void values(int e, double t, double* n) const {
    const std::size_t p = to_index(degree);
    const std::size_t s = to_index(first_basis[to_index(e)] + degree);  // knot index of span e
    const double* reciprocal = reciprocals[to_index(e)].data();
    std::array<double, kMaxDegree + 1> left;  // entries 1..p written before they are read
    std::array<double, kMaxDegree + 1> right;
    n[0] = 1.0;
    for (std::size_t j = 1; j <= p; ++j) {
      left[j] = t - knots[s + 1 - j];
      right[j] = knots[s + j] - t;
      double saved = 0.0;
      for (std::size_t r = 0; r < j; ++r) {
        const double temp = n[r] * *reciprocal++;
        n[r] = saved + right[r + 1] * temp;
        saved = left[j - r] * temp;
      }
      n[j] = saved;
    }
  }
};

Direction make_direction(int degree, int count, std::vector<double> knots) {
  Direction d;
  d.degree = degree;
  d.count = count;
  d.knots = std::move(knots);
  std::vector<double> nodes;
  std::vector<double> weights;
  gauss_legendre(degree + 1, nodes, weights);
  const std::size_t w = to_index(degree + 1);
  detail::BasisDerivatives basis;
  for (int s = degree; s < count; ++s) {
    const double lo = d.knots[to_index(s)];
    const double hi = d.knots[to_index(s + 1)];
    if (!(lo < hi)) continue;
    if (d.breaks.empty()) d.breaks.push_back(lo);
    d.breaks.push_back(hi);
    d.first_basis.push_back(s - degree);
    std::vector<double> reciprocal;
    for (int j = 1; j <= degree; ++j) {
      for (int r = 0; r < j; ++r) {
        // right[r + 1] + left[j - r] of A2.2: a knot interval that holds the whole span.
        reciprocal.push_back(1.0 /
                             (d.knots[to_index(s + r + 1)] - d.knots[to_index(s + r + 1 - j)]));
      }
    }
    d.reciprocals.push_back(std::move(reciprocal));
    std::array<std::vector<double>, 4> gram;
    for (auto& g : gram) g.assign(w * w, 0.0);
    for (std::size_t k = 0; k < nodes.size(); ++k) {
      const double t = 0.5 * (lo + hi) + 0.5 * (hi - lo) * nodes[k];
      const double dt = 0.5 * (hi - lo) * weights[k];
      detail::basis_derivatives(d.knots, degree, s, t, 3, basis);
      for (std::size_t r = 0; r < 4; ++r) {
        for (std::size_t a = 0; a < w; ++a) {
          for (std::size_t b = 0; b < w; ++b) gram[r][a * w + b] += dt * basis.ders[r][a] * basis.ders[r][b];
        }
      }
    }
    d.gram.push_back(std::move(gram));
  }
  return d;
}

// The normal equations of one fit in banded form: row k = i * n_v + j holds the entries
// (k, k') for k' = (i + di, j + dj), |di| <= p, |dj| <= q, of which only k' >= k are filled.
// The matrix is the same for x, y and z; the right-hand side has the three.
struct NormalEquations {
  std::vector<double> band;
  std::vector<Vec3> rhs;
  std::vector<int> span_points;  // points per quarter of each Bezier span (see CellSums)
};

// The data term gathered per Bezier span ("cell"): each point touches the (p+1)(q+1) basis
// functions of its cell only, so a dense local matrix per cell takes its outer product with
// contiguous, vectorisable updates; the cells go into the band once at the end. A block of
// points holds sums only for the cells it touches, in the order it touches them ("slots"):
// a block of a scan sorted by span touches a few cells, and its sums are then small to clear
// and to add up, where dense sums of every cell per block would be most of the work.
struct CellSums {
  std::vector<int> slot_of_cell;  // -1: no point in that cell
  std::vector<std::size_t> cell_of_slot;
  std::vector<double> matrix;  // per slot: W x W, upper triangle filled (W = (p+1)(q+1))
  std::vector<Vec3> rhs;       // per slot: W
  std::vector<int> points;     // per slot: 4 counts, one per quarter (half a span each way)

  CellSums(std::size_t cells, bool every_cell, std::size_t w) : slot_of_cell(cells, -1) {
    if (!every_cell) return;
    for (std::size_t c = 0; c < cells; ++c) std::ignore = slot(c, w);
  }

  // The slot of `cell` (a new one, zeroed, on its first point).
  [[nodiscard]] std::size_t slot(std::size_t cell, std::size_t w) {
    int& at = slot_of_cell[cell];
    if (at < 0) {
      at = static_cast<int>(cell_of_slot.size());
      cell_of_slot.push_back(cell);
      matrix.resize(matrix.size() + w * w, 0.0);
      rhs.resize(rhs.size() + w, Vec3::Zero());
      points.resize(points.size() + 4, 0);
    }
    return static_cast<std::size_t>(at);
  }

  // Adds `other`'s sums into these, which hold every cell (slot = cell).
  void add(const CellSums& other, std::size_t w) {
    for (std::size_t k = 0; k < other.cell_of_slot.size(); ++k) {
      const std::size_t cell = other.cell_of_slot[k];
      const std::size_t ww = w * w;
      for (std::size_t i = 0; i < ww; ++i) matrix[cell * ww + i] += other.matrix[k * ww + i];
      for (std::size_t i = 0; i < w; ++i) rhs[cell * w + i] += other.rhs[k * w + i];
      for (std::size_t i = 0; i < 4; ++i) points[cell * 4 + i] += other.points[k * 4 + i];
    }
  }
};

// Least squares for fixed parameters, with the two energies, on one layout.
class LeastSquares {
 public:
  LeastSquares(Direction u, Direction v) : u_(std::move(u)), v_(std::move(v)) {
    band_u_ = 2 * u_.degree + 1;
    band_v_ = 2 * v_.degree + 1;
    unknowns_ = to_index(u_.count) * to_index(v_.count);
    band_width_ = to_index(band_u_ * band_v_);
  }

  // The energy measures derivatives in mm: s_u, s_v are mm per unit of u and v. Each term
  // is coefficient * integral of |d^(r_u + r_v) S / du^r_u dv^r_v|^2 du dv; the coefficients
  // turn parameter derivatives into mm ones and du dv into area (s_u s_v du dv). Third order
  // (|S_uuu|^2 + 3|S_uuv|^2 + 3|S_uvv|^2 + |S_vvv|^2, invariant under turns in the plane):
  // it vanishes on every quadratic surface, so where it fills a hole the plate's curvature
  // carries on across (the thin-plate energy of second order would flatten it: 0.29 against
  // 0.11 mm in a 240 mm hole of the sample plate at 10^6 points), and as a prior it costs the
  // plate's curvature nothing.
  void set_scale(double s_u, double s_v) {
    const double area = s_u * s_v;
    third_order_ = {EnergyTerm{area / std::pow(s_u, 6), 3, 0},
                    EnergyTerm{3 * area / (std::pow(s_u, 4) * s_v * s_v), 2, 1},
                    EnergyTerm{3 * area / (s_u * s_u * std::pow(s_v, 4)), 1, 2},
                    EnergyTerm{area / std::pow(s_v, 6), 0, 3}};
  }

  [[nodiscard]] ParamDomain domain() const {
    return {u_.knots.front(), u_.knots.back(), v_.knots.front(), v_.knots.back()};
  }

  [[nodiscard]] std::size_t unknowns() const { return unknowns_; }

  [[nodiscard]] std::size_t cells() const { return to_index(u_.spans() * v_.spans()); }

  // The Bezier span (cell, row-major over the spans) that holds parameters uv.
  [[nodiscard]] std::size_t cell_at(const Vec2& uv) const {
    const double u = detail::clamp_param(uv.x(), u_.knots.front(), u_.knots.back());
    const double v = detail::clamp_param(uv.y(), v_.knots.front(), v_.knots.back());
    return to_index(u_.span_at(u) * v_.spans() + v_.span_at(v));
  }

  // The fit for fixed parameters: least squares, plus the energy where data are missing
  // (`smoothing`, relative to the data) and everywhere (`fairing_mm4`, absolute: mm^4 per unit
  // of energy, so that it weighs against the sum of squares in mm^2).
  [[nodiscard]] Result<BSplineSurface> fit(std::span<const Vec3> points,
                                           std::span<const Vec2> params, double smoothing,
                                           double fairing_mm4, int threads) const {
    NormalEquations system = accumulate(points, params, threads);
    if (smoothing > 0) add_smoothing(system, smoothing);
    if (fairing_mm4 > 0) add_energy(system, third_order_, [&](int, int) { return fairing_mm4; });
    return solve(system);
  }

 private:
  struct EnergyTerm {
    double coefficient;
    std::size_t order_u;
    std::size_t order_v;
  };
  using Energy = std::vector<EnergyTerm>;

  [[nodiscard]] std::size_t cell_width() const { return to_index(u_.width() * v_.width()); }

  // Sums the data term over the points in fixed blocks (partial sums added in block order,
  // so the result does not depend on the thread count).
  [[nodiscard]] NormalEquations accumulate(std::span<const Vec3> points,
                                           std::span<const Vec2> params, int threads) const {
    constexpr std::size_t kMaxBlocks = 16;
    constexpr std::size_t kPointsPerBlock = 4096;
    constexpr std::size_t kMaxPartialDoubles = std::size_t{1} << 23;  // 64 MB of partials
    const std::size_t w = cell_width();
    const std::size_t partial_doubles = cells() * w * (w + 3);
    const std::size_t by_memory = std::max<std::size_t>(1, kMaxPartialDoubles / partial_doubles);
    const std::size_t blocks = std::clamp((points.size() + kPointsPerBlock - 1) / kPointsPerBlock,
                                          std::size_t{1}, std::min(kMaxBlocks, by_memory));
    std::vector<CellSums> partial(blocks, CellSums(cells(), false, w));
    for_each_block(blocks, threads, [&](std::size_t b) {
      const std::size_t begin = points.size() * b / blocks;
      const std::size_t end = points.size() * (b + 1) / blocks;
      for (std::size_t i = begin; i < end; ++i) add_point(partial[b], points[i], params[i]);
    });
    // In block order, from zero (0 + x is x: the same sums as adding the blocks to the first).
    CellSums total(cells(), true, w);
    for (const CellSums& sums : partial) total.add(sums, w);
    return to_band(total);
  }

  void add_point(CellSums& sums, const Vec3& point, const Vec2& uv) const {
    const double u = detail::clamp_param(uv.x(), u_.knots.front(), u_.knots.back());
    const double v = detail::clamp_param(uv.y(), v_.knots.front(), v_.knots.back());
    const int eu = u_.span_at(u);
    const int ev = v_.span_at(v);
    // Not zero-filled: only the first p+1, q+1 and (p+1)(q+1) entries are used, all written.
    std::array<double, kMaxDegree + 1> bu;
    std::array<double, kMaxDegree + 1> bv;
    std::array<double, (kMaxDegree + 1) * (kMaxDegree + 1)> product;
    u_.values(eu, u, bu.data());
    v_.values(ev, v, bv.data());
    const std::size_t wu = to_index(u_.width());
    const std::size_t wv = to_index(v_.width());
    const std::size_t w = wu * wv;
    for (std::size_t a = 0; a < wu; ++a) {
      for (std::size_t c = 0; c < wv; ++c) product[a * wv + c] = bu[a] * bv[c];
    }
    const std::size_t slot = sums.slot(to_index(eu * v_.spans() + ev), w);
    const bool upper_u = 2 * u > u_.breaks[to_index(eu)] + u_.breaks[to_index(eu) + 1];
    const bool upper_v = 2 * v > v_.breaks[to_index(ev)] + v_.breaks[to_index(ev) + 1];
    sums.points[4 * slot + (upper_u ? 2 : 0) + (upper_v ? 1 : 0)] += 1;
    double* matrix = sums.matrix.data() + slot * w * w;
    Vec3* rhs = sums.rhs.data() + slot * w;
    for (std::size_t l = 0; l < w; ++l) {
      const double bl = product[l];
      rhs[l] += bl * point;
      double* row = matrix + l * w;
      for (std::size_t m = l; m < w; ++m) row[m] += bl * product[m];
    }
  }

  // Entry (k, k') of the band for local basis (a1, c1) -> (a2, c2) of one cell, k' >= k.
  [[nodiscard]] std::size_t band_offset(std::size_t a1, std::size_t c1, std::size_t a2,
                                        std::size_t c2) const {
    return (a2 - a1 + to_index(u_.degree)) * to_index(band_v_) + to_index(v_.degree) + c2 - c1;
  }

  // The cells' sums in the global band (local order (a, c) row-major follows the global
  // order, so a local upper entry is a global upper entry).
  [[nodiscard]] NormalEquations to_band(const CellSums& sums) const {
    NormalEquations s;
    s.band.assign(unknowns_ * band_width_, 0.0);
    s.rhs.assign(unknowns_, Vec3::Zero());
    s.span_points = sums.points;
    const std::size_t wv = to_index(v_.width());
    const std::size_t w = cell_width();
    const std::size_t nv = to_index(v_.count);
    for (int a = 0; a < u_.spans(); ++a) {
      for (int b = 0; b < v_.spans(); ++b) {
        const std::size_t cell = to_index(a * v_.spans() + b);
        const std::size_t row0 = to_index(u_.first_basis[to_index(a)]);
        const std::size_t col0 = to_index(v_.first_basis[to_index(b)]);
        const double* matrix = sums.matrix.data() + cell * w * w;
        for (std::size_t l = 0; l < w; ++l) {
          const std::size_t k = (row0 + l / wv) * nv + col0 + l % wv;
          s.rhs[k] += sums.rhs[cell * w + l];
          double* row = s.band.data() + k * band_width_;
          for (std::size_t m = l; m < w; ++m) {
            row[band_offset(l / wv, l % wv, m / wv, m % wv)] += matrix[l * w + m];
          }
        }
      }
    }
    return s;
  }

  // The trace of the energy's matrix over the whole domain: its size against the data's.
  [[nodiscard]] double energy_trace(const Energy& energy) const {
    const auto traces = [](const Direction& d) {
      std::array<double, 4> t{};
      const auto w = to_index(d.width());
      for (const auto& g : d.gram)
        for (std::size_t r = 0; r < 4; ++r)
          for (std::size_t a = 0; a < w; ++a) t[r] += g[r][a * w + a];
      return t;
    };
    const std::array<double, 4> tu = traces(u_);
    const std::array<double, 4> tv = traces(v_);
    double sum = 0;
    for (const EnergyTerm& term : energy)
      sum += term.coefficient * tu[term.order_u] * tv[term.order_v];
    return sum;
  }

  // Adds the sum over Bezier spans (a, b) of weight(a, b) times the energy's matrix there.
  void add_energy(NormalEquations& s, const Energy& energy,
                  const std::function<double(int, int)>& weight) const {
    const std::size_t wu = to_index(u_.width());
    const std::size_t wv = to_index(v_.width());
    const std::size_t nv = to_index(v_.count);
    for (int a = 0; a < u_.spans(); ++a) {
      for (int b = 0; b < v_.spans(); ++b) {
        const double w = weight(a, b);
        if (!(w > 0)) continue;
        const auto& gu = u_.gram[to_index(a)];
        const auto& gv = v_.gram[to_index(b)];
        const std::size_t row0 = to_index(u_.first_basis[to_index(a)]);
        const std::size_t col0 = to_index(v_.first_basis[to_index(b)]);
        for (std::size_t a1 = 0; a1 < wu; ++a1) {
          for (std::size_t c1 = 0; c1 < wv; ++c1) {
            double* row = s.band.data() + ((row0 + a1) * nv + col0 + c1) * band_width_;
            for (std::size_t a2 = a1; a2 < wu; ++a2) {
              for (std::size_t c2 = a2 == a1 ? c1 : 0; c2 < wv; ++c2) {
                double value = 0;
                for (const EnergyTerm& term : energy) {
                  value += term.coefficient * gu[term.order_u][a1 * wu + a2] *
                           gv[term.order_v][c1 * wv + c2];
                }
                row[band_offset(a1, c1, a2, c2)] += w * value;
              }
            }
          }
        }
      }
    }
  }

  // Adds lambda * sum_e h_e E_e: E_e the energy on Bezier span e, h_e = 1 on a span
  // without data fading to 0 at 4 (p+1)(q+1) points, lambda = smoothing * (trace of the data
  // term) / (trace of the energy over all spans), so `smoothing` weighs the energy against data
  // of the scan's own density. A span counts as holding as many points as four times its
  // emptiest quarter: points on one line (a single profile across a fine net) cross at most
  // three quarters, so they do not pass for a span the data fix.
  void add_smoothing(NormalEquations& s, double smoothing) const {
    double data_trace = 0;
    for (std::size_t k = 0; k < unknowns_; ++k)
      data_trace += s.band[k * band_width_ + band_width_ / 2];
    const double energy = energy_trace(third_order_);
    if (!(energy > 0) || !(data_trace > 0)) return;
    const double lambda = smoothing * data_trace / energy;
    const double enough = 4.0 * u_.width() * v_.width();
    // A floor keeps the system definite where a span's points still do not fix its shape
    // (two crossing profiles); it is far below anything a fit could see.
    constexpr double kFloor = 1e-12;
    add_energy(s, third_order_, [&](int a, int b) {
      const auto* quarters = s.span_points.data() + 4 * to_index(a * v_.spans() + b);
      const double count = 4.0 * *std::min_element(quarters, quarters + 4);
      return lambda * std::max(kFloor, std::clamp(1.0 - count / enough, 0.0, 1.0));
    });
  }

  [[nodiscard]] Result<BSplineSurface> solve(const NormalEquations& s) const {
    const int nv = v_.count;
    const auto n = static_cast<Eigen::Index>(unknowns_);
    std::vector<Eigen::Triplet<double>> entries;
    entries.reserve(unknowns_ * band_width_);
    for (std::size_t k = 0; k < unknowns_; ++k) {
      const int i = static_cast<int>(k / to_index(nv));
      const int j = static_cast<int>(k % to_index(nv));
      for (int di = 0; di <= u_.degree; ++di) {
        for (int dj = di == 0 ? 0 : -v_.degree; dj <= v_.degree; ++dj) {
          const int i2 = i + di;
          const int j2 = j + dj;
          if (i2 >= u_.count || j2 < 0 || j2 >= nv) continue;
          const double value =
              s.band[k * band_width_ + to_index((di + u_.degree) * band_v_ + dj + v_.degree)];
          if (value == 0) continue;
          const auto row = static_cast<Eigen::Index>(k);
          const auto column = static_cast<Eigen::Index>(i2 * nv + j2);
          entries.emplace_back(row, column, value);
          if (column != row) entries.emplace_back(column, row, value);
        }
      }
    }
    Eigen::SparseMatrix<double> matrix(n, n);
    matrix.setFromTriplets(entries.begin(), entries.end());
    Eigen::MatrixX3d rhs(n, 3);
    for (Eigen::Index k = 0; k < n; ++k)
      rhs.row(k) = s.rhs[static_cast<std::size_t>(k)].transpose();
    const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(matrix);
    const auto not_determined = [&] {
      return fit_error("the points do not determine the ", u_.count, " x ", nv,
                       " control net (too few of them spread over the surface; add smoothing "
                       "or use a smaller net)");
    };
    if (ldlt.info() != Eigen::Success) return not_determined();
    const Eigen::VectorXd pivots = ldlt.vectorD();
    if (!(pivots.minCoeff() > 1e-14 * pivots.cwiseAbs().maxCoeff())) return not_determined();
    const Eigen::MatrixX3d solution = ldlt.solve(rhs);
    if (!solution.allFinite()) return not_determined();
    std::vector<Vec3> net(unknowns_);
    for (Eigen::Index k = 0; k < n; ++k)
      net[static_cast<std::size_t>(k)] = solution.row(k).transpose();
    return BSplineSurface(u_.degree, v_.degree, u_.knots, v_.knots, u_.count, v_.count,
                          std::move(net));
  }

  Direction u_;
  Direction v_;
  int band_u_ = 0;
  int band_v_ = 0;
  std::size_t unknowns_ = 0;
  std::size_t band_width_ = 0;
  Energy third_order_;
};

// mm per unit of u and of v: the linear part of the map from parameters to points (least
// squares p ~ p0 + a u + b v gives |a|, |b|).
std::pair<double, double> parameter_scale(std::span<const Vec3> points,
                                          std::span<const Vec2> params) {
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d rhs = Eigen::Matrix3d::Zero();
  const Vec2 mean_uv = [&] {
    Vec2 m = Vec2::Zero();
    for (const Vec2& uv : params) m += uv;
    return Vec2(m / static_cast<double>(params.size()));
  }();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d basis(1.0, params[i].x() - mean_uv.x(), params[i].y() - mean_uv.y());
    normal.noalias() += basis * basis.transpose();
    rhs.noalias() += basis * points[i].transpose();
  }
  const Eigen::Matrix3d coefficients = normal.ldlt().solve(rhs);
  const double s_u = coefficients.row(1).norm();
  const double s_v = coefficients.row(2).norm();
  const double fallback = std::max({s_u, s_v, 1.0});
  return {std::isfinite(s_u) && s_u > 0 ? s_u : fallback,
          std::isfinite(s_v) && s_v > 0 ? s_v : fallback};
}

// The layout's problems as an error, or the two directions of the net.
Result<std::pair<Direction, Direction>> layout_of(const SurfaceFitOptions& o) {
  constexpr long long kMaxUnknowns = 250000;
  if (static_cast<long long>(o.ctrl_u) * o.ctrl_v > kMaxUnknowns) {
    return fit_error("control net ", o.ctrl_u, " x ", o.ctrl_v, " is larger than ", kMaxUnknowns,
                     " control points");
  }
  const bool sizes_ok = o.degree_u >= 1 && o.degree_u <= kMaxDegree && o.degree_v >= 1 &&
                        o.degree_v <= kMaxDegree && o.ctrl_u > o.degree_u && o.ctrl_v > o.degree_v;
  std::vector<double> ku = o.knots_u  ? *o.knots_u
                           : sizes_ok ? uniform_clamped_knots(o.degree_u, o.ctrl_u)
                                      : std::vector<double>{};
  std::vector<double> kv = o.knots_v  ? *o.knots_v
                           : sizes_ok ? uniform_clamped_knots(o.degree_v, o.ctrl_v)
                                      : std::vector<double>{};
  const std::size_t net =
      o.ctrl_u > 0 && o.ctrl_v > 0 ? to_index(o.ctrl_u) * to_index(o.ctrl_v) : 0;
  const auto problem = BSplineSurface::check_definition(
      o.degree_u, o.degree_v, ku, kv, o.ctrl_u, o.ctrl_v, std::vector<Vec3>(net, Vec3::Zero()), {});
  if (problem) return fit_error(*problem);
  return std::pair{make_direction(o.degree_u, o.ctrl_u, std::move(ku)),
                   make_direction(o.degree_v, o.ctrl_v, std::move(kv))};
}

// The footpoint of p on the boundary curve of `solver`'s surface where `pin` holds u or v (or
// the corner, when it holds both): Newton along the free parameter from `uv`.
Footpoint held_footpoint(const FootpointSolver& solver, const ParamDomain& d, const Vec3& p,
                         Vec2 uv, std::uint8_t pin) {
  if (pin & kUMin) uv.x() = d.u_min;
  if (pin & kUMax) uv.x() = d.u_max;
  if (pin & kVMin) uv.y() = d.v_min;
  if (pin & kVMax) uv.y() = d.v_max;
  const bool free_u = (pin & (kUMin | kUMax)) == 0;
  const bool free_v = (pin & (kVMin | kVMax)) == 0;
  const double lo = free_u ? d.u_min : d.v_min;
  const double hi = free_u ? d.u_max : d.v_max;
  double& t = free_u ? uv.x() : uv.y();
  SurfaceDerivatives s = solver.derivatives(uv.x(), uv.y());
  if (free_u || free_v) {
    for (int iteration = 0; iteration < 30; ++iteration) {
      const Vec3 r = s.point - p;
      const Vec3& tangent = free_u ? s.du : s.dv;
      const Vec3& curvature = free_u ? s.duu : s.dvv;
      const double gradient = r.dot(tangent);
      double hessian = tangent.squaredNorm() + r.dot(curvature);
      if (!(hessian > 0)) hessian = tangent.squaredNorm();
      if (!(hessian > 0)) break;
      double step = -gradient / hessian;
      const double f = r.squaredNorm();
      bool accepted = false;
      for (int halving = 0; halving < 30 && !accepted; ++halving, step *= 0.5) {
        const double trial = std::clamp(t + step, lo, hi);
        if (trial == t) break;
        const SurfaceDerivatives ts =
            solver.derivatives(free_u ? trial : uv.x(), free_u ? uv.y() : trial);
        if ((ts.point - p).squaredNorm() <= f) {
          accepted = true;
          const double moved_mm = std::abs(trial - t) * tangent.norm();
          t = trial;
          s = ts;
          if (moved_mm < 1e-9) iteration = 30;
        }
      }
      if (!accepted) break;
    }
  }
  Footpoint fp;
  fp.u = uv.x();
  fp.v = uv.y();
  fp.point = s.point;
  fp.distance_mm = (s.point - p).norm();
  return fp;
}

// Footpoints of all points on `surface`, warm from their current parameters, which they
// replace; returns the distances. Points with a pin get their footpoint on the edge that holds
// them. `step_tolerance_mm` as FootpointSolver::project: a correction step needs no last
// digit (a footpoint off by e along the surface changes the distance by about e^2 / distance);
// the reported residual takes every point free, at full precision (0).
std::vector<double> project(const BSplineSurface& surface, std::span<const Vec3> points,
                            Parameters& params, int threads, double step_tolerance_mm) {
  const FootpointSolver solver(surface);
  const ParamDomain domain = surface.domain();
  std::vector<double> distance_mm(points.size());
  parallel_for_chunks(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const std::uint8_t pin = params.pin(i);
      const Footpoint fp = pin == kFree
                               ? solver.project(points[i], params.uv[i], step_tolerance_mm)
                               : held_footpoint(solver, domain, points[i], params.uv[i], pin);
      params.uv[i] = Vec2(fp.u, fp.v);
      distance_mm[i] = fp.distance_mm;
    }
  });
  return distance_mm;
}

// Newton's step for the footpoint of p on the surface from (u, v), where S and its
// derivatives there are `d`, when it is a safe shortcut for the search: the step (a, b) lands
// within about 1.5 |Q| of the footpoint, Q = S_uu a^2 + 2 S_uv a b + S_vv b^2 the second-order
// term of S along it (Newton's error is quadratic in the step); on fits of noisy scans of the
// sample plate the error reached 8 |Q| (third derivatives), hence the margin. Nothing when
// that bound exceeds kStepToleranceMm, the Hessian is not positive or the step would leave
// the domain (the search holds parameters on the edges). It is the first step the search
// (FootpointSolver) takes from there too: where the search stops after it, the two agree to
// the last bit, and the shortcut saves the evaluation that tells the search to stop.
std::optional<Vec2> safe_newton_step(const SurfaceDerivatives& d, const Vec3& p, const Vec2& uv,
                                     const ParamDomain& domain) {
  constexpr double kErrorPerQ = 8.0;
  const Vec3 r = d.point - p;
  const double gu = r.dot(d.du);
  const double gv = r.dot(d.dv);
  const double huu = d.du.squaredNorm() + r.dot(d.duu);
  const double huv = d.du.dot(d.dv) + r.dot(d.duv);
  const double hvv = d.dv.squaredNorm() + r.dot(d.dvv);
  const double det = huu * hvv - huv * huv;
  if (!(huu > 0 && det > 0)) return std::nullopt;
  const double a = (-gu * hvv + gv * huv) / det;
  const double b = (gu * huv - gv * huu) / det;
  const Vec2 next(uv.x() + a, uv.y() + b);
  if (!(next.x() >= domain.u_min && next.x() <= domain.u_max && next.y() >= domain.v_min &&
        next.y() <= domain.v_max)) {
    return std::nullopt;
  }
  const Vec3 q = d.duu * (a * a) + d.duv * (2 * a * b) + d.dvv * (b * b);
  if (!(kErrorPerQ * q.norm() <= kStepToleranceMm)) return std::nullopt;
  return next;
}

// The correction step of the points that `done` does not mark (all free) onto `surface`:
// their parameters become their footpoints there, to kStepToleranceMm, as project() gives
// them, but where one Newton step from the current parameters is enough (safe_newton_step,
// if `newton_shortcut`) it costs one evaluation of the surface instead of the search's two.
void correct_rest(const BSplineSurface& surface, std::span<const Vec3> points, Parameters& params,
                  std::span<const std::uint8_t> done, bool newton_shortcut, int threads) {
  const FootpointSolver solver(surface);
  const ParamDomain domain = surface.domain();
  parallel_for_chunks(points.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      if (done[i] != 0) continue;
      Vec2& uv = params.uv[i];
      uv = Vec2(std::clamp(uv.x(), domain.u_min, domain.u_max),
                std::clamp(uv.y(), domain.v_min, domain.v_max));
      const auto step = newton_shortcut ? safe_newton_step(solver.derivatives(uv.x(), uv.y()),
                                                           points[i], uv, domain)
                                        : std::nullopt;
      if (step) {
        uv = *step;
      } else {
        const Footpoint fp = solver.project(points[i], uv, kStepToleranceMm);
        uv = Vec2(fp.u, fp.v);
      }
    }
  });
}

struct Residual {
  double sum_sq_mm2 = 0;
  double max_mm = 0;
};

Residual residual_of(const std::vector<double>& distance_mm) {
  Residual r;
  for (const double d : distance_mm) {
    r.sum_sq_mm2 += d * d;
    r.max_mm = std::max(r.max_mm, d);
  }
  return r;
}

// What parameter correction needs besides the points.
struct Correction {
  const LeastSquares* least_squares = nullptr;
  double smoothing = 0;
  double fairing = 0;    // SurfaceFitOptions::fairing
  double area_mm2 = 0;   // of the plate, for the fairing weight
  double tolerance = 0;  // SurfaceFitOptions::correction_tolerance
  int max_fits = 1;
  bool newton_shortcut = true;  // SurfaceFitOptions::newton_shortcut
  int threads = 0;
};

struct Corrected {
  BSplineSurface surface;
  Residual residual;
  double noise_variance_mm2 = 0;  // sigma^2 as the last fit's residuals show it
  int fits = 0;
};

// Parameter correction: fit, re-project the points on the fit (warm from their last
// parameters), refit, until a fit lowers the sum of squared residuals by less than
// `tolerance` times the noise the fit itself carries (sigma^2 x control points: what is left
// is well below the fit's own noise) or after max_fits fits. The first fit has no fairing; its
// residuals give sigma, and every later fit weighs the fairing with the sigma of the fit
// before. Leaves `params` at the footpoints on the returned surface.
Result<Corrected> correct(const Correction& c, std::span<const Vec3> points, Parameters& params) {
  const double unknowns = static_cast<double>(c.least_squares->unknowns());
  const double dof = std::max(1.0, static_cast<double>(points.size()) - unknowns);
  std::optional<Corrected> last;
  double fairing_mm4 = 0;
  for (int fit = 1; fit <= c.max_fits; ++fit) {
    auto surface = c.least_squares->fit(points, params.uv, c.smoothing, fairing_mm4, c.threads);
    if (!surface) return tl::unexpected(surface.error());
    const Residual residual =
        residual_of(project(*surface, points, params, c.threads, kStepToleranceMm));
    const double noise_variance = residual.sum_sq_mm2 / dof;
    const bool settled =
        last && fit > 2 &&
        last->residual.sum_sq_mm2 - residual.sum_sq_mm2 < c.tolerance * noise_variance * unknowns;
    last = Corrected{std::move(*surface), residual, noise_variance, fit};
    if (settled) break;
    fairing_mm4 = c.fairing * noise_variance * c.area_mm2;
  }
  return std::move(*last);
}

// About `count` of the n points, marked 1: those whose index hashes below the share count / n
// (Fibonacci hashing: a fixed, evenly spread subset that no row length of an organised scan
// can alias with), and every point that is held on the outline.
std::vector<std::uint8_t> spread_subset(const Parameters& params, std::size_t count) {
  const std::size_t n = params.uv.size();
  std::vector<std::uint8_t> chosen(n, 0);
  const double share = static_cast<double>(count) / static_cast<double>(n);
  const auto threshold = static_cast<std::uint64_t>(share * 18446744073709551615.0);
  for (std::size_t i = 0; i < n; ++i) {
    if (static_cast<std::uint64_t>(i) * 11400714819323198485ULL < threshold ||
        params.pin(i) != kFree) {
      chosen[i] = 1;
    }
  }
  return chosen;
}

// Each point's place when the points are grouped by the Bezier span their parameters fall in
// (spans in row-major order, points in input order within a span): a pass over the points in
// that order finds each span's data in cache and its span searches predicted, where a
// scattered scan would jump across the surface from one point to the next.
std::vector<std::size_t> span_positions(const LeastSquares& least_squares, std::span<const Vec2> uv,
                                        int threads) {
  std::vector<std::size_t> position(uv.size());
  parallel_for_chunks(uv.size(), threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) position[i] = least_squares.cell_at(uv[i]);
  });
  std::vector<std::size_t> next(least_squares.cells() + 1, 0);
  for (const std::size_t cell : position) ++next[cell + 1];
  for (std::size_t c = 1; c < next.size(); ++c) next[c] += next[c - 1];
  for (std::size_t& at : position) at = next[at]++;
  return position;
}

// Corrections of a large scan on the points `in_subset` marks (see spread_subset: as many as
// fix the net many times over, every held point among them), then one fit of all points. The
// subset's fit is within its noise of the full one, so the footpoints on it are as good
// parameters for the full fit as the full fit's own (a footpoint moves with the surface's
// slope change, second order in that noise). Leaves `params` at those footpoints (not on the
// returned surface).
Result<Corrected> correct_on_subset(const Correction& c, std::span<const Vec3> points,
                                    Parameters& params, std::span<const std::uint8_t> in_subset) {
  std::vector<std::size_t> subset;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (in_subset[i] != 0) subset.push_back(i);
  }
  std::vector<Vec3> subset_points;
  Parameters subset_params;
  subset_points.reserve(subset.size());
  subset_params.uv.reserve(subset.size());
  for (const std::size_t i : subset) {
    subset_points.push_back(points[i]);
    subset_params.uv.push_back(params.uv[i]);
    if (!params.pins.empty()) subset_params.pins.push_back(params.pins[i]);
  }
  auto coarse = correct(c, subset_points, subset_params);
  if (!coarse) return coarse;
  // The subset is at its footpoints on the coarse fit already, and holds every held point.
  for (std::size_t k = 0; k < subset.size(); ++k) params.uv[subset[k]] = subset_params.uv[k];
  correct_rest(coarse->surface, points, params, in_subset, c.newton_shortcut, c.threads);
  const double fairing_mm4 = c.fairing * coarse->noise_variance_mm2 * c.area_mm2;
  auto surface = c.least_squares->fit(points, params.uv, c.smoothing, fairing_mm4, c.threads);
  if (!surface) return tl::unexpected(surface.error());
  return Corrected{std::move(*surface), {}, coarse->noise_variance_mm2, coarse->fits + 1};
}

// A scan of more than 2 x subset_size points: corrected on a subset and fitted whole
// (correct_on_subset), worked on as a copy sorted by span (span_positions). Returns the fit
// and each point's distance to it at its exact footpoint, which `params` become (all free, in
// input order).
Result<std::pair<Corrected, std::vector<double>>> fit_large_scan(const Correction& c,
                                                                 std::span<const Vec3> points,
                                                                 Parameters& params,
                                                                 std::size_t subset_size) {
  const std::vector<std::uint8_t> chosen = spread_subset(params, subset_size);
  const std::vector<std::size_t> position = span_positions(*c.least_squares, params.uv, c.threads);
  // Gathered by scattering: the reads go in order, the writes of each span advance in step.
  std::vector<Vec3> sorted_points(points.size());
  Parameters sorted;
  sorted.uv.resize(points.size());
  std::vector<std::uint8_t> sorted_chosen(points.size());
  if (!params.pins.empty()) sorted.pins.resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    sorted_points[position[i]] = points[i];
    sorted.uv[position[i]] = params.uv[i];
    sorted_chosen[position[i]] = chosen[i];
    if (!params.pins.empty()) sorted.pins[position[i]] = params.pins[i];
  }
  auto corrected = correct_on_subset(c, sorted_points, sorted, sorted_chosen);
  if (!corrected) return tl::unexpected(corrected.error());
  sorted.pins.clear();
  const std::vector<double> sorted_distance_mm =
      project(corrected->surface, sorted_points, sorted, c.threads, 0.0);
  std::vector<double> distance_mm(points.size());
  params.pins.clear();
  parallel_for_chunks(points.size(), c.threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      distance_mm[i] = sorted_distance_mm[position[i]];
      params.uv[i] = sorted.uv[position[i]];
    }
  });
  return std::pair{std::move(*corrected), std::move(distance_mm)};
}

}  // namespace

const char* to_string(Parameterization parameterization) {
  switch (parameterization) {
    case Parameterization::automatic:
      return "automatic";
    case Parameterization::chordal:
      return "chordal";
    case Parameterization::base_surface:
      return "base-surface";
  }
  return "automatic";
}

SurfaceFitOptions SurfaceFitOptions::like(const BSplineSurface& layout) {
  SurfaceFitOptions o;
  o.ctrl_u = layout.count_u();
  o.ctrl_v = layout.count_v();
  o.degree_u = layout.degree_u();
  o.degree_v = layout.degree_v();
  o.knots_u = layout.knots_u();
  o.knots_v = layout.knots_v();
  return o;
}

std::optional<std::vector<std::size_t>> find_profiles(std::span<const Vec3> points) {
  for (const Vec3& p : points) {
    if (!p.allFinite()) return std::nullopt;
  }
  if (points.size() < 12) return std::nullopt;
  const auto frame = best_fit_plane(points);
  if (!frame) return std::nullopt;
  return profiles_in_plane(points, *frame);
}

Result<SurfaceFitResult> fit_surface(std::span<const Vec3> points,
                                     const SurfaceFitOptions& options) {
  auto layout = layout_of(options);
  if (!layout) return tl::unexpected(layout.error());
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) return fit_error("point ", i, " is not finite");
  }
  const std::size_t unknowns = to_index(options.ctrl_u) * to_index(options.ctrl_v);
  if (points.size() < unknowns) {
    return fit_error(points.size(), " points cannot determine a ", options.ctrl_u, " x ",
                     options.ctrl_v, " control net (need at least ", unknowns, ")");
  }
  if (!(options.smoothing >= 0) || !std::isfinite(options.smoothing)) {
    return fit_error("smoothing ", options.smoothing, " is not a weight >= 0");
  }
  if (!(options.fairing >= 0) || !std::isfinite(options.fairing)) {
    return fit_error("fairing ", options.fairing, " is not a weight >= 0");
  }
  if (!(options.correction_tolerance >= 0)) {
    return fit_error("correction_tolerance ", options.correction_tolerance, " is not >= 0");
  }
  if (options.max_corrections < 1) {
    return fit_error("max_corrections ", options.max_corrections, " allows no fit");
  }
  const auto frame = best_fit_plane(points);
  if (!frame) return tl::unexpected(frame.error());

  LeastSquares least_squares(std::move(layout->first), std::move(layout->second));
  const ParamDomain domain = least_squares.domain();

  Parameters params;
  std::optional<std::vector<std::size_t>> profiles;
  if (options.parameterization != Parameterization::base_surface) {
    profiles = profiles_in_plane(points, *frame);
  }
  if (options.parameterization == Parameterization::chordal && !profiles) {
    return fit_error(
        "chordal parameterisation needs the points as profiles (rows of a scan in "
        "order); these are not (use automatic or base-surface)");
  }
  if (profiles) {
    params = chordal_parameters(points, *profiles, *frame, domain);
  } else if (options.base_surface != nullptr) {
    params = base_surface_parameters(points, *options.base_surface, domain, options.threads);
  } else {
    params = plane_parameters(points, *frame, domain, options.threads);
  }
  const auto [s_u, s_v] = parameter_scale(points, params.uv);
  least_squares.set_scale(s_u, s_v);

  Correction correction;
  correction.least_squares = &least_squares;
  correction.smoothing = options.smoothing;
  correction.fairing = options.fairing;
  correction.area_mm2 = s_u * s_v * (domain.u_max - domain.u_min) * (domain.v_max - domain.v_min);
  correction.tolerance = options.correction_tolerance;
  correction.max_fits = options.max_corrections;
  correction.newton_shortcut = options.newton_shortcut;
  correction.threads = options.threads;

  // Scans larger than twice the subset: see fit_large_scan.
  const std::size_t subset_size =
      std::max<std::size_t>(kMinSubset, kSubsetPerControlPoint * least_squares.unknowns());
  std::optional<Corrected> corrected;
  std::vector<double> distance_mm;
  if (points.size() <= 2 * subset_size) {
    auto whole = correct(correction, points, params);
    if (!whole) return tl::unexpected(whole.error());
    corrected = std::move(*whole);
    // The reported residual: exact footpoints on the final surface, every point free.
    params.pins.clear();
    distance_mm = project(corrected->surface, points, params, options.threads, 0.0);
  } else {
    auto large = fit_large_scan(correction, points, params, subset_size);
    if (!large) return tl::unexpected(large.error());
    corrected = std::move(large->first);
    distance_mm = std::move(large->second);
  }
  const Residual residual = residual_of(distance_mm);
  return SurfaceFitResult{corrected->surface,
                          residual.max_mm,
                          std::sqrt(residual.sum_sq_mm2 / static_cast<double>(points.size())),
                          corrected->fits,
                          profiles ? Parameterization::chordal : Parameterization::base_surface,
                          profiles ? profiles->size() : 0,
                          std::move(params.uv)};
}

}  // namespace hullform::geometry
