#include "hullform/geometry/correspondence.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <sstream>
#include <vector>

#include "parallel.hpp"

namespace hullform::geometry {
namespace {

// Distance along the surface from (u, v) to the nearest edge of the domain (parameter gap
// times the local speed): how deep inside RD an intersection lies.
double boundary_distance_mm(const SurfaceDerivatives& d, const ParamDomain& dom, double u,
                            double v) {
  const double du = std::min(u - dom.u_min, dom.u_max - u) * d.du.norm();
  const double dv = std::min(v - dom.v_min, dom.v_max - v) * d.dv.norm();
  return std::min(du, dv);
}

// The residual of RD(u, v) off the line: its component across the line direction.
Vec3 across(const Vec3& point, const Vec3& a, const Vec3& direction) {
  const Vec3 offset = point - a;
  return offset - direction * direction.dot(offset);
}

// Gauss-Newton on the distance from RD to the line a b, from `uv` (inside RD's domain); the
// answer is never farther from the line than the start.
LineCorrespondence descend_to_line(const FootpointSolver& measured, const Vec3& a, const Vec3& b,
                                   Vec2 uv, const CorrespondenceOptions& options) {
  const ParamDomain dom = measured.surface().domain();
  const Vec3 direction = (b - a).normalized();
  SurfaceDerivatives d = measured.derivatives(uv.x(), uv.y());
  Vec3 r = across(d.point, a, direction);
  double f = r.squaredNorm();
  const double tolerance = 1e-3 * options.intersection_tolerance_mm;
  double damping = 0.0;
  for (int iteration = 0; iteration < 100 && f > tolerance * tolerance; ++iteration) {
    // Gauss-Newton on |P (S - a)|^2 with P the projector across the line; parameters at a
    // bound whose gradient points outward are held there (the answer may lie on an edge).
    const Vec3 ju = d.du - direction * direction.dot(d.du);
    const Vec3 jv = d.dv - direction * direction.dot(d.dv);
    const double gu = ju.dot(r), gv = jv.dot(r);
    const bool hold_u = (uv.x() <= dom.u_min && gu > 0) || (uv.x() >= dom.u_max && gu < 0);
    const bool hold_v = (uv.y() <= dom.v_min && gv > 0) || (uv.y() >= dom.v_max && gv < 0);
    if (hold_u && hold_v) break;
    Eigen::Matrix2d h;
    h << ju.dot(ju), ju.dot(jv), jv.dot(ju), jv.dot(jv);
    Vec2 g(gu, gv);
    if (hold_u) h(0, 1) = h(1, 0) = 0, g(0) = 0, h(0, 0) = 1;
    if (hold_v) h(0, 1) = h(1, 0) = 0, g(1) = 0, h(1, 1) = 1;
    // Levenberg damping keeps the step finite where the line runs along RD (a singular h).
    const double scale = h.diagonal().maxCoeff() + 1e-300;
    bool accepted = false;
    for (int attempt = 0; attempt < 30 && !accepted; ++attempt) {
      Eigen::Matrix2d damped = h;
      damped.diagonal().array() += damping * scale + 1e-14 * scale;
      Vec2 step = damped.ldlt().solve(-g);
      if (hold_u) step(0) = 0;
      if (hold_v) step(1) = 0;
      Vec2 trial_uv = uv + step;
      trial_uv.x() = std::clamp(trial_uv.x(), dom.u_min, dom.u_max);
      trial_uv.y() = std::clamp(trial_uv.y(), dom.v_min, dom.v_max);
      if (trial_uv == uv) break;
      const SurfaceDerivatives trial = measured.derivatives(trial_uv.x(), trial_uv.y());
      const Vec3 trial_r = across(trial.point, a, direction);
      const double trial_f = trial_r.squaredNorm();
      if (trial_f < f) {
        const double moved_mm = (trial.point - d.point).norm();
        uv = trial_uv, d = trial, r = trial_r, f = trial_f;
        damping = damping * 0.1;
        accepted = true;
        if (moved_mm < 1e-12 * (1.0 + d.point.norm())) iteration = 100;
      } else {
        damping = std::max(damping * 10.0, 1e-9);
      }
    }
    if (!accepted) break;
  }
  LineCorrespondence c;
  c.u = uv.x();
  c.v = uv.y();
  c.point = d.point;
  c.line_distance_mm = std::sqrt(f);
  c.line_parameter = direction.dot(d.point - a) / (b - a).norm();
  c.intersects = c.line_distance_mm <= options.intersection_tolerance_mm;
  c.boundary_distance_mm = boundary_distance_mm(d, dom, uv.x(), uv.y());
  return c;
}

// Runs row(i) for every i in [0, rows) on `threads` threads (0 = all cores), each row on one
// thread: a row's nodes start from each other, so the answers depend on the rows alone, not on
// how they are shared out. Rows are handed out one at a time (rows whose lines miss RD cost
// more).
void for_each_row(int rows, int cols, int threads, const std::function<void(int)>& row) {
  // Below a thousand nodes a thread costs more than it saves.
  detail::parallel_for_each(static_cast<std::size_t>(rows), rows * cols < 1024 ? 1 : threads,
                            [&](std::size_t i) { row(static_cast<int>(i)); });
}

// Where the next node of a row should start: its neighbour's answer, moved on by the step
// between the two before it when both met RD (the nodes are evenly spaced along the row).
Vec2 predicted_start(const ParamDomain& dom, const LineCorrespondence& previous,
                     const LineCorrespondence* before_previous) {
  Vec2 uv(previous.u, previous.v);
  if (before_previous != nullptr && previous.intersects && before_previous->intersects) {
    uv += uv - Vec2(before_previous->u, before_previous->v);
  }
  uv.x() = std::clamp(uv.x(), dom.u_min, dom.u_max);
  uv.y() = std::clamp(uv.y(), dom.v_min, dom.v_max);
  return uv;
}

}  // namespace

LineCorrespondence nearest_to_line(const FootpointSolver& measured, const Vec3& a, const Vec3& b,
                                   const CorrespondenceOptions& options) {
  const Footpoint start = measured.project(0.5 * (a + b));
  return descend_to_line(measured, a, b, Vec2(start.u, start.v), options);
}

Result<MappingGrid> map_correspondences(const FootpointSolver& measured, int rows, int cols,
                                        std::span<const Vec3> design_points,
                                        std::span<const Vec3> developed_points,
                                        const CorrespondenceOptions& options) {
  if (rows < 2 || cols < 2) {
    return make_error(ErrorCode::InvalidInput, "mapping grid must be at least 2 x 2 nodes, got " +
                                                   std::to_string(rows) + " x " +
                                                   std::to_string(cols));
  }
  const auto count = static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols);
  if (design_points.size() != count || developed_points.size() != count) {
    std::ostringstream message;
    message << "mapping grid of " << rows << " x " << cols << " nodes needs " << count
            << " design and developed points, got " << design_points.size() << " and "
            << developed_points.size();
    return make_error(ErrorCode::InvalidInput, message.str());
  }
  for (std::size_t k = 0; k < count; ++k) {
    if ((design_points[k] - developed_points[k]).norm() <= 1e-9) {
      std::ostringstream message;
      message << "node (" << k / static_cast<std::size_t>(cols) << ", "
              << k % static_cast<std::size_t>(cols)
              << ") has the same design and developed point: no line to follow";
      return make_error(ErrorCode::InvalidInput, message.str());
    }
  }
  MappingGrid grid;
  grid.rows = rows;
  grid.cols = cols;
  grid.nodes.resize(count);
  const ParamDomain dom = measured.surface().domain();
  for_each_row(rows, cols, options.threads, [&](int i) {
    // The first node of a row starts cold (RD's footpoint of the midpoint of a and b); every
    // other from its neighbour's answer, which is a few Gauss-Newton steps from its own. A
    // line that misses RD from there gets the cold answer, nearest_to_line's exactly.
    std::vector<LineCorrespondence> answers(static_cast<std::size_t>(cols));
    for (int j = 0; j < cols; ++j) {
      const std::size_t k = static_cast<std::size_t>(i) * static_cast<std::size_t>(cols) +
                            static_cast<std::size_t>(j);
      const auto uj = static_cast<std::size_t>(j);
      LineCorrespondence c;
      if (j > 0) {
        const Vec2 start =
            predicted_start(dom, answers[uj - 1], j > 1 ? &answers[uj - 2] : nullptr);
        c = descend_to_line(measured, design_points[k], developed_points[k], start, options);
      }
      if (j == 0 || !c.intersects) {
        c = nearest_to_line(measured, design_points[k], developed_points[k], options);
      }
      answers[uj] = c;
      MappingNode& node = grid.nodes[k];
      node.design_point = design_points[k];
      node.developed_point = developed_points[k];
      node.measured_point = c.point;
      node.line_distance_mm = c.line_distance_mm;
      const bool on_outline = i == 0 || j == 0 || i == rows - 1 || j == cols - 1;
      if (!c.intersects) {
        node.kind = CorrespondenceCase::None;
      } else if (on_outline && c.boundary_distance_mm > options.margin_band_mm) {
        node.kind = CorrespondenceCase::Margin;
      } else {
        node.kind = CorrespondenceCase::Inside;
      }
    }
  });
  return grid;
}

}  // namespace hullform::geometry
