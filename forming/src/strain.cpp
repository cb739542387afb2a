#include "hullform/forming/strain.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

#include "grid_math.hpp"

namespace hullform::forming {
namespace {

using geometry::CorrespondenceCase;
using geometry::MappingGrid;
using geometry::Vec3;

struct Derivatives {
  Vec3 u, v, uu, uv, vv;
};

// Gaussian-weighted local polynomial fit at each valid node, over valid nodes only. A plain
// Gaussian average is biased at borders (on a 5 m cylinder sampled every 30 mm it makes the
// border node's curvature three times too large). A local quadratic fit is the same
// smoothing made exact on quadratic surfaces; a cubic fit gives the same value wherever the
// window is symmetric (odd terms drop out) and is also exact on cubics where it is cut by
// the border, which keeps the border's metric right on tightly curved plates.
template <int Terms>
Eigen::Matrix<double, Terms, 1> monomials(double di, double dj) {
  Eigen::Matrix<double, 10, 1> all;
  all << 1.0, di, dj, di * di, di * dj, dj * dj, di * di * di, di * di * dj, di * dj * dj,
      dj * dj * dj;
  return all.template head<Terms>();
}

template <int Terms>
std::optional<Vec3> local_fit(const std::vector<Vec3>& points, const std::vector<char>& valid,
                              int rows, int cols, int i, int j, int radius, double sigma,
                              int min_nodes) {
  Eigen::Matrix<double, Terms, Terms> normal = Eigen::Matrix<double, Terms, Terms>::Zero();
  Eigen::Matrix<double, Terms, 3> rhs = Eigen::Matrix<double, Terms, 3>::Zero();
  int used = 0;
  for (int a = std::max(0, i - radius); a <= std::min(rows - 1, i + radius); ++a) {
    for (int b = std::max(0, j - radius); b <= std::min(cols - 1, j + radius); ++b) {
      if (!valid[index(a, b, cols)]) continue;
      const double di = a - i;
      const double dj = b - j;
      const double w = std::exp(-(di * di + dj * dj) / (2.0 * sigma * sigma));
      const Eigen::Matrix<double, Terms, 1> m = monomials<Terms>(di, dj);
      normal += w * m * m.transpose();
      rhs += w * m * points[index(a, b, cols)].transpose();
      ++used;
    }
  }
  if (used < min_nodes) return std::nullopt;
  Eigen::LDLT<Eigen::Matrix<double, Terms, Terms>> solver(normal);
  if (solver.info() != Eigen::Success || solver.rcond() < 1e-10) return std::nullopt;
  return Vec3(solver.solve(rhs).row(0).transpose());
}

// The cubic fit's value at the centre of a complete window is a fixed weighted sum of the
// window's points: its kernel, computed once.
std::vector<double> full_window_kernel(int radius, double sigma) {
  const int side = 2 * radius + 1;
  Eigen::Matrix<double, 10, 10> normal = Eigen::Matrix<double, 10, 10>::Zero();
  for (int a = -radius; a <= radius; ++a) {
    for (int b = -radius; b <= radius; ++b) {
      const double w = std::exp(-(a * a + b * b) / (2.0 * sigma * sigma));
      const Eigen::Matrix<double, 10, 1> m = monomials<10>(a, b);
      normal += w * m * m.transpose();
    }
  }
  const Eigen::Matrix<double, 10, 1> row =
      normal.ldlt().solve(Eigen::Matrix<double, 10, 1>::Unit(0));
  std::vector<double> kernel(static_cast<std::size_t>(side * side));
  for (int a = -radius; a <= radius; ++a) {
    for (int b = -radius; b <= radius; ++b) {
      const double w = std::exp(-(a * a + b * b) / (2.0 * sigma * sigma));
      kernel[static_cast<std::size_t>((a + radius) * side + (b + radius))] =
          w * row.dot(monomials<10>(a, b));
    }
  }
  return kernel;
}

std::vector<Vec3> smooth_points(const std::vector<Vec3>& points, const std::vector<char>& valid,
                                int rows, int cols, double sigma) {
  if (sigma <= 0.0) return points;
  const int radius = static_cast<int>(std::ceil(3.0 * sigma));
  const int side = 2 * radius + 1;
  const std::vector<double> kernel = full_window_kernel(radius, sigma);
  std::vector<Vec3> out = points;
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      if (!valid[index(i, j, cols)]) continue;
      bool complete = i >= radius && j >= radius && i + radius < rows && j + radius < cols;
      for (int a = i - radius; complete && a <= i + radius; ++a) {
        for (int b = j - radius; b <= j + radius; ++b) {
          if (!valid[index(a, b, cols)]) {
            complete = false;
            break;
          }
        }
      }
      if (complete) {
        Vec3 sum = Vec3::Zero();
        for (int a = 0; a < side; ++a) {
          for (int b = 0; b < side; ++b) {
            sum += kernel[static_cast<std::size_t>(a * side + b)] *
                   points[index(i - radius + a, j - radius + b, cols)];
          }
        }
        out[index(i, j, cols)] = sum;
        continue;
      }
      // Lower orders where the neighbourhood cannot carry a cubic (a thin strip of valid
      // nodes between excluded ones).
      std::optional<Vec3> fit = local_fit<10>(points, valid, rows, cols, i, j, radius, sigma, 16);
      if (!fit) fit = local_fit<6>(points, valid, rows, cols, i, j, radius, sigma, 9);
      if (!fit) fit = local_fit<3>(points, valid, rows, cols, i, j, radius, sigma, 4);
      if (!fit) fit = local_fit<1>(points, valid, rows, cols, i, j, radius, sigma, 1);
      if (fit) out[index(i, j, cols)] = *fit;
    }
  }
  return out;
}

// First derivative along one index direction at (i, j): central when both neighbours are
// usable, else second-order one-sided, else first-order one-sided.
// Which difference a first derivative came from: their truncation errors differ.
enum class Stencil { Central, OneSided, FirstOrder };

template <typename Field>
std::optional<Vec3> first_difference(const Field& value, const std::vector<char>& ok, int rows,
                                     int cols, int i, int j, int di, int dj,
                                     Stencil* stencil = nullptr) {
  const auto usable = [&](int k) {
    const int a = i + k * di;
    const int b = j + k * dj;
    return a >= 0 && a < rows && b >= 0 && b < cols && ok[index(a, b, cols)];
  };
  const auto at = [&](int k) -> Vec3 { return value(i + k * di, j + k * dj); };
  const auto used = [&](Stencil s) {
    if (stencil != nullptr) *stencil = s;
  };
  if (usable(-1) && usable(1)) {
    used(Stencil::Central);
    return (at(1) - at(-1)) / 2.0;
  }
  if (usable(1) && usable(2)) {
    used(Stencil::OneSided);
    return (-3.0 * at(0) + 4.0 * at(1) - at(2)) / 2.0;
  }
  if (usable(-1) && usable(-2)) {
    used(Stencil::OneSided);
    return (3.0 * at(0) - 4.0 * at(-1) + at(-2)) / 2.0;
  }
  used(Stencil::FirstOrder);
  if (usable(1)) return at(1) - at(0);
  if (usable(-1)) return at(0) - at(-1);
  return std::nullopt;
}

// Differences of points on a curved surface shorten (central) or lengthen (one-sided) the
// tangent: the truncation error h² x‴ / 6 (or −h² x‴ / 3) has x‴ ≈ −k² x′ along it, with
// k the normal curvature times the node step. Uncorrected, a flat plate and a 2 m cylinder
// sampled every 30 mm differ by 4e-5 in the middle and 7e-5 at the border in metric alone.
Vec3 corrected_tangent(const Vec3& tangent, const Vec3& second, const Vec3& normal,
                       Stencil stencil) {
  const double k = second.dot(normal) / tangent.norm();
  switch (stencil) {
    case Stencil::Central:
      return tangent / (1.0 - k * k / 6.0);
    case Stencil::OneSided:
      return tangent / (1.0 + k * k / 3.0);
    case Stencil::FirstOrder:
      return tangent;
  }
  return tangent;
}

// Second derivative along one index direction: the three-point difference centred on the
// node, or on its nearest neighbour when it is at a border.
std::optional<Vec3> second_difference(const std::vector<Vec3>& p, const std::vector<char>& ok,
                                      int rows, int cols, int i, int j, int di, int dj) {
  const auto usable = [&](int k) {
    const int a = i + k * di;
    const int b = j + k * dj;
    return a >= 0 && a < rows && b >= 0 && b < cols && ok[index(a, b, cols)];
  };
  const auto at = [&](int k) -> const Vec3& { return p[index(i + k * di, j + k * dj, cols)]; };
  if (usable(-1) && usable(1)) return at(-1) - 2.0 * at(0) + at(1);
  if (usable(1) && usable(2)) return at(0) - 2.0 * at(1) + at(2);
  if (usable(-1) && usable(-2)) return at(-2) - 2.0 * at(-1) + at(0);
  return std::nullopt;
}

// Derivatives of a point grid at every node where they exist; `ok` is updated to the nodes
// that have all five.
std::vector<std::optional<Derivatives>> differentiate(const std::vector<Vec3>& p,
                                                      const std::vector<char>& valid, int rows,
                                                      int cols) {
  const std::size_t n = p.size();
  const auto point = [&](int a, int b) -> Vec3 { return p[index(a, b, cols)]; };
  std::vector<Vec3> du(n, Vec3::Zero());
  std::vector<Vec3> dv(n, Vec3::Zero());
  std::vector<char> has_du(n, 0);
  std::vector<char> has_dv(n, 0);
  std::vector<Stencil> du_stencil(n, Stencil::Central);
  std::vector<Stencil> dv_stencil(n, Stencil::Central);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const std::size_t k = index(i, j, cols);
      if (!valid[k]) continue;
      if (auto d = first_difference(point, valid, rows, cols, i, j, 1, 0, &du_stencil[k])) {
        du[k] = *d;
        has_du[k] = 1;
      }
      if (auto d = first_difference(point, valid, rows, cols, i, j, 0, 1, &dv_stencil[k])) {
        dv[k] = *d;
        has_dv[k] = 1;
      }
    }
  }
  const auto du_at = [&](int a, int b) -> Vec3 { return du[index(a, b, cols)]; };
  const auto dv_at = [&](int a, int b) -> Vec3 { return dv[index(a, b, cols)]; };
  std::vector<std::optional<Derivatives>> out(n);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const std::size_t k = index(i, j, cols);
      if (!has_du[k] || !has_dv[k]) continue;
      const auto uu = second_difference(p, valid, rows, cols, i, j, 1, 0);
      const auto vv = second_difference(p, valid, rows, cols, i, j, 0, 1);
      // The mixed derivative two ways (v-difference of x_u, u-difference of x_v), averaged.
      const auto uv_a = first_difference(du_at, has_du, rows, cols, i, j, 0, 1);
      const auto uv_b = first_difference(dv_at, has_dv, rows, cols, i, j, 1, 0);
      if (!uu || !vv || (!uv_a && !uv_b)) continue;
      Vec3 uv = Vec3::Zero();
      if (uv_a && uv_b) {
        uv = 0.5 * (*uv_a + *uv_b);
      } else {
        uv = uv_a ? *uv_a : *uv_b;
      }
      const Vec3 cross = du[k].cross(dv[k]);
      if (cross.norm() == 0.0) continue;
      const Vec3 normal = cross.normalized();
      out[k] = Derivatives{corrected_tangent(du[k], *uu, normal, du_stencil[k]),
                           corrected_tangent(dv[k], *vv, normal, dv_stencil[k]), *uu, uv, *vv};
    }
  }
  return out;
}

PrincipalPair principal(const Eigen::Matrix2d& m, const Vec3& t1, const Vec3& t2,
                        bool by_magnitude) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(m);
  // Eigen sorts ascending.
  int major = 1;
  if (by_magnitude && std::abs(eig.eigenvalues()(0)) > std::abs(eig.eigenvalues()(1))) major = 0;
  const int minor = 1 - major;
  PrincipalPair out;
  out.major = eig.eigenvalues()(major);
  out.minor = eig.eigenvalues()(minor);
  out.major_dir =
      (eig.eigenvectors()(0, major) * t1 + eig.eigenvectors()(1, major) * t2).normalized();
  out.minor_dir =
      (eig.eigenvectors()(0, minor) * t1 + eig.eigenvectors()(1, minor) * t2).normalized();
  return out;
}

Eigen::Matrix2d first_form(const Derivatives& d) {
  Eigen::Matrix2d g;
  g << d.u.dot(d.u), d.u.dot(d.v), d.v.dot(d.u), d.v.dot(d.v);
  return g;
}

Eigen::Matrix2d second_form(const Derivatives& d, const Vec3& n) {
  Eigen::Matrix2d b;
  b << d.uu.dot(n), d.uv.dot(n), d.uv.dot(n), d.vv.dot(n);
  return b;
}

Result<void> check_grid(const MappingGrid& grid) {
  if (grid.rows < 3 || grid.cols < 3) {
    return make_error(ErrorCode::InvalidInput,
                      "mapping grid: expected at least 3 x 3 nodes, found " +
                          std::to_string(grid.rows) + " x " + std::to_string(grid.cols));
  }
  const std::size_t expected =
      static_cast<std::size_t>(grid.rows) * static_cast<std::size_t>(grid.cols);
  if (grid.nodes.size() != expected) {
    return make_error(ErrorCode::InvalidInput,
                      "mapping grid: expected rows x cols = " + std::to_string(expected) +
                          " nodes, found " + std::to_string(grid.nodes.size()));
  }
  for (int i = 0; i < grid.rows; ++i) {
    for (int j = 0; j < grid.cols; ++j) {
      const geometry::MappingNode& node = grid.at(i, j);
      if (node.kind == CorrespondenceCase::None) continue;
      if (!node.design_point.allFinite() || !node.measured_point.allFinite()) {
        return make_error(ErrorCode::InvalidInput,
                          "mapping grid: node (" + std::to_string(i) + ", " + std::to_string(j) +
                              ") has a coordinate that is not a finite number");
      }
    }
  }
  return {};
}

// Each point moved by `offset_mm` along its grid normal, oriented toward `up`; points without
// derivatives stay (they are not analysed).
std::vector<Vec3> offset_along_normals(const std::vector<Vec3>& points,
                                       const std::vector<std::optional<Derivatives>>& d,
                                       const Vec3& up, double offset_mm) {
  std::vector<Vec3> out = points;
  for (std::size_t k = 0; k < points.size(); ++k) {
    if (!d[k]) continue;
    Vec3 normal = d[k]->u.cross(d[k]->v);
    if (normal.norm() < 1e-12) continue;
    normal.normalize();
    if (normal.dot(up) < 0.0) normal = -normal;
    out[k] += offset_mm * normal;
  }
  return out;
}

}  // namespace

Result<StrainField> analyse_strain(const MappingGrid& grid, const Vec3& up_plate,
                                   const StrainOptions& options) {
  if (auto ok = check_grid(grid); !ok) return tl::unexpected(ok.error());
  if (!up_plate.allFinite() || up_plate.norm() < 1e-12) {
    return make_error(ErrorCode::InvalidInput, "strain analysis: the up direction has no length");
  }
  if (!std::isfinite(options.smoothing_sigma_nodes) || options.smoothing_sigma_nodes < 0.0 ||
      !std::isfinite(options.measured_offset_mm) || !std::isfinite(options.thickness_mm) ||
      options.thickness_mm < 0.0) {
    return make_error(
        ErrorCode::InvalidInput,
        "strain analysis: smoothing_sigma_nodes and thickness_mm must be non-negative "
        "numbers, measured_offset_mm a number");
  }
  const Vec3 up = up_plate.normalized();
  const int rows = grid.rows;
  const int cols = grid.cols;
  const std::size_t n = grid.nodes.size();
  std::vector<char> valid(n, 0);
  std::vector<Vec3> current(n, Vec3::Zero());
  std::vector<Vec3> design(n, Vec3::Zero());
  for (std::size_t k = 0; k < n; ++k) {
    valid[k] = grid.nodes[k].kind != CorrespondenceCase::None;
    current[k] = grid.nodes[k].measured_point;
    design[k] = grid.nodes[k].design_point;
  }
  const double sigma = options.smoothing_sigma_nodes;
  std::vector<Vec3> smooth_current = smooth_points(current, valid, rows, cols, sigma);
  const std::vector<Vec3> smooth_design =
      options.smooth_design ? smooth_points(design, valid, rows, cols, sigma) : design;

  auto current_d = differentiate(smooth_current, valid, rows, cols);
  if (options.measured_offset_mm != 0.0) {
    // Move the measured face onto the design's face along the current normal, then
    // differentiate again so both metrics describe the same face.
    for (std::size_t k = 0; k < n; ++k) {
      if (!current_d[k]) continue;
      Vec3 normal = current_d[k]->u.cross(current_d[k]->v).normalized();
      if (normal.dot(up) < 0.0) normal = -normal;
      smooth_current[k] -= options.measured_offset_mm * normal;
    }
    current_d = differentiate(smooth_current, valid, rows, cols);
  }
  const auto design_d = differentiate(smooth_design, valid, rows, cols);
  // The mid-surface, for the membrane strain: half a thickness from the design's face, toward
  // the other face (both grids describe the design's face by now).
  auto current_mid_d = current_d;
  auto design_mid_d = design_d;
  if (options.thickness_mm > 0.0) {
    const double to_mid_mm = (options.design_face_up ? -0.5 : 0.5) * options.thickness_mm;
    current_mid_d = differentiate(offset_along_normals(smooth_current, current_d, up, to_mid_mm),
                                  valid, rows, cols);
    design_mid_d = differentiate(offset_along_normals(smooth_design, design_d, up, to_mid_mm),
                                 valid, rows, cols);
  }

  StrainField field;
  field.rows = rows;
  field.cols = cols;
  field.up_plate = up;
  field.nodes.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    NodeStrain& out = field.nodes[k];
    out.position_mm = current[k];
    if (!current_d[k] || !design_d[k]) continue;
    const Derivatives& x = *current_d[k];
    const Derivatives& X = *design_d[k];
    Vec3 normal = x.u.cross(x.v);
    Vec3 design_normal = X.u.cross(X.v);
    if (normal.norm() < 1e-12 || design_normal.norm() < 1e-12) continue;
    normal.normalize();
    if (normal.dot(up) < 0.0) normal = -normal;
    design_normal.normalize();
    if (design_normal.dot(normal) < 0.0) design_normal = -design_normal;

    out.normal = normal;
    out.t1 = x.u.normalized();
    out.t2 = normal.cross(out.t1);
    out.du_mm = x.u;
    out.dv_mm = x.v;
    Eigen::Matrix2d t;
    t << out.t1.dot(x.u), out.t1.dot(x.v), out.t2.dot(x.u), out.t2.dot(x.v);
    const Eigen::Matrix2d t_inv = t.inverse();
    if (!current_mid_d[k] || !design_mid_d[k]) continue;
    // The mid-surfaces' tangents differ from the faces' by O(h κ): the membrane strain is
    // expressed in the face's frame T, which changes it by O(h κ E), far below what it reads.
    const Eigen::Matrix2d metric_change =
        first_form(*design_mid_d[k]) - first_form(*current_mid_d[k]);
    const Eigen::Matrix2d form_change = second_form(X, design_normal) - second_form(x, normal);
    out.membrane_strain = 0.5 * t_inv.transpose() * metric_change * t_inv;
    out.curvature_change_per_mm = t_inv.transpose() * form_change * t_inv;
    // Exact symmetry (the mixed terms are averaged, rounding is not).
    out.membrane_strain(0, 1) = out.membrane_strain(1, 0) =
        0.5 * (out.membrane_strain(0, 1) + out.membrane_strain(1, 0));
    out.curvature_change_per_mm(0, 1) = out.curvature_change_per_mm(1, 0) =
        0.5 * (out.curvature_change_per_mm(0, 1) + out.curvature_change_per_mm(1, 0));
    out.membrane = principal(out.membrane_strain, out.t1, out.t2, false);
    out.curvature = principal(out.curvature_change_per_mm, out.t1, out.t2, true);
    out.valid = true;
    ++field.valid_count;
  }
  if (field.valid_count < 9) {
    return make_error(ErrorCode::InvalidInput,
                      "strain analysis: only " + std::to_string(field.valid_count) +
                          " nodes can be analysed (need 9): too many nodes of case none");
  }
  return field;
}

}  // namespace hullform::forming
