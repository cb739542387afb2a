#include <algorithm>
#include <cmath>

#include "hullform/core/expects.hpp"
#include "hullform/plant/plant.hpp"

namespace hullform::plant {
namespace {

// Parameters at even arc length along the iso-curve through the middle of the other
// direction: `cells` + 1 values from the domain's start to its end.
std::vector<double> even_arc_parameters(const geometry::BSplineSurface& s, bool along_u, int cells,
                                        double* length_mm) {
  const geometry::ParamDomain d = s.domain();
  const double lo = along_u ? d.u_min : d.v_min;
  const double hi = along_u ? d.u_max : d.v_max;
  const double mid = along_u ? 0.5 * (d.v_min + d.v_max) : 0.5 * (d.u_min + d.u_max);
  auto point = [&](double t) { return along_u ? s.point(t, mid) : s.point(mid, t); };
  constexpr int kSamples = 512;
  std::vector<double> params(kSamples + 1), lengths(kSamples + 1, 0.0);
  geometry::Vec3 previous = point(lo);
  for (int k = 0; k <= kSamples; ++k) {
    params[static_cast<std::size_t>(k)] = lo + (hi - lo) * k / kSamples;
    const geometry::Vec3 p = point(params[static_cast<std::size_t>(k)]);
    if (k > 0)
      lengths[static_cast<std::size_t>(k)] =
          lengths[static_cast<std::size_t>(k - 1)] + (p - previous).norm();
    previous = p;
  }
  const double total = lengths.back();
  if (length_mm != nullptr) *length_mm = total;
  std::vector<double> out;
  if (cells <= 0) return out;
  out.reserve(static_cast<std::size_t>(cells) + 1);
  for (int i = 0; i <= cells; ++i) {
    const double target = total * i / cells;
    const auto it = std::lower_bound(lengths.begin(), lengths.end(), target);
    const auto k =
        static_cast<std::size_t>(std::clamp<std::ptrdiff_t>(it - lengths.begin(), 1, kSamples));
    const double span = lengths[k] - lengths[k - 1];
    const double w = span > 0 ? std::clamp((target - lengths[k - 1]) / span, 0.0, 1.0) : 0.0;
    out.push_back(params[k - 1] + w * (params[k] - params[k - 1]));
  }
  out.front() = lo;
  out.back() = hi;
  return out;
}

int cell_count(double length_mm, double target_edge_mm) {
  return std::max(2, static_cast<int>(std::lround(length_mm / target_edge_mm)));
}

}  // namespace

SurfaceMesh mesh_surface(const geometry::BSplineSurface& surface, double target_edge_mm) {
  HF_EXPECTS(target_edge_mm > 0);
  double length_u = 0.0;
  double length_v = 0.0;
  even_arc_parameters(surface, true, 0, &length_u);
  even_arc_parameters(surface, false, 0, &length_v);
  const std::vector<double> us =
      even_arc_parameters(surface, true, cell_count(length_u, target_edge_mm), nullptr);
  const std::vector<double> vs =
      even_arc_parameters(surface, false, cell_count(length_v, target_edge_mm), nullptr);
  SurfaceMesh out;
  out.rows = static_cast<int>(us.size());
  out.columns = static_cast<int>(vs.size());
  for (double u : us) {
    for (double v : vs) {
      out.mesh.vertices.push_back(surface.point(u, v));
      out.uv.emplace_back(u, v);
    }
  }
  auto id = [&](int i, int j) { return i * out.columns + j; };
  for (int i = 0; i + 1 < out.rows; ++i) {
    for (int j = 0; j + 1 < out.columns; ++j) {
      out.mesh.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      out.mesh.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  return out;
}

}  // namespace hullform::plant
