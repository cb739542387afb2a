#include "hullform/plant/shell.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <utility>

#include "hullform/core/expects.hpp"

namespace hullform::plant {
namespace {

using Matrix39 = Eigen::Matrix<double, 3, 9>;
using Matrix318 = Eigen::Matrix<double, 3, 18>;
using Matrix18 = Eigen::Matrix<double, 18, 18>;
using Vector18 = Eigen::Matrix<double, 18, 1>;

// Conjugate gradients on a stale factorisation: give up (and refactor) after this many, and
// refactor for the next step once a solve needed more than kRefactorAfterCgIterations.
constexpr int kMaxCgIterations = 20;
constexpr int kRefactorAfterCgIterations = 10;
constexpr int kSlots = 6;  // three triangle vertices, then the vertex across each edge
constexpr int kLocal = 3 * kSlots;

// Symmetric 2x2 tensor stored as (11, 12, 22).
Eigen::Matrix2d unpack(const Eigen::Vector3d& s) {
  Eigen::Matrix2d m;
  m << s(0), s(1), s(1), s(2);
  return m;
}

// The quadratic form r -> lambda tr^2(G R) + 2 mu tr((G R)^2) on symmetric R = (r11, r12, r22),
// G = a_bar^-1: plane-stress St Venant-Kirchhoff in the triangle's own (oblique) basis.
Eigen::Matrix3d svk_form(const Eigen::Vector3d& rest_metric, double lambda, double mu) {
  const Eigen::Matrix2d g = unpack(rest_metric).inverse();
  const Eigen::Vector3d trace(g(0, 0), 2.0 * g(0, 1), g(1, 1));
  // Entries of P = G R as linear functions of r.
  const Eigen::Vector3d p11(g(0, 0), g(0, 1), 0.0);
  const Eigen::Vector3d p12(0.0, g(0, 0), g(0, 1));
  const Eigen::Vector3d p21(g(0, 1), g(1, 1), 0.0);
  const Eigen::Vector3d p22(0.0, g(0, 1), g(1, 1));
  const Eigen::Matrix3d trace_of_square =
      p11 * p11.transpose() + p12 * p21.transpose() + p21 * p12.transpose() + p22 * p22.transpose();
  return lambda * trace * trace.transpose() + 2.0 * mu * trace_of_square;
}

double rest_area(const Eigen::Vector3d& rest_metric) {
  return 0.5 * std::sqrt(std::max(
                   0.0, rest_metric(0) * rest_metric(2) - rest_metric(1) * rest_metric(1)));
}

struct Stencil {
  std::array<int, kSlots> vertex{};
  std::array<Vec3, kSlots> p;
  std::array<bool, kSlots> present{};
};

// Membrane residual r = a - a_bar and its Jacobian over the triangle's 9 coordinates.
void membrane_terms(const Stencil& s, const Eigen::Vector3d& rest_metric, Eigen::Vector3d& r,
                    Matrix39* jacobian) {
  const Vec3 e1 = s.p[1] - s.p[0];
  const Vec3 e2 = s.p[2] - s.p[0];
  r = Eigen::Vector3d(e1.dot(e1), e1.dot(e2), e2.dot(e2)) - rest_metric;
  if (jacobian == nullptr) return;
  Matrix39& j = *jacobian;
  j.setZero();
  j.block<1, 3>(0, 0) = -2.0 * e1.transpose();
  j.block<1, 3>(0, 3) = 2.0 * e1.transpose();
  j.block<1, 3>(1, 0) = -(e1 + e2).transpose();
  j.block<1, 3>(1, 3) = e2.transpose();
  j.block<1, 3>(1, 6) = e1.transpose();
  j.block<1, 3>(2, 0) = -2.0 * e2.transpose();
  j.block<1, 3>(2, 6) = 2.0 * e2.transpose();
}

// Second derivatives of a11, a12, a22 are constant 3x3 vertex-block patterns (times I3).
const std::array<Eigen::Matrix3d, 3>& metric_hessian_patterns() {
  static const std::array<Eigen::Matrix3d, 3> patterns = [] {
    std::array<Eigen::Matrix3d, 3> m;
    m[0] << 2, -2, 0, -2, 2, 0, 0, 0, 0;
    m[1] << 2, -1, -1, -1, 0, 1, -1, 1, 0;
    m[2] << 2, 0, -2, 0, 0, 0, -2, 0, 2;
    return m;
  }();
  return patterns;
}

// s = h sin(phi/2) for the hinge with c opposite in this triangle, edge a -> b (this
// triangle's orientation), d opposite in the neighbour; gradient over (c, a, b, d).
// phi > 0 when the surface bends toward this triangle's normal (a valley seen from it).
double hinge_term(const Vec3& c, const Vec3& a, const Vec3& b, const Vec3& d,
                  Eigen::Matrix<double, 12, 1>* gradient) {
  const Vec3 edge = b - a;
  const double edge_length = edge.norm();
  const Vec3 n1_raw = (a - c).cross(b - c);
  const Vec3 n2_raw = (d - b).cross(d - a);
  const double n1_sq = n1_raw.squaredNorm();
  const double n2_sq = n2_raw.squaredNorm();
  const double n1_len = std::sqrt(n1_sq);
  const Vec3 n1 = n1_raw / n1_len;
  const Vec3 n2 = n2_raw / std::sqrt(n2_sq);
  const double phi = std::atan2(n1.cross(n2).dot(a - b) / edge_length, n1.dot(n2));
  const double height = n1_len / edge_length;
  const double half_sin = std::sin(0.5 * phi);
  const double s = height * half_sin;
  if (gradient == nullptr) return s;
  // Dihedral angle gradient (Bridson, Marino & Fedkiw 2003).
  const Vec3 w1 = n1_raw / n1_sq;
  const Vec3 w2 = n2_raw / n2_sq;
  const Vec3 dphi_c = edge_length * w1;
  const Vec3 dphi_d = edge_length * w2;
  const Vec3 dphi_a =
      ((c - b).dot(edge) / edge_length) * w1 + ((d - b).dot(edge) / edge_length) * w2;
  const Vec3 dphi_b =
      -((c - a).dot(edge) / edge_length) * w1 - ((d - a).dot(edge) / edge_length) * w2;
  // Height of c over the line a b.
  const double t = (c - a).dot(edge) / (edge_length * edge_length);
  const Vec3 up = (c - a - t * edge) / height;
  const double k_phi = 0.5 * height * std::cos(0.5 * phi);
  Eigen::Matrix<double, 12, 1>& g = *gradient;
  g.segment<3>(0) = half_sin * up + k_phi * dphi_c;
  g.segment<3>(3) = -half_sin * (1.0 - t) * up + k_phi * dphi_a;
  g.segment<3>(6) = -half_sin * t * up + k_phi * dphi_b;
  g.segment<3>(9) = k_phi * dphi_d;
  return s;
}

// II = 2 [[s0 + s1, s0], [s0, s0 + s2]] in the (e1, e2) basis, and its Jacobian over the
// stencil's 18 coordinates (columns of missing neighbours stay zero).
Eigen::Vector3d second_form_terms(const Stencil& s, Matrix318* jacobian) {
  std::array<double, 3> hinge{0.0, 0.0, 0.0};
  std::array<Eigen::Matrix<double, 1, kLocal>, 3> dhinge;
  for (int k = 0; k < 3; ++k) {
    dhinge[k].setZero();
    if (!s.present[3 + k]) continue;  // boundary edge: mid-edge normal = face normal
    const int ia = (k + 1) % 3;
    const int ib = (k + 2) % 3;
    Eigen::Matrix<double, 12, 1> g;
    hinge[k] = hinge_term(s.p[k], s.p[ia], s.p[ib], s.p[3 + k], jacobian ? &g : nullptr);
    if (jacobian == nullptr) continue;
    dhinge[k].segment<3>(3 * k) = g.segment<3>(0).transpose();
    dhinge[k].segment<3>(3 * ia) = g.segment<3>(3).transpose();
    dhinge[k].segment<3>(3 * ib) = g.segment<3>(6).transpose();
    dhinge[k].segment<3>(3 * (3 + k)) = g.segment<3>(9).transpose();
  }
  if (jacobian != nullptr) {
    jacobian->row(0) = 2.0 * (dhinge[0] + dhinge[1]);
    jacobian->row(1) = 2.0 * dhinge[0];
    jacobian->row(2) = 2.0 * (dhinge[0] + dhinge[2]);
  }
  return {2.0 * (hinge[0] + hinge[1]), 2.0 * hinge[0], 2.0 * (hinge[0] + hinge[2])};
}

// d II / d s_k: the part of the second form the mid-edge normal of edge k moves.
Eigen::Vector3d second_form_direction(int k) {
  switch (k) {
    case 0:
      return {2.0, 2.0, 2.0};
    case 1:
      return {2.0, 0.0, 0.0};
    default:
      return {0.0, 0.0, 2.0};
  }
}

Stencil make_stencil(const std::array<int, 3>& tri, const std::array<int, 3>& opposite,
                     const std::vector<Vec3>& x) {
  Stencil s;
  for (int k = 0; k < 3; ++k) {
    s.vertex[k] = tri[k];
    s.present[k] = true;
    s.p[k] = x[static_cast<std::size_t>(tri[k])];
    s.vertex[3 + k] = opposite[k];
    s.present[3 + k] = opposite[k] >= 0;
    s.p[3 + k] = opposite[k] >= 0 ? x[static_cast<std::size_t>(opposite[k])] : Vec3::Zero();
  }
  return s;
}

// The tangent 3x3 tensor T with e_i^T T e_j = form_ij on the triangle's edges.
Eigen::Matrix3d tensor_from_form(const Vec3& e1, const Vec3& e2, const Eigen::Vector3d& form) {
  Eigen::Matrix<double, 3, 2> basis;
  basis << e1, e2;
  const Eigen::Matrix2d metric = basis.transpose() * basis;
  const Eigen::Matrix<double, 3, 2> dual = basis * metric.inverse();
  return dual * unpack(form) * dual.transpose();
}

Eigen::Vector3d form_from_tensor(const Vec3& e1, const Vec3& e2, const Eigen::Matrix3d& tensor) {
  const Eigen::Matrix3d sym = 0.5 * (tensor + tensor.transpose());
  return {e1.dot(sym * e1), e1.dot(sym * e2), e2.dot(sym * e2)};
}

}  // namespace

// === Solver cache: support components, sparsity pattern, element-to-value map, factorisation.
struct DiscreteShell::Cache {
  std::array<int, 6> fixed_dofs{};
  std::vector<int> free_index;  // per global dof: reduced index or -1
  int free_count = 0;
  Eigen::SparseMatrix<double> hessian;  // lower triangle of the reduced Hessian
  std::vector<int> value_slot;          // per triangle, kLocal*kLocal indices into valuePtr or -1
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::AMDOrdering<int>> ldlt;
  bool analysed = false;
  bool factor_valid = false;
};

DiscreteShell::DiscreteShell(TriangleMesh mesh, ShellMaterial material)
    : material_(material),
      positions_(std::move(mesh.vertices)),
      triangles_(std::move(mesh.triangles)) {
  HF_EXPECTS(!triangles_.empty());
  HF_EXPECTS(material_.thickness_mm > 0 && material_.youngs_modulus_mpa > 0);
  HF_EXPECTS(material_.poisson_ratio > -1.0 && material_.poisson_ratio < 0.5);
  for (const auto& tri : triangles_) {
    for (int v : tri) HF_EXPECTS(v >= 0 && static_cast<std::size_t>(v) < positions_.size());
  }
  build_neighbours();
  rest_.resize(triangles_.size());
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    const Stencil s = make_stencil(triangles_[t], opposite_[t], positions_);
    Eigen::Vector3d r;
    membrane_terms(s, Eigen::Vector3d::Zero(), r, nullptr);
    HF_EXPECTS(rest_area(r) > 0);
    rest_[t].metric = r;
    rest_[t].second_form = second_form_terms(s, nullptr);
    update_stiffness(t);
  }
  choose_default_support();
}

DiscreteShell::~DiscreteShell() = default;
DiscreteShell::DiscreteShell(DiscreteShell&&) noexcept = default;
DiscreteShell& DiscreteShell::operator=(DiscreteShell&&) noexcept = default;

DiscreteShell::DiscreteShell(const DiscreteShell& other)
    : material_(other.material_),
      positions_(other.positions_),
      triangles_(other.triangles_),
      opposite_(other.opposite_),
      rest_(other.rest_),
      support_(other.support_) {}

DiscreteShell& DiscreteShell::operator=(const DiscreteShell& other) {
  if (this != &other) {
    DiscreteShell copy(other);
    *this = std::move(copy);
  }
  return *this;
}

void DiscreteShell::build_neighbours() {
  std::map<std::pair<int, int>, std::pair<std::size_t, int>> directed;  // edge -> (triangle, k)
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const int a = triangles_[t][static_cast<std::size_t>((k + 1) % 3)];
      const int b = triangles_[t][static_cast<std::size_t>((k + 2) % 3)];
      const bool fresh = directed.emplace(std::make_pair(a, b), std::make_pair(t, k)).second;
      HF_EXPECTS(fresh);  // a directed edge twice: non-manifold or inconsistently oriented
    }
  }
  opposite_.assign(triangles_.size(), {-1, -1, -1});
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const int a = triangles_[t][static_cast<std::size_t>((k + 1) % 3)];
      const int b = triangles_[t][static_cast<std::size_t>((k + 2) % 3)];
      const auto it = directed.find({b, a});
      if (it == directed.end()) continue;
      const auto [u, m] = it->second;
      opposite_[t][static_cast<std::size_t>(k)] = triangles_[u][static_cast<std::size_t>(m)];
    }
  }
}

void DiscreteShell::update_stiffness(std::size_t t) {
  const double e = material_.youngs_modulus_mpa;
  const double nu = material_.poisson_ratio;
  const double lambda = e * nu / (1.0 - nu * nu);
  const double mu = e / (2.0 * (1.0 + nu));
  const double h = material_.thickness_mm;
  RestState& rest = rest_[t];
  const Eigen::Matrix3d form = svk_form(rest.metric, lambda, mu);
  const double area = rest_area(rest.metric);
  rest.membrane_stiffness = area * (h / 4.0) * form;
  rest.bending_stiffness = area * (h * h * h / 12.0) * form;
  // A free edge carries no moment: its mid-edge normal is free, so the term s_k it would
  // give (II = M s) is minimised out of this triangle's quadratic energy, leaving the
  // stiffness projected off the directions M e_k.
  Eigen::Matrix<double, 3, Eigen::Dynamic> free_directions(3, 0);
  for (int k = 0; k < 3; ++k) {
    if (opposite_[t][static_cast<std::size_t>(k)] >= 0) continue;
    free_directions.conservativeResize(Eigen::NoChange, free_directions.cols() + 1);
    free_directions.col(free_directions.cols() - 1) = second_form_direction(k);
  }
  if (free_directions.cols() > 0) {
    const Eigen::Matrix3d& c = rest.bending_stiffness;
    const Eigen::MatrixXd cm = c * free_directions;
    const Eigen::MatrixXd reduced = free_directions.transpose() * cm;
    rest.bending_stiffness = c - cm * reduced.ldlt().solve(cm.transpose());
    rest.bending_stiffness =
        0.5 * (rest.bending_stiffness + rest.bending_stiffness.transpose()).eval();
  }
}

void DiscreteShell::transform(const Eigen::Isometry3d& to_from_from) {
  for (Vec3& p : positions_) p = to_from_from * p;
  // The factorisation stays a good preconditioner for the conjugate gradients while the
  // plate turns by a few degrees; a larger turn needs a new one.
  constexpr double kKeepFactorBelowRad = 0.05;
  if (cache_ && Eigen::AngleAxisd(to_from_from.linear()).angle() > kKeepFactorBelowRad) {
    cache_->factor_valid = false;
  }
}

void DiscreteShell::set_positions(std::vector<Vec3> positions) {
  HF_EXPECTS(positions.size() == positions_.size());
  positions_ = std::move(positions);
  if (cache_) cache_->factor_valid = false;
}

Vec3 DiscreteShell::triangle_normal(std::size_t t) const {
  const auto& tri = triangles_[t];
  const Vec3& p0 = positions_[static_cast<std::size_t>(tri[0])];
  return (positions_[static_cast<std::size_t>(tri[1])] - p0)
      .cross(positions_[static_cast<std::size_t>(tri[2])] - p0)
      .normalized();
}

double DiscreteShell::triangle_area(std::size_t t) const {
  const auto& tri = triangles_[t];
  const Vec3& p0 = positions_[static_cast<std::size_t>(tri[0])];
  return 0.5 * (positions_[static_cast<std::size_t>(tri[1])] - p0)
                   .cross(positions_[static_cast<std::size_t>(tri[2])] - p0)
                   .norm();
}

std::vector<Vec3> DiscreteShell::vertex_normals() const {
  std::vector<Vec3> normals(positions_.size(), Vec3::Zero());
  for (const auto& tri : triangles_) {
    const Vec3& p0 = positions_[static_cast<std::size_t>(tri[0])];
    const Vec3 area_normal = (positions_[static_cast<std::size_t>(tri[1])] - p0)
                                 .cross(positions_[static_cast<std::size_t>(tri[2])] - p0);
    for (int v : tri) normals[static_cast<std::size_t>(v)] += area_normal;
  }
  for (Vec3& n : normals) n.normalize();
  return normals;
}

Eigen::Matrix3d DiscreteShell::curvature_tensor(std::size_t t) const {
  const Stencil s = make_stencil(triangles_[t], opposite_[t], positions_);
  Eigen::Vector3d form = second_form_terms(s, nullptr);
  // On a free edge the mid-edge normal takes the value that minimises the bending energy.
  Eigen::Matrix<double, 3, Eigen::Dynamic> free_directions(3, 0);
  for (int k = 0; k < 3; ++k) {
    if (opposite_[t][static_cast<std::size_t>(k)] >= 0) continue;
    free_directions.conservativeResize(Eigen::NoChange, free_directions.cols() + 1);
    free_directions.col(free_directions.cols() - 1) = second_form_direction(k);
  }
  if (free_directions.cols() > 0) {
    const double e = material_.youngs_modulus_mpa;
    const double nu = material_.poisson_ratio;
    const Eigen::Matrix3d c =
        svk_form(rest_[t].metric, e * nu / (1.0 - nu * nu), e / (2.0 * (1.0 + nu)));
    const Eigen::MatrixXd cm = c * free_directions;
    const Eigen::VectorXd free_values = (free_directions.transpose() * cm)
                                            .ldlt()
                                            .solve(-cm.transpose() * (form - rest_[t].second_form));
    form += free_directions * free_values;
  }
  return tensor_from_form(s.p[1] - s.p[0], s.p[2] - s.p[0], form);
}

void DiscreteShell::add_inherent_deformation(std::size_t t, const Eigen::Matrix3d& strain,
                                             const Eigen::Matrix3d& curvature) {
  HF_EXPECTS(t < triangles_.size());
  const auto& tri = triangles_[t];
  const Vec3& p0 = positions_[static_cast<std::size_t>(tri[0])];
  const Vec3 e1 = positions_[static_cast<std::size_t>(tri[1])] - p0;
  const Vec3 e2 = positions_[static_cast<std::size_t>(tri[2])] - p0;
  RestState& rest = rest_[t];
  // The current edges stand in for the rest edges: they differ by the elastic strain, so
  // the error is (elastic strain) x (eigenstrain), ~1e-7.
  rest.metric += 2.0 * form_from_tensor(e1, e2, strain);
  rest.second_form += form_from_tensor(e1, e2, curvature);
  HF_EXPECTS(rest_area(rest.metric) > 0);
  update_stiffness(t);
}

double DiscreteShell::membrane_energy(const std::vector<Vec3>& x) const {
  HF_EXPECTS(x.size() == positions_.size());
  double total = 0.0;
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    const Stencil s = make_stencil(triangles_[t], opposite_[t], x);
    Eigen::Vector3d r;
    membrane_terms(s, rest_[t].metric, r, nullptr);
    total += 0.5 * r.dot(rest_[t].membrane_stiffness * r);
  }
  return total;
}

double DiscreteShell::bending_energy(const std::vector<Vec3>& x) const {
  HF_EXPECTS(x.size() == positions_.size());
  double total = 0.0;
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    const Stencil s = make_stencil(triangles_[t], opposite_[t], x);
    const Eigen::Vector3d r = second_form_terms(s, nullptr) - rest_[t].second_form;
    total += 0.5 * r.dot(rest_[t].bending_stiffness * r);
  }
  return total;
}

double DiscreteShell::energy(const std::vector<Vec3>& x) const {
  return membrane_energy(x) + bending_energy(x);
}

double DiscreteShell::energy() const { return energy(positions_); }

Eigen::VectorXd DiscreteShell::gradient(const std::vector<Vec3>& x) const {
  HF_EXPECTS(x.size() == positions_.size());
  Eigen::VectorXd g = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(3 * x.size()));
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    const Stencil s = make_stencil(triangles_[t], opposite_[t], x);
    Eigen::Vector3d rm;
    Matrix39 jm;
    membrane_terms(s, rest_[t].metric, rm, &jm);
    Matrix318 jb;
    const Eigen::Vector3d rb = second_form_terms(s, &jb) - rest_[t].second_form;
    Vector18 local = jb.transpose() * (rest_[t].bending_stiffness * rb);
    local.head<9>() += jm.transpose() * (rest_[t].membrane_stiffness * rm);
    for (int slot = 0; slot < kSlots; ++slot) {
      if (!s.present[static_cast<std::size_t>(slot)]) continue;
      g.segment<3>(3 * s.vertex[static_cast<std::size_t>(slot)]) += local.segment<3>(3 * slot);
    }
  }
  return g;
}

// === Support

void DiscreteShell::choose_default_support() {
  Vec3 centroid = Vec3::Zero();
  for (const Vec3& p : positions_) centroid += p;
  centroid /= static_cast<double>(positions_.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Vec3& p : positions_) scatter += (p - centroid) * (p - centroid).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  const Vec3 axis1 = eig.eigenvectors().col(2);
  const Vec3 axis2 = eig.eigenvectors().col(1);
  double extent1 = 0.0;
  double extent2 = 0.0;
  for (const Vec3& p : positions_) {
    extent1 = std::max(extent1, std::abs((p - centroid).dot(axis1)));
    extent2 = std::max(extent2, std::abs((p - centroid).dot(axis2)));
  }
  auto nearest = [&](const Vec3& q, int avoid_a, int avoid_b) {
    int best = -1;
    double best_d = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < positions_.size(); ++i) {
      const int id = static_cast<int>(i);
      if (id == avoid_a || id == avoid_b) continue;
      const double d = (positions_[i] - q).squaredNorm();
      if (d < best_d) {
        best_d = d;
        best = id;
      }
    }
    return best;
  };
  const int p0 = nearest(centroid, -1, -1);
  const Vec3 c0 = positions_[static_cast<std::size_t>(p0)];
  const int p1 = nearest(c0 + 0.25 * extent1 * axis1, p0, -1);
  const int p2 = nearest(c0 + 0.25 * std::max(extent2, 1e-3 * extent1) * axis2, p0, p1);
  HF_EXPECTS(p1 >= 0 && p2 >= 0);
  support_ = {p0, p1, p2};
  cache_.reset();
}

void DiscreteShell::set_support(const std::array<int, 3>& vertices) {
  for (int v : vertices) HF_EXPECTS(v >= 0 && static_cast<std::size_t>(v) < positions_.size());
  HF_EXPECTS(vertices[0] != vertices[1] && vertices[0] != vertices[2] &&
             vertices[1] != vertices[2]);
  support_ = vertices;
  cache_.reset();
}

namespace {

// The six held components: all of the first support vertex, the two components of the second
// and the one of the third (cell axes) that best stop the three rotations about the first.
std::array<int, 6> support_components(const std::array<int, 3>& support, const std::vector<Vec3>& x,
                                      const std::array<int, 6>* current) {
  const Vec3 r1 = x[static_cast<std::size_t>(support[1])] - x[static_cast<std::size_t>(support[0])];
  const Vec3 r2 = x[static_cast<std::size_t>(support[2])] - x[static_cast<std::size_t>(support[0])];
  const double scale = r1.norm() * r1.norm() * r2.norm();
  std::array<int, 3> best{0, 1, 2};
  double best_det = -1.0;
  for (int j1 = 0; j1 < 3; ++j1) {
    for (int j2 = j1 + 1; j2 < 3; ++j2) {
      for (int j3 = 0; j3 < 3; ++j3) {
        Eigen::Matrix3d m;
        m.row(0) = r1.cross(Vec3::Unit(j1)).transpose();
        m.row(1) = r1.cross(Vec3::Unit(j2)).transpose();
        m.row(2) = r2.cross(Vec3::Unit(j3)).transpose();
        const double det = std::abs(m.determinant());
        if (det > best_det * (1.0 + 1e-9)) {
          best_det = det;
          best = {j1, j2, j3};
        }
      }
    }
  }
  HF_EXPECTS(best_det > 1e-9 * scale);  // the support vertices are (nearly) collinear
  if (current != nullptr) {
    // Keep the components in use while they still hold well: a new choice means a new
    // sparsity pattern and factorisation.
    const std::array<int, 3> axes{(*current)[3] % 3, (*current)[4] % 3, (*current)[5] % 3};
    Eigen::Matrix3d m;
    m.row(0) = r1.cross(Vec3::Unit(axes[0])).transpose();
    m.row(1) = r1.cross(Vec3::Unit(axes[1])).transpose();
    m.row(2) = r2.cross(Vec3::Unit(axes[2])).transpose();
    if ((*current)[0] == 3 * support[0] && (*current)[3] / 3 == support[1] &&
        (*current)[5] / 3 == support[2] && std::abs(m.determinant()) >= 0.5 * best_det) {
      return *current;
    }
  }
  return {3 * support[0],           3 * support[0] + 1,       3 * support[0] + 2,
          3 * support[1] + best[0], 3 * support[1] + best[1], 3 * support[2] + best[2]};
}

}  // namespace

// === Newton

void DiscreteShell::build_cache(const std::array<int, 6>& fixed) {
  cache_ = std::make_unique<Cache>();
  Cache& c = *cache_;
  c.fixed_dofs = fixed;
  const std::size_t dofs = 3 * positions_.size();
  c.free_index.assign(dofs, 0);
  for (int f : fixed) c.free_index[static_cast<std::size_t>(f)] = -1;
  for (std::size_t i = 0; i < dofs; ++i) {
    if (c.free_index[i] == 0) c.free_index[i] = c.free_count++;
  }
  auto global = [&](const Stencil& s, int local) {
    const auto slot = static_cast<std::size_t>(local / 3);
    if (!s.present[slot]) return -1;
    return c.free_index[static_cast<std::size_t>(3 * s.vertex[slot] + local % 3)];
  };
  // Pattern: every pair of stencil coordinates, lower triangle of the reduced system.
  std::vector<Eigen::Triplet<double>> pattern;
  pattern.reserve(triangles_.size() * kLocal * (kLocal + 1) / 2);
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    const Stencil s = make_stencil(triangles_[t], opposite_[t], positions_);
    for (int i = 0; i < kLocal; ++i) {
      const int gi = global(s, i);
      for (int j = 0; gi >= 0 && j < kLocal; ++j) {
        const int gj = global(s, j);
        if (gj >= 0 && gi >= gj) pattern.emplace_back(gi, gj, 0.0);
      }
    }
  }
  c.hessian.resize(c.free_count, c.free_count);
  c.hessian.setFromTriplets(pattern.begin(), pattern.end());
  c.hessian.makeCompressed();
  // Where each element entry lands in the compressed value array.
  c.value_slot.assign(triangles_.size() * kLocal * kLocal, -1);
  const int* outer = c.hessian.outerIndexPtr();
  const int* inner = c.hessian.innerIndexPtr();
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    const Stencil s = make_stencil(triangles_[t], opposite_[t], positions_);
    for (int i = 0; i < kLocal; ++i) {
      const int gi = global(s, i);
      for (int j = 0; gi >= 0 && j < kLocal; ++j) {
        const int gj = global(s, j);
        if (gj < 0 || gi < gj) continue;
        const int* hit = std::lower_bound(inner + outer[gj], inner + outer[gj + 1], gi);
        c.value_slot[t * kLocal * kLocal + static_cast<std::size_t>(i * kLocal + j)] =
            static_cast<int>(hit - inner);
      }
    }
  }
}

Eigen::VectorXd DiscreteShell::assemble(bool membrane_geometric_stiffness) {
  Cache& c = *cache_;
  double* values = c.hessian.valuePtr();
  std::fill(values, values + c.hessian.nonZeros(), 0.0);
  Eigen::VectorXd full = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(3 * positions_.size()));
  const auto& patterns = metric_hessian_patterns();
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    const Stencil s = make_stencil(triangles_[t], opposite_[t], positions_);
    const RestState& rest = rest_[t];
    Eigen::Vector3d rm;
    Matrix39 jm;
    membrane_terms(s, rest.metric, rm, &jm);
    Matrix318 jb;
    const Eigen::Vector3d rb = second_form_terms(s, &jb) - rest.second_form;
    const Eigen::Vector3d stress = rest.membrane_stiffness * rm;
    Vector18 local_gradient = jb.transpose() * (rest.bending_stiffness * rb);
    local_gradient.head<9>() += jm.transpose() * stress;
    Matrix18 local = jb.transpose() * rest.bending_stiffness * jb;
    local.topLeftCorner<9, 9>() += jm.transpose() * rest.membrane_stiffness * jm;
    if (membrane_geometric_stiffness) {
      const Eigen::Matrix3d blocks =
          stress(0) * patterns[0] + stress(1) * patterns[1] + stress(2) * patterns[2];
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b)
          local.block<3, 3>(3 * a, 3 * b).diagonal().array() += blocks(a, b);
      }
    }
    const int* slot = &c.value_slot[t * kLocal * kLocal];
    for (int i = 0; i < kLocal * kLocal; ++i) {
      if (slot[i] >= 0) values[slot[i]] += local(i / kLocal, i % kLocal);
    }
    for (int v = 0; v < kSlots; ++v) {
      if (!s.present[static_cast<std::size_t>(v)]) continue;
      full.segment<3>(3 * s.vertex[static_cast<std::size_t>(v)]) +=
          local_gradient.segment<3>(3 * v);
    }
  }
  Eigen::VectorXd reduced(c.free_count);
  for (std::size_t i = 0; i < c.free_index.size(); ++i) {
    if (c.free_index[i] >= 0) reduced(c.free_index[i]) = full(static_cast<Eigen::Index>(i));
  }
  return reduced;
}

bool DiscreteShell::factorize() {
  Cache& c = *cache_;
  if (!c.analysed) {
    c.ldlt.analyzePattern(c.hessian);
    c.analysed = true;
  }
  c.ldlt.factorize(c.hessian);
  c.factor_valid = c.ldlt.info() == Eigen::Success && c.ldlt.vectorD().minCoeff() > 0.0;
  return c.factor_valid;
}

std::optional<Eigen::VectorXd> DiscreteShell::preconditioned_cg(const Eigen::VectorXd& rhs,
                                                                double tolerance, int* iterations) {
  Cache& c = *cache_;
  const auto hessian = c.hessian.selfadjointView<Eigen::Lower>();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(rhs.size());
  Eigen::VectorXd r = rhs;
  Eigen::VectorXd z = c.ldlt.solve(r);
  Eigen::VectorXd p = z;
  double rz = r.dot(z);
  const double stop = tolerance * rhs.norm();
  for (int k = 0; k < kMaxCgIterations; ++k) {
    const Eigen::VectorXd hp = hessian * p;
    const double curvature = p.dot(hp);
    if (!(curvature > 0)) return std::nullopt;  // not positive definite here
    const double alpha = rz / curvature;
    x += alpha * p;
    r -= alpha * hp;
    if (r.norm() <= stop) {
      *iterations = k + 1;
      return x;
    }
    z = c.ldlt.solve(r);
    const double rz_next = r.dot(z);
    p = z + (rz_next / rz) * p;
    rz = rz_next;
  }
  return std::nullopt;
}

std::vector<Vec3> DiscreteShell::stepped(const Eigen::VectorXd& step, double alpha) const {
  std::vector<Vec3> x = positions_;
  const Cache& c = *cache_;
  for (std::size_t i = 0; i < c.free_index.size(); ++i) {
    if (c.free_index[i] >= 0)
      x[i / 3](static_cast<Eigen::Index>(i % 3)) += alpha * step(c.free_index[i]);
  }
  return x;
}

ShellSolveReport DiscreteShell::solve(const ShellSolveOptions& options) {
  const std::array<int, 6> fixed =
      support_components(support_, positions_, cache_ ? &cache_->fixed_dofs : nullptr);
  if (!cache_ || cache_->fixed_dofs != fixed) build_cache(fixed);
  Cache& c = *cache_;

  bool membrane_geometric_stiffness = true;
  ShellSolveReport report;
  Eigen::VectorXd g = assemble(membrane_geometric_stiffness);
  report.initial_residual_n = g.norm();
  report.final_residual_n = report.initial_residual_n;
  const double target =
      options.relative_tolerance *
      (options.reference_residual_n > 0 ? options.reference_residual_n : report.initial_residual_n);
  if (report.initial_residual_n <= target) {
    report.converged = true;
    return report;
  }
  double energy_now = energy(positions_);
  // Inexact Newton (Eisenstat-Walker): a loose linear solve while far from equilibrium,
  // tighter as the residual falls.
  double forcing = 1e-2;
  while (report.iterations < options.max_iterations) {
    // Newton direction: iterative on the old factorisation, else a fresh one.
    bool fresh = false;
    int cg_iterations = 0;
    std::optional<Eigen::VectorXd> step;
    if (c.factor_valid) step = preconditioned_cg(-g, forcing, &cg_iterations);
    if (!step) {
      if (!factorize()) {
        if (!membrane_geometric_stiffness) break;
        // Compressed membranes near buckling: Gauss-Newton keeps the step a descent direction.
        membrane_geometric_stiffness = false;
        g = assemble(membrane_geometric_stiffness);
        if (!factorize()) break;
      }
      ++report.factorizations;
      fresh = true;
      step = -c.ldlt.solve(g);
    }
    // Backtracking on the energy (Armijo), accepting a change lost in rounding.
    const double slope = g.dot(*step);
    bool accepted = false;
    std::vector<Vec3> trial;
    double energy_trial = energy_now;
    double alpha = 1.0;
    for (int halving = 0; slope < 0.0 && halving < 40 && !accepted; ++halving, alpha *= 0.5) {
      trial = stepped(*step, alpha);
      energy_trial = energy(trial);
      accepted = energy_trial <= energy_now + 1e-4 * alpha * slope ||
                 std::abs(energy_trial - energy_now) <= 1e-13 * std::abs(energy_now);
    }
    if (!accepted) {
      if (fresh) break;  // a fresh Newton step that cannot descend: give up
      c.factor_valid = false;
      continue;
    }
    positions_ = std::move(trial);
    energy_now = energy_trial;
    ++report.iterations;
    const double previous = g.norm();
    g = assemble(membrane_geometric_stiffness);
    report.final_residual_n = g.norm();
    if (report.final_residual_n <= target) {
      report.converged = true;
      break;
    }
    // A factorisation costs about twenty solves: renew it once the old one needs many.
    if (!fresh && cg_iterations > kRefactorAfterCgIterations) c.factor_valid = false;
    const double ratio = report.final_residual_n / previous;
    forcing = std::clamp(ratio * ratio, 1e-6, 1e-2);
  }
  return report;
}

}  // namespace hullform::plant
