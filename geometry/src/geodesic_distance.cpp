#include "geodesic_distance.hpp"

#include <array>
#include <cmath>
#include <limits>

namespace hullform::geometry::detail {
namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

constexpr std::array<double, 5> kGauss5Nodes{-0.9061798459386640, -0.5384693101056831, 0.0,
                                             0.5384693101056831, 0.9061798459386640};
constexpr std::array<double, 5> kGauss5Weights{0.2369268850561891, 0.4786286704993665,
                                               0.5688888888888889, 0.4786286704993665,
                                               0.2369268850561891};
std::size_t to_size(int k) { return static_cast<std::size_t>(k); }

// Bubble functions t(1-t)(2t-1)^k, k = 0..2, that bend the parameter path and keep its ends.
struct Bubbles {
  std::array<double, 3> value;
  std::array<double, 3> slope;
};
Bubbles bubbles(double t) {
  const double s = 2.0 * t - 1.0, b = t * (1.0 - t), db = 1.0 - 2.0 * t;
  return {{b, b * s, b * s * s}, {db, db * s + 2.0 * b, db * s * s + 4.0 * b * s}};
}

struct QuadraturePoint {
  double t;
  double weight;
};

// Gauss points on [0, 1], split where the straight path p -> q crosses a knot line so that
// every piece lies on one polynomial patch.
std::vector<QuadraturePoint> path_quadrature(const ExtendedSurface& s, const Vec2& p,
                                             const Vec2& q) {
  std::vector<double> cuts{0.0, 1.0};
  auto add_crossings = [&](const std::vector<double>& breaks, double a, double b) {
    if (a == b) return;
    for (std::size_t k = 1; k + 1 < breaks.size(); ++k) {
      const double t = (breaks[k] - a) / (b - a);
      if (t > 1e-9 && t < 1.0 - 1e-9) cuts.push_back(t);
    }
  };
  add_crossings(s.breaks_u(), p.x(), q.x());
  add_crossings(s.breaks_v(), p.y(), q.y());
  std::sort(cuts.begin(), cuts.end());
  std::vector<QuadraturePoint> points;
  points.reserve(5 * (cuts.size() - 1));
  for (std::size_t k = 0; k + 1 < cuts.size(); ++k) {
    const double a = cuts[k], b = cuts[k + 1];
    if (b - a < 1e-12) continue;
    for (std::size_t g = 0; g < kGauss5Nodes.size(); ++g)
      points.push_back(
          {0.5 * (a + b) + 0.5 * (b - a) * kGauss5Nodes[g], 0.5 * (b - a) * kGauss5Weights[g]});
  }
  return points;
}

}  // namespace

double geodesic_length(const ExtendedSurface& s, const Vec2& p, const Vec2& q) {
  const Vec2 d = q - p;
  if (d.squaredNorm() == 0.0) return 0.0;
  const std::vector<QuadraturePoint> quadrature = path_quadrature(s, p, q);
  auto tangent_at = [&](const Vec6& c, const QuadraturePoint& g, Bubbles& b, SurfaceDerivatives& e,
                        Vec2& slope) {
    b = bubbles(g.t);
    Vec2 x = p + g.t * d;
    slope = d;
    for (int k = 0; k < 3; ++k) {
      const Vec2 ck = c.segment<2>(2 * k);
      x += b.value[to_size(k)] * ck;
      slope += b.slope[to_size(k)] * ck;
    }
    e = s.at(x.x(), x.y());
    return Vec3(e.du * slope.x() + e.dv * slope.y());
  };

  Vec6 c = Vec6::Zero(), best = Vec6::Zero();
  double best_energy = std::numeric_limits<double>::infinity();
  for (int iteration = 0; iteration < 8; ++iteration) {
    Mat6 normal = Mat6::Zero();
    Vec6 gradient = Vec6::Zero();
    double energy = 0.0;
    for (const QuadraturePoint& g : quadrature) {
      Bubbles b;
      SurfaceDerivatives e;
      Vec2 slope;
      const Vec3 r = tangent_at(c, g, b, e, slope);
      energy += g.weight * r.squaredNorm();
      const Vec3 along_u = e.duu * slope.x() + e.duv * slope.y();  // d(S_x x')/du
      const Vec3 along_v = e.duv * slope.x() + e.dvv * slope.y();
      Eigen::Matrix<double, 3, 6> jacobian;
      for (int k = 0; k < 3; ++k) {
        const double phi = b.value[to_size(k)], dphi = b.slope[to_size(k)];
        jacobian.col(2 * k) = e.du * dphi + along_u * phi;
        jacobian.col(2 * k + 1) = e.dv * dphi + along_v * phi;
      }
      normal.noalias() += g.weight * jacobian.transpose() * jacobian;
      gradient.noalias() += g.weight * jacobian.transpose() * r;
    }
    if (!(energy < best_energy)) break;
    best_energy = energy;
    best = c;
    normal.diagonal().array() += 1e-14 * normal.trace() + 1e-300;
    const Vec6 step = normal.ldlt().solve(-gradient);
    if (!step.allFinite()) break;
    c += step;
    if (step.lpNorm<Eigen::Infinity>() <= 1e-14 * d.lpNorm<Eigen::Infinity>()) break;
  }
  double length = 0.0;
  for (const QuadraturePoint& g : quadrature) {
    Bubbles b;
    SurfaceDerivatives e;
    Vec2 slope;
    length += g.weight * tangent_at(best, g, b, e, slope).norm();
  }
  return length;
}

}  // namespace hullform::geometry::detail
