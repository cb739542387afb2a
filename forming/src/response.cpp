#include "hullform/forming/response.hpp"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <string>

namespace hullform::forming {
namespace {

using geometry::Vec3;

constexpr int kNone = -1;

// A spring of the membrane lattice between two nodes.
struct Spring {
  int a;
  int b;
  double target_length_mm;  // current length stretched by the inherent strain along it
  double scale;             // √(12/h² · area)
};

// A normal curvature read off the node positions: n · Σ coefficient · x_node.
struct Stencil {
  std::array<int, 4> node{kNone, kNone, kNone, kNone};
  std::array<double, 4> coefficient{0, 0, 0, 0};
  bool present = false;
};

// Per node: curvature along the rows (i), along the columns (j), and the twist.
struct NodeStencils {
  Stencil uu, vv, uv;
  Vec3 t_u = Vec3::Zero();  // unit grid directions in the current shape
  Vec3 t_v = Vec3::Zero();
  double area_mm2 = 0.0;
  Vec3 up = Vec3::UnitZ();  // the current normal, toward the up face
};

struct Grid {
  int rows;
  int cols;
  std::vector<char> valid;
  [[nodiscard]] int index(int i, int j) const {
    if (i < 0 || j < 0 || i >= rows || j >= cols) return kNone;
    const int k = i * cols + j;
    return valid[static_cast<std::size_t>(k)] ? k : kNone;
  }
};

Stencil second_difference(const std::vector<Vec3>& x, int before, int at, int after) {
  Stencil s;
  if (before == kNone || after == kNone) return s;
  const double h_before =
      (x[static_cast<std::size_t>(at)] - x[static_cast<std::size_t>(before)]).norm();
  const double h_after =
      (x[static_cast<std::size_t>(after)] - x[static_cast<std::size_t>(at)]).norm();
  if (!(h_before > 0.0 && h_after > 0.0)) return s;
  const double c_before = 2.0 / (h_before * (h_before + h_after));
  const double c_after = 2.0 / (h_after * (h_before + h_after));
  s.node = {before, at, after, kNone};
  s.coefficient = {c_before, -(c_before + c_after), c_after, 0.0};
  s.present = true;
  return s;
}

// Unit tangent along a grid line through node k: central where both neighbours exist.
Vec3 grid_tangent(const std::vector<Vec3>& x, int before, int at, int after) {
  const int from = before != kNone ? before : at;
  const int to = after != kNone ? after : at;
  if (from == to) return Vec3::Zero();
  return (x[static_cast<std::size_t>(to)] - x[static_cast<std::size_t>(from)]).normalized();
}

std::vector<NodeStencils> build_stencils(const Grid& g, const StrainField& field,
                                         const std::vector<Vec3>& x0) {
  std::vector<NodeStencils> out(x0.size());
  for (int i = 0; i < g.rows; ++i) {
    for (int j = 0; j < g.cols; ++j) {
      const int k = g.index(i, j);
      if (k == kNone) continue;
      const NodeStrain& node = field.nodes[static_cast<std::size_t>(k)];
      NodeStencils& s = out[static_cast<std::size_t>(k)];
      const int im = g.index(i - 1, j), ip = g.index(i + 1, j);
      const int jm = g.index(i, j - 1), jp = g.index(i, j + 1);
      s.uu = second_difference(x0, im, k, ip);
      s.vv = second_difference(x0, jm, k, jp);
      s.t_u = grid_tangent(x0, im, k, ip);
      s.t_v = grid_tangent(x0, jm, k, jp);
      s.area_mm2 = node.du_mm.cross(node.dv_mm).norm();
      s.up = node.normal;
      const int pp = g.index(i + 1, j + 1), pm = g.index(i + 1, j - 1);
      const int mp = g.index(i - 1, j + 1), mm = g.index(i - 1, j - 1);
      if (s.uu.present && s.vv.present && pp != kNone && pm != kNone && mp != kNone &&
          mm != kNone) {
        const double span_u =
            (x0[static_cast<std::size_t>(ip)] - x0[static_cast<std::size_t>(im)]).norm();
        const double span_v =
            (x0[static_cast<std::size_t>(jp)] - x0[static_cast<std::size_t>(jm)]).norm();
        const double c = 1.0 / (span_u * span_v);
        s.uv.node = {pp, pm, mp, mm};
        s.uv.coefficient = {c, -c, -c, c};
        s.uv.present = true;
      }
    }
  }
  return out;
}

// The unit normal at each node of shape x (toward the face that was up), from the grid
// tangents.
std::vector<Vec3> normals(const Grid& g, const std::vector<NodeStencils>& stencils,
                          const std::vector<Vec3>& x) {
  std::vector<Vec3> n(x.size(), Vec3::Zero());
  for (int i = 0; i < g.rows; ++i) {
    for (int j = 0; j < g.cols; ++j) {
      const int k = g.index(i, j);
      if (k == kNone) continue;
      const Vec3 tu = grid_tangent(x, g.index(i - 1, j), k, g.index(i + 1, j));
      const Vec3 tv = grid_tangent(x, g.index(i, j - 1), k, g.index(i, j + 1));
      Vec3 m = tu.cross(tv);
      if (m.norm() == 0.0) m = stencils[static_cast<std::size_t>(k)].up;
      m.normalize();
      n[static_cast<std::size_t>(k)] =
          m.dot(stencils[static_cast<std::size_t>(k)].up) < 0.0 ? -m : m;
    }
  }
  return n;
}

double curvature(const Stencil& s, const Vec3& n, const std::vector<Vec3>& x) {
  Vec3 sum = Vec3::Zero();
  for (int q = 0; q < 4; ++q) {
    if (s.node[static_cast<std::size_t>(q)] != kNone) {
      sum += s.coefficient[static_cast<std::size_t>(q)] *
             x[static_cast<std::size_t>(s.node[static_cast<std::size_t>(q)])];
    }
  }
  return n.dot(sum);
}

struct Curvatures {
  double uu = 0.0, vv = 0.0, uv = 0.0;
};

std::vector<Curvatures> curvatures(const std::vector<NodeStencils>& stencils,
                                   const std::vector<Vec3>& n, const std::vector<Vec3>& x) {
  std::vector<Curvatures> out(x.size());
  for (std::size_t k = 0; k < x.size(); ++k) {
    const NodeStencils& s = stencils[k];
    if (s.uu.present) out[k].uu = curvature(s.uu, n[k], x);
    if (s.vv.present) out[k].vv = curvature(s.vv, n[k], x);
    if (s.uv.present) out[k].uv = curvature(s.uv, n[k], x);
  }
  return out;
}

std::vector<Spring> build_springs(const Grid& g, const std::vector<Vec3>& x0,
                                  const InherentLoad& load, double membrane_per_mm2) {
  std::vector<Spring> springs;
  const auto add = [&](int a, int b, double area) {
    const Vec3 d = x0[static_cast<std::size_t>(b)] - x0[static_cast<std::size_t>(a)];
    const double length = d.norm();
    if (!(length > 0.0)) return;
    const Vec3 e = d / length;
    const Eigen::Matrix3d strain =
        0.5 * (load.strain[static_cast<std::size_t>(a)] + load.strain[static_cast<std::size_t>(b)]);
    springs.push_back(
        {a, b, length * (1.0 + e.dot(strain * e)), std::sqrt(membrane_per_mm2 * area)});
  };
  // Each complete cell spreads its area over its four sides (each shared with the next cell)
  // and its two diagonals: an eighth to a side, a quarter to a diagonal.
  for (int i = 0; i + 1 < g.rows; ++i) {
    for (int j = 0; j + 1 < g.cols; ++j) {
      const int k00 = g.index(i, j), k10 = g.index(i + 1, j);
      const int k01 = g.index(i, j + 1), k11 = g.index(i + 1, j + 1);
      if (k00 == kNone || k10 == kNone || k01 == kNone || k11 == kNone) continue;
      const double area =
          0.5 * ((x0[static_cast<std::size_t>(k10)] - x0[static_cast<std::size_t>(k00)])
                     .cross(x0[static_cast<std::size_t>(k01)] - x0[static_cast<std::size_t>(k00)])
                     .norm() +
                 (x0[static_cast<std::size_t>(k10)] - x0[static_cast<std::size_t>(k11)])
                     .cross(x0[static_cast<std::size_t>(k01)] - x0[static_cast<std::size_t>(k11)])
                     .norm());
      add(k00, k10, area / 8.0);
      add(k01, k11, area / 8.0);
      add(k00, k01, area / 8.0);
      add(k10, k11, area / 8.0);
      add(k00, k11, area / 4.0);
      add(k10, k01, area / 4.0);
    }
  }
  return springs;
}

// The bending residuals of one node: rows of (stencils with weights, rest value).
struct BendingTerm {
  std::array<const Stencil*, 2> stencil{nullptr, nullptr};
  std::array<double, 2> sign{0.0, 0.0};
  double scale = 0.0;
  double rest = 0.0;
  int node = kNone;
};

double inherent_along(const Eigen::Matrix3d& k, const Vec3& a, const Vec3& b) {
  return a.dot(k * b);
}

std::vector<BendingTerm> build_bending(const std::vector<NodeStencils>& stencils,
                                       const std::vector<Curvatures>& rest_shape,
                                       const InherentLoad& load, double poisson) {
  std::vector<BendingTerm> terms;
  for (std::size_t k = 0; k < stencils.size(); ++k) {
    const NodeStencils& s = stencils[k];
    const double area = s.area_mm2;
    if (!(area > 0.0)) continue;
    const Eigen::Matrix3d& k0 = load.curvature_per_mm[k];
    const double rest_uu = rest_shape[k].uu + inherent_along(k0, s.t_u, s.t_u);
    const double rest_vv = rest_shape[k].vv + inherent_along(k0, s.t_v, s.t_v);
    const int node = static_cast<int>(k);
    if (s.uu.present && s.vv.present) {
      terms.push_back({{&s.uu, &s.vv},
                       {1.0, 1.0},
                       std::sqrt(0.5 * (1.0 + poisson) * area),
                       rest_uu + rest_vv,
                       node});
      terms.push_back({{&s.uu, &s.vv},
                       {1.0, -1.0},
                       std::sqrt(0.5 * (1.0 - poisson) * area),
                       rest_uu - rest_vv,
                       node});
    } else if (s.uu.present) {
      terms.push_back({{&s.uu, nullptr}, {1.0, 0.0}, std::sqrt(area), rest_uu, node});
    } else if (s.vv.present) {
      terms.push_back({{&s.vv, nullptr}, {1.0, 0.0}, std::sqrt(area), rest_vv, node});
    }
    if (s.uv.present) {
      const double rest_uv = rest_shape[k].uv + inherent_along(k0, s.t_u, s.t_v);
      terms.push_back(
          {{&s.uv, nullptr}, {1.0, 0.0}, std::sqrt(2.0 * (1.0 - poisson) * area), rest_uv, node});
    }
  }
  return terms;
}

class Shell {
 public:
  // Views of the caller's pieces (the bending terms point into the stencils).
  Shell(const Grid& grid, const std::vector<NodeStencils>& stencils,
        const std::vector<Spring>& springs, const std::vector<BendingTerm>& bending,
        const std::vector<int>& unknown)
      : grid_(grid), stencils_(stencils), springs_(springs), bending_(bending), unknown_(unknown) {
    for (int u : unknown_) unknowns_ = std::max(unknowns_, u + 1);
  }

  [[nodiscard]] double energy(const std::vector<Vec3>& x) const {
    const std::vector<Vec3> n = normals(grid_, stencils_, x);
    double sum = 0.0;
    for (const Spring& s : springs_) {
      const double r = spring_residual(s, x);
      sum += r * r;
    }
    for (const BendingTerm& t : bending_) {
      const double r = bending_residual(t, n, x);
      sum += r * r;
    }
    return sum;
  }

  // One Levenberg-Marquardt step's system at x: JᵀJ and −Jᵀr, normals held.
  void linearise(const std::vector<Vec3>& x, Eigen::SparseMatrix<double>& jtj,
                 Eigen::VectorXd& rhs) const {
    const std::vector<Vec3> n = normals(grid_, stencils_, x);
    std::vector<Eigen::Triplet<double>> entries;
    Eigen::VectorXd r(static_cast<Eigen::Index>(springs_.size() + bending_.size()));
    int row = 0;
    const auto put = [&](int node, const Vec3& gradient) {
      const int u = unknown_[static_cast<std::size_t>(node)];
      for (int c = 0; c < 3; ++c) entries.emplace_back(row, 3 * u + c, gradient(c));
    };
    for (const Spring& s : springs_) {
      const Vec3 d = x[static_cast<std::size_t>(s.b)] - x[static_cast<std::size_t>(s.a)];
      const Vec3 e = d.normalized();
      r(row) = spring_residual(s, x);
      const double g = s.scale / s.target_length_mm;
      put(s.b, g * e);
      put(s.a, -g * e);
      ++row;
    }
    for (const BendingTerm& t : bending_) {
      r(row) = bending_residual(t, n, x);
      const Vec3& normal = n[static_cast<std::size_t>(t.node)];
      for (int q = 0; q < 2; ++q) {
        const Stencil* s = t.stencil[static_cast<std::size_t>(q)];
        if (s == nullptr) continue;
        for (int p = 0; p < 4; ++p) {
          const int node = s->node[static_cast<std::size_t>(p)];
          if (node == kNone) continue;
          put(node, t.scale * t.sign[static_cast<std::size_t>(q)] *
                        s->coefficient[static_cast<std::size_t>(p)] * normal);
        }
      }
      ++row;
    }
    Eigen::SparseMatrix<double> j(row, 3 * unknowns_);
    j.setFromTriplets(entries.begin(), entries.end());
    jtj = j.transpose() * j;
    rhs = -(j.transpose() * r);
  }

  [[nodiscard]] int unknowns() const { return unknowns_; }
  [[nodiscard]] const std::vector<int>& unknown() const { return unknown_; }

 private:
  static double spring_residual(const Spring& s, const std::vector<Vec3>& x) {
    const double length =
        (x[static_cast<std::size_t>(s.b)] - x[static_cast<std::size_t>(s.a)]).norm();
    return s.scale * (length - s.target_length_mm) / s.target_length_mm;
  }

  static double bending_residual(const BendingTerm& t, const std::vector<Vec3>& n,
                                 const std::vector<Vec3>& x) {
    double value = 0.0;
    const Vec3& normal = n[static_cast<std::size_t>(t.node)];
    for (int q = 0; q < 2; ++q) {
      const Stencil* s = t.stencil[static_cast<std::size_t>(q)];
      if (s != nullptr) value += t.sign[static_cast<std::size_t>(q)] * curvature(*s, normal, x);
    }
    return t.scale * (value - t.rest);
  }

  const Grid& grid_;
  const std::vector<NodeStencils>& stencils_;
  const std::vector<Spring>& springs_;
  const std::vector<BendingTerm>& bending_;
  const std::vector<int>& unknown_;
  int unknowns_ = 0;
};

std::vector<Vec3> moved(const std::vector<Vec3>& x, const std::vector<int>& unknown,
                        const Eigen::VectorXd& step, double* largest_mm) {
  std::vector<Vec3> out = x;
  double largest = 0.0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    const int u = unknown[k];
    if (u == kNone) continue;
    const Vec3 d = step.segment<3>(3 * u);
    out[k] += d;
    largest = std::max(largest, d.norm());
  }
  if (largest_mm != nullptr) *largest_mm = largest;
  return out;
}

// Levenberg-Marquardt with the normals of each iterate held while its step is solved.
int relax(const Shell& shell, std::vector<Vec3>& x, const ResponseOptions& options,
          bool& converged) {
  converged = false;
  double current = shell.energy(x);
  double lambda = 1e-6;
  int iterations = 0;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  bool analysed = false;  // the springs and stencils fix the sparsity: one ordering serves all
  while (iterations < options.max_iterations) {
    Eigen::SparseMatrix<double> jtj;
    Eigen::VectorXd rhs;
    shell.linearise(x, jtj, rhs);
    const Eigen::VectorXd diagonal = jtj.diagonal();
    const double floor = 1e-12 * (diagonal.maxCoeff() + 1e-300);
    bool accepted = false;
    double largest_mm = 0.0;
    for (int attempt = 0; attempt < 12 && !accepted; ++attempt) {
      Eigen::SparseMatrix<double> damped = jtj;
      for (int q = 0; q < damped.rows(); ++q) damped.coeffRef(q, q) += lambda * diagonal(q) + floor;
      if (!analysed) solver.analyzePattern(damped), analysed = true;
      solver.factorize(damped);
      if (solver.info() != Eigen::Success) {
        lambda *= 10.0;
        continue;
      }
      const Eigen::VectorXd step = solver.solve(rhs);
      std::vector<Vec3> trial = moved(x, shell.unknown(), step, &largest_mm);
      const double e = shell.energy(trial);
      if (e <= current) {
        x = std::move(trial);
        current = e;
        lambda = std::max(1e-9, lambda / 4.0);
        accepted = true;
      } else {
        lambda *= 8.0;
      }
    }
    ++iterations;
    // No damped step lowers the energy: as far as the held-normal model can tell, a minimum.
    if (!accepted || largest_mm < options.step_tolerance_mm) {
      converged = true;
      break;
    }
  }
  return iterations;
}

// A component missing at a node (no stencil there: borders) is the mean of its grid
// neighbours' that have it.
void fill_missing(const Grid& g, const std::vector<NodeStencils>& stencils,
                  std::vector<Curvatures>& change) {
  const std::vector<Curvatures> known = change;
  for (int i = 0; i < g.rows; ++i) {
    for (int j = 0; j < g.cols; ++j) {
      const int k = g.index(i, j);
      if (k == kNone) continue;
      const NodeStencils& s = stencils[static_cast<std::size_t>(k)];
      std::array<double, 3> sum{0, 0, 0};
      std::array<int, 3> count{0, 0, 0};
      for (const auto& [di, dj] :
           {std::pair{-1, 0}, {1, 0}, {0, -1}, {0, 1}, {1, 1}, {-1, -1}, {1, -1}, {-1, 1}}) {
        const int q = g.index(i + di, j + dj);
        if (q == kNone) continue;
        const NodeStencils& o = stencils[static_cast<std::size_t>(q)];
        const Curvatures& c = known[static_cast<std::size_t>(q)];
        if (o.uu.present) sum[0] += c.uu, ++count[0];
        if (o.vv.present) sum[1] += c.vv, ++count[1];
        if (o.uv.present) sum[2] += c.uv, ++count[2];
      }
      Curvatures& out = change[static_cast<std::size_t>(k)];
      if (!s.uu.present && count[0] > 0) out.uu = sum[0] / count[0];
      if (!s.vv.present && count[1] > 0) out.vv = sum[1] / count[1];
      if (!s.uv.present && count[2] > 0) out.uv = sum[2] / count[2];
    }
  }
}

// The 2x2 form in the (non-orthonormal) grid directions as a 3x3 tensor of the plate frame:
// K = T⁺ᵀ k T⁺ with T = [t_u t_v], so that fᵀ K f is the normal curvature along f.
Eigen::Matrix3d to_plate(const NodeStencils& s, const Curvatures& c) {
  Eigen::Matrix<double, 3, 2> t;
  t.col(0) = s.t_u;
  t.col(1) = s.t_v;
  const Eigen::Matrix2d gram = t.transpose() * t;
  if (std::abs(gram.determinant()) < 1e-12) return Eigen::Matrix3d::Zero();
  const Eigen::Matrix<double, 2, 3> pseudo = gram.inverse() * t.transpose();
  Eigen::Matrix2d k;
  k << c.uu, c.uv, c.uv, c.vv;
  return pseudo.transpose() * k * pseudo;
}

}  // namespace

Result<PlateResponse> predict_response(const StrainField& current, double thickness_mm,
                                       const InherentLoad& load, const ResponseOptions& options) {
  const std::size_t count = current.nodes.size();
  if (load.curvature_per_mm.size() != count || load.strain.size() != count) {
    return make_error(ErrorCode::InvalidInput, "plate response: the inherent load has " +
                                                   std::to_string(load.curvature_per_mm.size()) +
                                                   " nodes, the grid " + std::to_string(count));
  }
  if (!(thickness_mm > 0.0) || !std::isfinite(thickness_mm)) {
    return make_error(ErrorCode::InvalidInput, "plate response: thickness must be positive");
  }
  Grid grid{current.rows, current.cols, std::vector<char>(count, 0)};
  std::vector<Vec3> x0(count, Vec3::Zero());
  std::vector<int> unknown(count, kNone);
  int unknowns = 0;
  for (std::size_t k = 0; k < count; ++k) {
    x0[k] = current.nodes[k].position_mm;
    if (!current.nodes[k].valid) continue;
    grid.valid[k] = 1;
    unknown[k] = unknowns++;
  }
  if (unknowns < 9) {
    return make_error(ErrorCode::InvalidInput, "plate response: " + std::to_string(unknowns) +
                                                   " valid nodes, at least 9 needed");
  }
  const double membrane_per_mm2 = 12.0 / (thickness_mm * thickness_mm);
  const std::vector<NodeStencils> stencils = build_stencils(grid, current, x0);
  const std::vector<Curvatures> before = curvatures(stencils, normals(grid, stencils, x0), x0);
  const std::vector<Spring> springs = build_springs(grid, x0, load, membrane_per_mm2);
  const std::vector<BendingTerm> bending =
      build_bending(stencils, before, load, options.poisson_ratio);
  const Shell shell(grid, stencils, springs, bending, unknown);
  PlateResponse response;
  response.position_mm = x0;
  response.iterations = relax(shell, response.position_mm, options, response.converged);
  std::vector<Curvatures> change =
      curvatures(stencils, normals(grid, stencils, response.position_mm), response.position_mm);
  for (std::size_t k = 0; k < count; ++k) {
    change[k].uu -= before[k].uu;
    change[k].vv -= before[k].vv;
    change[k].uv -= before[k].uv;
  }
  fill_missing(grid, stencils, change);
  response.curvature_change_per_mm.assign(count, Eigen::Matrix3d::Zero());
  for (std::size_t k = 0; k < count; ++k) {
    if (grid.valid[k]) response.curvature_change_per_mm[k] = to_plate(stencils[k], change[k]);
  }
  return response;
}

}  // namespace hullform::forming
