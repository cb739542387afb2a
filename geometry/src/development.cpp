#include "hullform/geometry/development.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>

#include "bspline_basis.hpp"
#include "geodesic_distance.hpp"
#include "hullform/geometry/registration.hpp"
#include "parallel.hpp"

namespace hullform::geometry {
namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat32 = Eigen::Matrix<double, 3, 2>;
using Mat23 = Eigen::Matrix<double, 2, 3>;

using detail::ExtendedSurface;
using detail::geodesic_length;

std::size_t to_size(int k) { return static_cast<std::size_t>(k); }

// === The node grid and its triangles

struct Grid {
  int rows = 0;
  int cols = 0;
  std::vector<Vec2> params;
  std::vector<Vec3> points;

  [[nodiscard]] int node(int i, int j) const { return i * cols + j; }
  [[nodiscard]] int count() const { return rows * cols; }
};

Grid make_grid(const BSplineSurface& design, int rows, int cols) {
  const ParamDomain d = design.domain();
  Grid g;
  g.rows = rows;
  g.cols = cols;
  for (int i = 0; i < rows; ++i) {
    const double u = i == rows - 1 ? d.u_max : d.u_min + (d.u_max - d.u_min) * i / (rows - 1);
    for (int j = 0; j < cols; ++j) {
      const double v = j == cols - 1 ? d.v_max : d.v_min + (d.v_max - d.v_min) * j / (cols - 1);
      g.params.emplace_back(u, v);
      g.points.push_back(design.point(u, v));
    }
  }
  return g;
}

// Geodesic lengths of every grid edge and both diagonals of every quad.
struct EdgeLengths {
  std::vector<double> along_u;        // (i, j)-(i+1, j), index i * cols + j
  std::vector<double> along_v;        // (i, j)-(i, j+1), index i * (cols - 1) + j
  std::vector<double> diagonal;       // (i, j)-(i+1, j+1), index i * (cols - 1) + j
  std::vector<double> anti_diagonal;  // (i+1, j)-(i, j+1), index i * (cols - 1) + j
};

EdgeLengths edge_lengths(const ExtendedSurface& s, const Grid& g, int threads) {
  std::vector<std::array<int, 2>> edges;
  for (int i = 0; i + 1 < g.rows; ++i)
    for (int j = 0; j < g.cols; ++j) edges.push_back({g.node(i, j), g.node(i + 1, j)});
  for (int i = 0; i < g.rows; ++i)
    for (int j = 0; j + 1 < g.cols; ++j) edges.push_back({g.node(i, j), g.node(i, j + 1)});
  for (int i = 0; i + 1 < g.rows; ++i)
    for (int j = 0; j + 1 < g.cols; ++j) edges.push_back({g.node(i, j), g.node(i + 1, j + 1)});
  for (int i = 0; i + 1 < g.rows; ++i)
    for (int j = 0; j + 1 < g.cols; ++j) edges.push_back({g.node(i + 1, j), g.node(i, j + 1)});

  std::vector<double> lengths(edges.size());
  auto run = [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k)
      lengths[k] =
          geodesic_length(s, g.params[to_size(edges[k][0])], g.params[to_size(edges[k][1])]);
  };
  // Each edge is its own answer: any split gives the same lengths.
  detail::parallel_for_chunks(edges.size(), threads, run, 2048);
  EdgeLengths out;
  const auto nu = to_size((g.rows - 1) * g.cols), nv = to_size(g.rows * (g.cols - 1));
  const auto nq = to_size((g.rows - 1) * (g.cols - 1));
  auto slice = [&](std::size_t from, std::size_t n) {
    return std::vector<double>(lengths.begin() + static_cast<std::ptrdiff_t>(from),
                               lengths.begin() + static_cast<std::ptrdiff_t>(from + n));
  };
  out.along_u = slice(0, nu);
  out.along_v = slice(nu, nv);
  out.diagonal = slice(nu + nv, nq);
  out.anti_diagonal = slice(nu + nv + nq, nq);
  return out;
}

// A rest triangle: the developed map is linear on it, F = sum_k b_k grad_k^T.
struct Triangle {
  std::array<int, 3> nodes{};
  Mat32 grad = Mat32::Zero();   // row k: gradient of vertex k's hat function, rest coordinates
  double weight = 0.0;          // half the rest area: each quad is covered twice
  Mat32 frame = Mat32::Zero();  // rest coordinates -> design tangent directions
};

// Rest shape from the three side lengths; false for a (nearly) degenerate triangle.
bool make_triangle(const Grid& g, std::array<int, 3> nodes, double l01, double l02, double l12,
                   Triangle& out) {
  const double longest = std::max({l01, l02, l12});
  if (!(l01 > 1e-9 * longest) || !(longest > 0)) return false;
  const double x2 = (l01 * l01 + l02 * l02 - l12 * l12) / (2.0 * l01);
  const double y2_squared = l02 * l02 - x2 * x2;
  if (!(y2_squared > 1e-16 * longest * longest)) return false;
  const double y2 = std::sqrt(y2_squared);
  Eigen::Matrix2d rest;
  rest << l01, x2, 0.0, y2;  // columns: X1 - X0, X2 - X0
  const Eigen::Matrix2d inverse = rest.inverse();
  out.nodes = nodes;
  out.grad.row(1) = inverse.row(0);
  out.grad.row(2) = inverse.row(1);
  out.grad.row(0) = -inverse.row(0) - inverse.row(1);
  out.weight = 0.25 * l01 * y2;
  const Vec3 a0 = g.points[to_size(nodes[0])];
  const Vec3 e1 = g.points[to_size(nodes[1])] - a0, e2 = g.points[to_size(nodes[2])] - a0;
  const Vec3 n = e1.cross(e2);
  if (!(n.norm() > 0)) return false;
  out.frame.col(0) = e1.normalized();
  out.frame.col(1) = n.normalized().cross(out.frame.col(0));
  return true;
}

// Four triangles per quad, one at each corner (both diagonal splits), all counter-clockwise
// in (u, v), i.e. about RA's normal.
std::vector<Triangle> make_triangles(const Grid& g, const EdgeLengths& e) {
  std::vector<Triangle> triangles;
  triangles.reserve(to_size(4 * (g.rows - 1) * (g.cols - 1)));
  for (int i = 0; i + 1 < g.rows; ++i) {
    for (int j = 0; j + 1 < g.cols; ++j) {
      const int n00 = g.node(i, j), n10 = g.node(i + 1, j), n01 = g.node(i, j + 1),
                n11 = g.node(i + 1, j + 1);
      const double u0 = e.along_u[to_size(i * g.cols + j)],
                   u1 = e.along_u[to_size(i * g.cols + j + 1)];
      const double v0 = e.along_v[to_size(i * (g.cols - 1) + j)];
      const double v1 = e.along_v[to_size((i + 1) * (g.cols - 1) + j)];
      const double d1 = e.diagonal[to_size(i * (g.cols - 1) + j)];
      const double d2 = e.anti_diagonal[to_size(i * (g.cols - 1) + j)];
      Triangle t;
      if (make_triangle(g, {n00, n10, n01}, u0, v0, d2, t)) triangles.push_back(t);
      if (make_triangle(g, {n10, n11, n00}, v1, u0, d1, t)) triangles.push_back(t);
      if (make_triangle(g, {n11, n01, n10}, u1, v1, d2, t)) triangles.push_back(t);
      if (make_triangle(g, {n01, n00, n11}, v0, u1, d1, t)) triangles.push_back(t);
    }
  }
  return triangles;
}

// === Sparse symmetric systems over the node coordinates (2 per node), some held fixed

class TriangleSystem {
 public:
  TriangleSystem(int nodes, const std::vector<Triangle>& triangles, const std::vector<int>& fixed)
      : reduced_(to_size(2 * nodes), 0) {
    for (int dof : fixed) reduced_[to_size(dof)] = -1;
    int next = 0;
    for (int& r : reduced_) r = r < 0 ? -1 : next++;
    size_ = next;
    std::vector<Eigen::Triplet<double>> pattern;
    pattern.reserve(triangles.size() * 21);
    for (const Triangle& t : triangles) {
      for (int a = 0; a < 6; ++a)
        for (int b = 0; b < 6; ++b) {
          const int r = row(t, a), c = row(t, b);
          if (r >= 0 && c >= 0 && r >= c) pattern.emplace_back(r, c, 0.0);
        }
    }
    matrix_.resize(size_, size_);
    matrix_.setFromTriplets(pattern.begin(), pattern.end());
    matrix_.makeCompressed();
    slots_.resize(triangles.size() * 36, -1);
    for (std::size_t k = 0; k < triangles.size(); ++k) {
      for (int a = 0; a < 6; ++a)
        for (int b = 0; b < 6; ++b) {
          const int r = row(triangles[k], a), c = row(triangles[k], b);
          if (r < 0 || c < 0 || r < c) continue;
          const int* begin = matrix_.innerIndexPtr() + matrix_.outerIndexPtr()[c];
          const int* end = matrix_.innerIndexPtr() + matrix_.outerIndexPtr()[c + 1];
          slots_[k * 36 + to_size(a * 6 + b)] =
              static_cast<int>(std::lower_bound(begin, end, r) - matrix_.innerIndexPtr());
        }
    }
    rhs_ = Eigen::VectorXd::Zero(size_);
    solver_.analyzePattern(matrix_);
  }

  void clear() {
    std::fill(matrix_.valuePtr(), matrix_.valuePtr() + matrix_.nonZeros(), 0.0);
    rhs_.setZero();
  }

  // Adds the local system hessian * x = -gradient of triangle k; `fixed_values` (full size)
  // moves the known coordinates to the right-hand side.
  void add(std::size_t k, const Triangle& t, const Mat6& hessian, const Vec6& gradient,
           const Eigen::VectorXd* fixed_values = nullptr) {
    for (int a = 0; a < 6; ++a) {
      const int r = row(t, a);
      if (r < 0) continue;
      rhs_(r) -= gradient(a);
      for (int b = 0; b < 6; ++b) {
        const int slot = slots_[k * 36 + to_size(a * 6 + b)];
        if (slot >= 0) matrix_.valuePtr()[slot] += hessian(a, b);
        if (fixed_values && row(t, b) < 0) rhs_(r) -= hessian(a, b) * (*fixed_values)(dof(t, b));
      }
    }
  }

  void add_to_diagonal(double value) {
    for (int c = 0; c < size_; ++c) matrix_.coeffRef(c, c) += value;
  }
  [[nodiscard]] double max_diagonal() const {
    double m = 0.0;
    for (int c = 0; c < size_; ++c) m = std::max(m, matrix_.coeff(c, c));
    return m;
  }

  // Solves; the fixed coordinates come back as `fixed_values` (or 0). `require_positive`
  // refuses a matrix that is not positive definite.
  [[nodiscard]] bool solve(Eigen::VectorXd& full, bool require_positive = false,
                           const Eigen::VectorXd* fixed_values = nullptr) {
    solver_.factorize(matrix_);
    if (solver_.info() != Eigen::Success) return false;
    if (require_positive && !(solver_.vectorD().minCoeff() > 0)) return false;
    const Eigen::VectorXd x = solver_.solve(rhs_);
    if (solver_.info() != Eigen::Success || !x.allFinite()) return false;
    full.resize(static_cast<Eigen::Index>(reduced_.size()));
    for (std::size_t k = 0; k < reduced_.size(); ++k) {
      const int r = reduced_[k];
      full(static_cast<Eigen::Index>(k)) =
          r >= 0 ? x(r) : (fixed_values ? (*fixed_values)(static_cast<Eigen::Index>(k)) : 0.0);
    }
    return true;
  }

 private:
  static int dof(const Triangle& t, int a) { return 2 * t.nodes[to_size(a / 2)] + a % 2; }
  [[nodiscard]] int row(const Triangle& t, int a) const { return reduced_[to_size(dof(t, a))]; }

  std::vector<int> reduced_;  // coordinate -> unknown index, -1 when fixed
  int size_ = 0;
  Eigen::SparseMatrix<double> matrix_;  // lower triangle
  std::vector<int> slots_;              // triangle k, local (a, b) -> index into the values
  Eigen::VectorXd rhs_;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower> solver_;
};

using Placement = Eigen::VectorXd;  // (x0, y0, x1, y1, ...)

Vec2 at(const Placement& b, int node) { return b.segment<2>(2 * node); }

Eigen::Matrix2d deformation(const Triangle& t, const Placement& b) {
  Eigen::Matrix2d f = Eigen::Matrix2d::Zero();
  for (int k = 0; k < 3; ++k) f += at(b, t.nodes[to_size(k)]) * t.grad.row(k);
  return f;
}

Eigen::Matrix2d green_strain(const Eigen::Matrix2d& f) {
  return 0.5 * (f.transpose() * f - Eigen::Matrix2d::Identity());
}

double energy(const std::vector<Triangle>& triangles, const Placement& b) {
  double sum = 0.0;
  for (const Triangle& t : triangles)
    sum += t.weight * green_strain(deformation(t, b)).squaredNorm();
  return sum;
}

// Half the gradient and half the Hessian of one triangle's weight * |E|^2. `exact` false drops
// the compressive part of E from the second-order term, which keeps the Hessian positive
// semi-definite (Gauss-Newton where the triangle is compressed) for steps far from the optimum.
void strain_derivatives(const Triangle& t, const Placement& b, bool exact, Mat6& hessian,
                        Vec6& gradient) {
  const Eigen::Matrix2d f = deformation(t, b);
  const Eigen::Matrix2d e = green_strain(f);
  Vec6 d11, d22, d12;  // dE_11, dE_22, dE_12 by the six coordinates
  for (int k = 0; k < 3; ++k) {
    const double g1 = t.grad(k, 0), g2 = t.grad(k, 1);
    d11.segment<2>(2 * k) = g1 * f.col(0);
    d22.segment<2>(2 * k) = g2 * f.col(1);
    d12.segment<2>(2 * k) = 0.5 * (g2 * f.col(0) + g1 * f.col(1));
  }
  gradient = t.weight * (e(0, 0) * d11 + e(1, 1) * d22 + 2.0 * e(0, 1) * d12);
  hessian =
      t.weight * (d11 * d11.transpose() + d22 * d22.transpose() + 2.0 * d12 * d12.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig;
  eig.computeDirect(e);
  const Eigen::Vector2d positive = exact ? eig.eigenvalues() : eig.eigenvalues().cwiseMax(0.0);
  const Eigen::Matrix2d stretch =
      eig.eigenvectors() * positive.asDiagonal() * eig.eigenvectors().transpose();
  const Eigen::Matrix3d coupling = t.grad * stretch * t.grad.transpose();
  for (int k = 0; k < 3; ++k)
    for (int l = 0; l < 3; ++l)
      hessian.block<2, 2>(2 * k, 2 * l).diagonal().array() += t.weight * coupling(k, l);
}

// Least-squares conformal map (Levy et al. 2002): minimises the anti-conformal part of F with
// two far-apart nodes pinned. Exact for developable RA up to scale; a fold-free start otherwise.
bool conformal_start(int nodes, const std::vector<Triangle>& triangles, int pin0, int pin1,
                     double pin_distance, Placement& b) {
  Placement pinned = Placement::Zero(2 * nodes);
  pinned(2 * pin1) = pin_distance;
  TriangleSystem system(nodes, triangles, {2 * pin0, 2 * pin0 + 1, 2 * pin1, 2 * pin1 + 1});
  system.clear();
  for (std::size_t k = 0; k < triangles.size(); ++k) {
    const Triangle& t = triangles[k];
    Vec6 c1, c2;  // F11 - F22 and F12 + F21 as linear forms of (x0, y0, x1, y1, x2, y2)
    for (int v = 0; v < 3; ++v) {
      c1.segment<2>(2 * v) = Vec2(t.grad(v, 0), -t.grad(v, 1));
      c2.segment<2>(2 * v) = Vec2(t.grad(v, 1), t.grad(v, 0));
    }
    const Mat6 h = t.weight * (c1 * c1.transpose() + c2 * c2.transpose());
    system.add(k, t, h, Vec6::Zero(), &pinned);
  }
  if (!system.solve(b, false, &pinned)) return false;
  // Scale to the rest area (LSCM's scale is the pins').
  double rest = 0.0, developed = 0.0;
  for (const Triangle& t : triangles) {
    rest += t.weight;
    developed += t.weight * deformation(t, b).determinant();
  }
  if (!(std::abs(developed) > 0)) return false;
  b *= std::sqrt(rest / std::abs(developed));
  if (developed < 0)  // mirror into the orientation of RA's normal
    for (int n = 0; n < nodes; ++n) b(2 * n + 1) = -b(2 * n + 1);
  return true;
}

// Rotates and shifts b so that node pin0 sits at the origin and pin1 on the +x axis.
void fix_gauge(Placement& b, int pin0, int pin1) {
  const Vec2 origin = at(b, pin0);
  const Vec2 axis = (at(b, pin1) - origin).normalized();
  Eigen::Matrix2d r;
  r << axis.x(), axis.y(), -axis.y(), axis.x();
  for (Eigen::Index n = 0; n < b.size() / 2; ++n)
    b.segment<2>(2 * n) = r * (b.segment<2>(2 * n) - origin);
}

struct NewtonOutcome {
  int iterations = 0;
  bool converged = false;
  bool failed = false;
};

// Newton with backtracking on sum(weight |E|^2); rigid motions held by pin0 (x, y) and
// pin1 (y) after fix_gauge.
NewtonOutcome minimise_strain(int nodes, const std::vector<Triangle>& triangles, int pin0, int pin1,
                              const DevelopmentOptions& options, Placement& b) {
  fix_gauge(b, pin0, pin1);
  TriangleSystem system(nodes, triangles, {2 * pin0, 2 * pin0 + 1, 2 * pin1 + 1});
  NewtonOutcome out;
  double current = energy(triangles, b);
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    out.iterations = iteration + 1;
    if (current == 0.0) {
      out.converged = true;
      break;
    }
    // Exact Newton while its Hessian is positive definite (always near the optimum, so the
    // convergence is quadratic), the convexified one otherwise.
    Eigen::VectorXd full_gradient, step;
    bool solved = false;
    for (const bool exact : {true, false}) {
      system.clear();
      full_gradient = Eigen::VectorXd::Zero(b.size());
      for (std::size_t k = 0; k < triangles.size(); ++k) {
        Mat6 h;
        Vec6 g;
        strain_derivatives(triangles[k], b, exact, h, g);
        system.add(k, triangles[k], h, g);
        for (int a = 0; a < 6; ++a)
          full_gradient(2 * triangles[k].nodes[to_size(a / 2)] + a % 2) += g(a);
      }
      solved = system.solve(step, /*require_positive=*/true);
      if (solved) break;
    }
    for (int damping = 0; !solved && damping < 8; ++damping) {
      system.add_to_diagonal(std::pow(10.0, damping - 10) *
                             std::max(system.max_diagonal(), 1e-300));
      solved = system.solve(step);
    }
    const double slope = 2.0 * full_gradient.dot(step);  // directional derivative of the energy
    double fraction = 1.0;
    Placement trial = b + step;
    double trial_energy = energy(triangles, trial);
    while (!(trial_energy <= current + 1e-4 * fraction * std::min(slope, 0.0)) && fraction > 1e-6) {
      fraction *= 0.5;
      trial = b + fraction * step;
      trial_energy = energy(triangles, trial);
    }
    const double step_mm = step.reshaped(2, step.size() / 2).colwise().norm().maxCoeff();
    if (!(trial_energy <= current)) {  // no descent left: converged only if at rounding level
      out.converged = step_mm <= options.step_tolerance_mm;
      break;
    }
    b = trial;
    current = trial_energy;
    if (fraction * step_mm <= options.step_tolerance_mm) {
      out.converged = true;
      break;
    }
  }
  return out;
}

// === Strains at the nodes

struct NodeStrain {
  double major = 0.0, minor = 0.0;
  Vec3 direction = Vec3::Zero();
  Vec2 developed_direction = Vec2::Zero();
};

// Green strain of the adjacent triangles (rest area weighted) taken into RA's tangent plane at
// the node, principal values turned into engineering strains (stretch - 1).
std::vector<NodeStrain> node_strains(const BSplineSurface& design, const Grid& g,
                                     const std::vector<Triangle>& triangles, const Placement& b) {
  std::vector<Eigen::Matrix3d> strain(to_size(g.count()), Eigen::Matrix3d::Zero());
  std::vector<Mat23> to_developed(to_size(g.count()), Mat23::Zero());
  std::vector<double> weight(to_size(g.count()), 0.0);
  for (const Triangle& t : triangles) {
    const Eigen::Matrix2d f = deformation(t, b);
    const Eigen::Matrix3d e = t.frame * green_strain(f) * t.frame.transpose();
    const Mat23 l = f * t.frame.transpose();
    for (int n : t.nodes) {
      strain[to_size(n)] += t.weight * e;
      to_developed[to_size(n)] += t.weight * l;
      weight[to_size(n)] += t.weight;
    }
  }
  std::vector<NodeStrain> out(to_size(g.count()));
  for (int n = 0; n < g.count(); ++n) {
    const Vec2 uv = g.params[to_size(n)];
    const Vec3 normal = design.normal(uv.x(), uv.y());
    const SurfaceDerivatives d = design.derivatives(uv.x(), uv.y());
    Vec3 e1 = d.du - d.du.dot(normal) * normal;
    if (!(e1.norm() > 1e-12 * (d.du.norm() + d.dv.norm())))
      e1 = d.dv - d.dv.dot(normal) * normal;  // collapsed row: S_u vanishes
    if (!(e1.norm() > 0)) e1 = normal.unitOrthogonal();
    e1.normalize();
    const Vec3 e2 = normal.cross(e1);
    Mat32 basis;
    basis << e1, e2;
    const Eigen::Matrix2d local =
        basis.transpose() * strain[to_size(n)] * basis / weight[to_size(n)];
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig;
    eig.computeDirect(local);
    auto engineering = [](double green) {
      return std::sqrt(std::max(0.0, 1.0 + 2.0 * green)) - 1.0;
    };
    NodeStrain& s = out[to_size(n)];
    s.major = engineering(eig.eigenvalues()(1));
    s.minor = engineering(eig.eigenvalues()(0));
    Eigen::Vector2d dir = eig.eigenvectors().col(1);
    if (dir.x() < 0 || (dir.x() == 0 && dir.y() < 0)) dir = -dir;
    s.direction = basis * dir;
    const Vec2 developed = to_developed[to_size(n)] * s.direction;
    s.developed_direction = developed.norm() > 0 ? developed.normalized() : Vec2::Zero();
  }
  return out;
}

// === The developed plate as a B-spline

std::vector<double> halve_spans(const std::vector<double>& knots, int degree) {
  std::vector<double> out;
  for (std::size_t k = 0; k + 1 < knots.size(); ++k) {
    out.push_back(knots[k]);
    if (knots[k + 1] > knots[k] && k >= to_size(degree))
      out.push_back(0.5 * (knots[k] + knots[k + 1]));
  }
  out.push_back(knots.back());
  return out;
}

Eigen::MatrixXd collocation(const std::vector<double>& knots, int degree,
                            const std::vector<double>& at) {
  const int count = static_cast<int>(knots.size()) - degree - 1;
  Eigen::MatrixXd n = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(at.size()), count);
  for (std::size_t r = 0; r < at.size(); ++r) {
    const int span = detail::find_span(knots, degree, count, at[r]);
    detail::BasisDerivatives basis;
    detail::basis_values(knots, degree, span, at[r], basis);
    for (int k = 0; k <= degree; ++k)
      n(static_cast<Eigen::Index>(r), span - degree + k) = basis.ders[0][to_size(k)];
  }
  return n;
}

struct SurfaceFit {
  std::vector<double> knots_u, knots_v;
  std::vector<Vec3> points;
  double max_mm = std::numeric_limits<double>::infinity();
  bool ok = false;
};

// Least squares of the node grid on a tensor-product space: separable, P = Nu^+ B Nv^+T.
SurfaceFit fit_nodes(const std::vector<double>& ku, int pu, const std::vector<double>& kv, int pv,
                     const std::vector<double>& us, const std::vector<double>& vs,
                     const Eigen::MatrixXd& x, const Eigen::MatrixXd& y) {
  SurfaceFit fit;
  const Eigen::MatrixXd nu = collocation(ku, pu, us), nv = collocation(kv, pv, vs);
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qu(nu), qv(nv);
  if (qu.rank() < nu.cols() || qv.rank() < nv.cols()) return fit;
  auto solve = [&](const Eigen::MatrixXd& values) -> Eigen::MatrixXd {
    const Eigen::MatrixXd along_u = qu.solve(values);  // n_u x cols
    return qv.solve(along_u.transpose()).transpose();  // n_u x n_v
  };
  const Eigen::MatrixXd px = solve(x), py = solve(y);
  const Eigen::MatrixXd rx = nu * px * nv.transpose() - x, ry = nu * py * nv.transpose() - y;
  fit.max_mm = std::sqrt((rx.array().square() + ry.array().square()).maxCoeff());
  fit.knots_u = ku;
  fit.knots_v = kv;
  for (Eigen::Index i = 0; i < px.rows(); ++i)
    for (Eigen::Index j = 0; j < px.cols(); ++j) fit.points.emplace_back(px(i, j), py(i, j), 0.0);
  fit.ok = true;
  return fit;
}

struct DevelopedSurface {
  BSplineSurface surface;
  double fit_max_mm;
};

DevelopedSurface fit_developed(const BSplineSurface& design, const Grid& g, const Placement& b,
                               double tolerance_mm) {
  const ParamDomain d = design.domain();
  const int pu = std::min(design.degree_u(), g.rows - 1),
            pv = std::min(design.degree_v(), g.cols - 1);
  std::vector<double> us, vs;
  for (int i = 0; i < g.rows; ++i) us.push_back(g.params[to_size(g.node(i, 0))].x());
  for (int j = 0; j < g.cols; ++j) vs.push_back(g.params[to_size(g.node(0, j))].y());
  Eigen::MatrixXd x(g.rows, g.cols), y(g.rows, g.cols);
  for (int i = 0; i < g.rows; ++i)
    for (int j = 0; j < g.cols; ++j) {
      x(i, j) = b(2 * g.node(i, j));
      y(i, j) = b(2 * g.node(i, j) + 1);
    }
  // RA's knots when its net is no larger than the node grid, else uniform ones.
  auto start = [](const std::vector<double>& knots, int degree, int design_degree, int count,
                  int nodes, double lo, double hi) {
    if (degree == design_degree && count <= nodes) return knots;
    return uniform_clamped_knots(degree, std::min(count, nodes), lo, hi);
  };
  std::vector<double> ku =
      start(design.knots_u(), pu, design.degree_u(), design.count_u(), g.rows, d.u_min, d.u_max);
  std::vector<double> kv =
      start(design.knots_v(), pv, design.degree_v(), design.count_v(), g.cols, d.v_min, d.v_max);
  SurfaceFit best = fit_nodes(ku, pu, kv, pv, us, vs, x, y);
  if (!best.ok) {  // RA's knots leave a span without nodes: uniform knots always have some
    ku = uniform_clamped_knots(pu, std::min(design.count_u(), g.rows), d.u_min, d.u_max);
    kv = uniform_clamped_knots(pv, std::min(design.count_v(), g.cols), d.v_min, d.v_max);
    best = fit_nodes(ku, pu, kv, pv, us, vs, x, y);
  }
  // Halve the spans of whichever direction helps more (both when neither helps alone), while
  // the net stays no larger than the node grid.
  auto room = [](const std::vector<double>& knots, int degree, int nodes) {
    return static_cast<int>(knots.size()) - degree - 1 <= nodes;
  };
  while (best.ok && best.max_mm > tolerance_mm) {
    const std::vector<double> finer_u = halve_spans(ku, pu), finer_v = halve_spans(kv, pv);
    const bool room_u = room(finer_u, pu, g.rows), room_v = room(finer_v, pv, g.cols);
    SurfaceFit by_u, by_v, by_both;
    if (room_u) by_u = fit_nodes(finer_u, pu, kv, pv, us, vs, x, y);
    if (room_v) by_v = fit_nodes(ku, pu, finer_v, pv, us, vs, x, y);
    SurfaceFit* chosen = by_u.max_mm <= by_v.max_mm ? &by_u : &by_v;
    if (room_u && room_v && !(chosen->max_mm < 0.5 * best.max_mm)) {
      by_both = fit_nodes(finer_u, pu, finer_v, pv, us, vs, x, y);
      if (by_both.max_mm < chosen->max_mm) chosen = &by_both;
    }
    if (!chosen->ok || !(chosen->max_mm < best.max_mm)) break;
    best = std::move(*chosen);
    ku = best.knots_u;
    kv = best.knots_v;
  }
  const int nu = static_cast<int>(best.knots_u.size()) - pu - 1;
  const int nv = static_cast<int>(best.knots_v.size()) - pv - 1;
  return {BSplineSurface(pu, pv, best.knots_u, best.knots_v, nu, nv, best.points), best.max_mm};
}

// === Placement of RA above RB (§5.1.1)

// Area centroid of RA's node mesh (both splits of every quad), the same construction as RB's
// so that a plate developing into itself is placed onto itself.
Vec3 mesh_mass_centre(const Grid& g, const std::vector<Triangle>& triangles) {
  Vec3 moment = Vec3::Zero();
  double area = 0.0;
  for (const Triangle& t : triangles) {
    const Vec3& p0 = g.points[to_size(t.nodes[0])];
    const Vec3& p1 = g.points[to_size(t.nodes[1])];
    const Vec3& p2 = g.points[to_size(t.nodes[2])];
    const double a = 0.5 * (p1 - p0).cross(p2 - p0).norm();
    moment += a * (p0 + p1 + p2) / 3.0;
    area += a;
  }
  return moment / area;
}

// The least value of up . RA(u, v) over the closed domain: the best local minima of a sampling
// refined by projected Newton (bounds held as active constraints).
double lowest_height(const BSplineSurface& s, const Vec3& up, int samples_u, int samples_v) {
  const ParamDomain d = s.domain();
  const detail::BezierPatches patches(s);
  const std::array<double, 2> lo{d.u_min, d.v_min}, hi{d.u_max, d.v_max};
  auto sample_param = [&](int i, int n, int axis) {
    return i == n - 1 ? hi[to_size(axis)]
                      : lo[to_size(axis)] + (hi[to_size(axis)] - lo[to_size(axis)]) * i / (n - 1);
  };
  std::vector<double> height(to_size(samples_u * samples_v));
  for (int i = 0; i < samples_u; ++i)
    for (int j = 0; j < samples_v; ++j)
      height[to_size(i * samples_v + j)] =
          up.dot(s.point(sample_param(i, samples_u, 0), sample_param(j, samples_v, 1)));
  std::vector<std::pair<double, int>> seeds;
  for (int i = 0; i < samples_u; ++i)
    for (int j = 0; j < samples_v; ++j) {
      const double h = height[to_size(i * samples_v + j)];
      bool local = true;
      for (int di = -1; di <= 1 && local; ++di)
        for (int dj = -1; dj <= 1 && local; ++dj) {
          const int a = i + di, c = j + dj;
          if ((di || dj) && a >= 0 && c >= 0 && a < samples_u && c < samples_v &&
              height[to_size(a * samples_v + c)] < h)
            local = false;
        }
      if (local) seeds.emplace_back(h, i * samples_v + j);
    }
  std::sort(seeds.begin(), seeds.end());
  if (seeds.size() > 8) seeds.resize(8);
  double lowest = seeds.front().first;
  const double span = std::max(hi[0] - lo[0], hi[1] - lo[1]);
  for (const auto& [h0, index] : seeds) {
    Eigen::Vector2d x(sample_param(index / samples_v, samples_u, 0),
                      sample_param(index % samples_v, samples_v, 1));
    double h = h0;
    for (int iteration = 0; iteration < 60; ++iteration) {
      const SurfaceDerivatives e = patches.derivatives(x.x(), x.y());
      const Eigen::Vector2d g(up.dot(e.du), up.dot(e.dv));
      Eigen::Matrix2d hess;
      hess << up.dot(e.duu), up.dot(e.duv), up.dot(e.duv), up.dot(e.dvv);
      std::array<bool, 2> free{};
      for (int a = 0; a < 2; ++a) {
        const bool at_lo = x(a) <= lo[to_size(a)] && g(a) > 0,
                   at_hi = x(a) >= hi[to_size(a)] && g(a) < 0;
        free[to_size(a)] = !at_lo && !at_hi;
      }
      Eigen::Vector2d step = Eigen::Vector2d::Zero();
      if (free[0] && free[1] && hess.determinant() > 0 && hess(0, 0) > 0) {
        step = -hess.inverse() * g;
      } else {  // a descent step on the free coordinates
        for (int a = 0; a < 2; ++a)
          if (free[to_size(a)]) step(a) = hess(a, a) > 0 ? -g(a) / hess(a, a) : -g(a);
      }
      const double limit = 0.1 * span;
      if (step.norm() > limit) step *= limit / step.norm();
      bool moved = false;
      for (double fraction = 1.0; fraction > 1e-10; fraction *= 0.5) {
        Eigen::Vector2d trial = x + fraction * step;
        trial.x() = std::clamp(trial.x(), lo[0], hi[0]);
        trial.y() = std::clamp(trial.y(), lo[1], hi[1]);
        const double ht = up.dot(patches.derivatives(trial.x(), trial.y()).point);
        if (ht < h) {
          moved = (trial - x).norm() > 1e-15 * span;
          x = trial;
          h = ht;
          break;
        }
      }
      if (!moved) break;
    }
    lowest = std::min(lowest, h);
  }
  return lowest;
}

Eigen::Isometry3d place_design(const BSplineSurface& design, const Grid& g,
                               const std::vector<Triangle>& triangles, const Placement& b,
                               const Vec3& design_centre) {
  std::vector<double> node_area(to_size(g.count()), 0.0);
  for (const Triangle& t : triangles)
    for (int n : t.nodes) node_area[to_size(n)] += t.weight / 3.0;
  std::vector<Vec3> developed(to_size(g.count()));
  for (int n = 0; n < g.count(); ++n) developed[to_size(n)] = Vec3(b(2 * n), b(2 * n + 1), 0.0);
  Eigen::Isometry3d placement = Eigen::Isometry3d::Identity();
  placement.linear() = horn_rigid_transform(g.points, developed, node_area).linear();
  placement.translation() = -(placement.linear() * design_centre);
  const Vec3 up = placement.linear().transpose() * Vec3::UnitZ();
  // Placed heights are up . RA + t_z: RA's lowest point comes to z = 0.
  placement.translation().z() = -lowest_height(design, up, 2 * g.rows - 1, 2 * g.cols - 1);
  return placement;
}

// Moves b so that RB's mass centre is the origin and the developed u direction is +x.
void to_reference_frame(const Grid& g, const std::vector<Triangle>& triangles, Placement& b) {
  Vec2 moment = Vec2::Zero();
  double area = 0.0;
  for (const Triangle& t : triangles) {
    const Vec2 p0 = at(b, t.nodes[0]), p1 = at(b, t.nodes[1]), p2 = at(b, t.nodes[2]);
    const Eigen::Matrix2d sides = (Eigen::Matrix2d() << p1 - p0, p2 - p0).finished();
    const double a = 0.5 * sides.determinant();  // each quad twice, weights cancel
    moment += a * (p0 + p1 + p2) / 3.0;
    area += a;
  }
  const Vec2 centre = moment / area;
  Vec2 first = Vec2::Zero(), last = Vec2::Zero();
  for (int j = 0; j < g.cols; ++j) {
    first += at(b, g.node(0, j));
    last += at(b, g.node(g.rows - 1, j));
  }
  Vec2 axis = last - first;
  axis = axis.norm() > 0 ? axis.normalized() : Vec2::UnitX();
  Eigen::Matrix2d r;
  r << axis.x(), axis.y(), -axis.y(), axis.x();
  for (int n = 0; n < g.count(); ++n) b.segment<2>(2 * n) = r * (at(b, n) - centre);
}

std::string node_name(const Grid& g, int n) {
  std::ostringstream s;
  s << "node (" << n / g.cols << ", " << n % g.cols << ") at (u=" << g.params[to_size(n)].x()
    << ", v=" << g.params[to_size(n)].y() << ")";
  return s.str();
}

}  // namespace

Result<Development> develop(const BSplineSurface& design, const DevelopmentOptions& options) {
  if (options.rows < 2 || options.cols < 2 || options.rows > 1000 || options.cols > 1000) {
    return make_error(ErrorCode::InvalidInput,
                      "development: node grid " + std::to_string(options.rows) + " x " +
                          std::to_string(options.cols) + " must be between 2 x 2 and 1000 x 1000");
  }
  if (!(options.step_tolerance_mm > 0) || !(options.fit_tolerance_mm > 0) ||
      options.max_iterations < 1 || options.threads < 0) {
    return make_error(ErrorCode::InvalidInput,
                      "development: step and fit tolerances must be positive, max_iterations >= 1, "
                      "threads >= 0");
  }
  const double area_design = design.area_mm2();
  const double size = design.control_box().size().norm();
  if (!std::isfinite(area_design) || !std::isfinite(size) || !(area_design > 1e-12 * size * size)) {
    return make_error(ErrorCode::InvalidInput,
                      "development: degenerate surface (area " + std::to_string(area_design) +
                          " mm^2 for a control net " + std::to_string(size) + " mm across)");
  }

  const Grid grid = make_grid(design, options.rows, options.cols);
  for (int n = 0; n < grid.count(); ++n)
    if (!grid.points[to_size(n)].allFinite())
      return make_error(ErrorCode::InvalidInput,
                        "development: surface point not finite at " + node_name(grid, n));
  const ExtendedSurface extended(design);
  const int threads = static_cast<int>(detail::thread_count(options.threads));
  const std::vector<Triangle> triangles =
      make_triangles(grid, edge_lengths(extended, grid, threads));
  std::vector<bool> covered(to_size(grid.count()), false);
  for (const Triangle& t : triangles)
    for (int n : t.nodes) covered[to_size(n)] = true;
  for (int n = 0; n < grid.count(); ++n)
    if (!covered[to_size(n)])
      return make_error(ErrorCode::InvalidInput,
                        "development: degenerate surface: " + node_name(grid, n) +
                            " lies in no triangle of positive area");

  // Pins: the two far ends of the longer grid diagonal.
  const int corners[4] = {grid.node(0, 0), grid.node(grid.rows - 1, grid.cols - 1),
                          grid.node(grid.rows - 1, 0), grid.node(0, grid.cols - 1)};
  const double diag_a =
      (grid.points[to_size(corners[0])] - grid.points[to_size(corners[1])]).norm();
  const double diag_b =
      (grid.points[to_size(corners[2])] - grid.points[to_size(corners[3])]).norm();
  const int pin0 = diag_a >= diag_b ? corners[0] : corners[2];
  const int pin1 = diag_a >= diag_b ? corners[1] : corners[3];

  Placement b;
  if (!conformal_start(grid.count(), triangles, pin0, pin1, std::max(diag_a, diag_b), b))
    return make_error(ErrorCode::InvalidInput,
                      "development: degenerate surface: the conformal map is singular");
  const NewtonOutcome newton = minimise_strain(grid.count(), triangles, pin0, pin1, options, b);
  if (newton.failed || !b.allFinite())
    return make_error(ErrorCode::Internal, "development: the strain minimisation broke down");
  for (const Triangle& t : triangles) {
    if (!(deformation(t, b).determinant() > 0)) {
      return make_error(ErrorCode::Unsupported,
                        "development: the least-strain development folds over itself near " +
                            node_name(grid, t.nodes[0]));
    }
  }
  to_reference_frame(grid, triangles, b);

  const std::vector<NodeStrain> strains = node_strains(design, grid, triangles, b);
  DevelopedSurface developed = fit_developed(design, grid, b, options.fit_tolerance_mm);
  const Vec3 centre = mesh_mass_centre(grid, triangles);
  const Eigen::Isometry3d reference_from_design = place_design(design, grid, triangles, b, centre);

  double rest = 0.0, developed_area = 0.0;
  for (const Triangle& t : triangles) {
    rest += t.weight;
    developed_area += t.weight * deformation(t, b).determinant();
  }
  Development out{.rows = grid.rows,
                  .cols = grid.cols,
                  .nodes = std::vector<DevelopmentNode>(to_size(grid.count())),
                  .max_strain = 0.0,
                  .mean_strain = 0.0,
                  .area_design_mm2 = area_design,
                  .area_developed_mm2 = area_design * developed_area / rest,
                  .energy_mm2 = energy(triangles, b),
                  .iterations = newton.iterations,
                  .converged = newton.converged,
                  .developed_surface = std::move(developed.surface),
                  .developed_fit_max_mm = developed.fit_max_mm,
                  .reference_from_design = reference_from_design,
                  .design_mass_centre = centre};
  double sum = 0.0;
  for (int n = 0; n < grid.count(); ++n) {
    DevelopmentNode& node = out.nodes[to_size(n)];
    const NodeStrain& s = strains[to_size(n)];
    node.u = grid.params[to_size(n)].x();
    node.v = grid.params[to_size(n)].y();
    node.design_point = grid.points[to_size(n)];
    node.design_point_reference = reference_from_design * node.design_point;
    node.developed_point = Vec3(b(2 * n), b(2 * n + 1), 0.0);
    node.strain_major = s.major;
    node.strain_minor = s.minor;
    node.major_direction = s.direction;
    node.major_direction_developed =
        Vec3(s.developed_direction.x(), s.developed_direction.y(), 0.0);
    const double largest = std::max(std::abs(s.major), std::abs(s.minor));
    out.max_strain = std::max(out.max_strain, largest);
    sum += largest;
  }
  out.mean_strain = sum / grid.count();
  return out;
}

}  // namespace hullform::geometry
