#include "streamlines.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>

namespace hullform::forming {
namespace {

using geometry::Vec3;

constexpr double kMaxStepTurnRad = 0.785;  // 45° in one step: the field is singular there

struct Evaluated {
  LocalFrame frame;
  FamilyNeed need;
};

class Tracer {
 public:
  Tracer(const FieldSampler& sampler, const FamilySpec& spec, const TraceOptions& options)
      : sampler_(sampler),
        spec_(spec),
        options_(options),
        hash_(std::max(spec.min_spacing_mm * 0.5, 1.0), sampler.field().up_plate) {}

  std::vector<Streamline> run() {
    std::vector<GridPoint> starts = start_points();
    std::deque<GridPoint> queue;
    std::size_t next_start = 0;
    for (;;) {
      if (queue.empty()) {
        // The middle of the mask first; later starts reach parts no seed has reached.
        while (next_start < starts.size() && !valid_seed(starts[next_start])) ++next_start;
        if (next_start == starts.size()) break;
        queue.push_back(starts[next_start++]);
      }
      const GridPoint seed = queue.front();
      queue.pop_front();
      if (!valid_seed(seed)) continue;
      Streamline line = trace_from(seed);
      if (line.length_mm() < options_.min_length_mm) continue;
      add(line);
      for (const GridPoint& candidate : seeds_beside(lines_.back())) queue.push_back(candidate);
    }
    measure_served();
    return std::move(lines_);
  }

 private:
  // === Field access

  std::optional<Evaluated> evaluate(const GridPoint& uv) const {
    auto frame = sampler_.frame(uv);
    if (!frame) return std::nullopt;
    Evaluated out{*frame, spec_.sample(uv, *frame)};
    return out;
  }

  // Inside the usable cells and the family's mask (the served region ignores the margin).
  bool in_mask(const std::optional<Evaluated>& e) const {
    return e && e->need.need >= spec_.threshold && e->need.across.squaredNorm() > 0.5;
  }

  bool in_trace_region(const GridPoint& uv, const std::optional<Evaluated>& e) const {
    return in_mask(e) && sampler_.edge_distance_mm(uv, e->frame) >= options_.edge_margin_mm;
  }

  static Vec3 line_tangent(const Evaluated& e, const Vec3& orient) {
    Vec3 t = e.frame.normal.cross(e.need.across).normalized();
    if (orient.squaredNorm() > 0.0 && t.dot(orient) < 0.0) t = -t;
    return t;
  }

  LineSample make_sample(const GridPoint& uv, const Evaluated& e, const Vec3& tangent,
                         double arc) const {
    LineSample s;
    s.uv = uv;
    s.position = e.frame.position;
    s.normal = e.frame.normal;
    s.tangent = tangent;
    s.across = tangent.cross(e.frame.normal).normalized();  // the family's direction, ±
    s.arc_mm = arc;
    s.need = e.need.need;
    s.bending_limit = e.need.bending_limit;
    s.spacing_mm = spec_.spacing(e.need.need);
    return s;
  }

  // === Seeds

  std::vector<GridPoint> start_points() const {
    std::vector<std::pair<GridPoint, Vec3>> mask;
    Vec3 centroid = Vec3::Zero();
    for (int i = 0; i < sampler_.rows(); ++i) {
      for (int j = 0; j < sampler_.cols(); ++j) {
        const GridPoint uv(i, j);
        const auto e = evaluate(uv);
        if (!in_trace_region(uv, e)) continue;
        mask.emplace_back(uv, e->frame.position);
        centroid += e->frame.position;
      }
    }
    std::vector<GridPoint> out;
    if (mask.empty()) return out;
    centroid /= static_cast<double>(mask.size());
    std::stable_sort(mask.begin(), mask.end(), [&](const auto& a, const auto& b) {
      return (a.second - centroid).squaredNorm() < (b.second - centroid).squaredNorm();
    });
    // Start exactly at the centroid when it lies in the mask (symmetric line placement).
    const auto nearest = evaluate(mask.front().first);
    const Vec3 offset = centroid - nearest->frame.position;
    const Vec3 tangential = offset - offset.dot(nearest->frame.normal) * nearest->frame.normal;
    if (auto uv = sampler_.move(mask.front().first, tangential, 4)) {
      if (in_trace_region(*uv, evaluate(*uv))) out.push_back(*uv);
    }
    for (const auto& m : mask) out.push_back(m.first);
    return out;
  }

  bool valid_seed(const GridPoint& uv) const {
    const auto e = evaluate(uv);
    if (!in_trace_region(uv, e)) return false;
    const double separation = spec_.spacing(e->need.need);
    return nearest_other(e->frame.position, separation, -1) >= 0.99 * separation;
  }

  std::vector<GridPoint> seeds_beside(const Streamline& line) const {
    std::vector<GridPoint> out;
    double last_arc = -std::numeric_limits<double>::infinity();
    for (const LineSample& s : line.samples) {
      if (s.arc_mm - last_arc < 0.25 * s.spacing_mm) continue;
      last_arc = s.arc_mm;
      const int substeps =
          std::max(1, static_cast<int>(std::ceil(s.spacing_mm / options_.step_mm)));
      for (const double side : {1.0, -1.0}) {
        if (auto uv = sampler_.move(s.uv, side * s.spacing_mm * s.across, substeps)) {
          out.push_back(*uv);
        }
      }
    }
    return out;
  }

  // === Tracing

  // Distance from p to the nearest sample of a line other than `skip_line`, looked for up to
  // `radius` (infinity when none is that close).
  double nearest_other(const Vec3& p, double radius, int skip_line) const {
    double best = std::numeric_limits<double>::infinity();
    hash_.near(p, radius, [&](int id) {
      const auto [line, k] = ids_[static_cast<std::size_t>(id)];
      if (line == skip_line) return;
      const double d = (lines_[static_cast<std::size_t>(line)].samples[k].position - p).norm();
      best = std::min(best, d);
    });
    return best;
  }

  // The largest fraction t of the Euler step that stays in the trace region.
  std::optional<std::pair<GridPoint, Evaluated>> last_inside(const GridPoint& uv,
                                                             const Vec3& step) const {
    double lo = 0.0;
    double hi = 1.0;
    std::optional<std::pair<GridPoint, Evaluated>> best;
    for (int k = 0; k < 12; ++k) {
      const double mid = 0.5 * (lo + hi);
      const auto moved = sampler_.move(uv, mid * step);
      const auto e = moved ? evaluate(*moved) : std::nullopt;
      if (moved && in_trace_region(*moved, e)) {
        lo = mid;
        best.emplace(*moved, *e);
      } else {
        hi = mid;
      }
    }
    if (lo * step.norm() < 0.5) return std::nullopt;
    return best;
  }

  // One direction from the seed; the returned samples exclude the seed.
  std::vector<LineSample> trace_direction(const GridPoint& seed, const Evaluated& seed_eval,
                                          const Vec3& start_tangent,
                                          const std::vector<LineSample>& own) const {
    std::vector<LineSample> out;
    GridPoint uv = seed;
    Vec3 tangent = start_tangent;
    Evaluated here = seed_eval;
    double arc = 0.0;
    const double h = options_.step_mm;
    // Closing on itself: back near a sample that is far away along the line. `own` holds
    // the samples traced from the seed the other way.
    const auto own_loop = [&](const Vec3& p, double arc_here, double sep) {
      const double radius = options_.test_fraction * sep;
      for (const LineSample& s : own) {
        if (arc_here + s.arc_mm > 2.0 * sep && (s.position - p).norm() < radius) return true;
      }
      for (const LineSample& s : out) {
        if (arc_here - s.arc_mm > 2.0 * sep && (s.position - p).norm() < radius) return true;
      }
      return false;
    };
    // Bounded in steps too, so a step that makes no progress cannot loop forever.
    const int max_steps = static_cast<int>(2.0 * options_.max_length_mm / h) + 16;
    for (int steps = 0; arc < options_.max_length_mm && steps < max_steps; ++steps) {
      const Vec3 t0 = line_tangent(here, tangent);
      const auto mid_uv = sampler_.move(uv, 0.5 * h * t0);
      const auto mid = mid_uv ? evaluate(*mid_uv) : std::nullopt;
      std::optional<GridPoint> next_uv;
      std::optional<Evaluated> next;
      Vec3 t_step = t0;
      if (mid && in_mask(mid)) {
        t_step = line_tangent(*mid, t0);
        next_uv = sampler_.move(uv, h * t_step);
        if (next_uv) next = evaluate(*next_uv);
      }
      if (!next_uv || !in_trace_region(*next_uv, next)) {
        // Clip exactly where the line leaves the mask or reaches the edge margin.
        if (auto last = last_inside(uv, h * t0)) {
          const double d = (last->second.frame.position - here.frame.position).norm();
          out.push_back(make_sample(last->first, last->second, t0, arc + d));
        }
        break;
      }
      if (t_step.dot(tangent) < std::cos(kMaxStepTurnRad)) break;  // a singularity
      const double sep = spec_.spacing(next->need.need);
      if (nearest_other(next->frame.position, options_.test_fraction * sep, -1) <
          options_.test_fraction * sep) {
        break;
      }
      const double next_arc = arc + (next->frame.position - here.frame.position).norm();
      if (own_loop(next->frame.position, next_arc, sep)) break;
      arc = next_arc;
      tangent = line_tangent(*next, t_step);
      out.push_back(make_sample(*next_uv, *next, tangent, arc));
      uv = *next_uv;
      here = *next;
    }
    return out;
  }

  Streamline trace_from(const GridPoint& seed) const {
    const Evaluated e = *evaluate(seed);
    const Vec3 t = line_tangent(e, Vec3::Zero());
    const std::vector<LineSample> forward = trace_direction(seed, e, t, {});
    const std::vector<LineSample> backward = trace_direction(seed, e, -t, forward);
    Streamline line;
    line.samples.reserve(forward.size() + backward.size() + 1);
    for (auto it = backward.rbegin(); it != backward.rend(); ++it) {
      LineSample s = *it;
      s.tangent = -s.tangent;
      s.across = s.tangent.cross(s.normal).normalized();
      line.samples.push_back(s);
    }
    line.samples.push_back(make_sample(seed, e, t, 0.0));
    for (const LineSample& s : forward) line.samples.push_back(s);
    // Arc lengths from the start.
    double arc = 0.0;
    for (std::size_t k = 0; k < line.samples.size(); ++k) {
      if (k > 0) arc += (line.samples[k].position - line.samples[k - 1].position).norm();
      line.samples[k].arc_mm = arc;
    }
    return line;
  }

  void add(const Streamline& line) {
    const int id_line = static_cast<int>(lines_.size());
    lines_.push_back(line);
    for (std::size_t k = 0; k < line.samples.size(); ++k) {
      hash_.insert(line.samples[k].position, static_cast<int>(ids_.size()));
      ids_.emplace_back(id_line, k);
    }
  }

  // === Served widths

  // Distance across from sample s, on one side, to the neighbouring line's crossing.
  double neighbour_gap(int line_id, const LineSample& s, double side) const {
    double best = std::numeric_limits<double>::infinity();
    hash_.near(s.position, 2.0 * s.spacing_mm + options_.step_mm, [&](int id) {
      const auto [line, k] = ids_[static_cast<std::size_t>(id)];
      if (line == line_id) return;
      const auto& other = lines_[static_cast<std::size_t>(line)].samples;
      for (const std::size_t a : {k == 0 ? k : k - 1, k}) {
        const std::size_t b = a + 1;
        if (b >= other.size()) continue;
        const Vec3 pa = other[a].position - s.position;
        const Vec3 pb = other[b].position - s.position;
        const double ta = pa.dot(s.tangent);
        const double tb = pb.dot(s.tangent);
        if (ta * tb > 0.0 || ta == tb) continue;
        const double oa = pa.dot(s.across);
        const double ob = pb.dot(s.across);
        const double o = oa + (ob - oa) * ta / (ta - tb);
        if (o * side > 0.0) best = std::min(best, std::abs(o));
      }
      // A neighbour ending level with this sample still bounds it.
      if (k == 0 || k + 1 == other.size()) {
        const Vec3 d = other[k].position - s.position;
        const double o = d.dot(s.across);
        if (std::abs(d.dot(s.tangent)) <= options_.step_mm && o * side > 0.0) {
          best = std::min(best, std::abs(o));
        }
      }
    });
    return best;
  }

  // How far across from s, on one side, the family's need lasts (up to `cap`).
  double extent(const LineSample& s, double side, double cap) const {
    GridPoint uv = s.uv;
    Vec3 direction = side * s.across;
    double travelled = 0.0;
    const double h = options_.step_mm;
    while (travelled < cap) {
      const double step = std::min(h, cap - travelled);
      const auto f = sampler_.frame(uv);
      if (!f) break;
      direction = (direction - direction.dot(f->normal) * f->normal).normalized();
      const auto moved = sampler_.move(uv, step * direction);
      if (moved && in_mask(evaluate(*moved))) {
        uv = *moved;
        travelled += step;
        continue;
      }
      // Bisect to the border of the need (or the plate edge).
      double lo = 0.0;
      double hi = 1.0;
      for (int k = 0; k < 10; ++k) {
        const double mid = 0.5 * (lo + hi);
        const auto m = sampler_.move(uv, mid * step * direction);
        const bool ok = m && in_mask(evaluate(*m));
        (ok ? lo : hi) = mid;
      }
      travelled += lo * step;
      break;
    }
    return travelled;
  }

  void measure_served() {
    for (std::size_t l = 0; l < lines_.size(); ++l) {
      for (LineSample& s : lines_[l].samples) {
        for (const double side : {-1.0, 1.0}) {
          const double gap = neighbour_gap(static_cast<int>(l), s, side);
          const double cap = std::min(0.5 * gap, s.spacing_mm);
          const double w = extent(s, side, cap);
          (side < 0 ? s.left_mm : s.right_mm) = w;
        }
        // A line squeezed between converging neighbours still serves some width.
        const double floor = 0.25 * s.spacing_mm;
        if (s.served_mm() < floor) {
          const double add = 0.5 * (floor - s.served_mm());
          s.left_mm += add;
          s.right_mm += add;
        }
      }
    }
  }

  const FieldSampler& sampler_;
  const FamilySpec& spec_;
  const TraceOptions& options_;
  SpatialHash hash_;
  std::vector<Streamline> lines_;
  std::vector<std::pair<int, std::size_t>> ids_;
};

}  // namespace

std::vector<Streamline> trace_family(const FieldSampler& sampler, const FamilySpec& spec,
                                     const TraceOptions& options) {
  return Tracer(sampler, spec, options).run();
}

}  // namespace hullform::forming
