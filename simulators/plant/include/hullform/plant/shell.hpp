#pragma once
/// \file
/// A plate as a discrete elastic shell: a mid-surface triangle mesh, St Venant-Kirchhoff
/// membrane and bending energies per triangle against a rest metric and a rest second
/// fundamental form, large deflection, equilibrium by Newton. Inherent (eigen) strain and
/// curvature enter as changes of the rest state, so a heated band is simply a region whose
/// rest shape differs from its neighbours'.
///
/// Per triangle, in the basis of its edge vectors e1 = p1 - p0, e2 = p2 - p0:
///  - metric a_ij = e_i . e_j; membrane energy A (h/2) [lambda tr^2(eps) + 2 mu tr(eps^2)] with
///    eps = a_bar^-1 (a - a_bar) / 2 (plane-stress lambda = E nu / (1 - nu^2), mu = E / 2(1 + nu));
///  - second form from mid-edge normals (Grinspun et al. 2006 shape operator; Chen et al. 2018
///    "libshell"): II = 2 [[s0 + s1, s0], [s0, s0 + s2]], s_k = h_k sin(phi_k / 2), phi_k the
///    dihedral angle at the edge opposite vertex k, h_k the triangle's height over that edge;
///    bending energy A (h^3/24) [lambda tr^2(K) + 2 mu tr(K^2)], K = a_bar^-1 (II - II_bar).
///    On a free (boundary) edge the mid-edge normal is free: its s_k is minimised out of the
///    triangle's quadratic energy (no moment across a free edge). On a translation-invariant
///    mesh the operator is exact for quadratic surfaces.
///
/// Newton: exact membrane Hessian (Gauss-Newton when it is indefinite), Gauss-Newton bending
/// Hessian (the dropped terms are about curvature x edge length, ~1e-2 relative, so Newton
/// converges linearly at about that rate), backtracking line search on the energy. Each
/// step is solved by conjugate gradients preconditioned with the last sparse LDLT
/// factorisation, which carries over while the plate turns by a few degrees; a new one is
/// made when the conjugate gradients need many iterations.
/// Rigid motion is removed by holding six components of three vertices (a statically
/// determinate support: a free plate stays free).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <optional>
#include <vector>

#include "hullform/geometry/types.hpp"

namespace hullform::plant {

using geometry::Vec3;

/// Vertices and consistently oriented triangles of a manifold mesh (boundary allowed).
struct TriangleMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 3>> triangles;
};

struct ShellMaterial {
  double thickness_mm = 29.0;
  double youngs_modulus_mpa = 206000.0;
  double poisson_ratio = 0.3;
};

struct ShellSolveOptions {
  /// Stop when |gradient| <= relative_tolerance * reference, the reference being
  /// reference_residual_n when it is > 0, else |gradient| at the start of the solve.
  double relative_tolerance = 1e-8;
  double reference_residual_n = 0.0;
  int max_iterations = 60;
};

struct ShellSolveReport {
  int iterations = 0;
  int factorizations = 0;
  double initial_residual_n = 0.0;  ///< |gradient| (N) before the first step
  double final_residual_n = 0.0;
  bool converged = false;
};

/// The elastic state of a plate: current positions plus the rest state of every triangle.
class DiscreteShell {
 public:
  /// Stress-free in the mesh's shape (rest state = current state). Precondition: a manifold,
  /// consistently oriented mesh with non-degenerate triangles and at least one triangle.
  DiscreteShell(TriangleMesh mesh, ShellMaterial material);
  ~DiscreteShell();
  DiscreteShell(const DiscreteShell& other);
  DiscreteShell& operator=(const DiscreteShell& other);
  DiscreteShell(DiscreteShell&&) noexcept;
  DiscreteShell& operator=(DiscreteShell&&) noexcept;

  // === State
  [[nodiscard]] const std::vector<Vec3>& positions() const { return positions_; }
  [[nodiscard]] const std::vector<std::array<int, 3>>& triangles() const { return triangles_; }
  [[nodiscard]] const ShellMaterial& material() const { return material_; }
  [[nodiscard]] std::size_t vertex_count() const { return positions_.size(); }
  [[nodiscard]] std::size_t triangle_count() const { return triangles_.size(); }
  /// Moves every vertex rigidly (the energy does not change).
  void transform(const Eigen::Isometry3d& to_from_from);
  /// Replaces the positions (same count); the rest state is kept.
  void set_positions(std::vector<Vec3> positions);

  // === Geometry of the current state
  /// Unit normal of triangle t, (p1 - p0) x (p2 - p0) normalised: the mesh's own side.
  [[nodiscard]] Vec3 triangle_normal(std::size_t t) const;
  [[nodiscard]] double triangle_area(std::size_t t) const;
  /// Area-weighted vertex normals on the mesh's own side.
  [[nodiscard]] std::vector<Vec3> vertex_normals() const;
  /// The discrete second fundamental form of triangle t as a tangent 3x3 tensor (1/mm),
  /// positive where the surface bends toward the triangle normal (on a free edge, with the
  /// mid-edge normal that minimises the energy).
  [[nodiscard]] Eigen::Matrix3d curvature_tensor(std::size_t t) const;

  // === Rest state
  /// Adds inherent strain and curvature to triangle t's rest state: symmetric 3x3 tensors
  /// tangent to the triangle as it is now (their normal components are ignored). Strain < 0
  /// shrinks; curvature > 0 bends toward the triangle normal.
  void add_inherent_deformation(std::size_t t, const Eigen::Matrix3d& strain,
                                const Eigen::Matrix3d& curvature);

  // === Energy (N mm) and its gradient (N), at the current positions or at given ones
  [[nodiscard]] double energy() const;
  [[nodiscard]] double energy(const std::vector<Vec3>& positions) const;
  [[nodiscard]] double membrane_energy(const std::vector<Vec3>& positions) const;
  [[nodiscard]] double bending_energy(const std::vector<Vec3>& positions) const;
  /// 3 * vertex_count() entries, vertex-major.
  [[nodiscard]] Eigen::VectorXd gradient(const std::vector<Vec3>& positions) const;

  // === Equilibrium
  /// The three vertices that hold the plate (all of the first, two components of the second,
  /// one of the third, chosen for a non-singular support). Default: the vertex nearest the
  /// centroid and two more a quarter of the plate's extent away along its two main axes.
  void set_support(const std::array<int, 3>& vertices);
  [[nodiscard]] const std::array<int, 3>& support() const { return support_; }
  /// Moves the free components to the nearest energy minimum from the current positions.
  ShellSolveReport solve(const ShellSolveOptions& options = {});

 private:
  struct Cache;
  struct RestState {
    Eigen::Vector3d metric;              // a_bar (11, 12, 22)
    Eigen::Vector3d second_form;         // II_bar (11, 12, 22)
    Eigen::Matrix3d membrane_stiffness;  // W_m = 1/2 r^T C r, r = a - a_bar
    Eigen::Matrix3d bending_stiffness;   // W_b = 1/2 r^T C r, r = II - II_bar
  };

  void update_stiffness(std::size_t t);
  void choose_default_support();
  void build_neighbours();
  // Newton's pieces (shell.cpp): sparsity pattern for the held components, Hessian into it
  // and reduced gradient, LDLT, conjugate gradients on the last LDLT, a step of the positions.
  void build_cache(const std::array<int, 6>& fixed_components);
  Eigen::VectorXd assemble(bool membrane_geometric_stiffness);
  bool factorize();
  std::optional<Eigen::VectorXd> preconditioned_cg(const Eigen::VectorXd& rhs, double tolerance,
                                                   int* iterations);
  [[nodiscard]] std::vector<Vec3> stepped(const Eigen::VectorXd& step, double alpha) const;

  ShellMaterial material_;
  std::vector<Vec3> positions_;
  std::vector<std::array<int, 3>> triangles_;
  /// Vertex across the edge opposite local vertex k of each triangle, -1 on the boundary.
  std::vector<std::array<int, 3>> opposite_;
  std::vector<RestState> rest_;
  std::array<int, 3> support_{0, 0, 0};
  std::unique_ptr<Cache> cache_;  // sparsity pattern and factorisation; rebuilt when missing
};

}  // namespace hullform::plant
