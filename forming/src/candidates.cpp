#include "candidates.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "hullform/core/units.hpp"

namespace hullform::forming {
namespace {

using geometry::Vec3;

struct Piece {
  std::size_t first = 0;  // sample range, inclusive
  std::size_t last = 0;
  std::vector<Vec3> vertices;
  std::vector<GridPoint> vertex_uv;
  std::vector<double> vertex_arc;  // arc position of each vertex along the streamline
};

double point_segment_distance(const Vec3& p, const Vec3& a, const Vec3& b, double* t_out) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  double t = len2 > 0.0 ? (p - a).dot(ab) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  if (t_out != nullptr) *t_out = t;
  return (p - (a + t * ab)).norm();
}

// The sample index range [first, last] as a position at arc `arc` (linear between samples).
std::pair<Vec3, GridPoint> at_arc(const std::vector<LineSample>& s, std::size_t first,
                                  std::size_t last, double arc) {
  std::size_t k = first;
  while (k + 1 < last && s[k + 1].arc_mm < arc) ++k;
  const double span = s[k + 1].arc_mm - s[k].arc_mm;
  const double f = span > 0.0 ? std::clamp((arc - s[k].arc_mm) / span, 0.0, 1.0) : 0.0;
  return {(1.0 - f) * s[k].position + f * s[k + 1].position, (1.0 - f) * s[k].uv + f * s[k + 1].uv};
}

// Moves a point onto the measured face (along its normal), starting from grid point `uv`.
std::pair<Vec3, GridPoint> onto_surface(const FieldSampler& sampler, const Vec3& p, GridPoint uv) {
  for (int k = 0; k < 4; ++k) {
    const auto f = sampler.frame(uv);
    if (!f) break;
    Vec3 d = p - f->position;
    d -= d.dot(f->normal) * f->normal;
    const auto moved = sampler.move(uv, d);
    if (!moved || !sampler.usable(*moved)) break;
    uv = *moved;
  }
  const auto f = sampler.frame(uv);
  return {f ? f->position : p, uv};
}

double chord_deviation(const std::vector<LineSample>& s, std::size_t first, std::size_t last) {
  double worst = 0.0;
  for (std::size_t k = first; k <= last; ++k) {
    worst = std::max(
        worst, point_segment_distance(s[k].position, s[first].position, s[last].position, nullptr));
  }
  return worst;
}

double turn_rad(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 u = (b - a).normalized();
  const Vec3 v = (c - b).normalized();
  return std::acos(std::clamp(u.dot(v), -1.0, 1.0));
}

void simplify(const std::vector<LineSample>& s, std::size_t first, std::size_t last,
              const FieldSampler& sampler, const LineOptions& o, std::vector<Piece>& out) {
  const double length = s[last].arc_mm - s[first].arc_mm;
  if (last <= first || length < o.min_length_mm) return;
  Piece piece;
  piece.first = first;
  piece.last = last;
  if (chord_deviation(s, first, last) <= o.straight_tolerance_mm) {
    const Vec3 a = s[first].position;
    const Vec3 b = s[last].position;
    if ((b - a).norm() < o.min_length_mm) return;  // the arc was long enough, the chord is not
    const int n =
        std::max(1, static_cast<int>(std::ceil((b - a).norm() / o.max_straight_segment_mm)));
    for (int k = 0; k <= n; ++k) {
      const double f = static_cast<double>(k) / n;
      const double arc = s[first].arc_mm + f * length;
      if (k == 0 || k == n) {
        const LineSample& end = k == 0 ? s[first] : s[last];
        piece.vertices.push_back(end.position);
        piece.vertex_uv.push_back(end.uv);
      } else {
        const auto [near, uv] = at_arc(s, first, last, arc);
        (void)near;
        const auto [p, puv] = onto_surface(sampler, (1.0 - f) * a + f * b, uv);
        piece.vertices.push_back(p);
        piece.vertex_uv.push_back(puv);
      }
      piece.vertex_arc.push_back(arc);
    }
    out.push_back(std::move(piece));
    return;
  }
  // A polyline through the streamline, segments of about equal arc, each ≥ min_segment_mm.
  const int n = std::max(1, static_cast<int>(std::floor(length / (1.02 * o.min_segment_mm))));
  for (int k = 0; k <= n; ++k) {
    const double arc = s[first].arc_mm + length * k / n;
    if (k == 0 || k == n) {
      const LineSample& end = k == 0 ? s[first] : s[last];
      piece.vertices.push_back(end.position);
      piece.vertex_uv.push_back(end.uv);
    } else {
      const auto [p, uv] = at_arc(s, first, last, arc);
      const auto [q, quv] = onto_surface(sampler, p, uv);
      piece.vertices.push_back(q);
      piece.vertex_uv.push_back(quv);
    }
    piece.vertex_arc.push_back(arc);
  }
  // Chords can fall short of the arc where the streamline wanders: merge vertices until every
  // segment is at least min_segment_mm long.
  std::vector<std::size_t> keep = {0};
  const std::size_t last_vertex = piece.vertices.size() - 1;
  for (std::size_t v = 1; v < last_vertex; ++v) {
    if ((piece.vertices[v] - piece.vertices[keep.back()]).norm() >= o.min_segment_mm)
      keep.push_back(v);
  }
  if (keep.size() > 1 &&
      (piece.vertices[last_vertex] - piece.vertices[keep.back()]).norm() < o.min_segment_mm) {
    keep.pop_back();
  }
  keep.push_back(last_vertex);
  if ((piece.vertices[last_vertex] - piece.vertices[0]).norm() < o.min_segment_mm) return;
  double polyline_length = 0.0;
  for (std::size_t k = 1; k < keep.size(); ++k) {
    polyline_length += (piece.vertices[keep[k]] - piece.vertices[keep[k - 1]]).norm();
  }
  if (polyline_length < o.min_length_mm) return;  // too curly to be a pass
  if (keep.size() < piece.vertices.size()) {
    Piece merged;
    merged.first = piece.first;
    merged.last = piece.last;
    for (const std::size_t v : keep) {
      merged.vertices.push_back(piece.vertices[v]);
      merged.vertex_uv.push_back(piece.vertex_uv[v]);
      merged.vertex_arc.push_back(piece.vertex_arc[v]);
    }
    piece = std::move(merged);
  }
  const double max_turn = deg_to_rad(o.max_turn_deg);
  for (std::size_t v = 1; v + 1 < piece.vertices.size(); ++v) {
    if (turn_rad(piece.vertices[v - 1], piece.vertices[v], piece.vertices[v + 1]) <= max_turn) {
      continue;
    }
    // Too sharp for the head: two passes meeting at this vertex.
    std::size_t split = first;
    while (split < last && s[split].arc_mm < piece.vertex_arc[v]) ++split;
    simplify(s, first, split, sampler, o, out);
    simplify(s, split, last, sampler, o, out);
    return;
  }
  out.push_back(std::move(piece));
}

struct Run {
  std::size_t first_segment;
  std::size_t last_segment;  // inclusive
  double length_mm;
  double amount_integral;  // ∫ required amount ds
  double limit_integral;   // ∫ angle the face can take ds (shrink passes; infinite for bending)
  SpeedChoice choice;
};

// Bending passes: the speed for the angle. Shrink passes: the speed for the shrinkage, but
// no slower than the speed whose angle the face can take across the pass.
SpeedChoice speed_for(const ProcessModel& model, PassKind kind, double amount, double limit) {
  if (kind == PassKind::Bending) return model.speed_for_angle(amount);
  SpeedChoice shrink = model.speed_for_shrink(amount);
  if (std::isfinite(limit)) {
    const SpeedChoice bend = model.speed_for_angle(limit);
    if (bend.speed_mm_s > shrink.speed_mm_s) {
      shrink = bend;
      shrink.capped = false;
    }
  }
  return shrink;
}

double rounded_speed(const ProcessModel& model, double speed, double resolution) {
  if (resolution > 0.0) speed = std::round(speed / resolution) * resolution;
  return std::clamp(speed, model.range().slowest_mm_s, model.range().fastest_mm_s);
}

void set_run_speed(Run& run, const ProcessModel& model, PassKind kind, double resolution) {
  const double amount = run.amount_integral / std::max(run.length_mm, 1e-9);
  const double limit = run.limit_integral / std::max(run.length_mm, 1e-9);
  SpeedChoice c = speed_for(model, kind, amount, limit);
  const double v = rounded_speed(model, c.speed_mm_s, resolution);
  const bool capped = c.capped;
  c.speed_mm_s = v;
  c.angle_rad = model.angle_rad(v);
  c.shrink_mm = model.shrink_mm(v);
  c.capped = capped;
  run.choice = c;
}

// Speeds per segment from the required amount along the piece, in at most max_runs runs.
std::vector<Run> speed_runs(const std::vector<LineSample>& s, const Piece& piece,
                            const ProcessModel& model, PassKind kind, const LineOptions& o) {
  std::vector<Run> runs;
  const std::size_t segments = piece.vertices.size() - 1;
  for (std::size_t g = 0; g < segments; ++g) {
    const double a0 = piece.vertex_arc[g];
    const double a1 = piece.vertex_arc[g + 1];
    double sum = 0.0;
    double limit = 0.0;
    int count = 0;
    for (std::size_t k = piece.first; k <= piece.last; ++k) {
      if (s[k].arc_mm < a0 - 1e-9 || s[k].arc_mm > a1 + 1e-9) continue;
      sum += s[k].need * s[k].served_mm();
      limit += s[k].bending_limit * s[k].served_mm();
      ++count;
    }
    if (count == 0) {
      const auto mid = std::min_element(
          s.begin() + static_cast<long>(piece.first), s.begin() + static_cast<long>(piece.last) + 1,
          [&](const LineSample& x, const LineSample& y) {
            return std::abs(x.arc_mm - 0.5 * (a0 + a1)) < std::abs(y.arc_mm - 0.5 * (a0 + a1));
          });
      sum = mid->need * mid->served_mm();
      limit = mid->bending_limit * mid->served_mm();
      count = 1;
    }
    const double length = (piece.vertices[g + 1] - piece.vertices[g]).norm();
    Run run{g, g, length, length * sum / count, length * limit / count, {}};
    set_run_speed(run, model, kind, o.speed_resolution_mm_s);
    runs.push_back(run);
  }
  const auto merge = [&](std::size_t r) {
    Run& a = runs[r];
    const Run& b = runs[r + 1];
    a.last_segment = b.last_segment;
    a.length_mm += b.length_mm;
    a.amount_integral += b.amount_integral;
    a.limit_integral += b.limit_integral;
    set_run_speed(a, model, kind, o.speed_resolution_mm_s);
    runs.erase(runs.begin() + static_cast<long>(r) + 1);
  };
  const auto merge_equal = [&]() {
    for (std::size_t r = 0; r + 1 < runs.size();) {
      if (runs[r].choice.speed_mm_s == runs[r + 1].choice.speed_mm_s) {
        merge(r);
      } else {
        ++r;
      }
    }
  };
  merge_equal();
  while (runs.size() > static_cast<std::size_t>(std::max(1, o.max_speed_runs))) {
    std::size_t best = 0;
    double best_cost = std::numeric_limits<double>::infinity();
    for (std::size_t r = 0; r + 1 < runs.size(); ++r) {
      const double la = runs[r].length_mm;
      const double lb = runs[r + 1].length_mm;
      const double cost =
          std::abs(runs[r].choice.speed_mm_s - runs[r + 1].choice.speed_mm_s) * la * lb / (la + lb);
      if (cost < best_cost) {
        best_cost = cost;
        best = r;
      }
    }
    merge(best);
    merge_equal();
  }
  return runs;
}

}  // namespace

std::vector<Candidate> build_candidates(const Streamline& line, const FieldSampler& sampler,
                                        const ProcessModel& model, const LineParams& params,
                                        PassKind kind, int face, int family, int priority) {
  std::vector<Candidate> out;
  const auto& s = line.samples;
  if (s.size() < 2) return out;
  std::vector<Piece> pieces;
  simplify(s, 0, s.size() - 1, sampler, params.lines, pieces);
  for (const Piece& piece : pieces) {
    const std::vector<Run> runs = speed_runs(s, piece, model, kind, params.lines);
    Candidate c;
    c.face = face;
    c.family = family;
    c.priority = priority;
    c.vertex_uv = piece.vertex_uv;
    HeatingPass& pass = c.pass;
    pass.kind = kind;
    pass.side = face > 0 ? PlateSide::Top : PlateSide::Bottom;
    pass.path_plate_mm.assign(piece.vertices.begin(), piece.vertices.end());
    pass.power_kw = model.power_kw();
    pass.speed_mm_s.assign(piece.vertices.size() - 1, 0.0);
    double length = 0.0;
    double time = 0.0;
    for (const Run& run : runs) {
      for (std::size_t g = run.first_segment; g <= run.last_segment; ++g) {
        pass.speed_mm_s[g] = run.choice.speed_mm_s;
      }
      length += run.length_mm;
      time += run.length_mm / run.choice.speed_mm_s;
      pass.capped = pass.capped || run.choice.capped;
    }
    const double mean_speed = length / time;
    pass.predicted_angle_deg = rad_to_deg(model.angle_rad(mean_speed));
    pass.predicted_shrink_mm = model.shrink_mm(mean_speed);
    c.heating_s = time;
    double served = 0.0;
    double weight = 0.0;
    for (std::size_t k = piece.first; k <= piece.last; ++k) {
      c.samples.push_back(s[k]);
      // The segment this sample lies on, for the speed that heats it.
      std::size_t g = 0;
      while (g + 2 < piece.vertex_arc.size() && piece.vertex_arc[g + 1] < s[k].arc_mm) ++g;
      const double v = pass.speed_mm_s[g];
      c.sample_angle_rad.push_back(model.angle_rad(v));
      const double w = k + 1 <= piece.last ? s[k + 1].arc_mm - s[k].arc_mm : 0.0;
      served += w * s[k].served_mm();
      weight += w;
    }
    pass.spacing_mm = weight > 0.0 ? served / weight : c.samples.front().served_mm();
    out.push_back(std::move(c));
  }
  return out;
}

// === Effects on the node grid

std::vector<Eigen::Matrix3d> bending_effect(const std::vector<const Candidate*>& passes,
                                            const StrainField& field, const LineParams& params) {
  const std::size_t n = field.nodes.size();
  std::vector<Eigen::Matrix3d> out(n, Eigen::Matrix3d::Zero());
  if (passes.empty()) return out;
  double reach = 0.0;
  SpatialHash hash(std::max(params.lines.min_spacing_mm * 0.5, 10.0), field.up_plate);
  std::vector<std::pair<std::size_t, std::size_t>> ids;
  for (std::size_t c = 0; c < passes.size(); ++c) {
    for (std::size_t k = 0; k < passes[c]->samples.size(); ++k) {
      const LineSample& s = passes[c]->samples[k];
      hash.insert(s.position, static_cast<int>(ids.size()));
      ids.emplace_back(c, k);
      reach = std::max({reach, s.left_mm, s.right_mm});
    }
  }
  reach += params.end_allowance_mm + params.lines.step_mm;
  const double step = params.lines.step_mm;
  std::vector<double> best_distance(passes.size(), std::numeric_limits<double>::infinity());
  std::vector<std::size_t> best_sample(passes.size(), 0);
  std::vector<std::size_t> touched;
  struct Hit {
    std::size_t pass;
    std::size_t sample;
    double offset;
  };
  std::vector<Hit> hits;
  for (std::size_t node = 0; node < n; ++node) {
    const NodeStrain& ns = field.nodes[node];
    if (!ns.valid) continue;
    const Vec3& q = ns.position_mm;
    touched.clear();
    hash.near(q, reach, [&](int id) {
      const auto [c, k] = ids[static_cast<std::size_t>(id)];
      const double d = (passes[c]->samples[k].position - q).squaredNorm();
      if (best_distance[c] == std::numeric_limits<double>::infinity()) touched.push_back(c);
      if (d < best_distance[c]) {
        best_distance[c] = d;
        best_sample[c] = k;
      }
    });
    hits.clear();
    for (const std::size_t c : touched) {
      const auto& samples = passes[c]->samples;
      const std::size_t k = best_sample[c];
      const LineSample& s = samples[k];
      const Vec3 d = q - s.position;
      const double along = d.dot(s.tangent);
      const double offset = d.dot(s.across);
      const bool at_start = k == 0 && along < 0.0;
      const bool at_end = k + 1 == samples.size() && along > 0.0;
      const double along_limit = (at_start || at_end) ? params.end_allowance_mm : step;
      if (std::abs(along) > along_limit + 1e-9) continue;
      if (offset < -s.left_mm - 1e-9 || offset > s.right_mm + 1e-9) continue;
      hits.push_back({c, k, offset});
    }
    for (const std::size_t c : touched) best_distance[c] = std::numeric_limits<double>::infinity();
    // One pass per family: the nearest.
    std::sort(hits.begin(), hits.end(), [&](const Hit& a, const Hit& b) {
      if (passes[a.pass]->family != passes[b.pass]->family) {
        return passes[a.pass]->family < passes[b.pass]->family;
      }
      return std::abs(a.offset) < std::abs(b.offset);
    });
    int last_family = std::numeric_limits<int>::min();
    for (const Hit& h : hits) {
      const Candidate& c = *passes[h.pass];
      if (c.family == last_family) continue;
      last_family = c.family;
      const LineSample& s = c.samples[h.sample];
      const double served = std::max(s.served_mm(), 1e-9);
      out[node] +=
          (c.face * c.sample_angle_rad[h.sample] / served) * (s.across * s.across.transpose());
    }
  }
  return out;
}

// === Polyline distances

double point_polyline_distance(const Vec3& p, const std::vector<Vec3>& line, Vec3* direction,
                               std::size_t* segment, double* along) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k + 1 < line.size(); ++k) {
    double t = 0.0;
    const double d = point_segment_distance(p, line[k], line[k + 1], &t);
    if (d < best) {
      best = d;
      const Vec3 dir = (line[k + 1] - line[k]).normalized();
      if (direction != nullptr) *direction = dir;
      if (segment != nullptr) *segment = k;
      if (along != nullptr) {
        // How far past the polyline's ends the point's foot lies (0 inside).
        double beyond = 0.0;
        if (k == 0 && t == 0.0) beyond = -(p - line[0]).dot(dir);
        if (k + 2 == line.size() && t == 1.0) beyond = (p - line[k + 1]).dot(dir);
        *along = std::max(0.0, beyond);
      }
    }
  }
  return best;
}

namespace {

// Least distance between segments [a0, a1] and [b0, b1] (Lumelsky's clamped solution).
double segment_distance(const Vec3& a0, const Vec3& a1, const Vec3& b0, const Vec3& b1) {
  const Vec3 u = a1 - a0;
  const Vec3 v = b1 - b0;
  const Vec3 w = a0 - b0;
  const double a = u.dot(u);
  const double b = u.dot(v);
  const double c = v.dot(v);
  const double d = u.dot(w);
  const double e = v.dot(w);
  const double den = a * c - b * b;
  double s = den > 1e-12 * a * c ? std::clamp((b * e - c * d) / den, 0.0, 1.0) : 0.0;
  double t = c > 0.0 ? (b * s + e) / c : 0.0;
  if (t < 0.0) {
    t = 0.0;
    s = a > 0.0 ? std::clamp(-d / a, 0.0, 1.0) : 0.0;
  } else if (t > 1.0) {
    t = 1.0;
    s = a > 0.0 ? std::clamp((b - d) / a, 0.0, 1.0) : 0.0;
  }
  return (w + s * u - t * v).norm();
}

}  // namespace

double polyline_distance(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < a.size(); ++i) {
    for (std::size_t j = 0; j + 1 < b.size(); ++j) {
      best = std::min(best, segment_distance(a[i], a[i + 1], b[j], b[j + 1]));
    }
  }
  return best;
}

}  // namespace hullform::forming
