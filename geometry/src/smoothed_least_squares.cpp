#include "smoothed_least_squares.hpp"

#include <Eigen/Cholesky>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <tuple>

#include "bspline_basis.hpp"
#include "parallel.hpp"

namespace hullform::geometry::detail {
namespace {

// The largest weighted system (3 x control points) solved dense: up to a net of about 100
// control points the band holds most of the matrix anyway.
constexpr Eigen::Index kMaxDenseWeighted = 330;

// Gauss-Legendre nodes and weights on [-1, 1] (Newton on the Legendre polynomial).
void gauss_legendre(int n, std::vector<double>& nodes, std::vector<double>& weights) {
  nodes.assign(to_index(n), 0.0);
  weights.assign(to_index(n), 0.0);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5));
    double derivative = 1;
    for (int iteration = 0; iteration < 100; ++iteration) {
      double p0 = 1;
      double p1 = z;
      for (int j = 2; j <= n; ++j) {
        const double p2 = ((2 * j - 1) * z * p1 - (j - 1) * p0) / j;
        p0 = p1;
        p1 = p2;
      }
      derivative = n * (z * p1 - p0) / (z * z - 1);
      const double step = p1 / derivative;
      z -= step;
      if (std::abs(step) < 1e-16) break;
    }
    nodes[to_index(i)] = z;
    weights[to_index(i)] = 2 / ((1 - z * z) * derivative * derivative);
  }
}

}  // namespace

Direction make_direction(int degree, int count, std::vector<double> knots) {
  Direction d;
  d.degree = degree;
  d.count = count;
  d.knots = std::move(knots);
  std::vector<double> nodes;
  std::vector<double> weights;
  gauss_legendre(degree + 1, nodes, weights);
  const std::size_t w = to_index(degree + 1);
  BasisDerivatives basis;
  for (int s = degree; s < count; ++s) {
    const double lo = d.knots[to_index(s)];
    const double hi = d.knots[to_index(s + 1)];
    if (!(lo < hi)) continue;
    if (d.breaks.empty()) d.breaks.push_back(lo);
    d.breaks.push_back(hi);
    d.first_basis.push_back(s - degree);
    std::vector<double> reciprocal;
    for (int j = 1; j <= degree; ++j) {
      for (int r = 0; r < j; ++r) {
        // right[r + 1] + left[j - r] of A2.2: a knot interval that holds the whole span.
        reciprocal.push_back(1.0 /
                             (d.knots[to_index(s + r + 1)] - d.knots[to_index(s + r + 1 - j)]));
      }
    }
    d.reciprocals.push_back(std::move(reciprocal));
    std::array<std::vector<double>, 4> gram;
    for (auto& g : gram) g.assign(w * w, 0.0);
    for (std::size_t k = 0; k < nodes.size(); ++k) {
      const double t = 0.5 * (lo + hi) + 0.5 * (hi - lo) * nodes[k];
      const double dt = 0.5 * (hi - lo) * weights[k];
      basis_derivatives(d.knots, degree, s, t, 3, basis);
      for (std::size_t r = 0; r < 4; ++r) {
        for (std::size_t a = 0; a < w; ++a) {
          for (std::size_t b = 0; b < w; ++b)
            gram[r][a * w + b] += dt * basis.ders[r][a] * basis.ders[r][b];
        }
      }
    }
    d.gram.push_back(std::move(gram));
  }
  return d;
}

// The normal equations of one fit in banded form: row k = i * n_v + j holds the entries
// (k, k') for k' = (i + di, j + dj), |di| <= p, |dj| <= q, of which only k' >= k are filled.
// The matrix is the same for x, y and z; the right-hand side has the three.
struct LeastSquares::NormalEquations {
  std::vector<double> band;
  std::vector<Vec3> rhs;
  std::vector<int> span_points;  // points per quarter of each Bezier span (see CellSums)
};

// The data term gathered per Bezier span ("cell"): each point touches the (p+1)(q+1) basis
// functions of its cell only, so a dense local matrix per cell takes its outer product with
// contiguous, vectorisable updates; the cells go into the band once at the end. A block of
// points holds sums only for the cells it touches, in the order it touches them ("slots"):
// a block of a scan sorted by span touches a few cells, and its sums are then small to clear
// and to add up, where dense sums of every cell per block would be most of the work.
struct LeastSquares::CellSums {
  std::vector<int> slot_of_cell;  // -1: no point in that cell
  std::vector<std::size_t> cell_of_slot;
  std::vector<double> matrix;  // per slot: W x W, upper triangle filled (W = (p+1)(q+1))
  std::vector<Vec3> rhs;       // per slot: W
  std::vector<int> points;     // per slot: 4 counts, one per quarter (half a span each way)

  CellSums(std::size_t cells, bool every_cell, std::size_t w) : slot_of_cell(cells, -1) {
    if (!every_cell) return;
    for (std::size_t c = 0; c < cells; ++c) std::ignore = slot(c, w);
  }

  // The slot of `cell` (a new one, zeroed, on its first point).
  [[nodiscard]] std::size_t slot(std::size_t cell, std::size_t w) {
    int& at = slot_of_cell[cell];
    if (at < 0) {
      at = static_cast<int>(cell_of_slot.size());
      cell_of_slot.push_back(cell);
      matrix.resize(matrix.size() + w * w, 0.0);
      rhs.resize(rhs.size() + w, Vec3::Zero());
      points.resize(points.size() + 4, 0);
    }
    return static_cast<std::size_t>(at);
  }

  // Adds `other`'s sums into these, which hold every cell (slot = cell).
  void add(const CellSums& other, std::size_t w) {
    for (std::size_t k = 0; k < other.cell_of_slot.size(); ++k) {
      const std::size_t cell = other.cell_of_slot[k];
      const std::size_t ww = w * w;
      for (std::size_t i = 0; i < ww; ++i) matrix[cell * ww + i] += other.matrix[k * ww + i];
      for (std::size_t i = 0; i < w; ++i) rhs[cell * w + i] += other.rhs[k * w + i];
      for (std::size_t i = 0; i < 4; ++i) points[cell * 4 + i] += other.points[k * 4 + i];
    }
  }
};

LeastSquares::LeastSquares(Direction u, Direction v) : u_(std::move(u)), v_(std::move(v)) {
  band_u_ = 2 * u_.degree + 1;
  band_v_ = 2 * v_.degree + 1;
  unknowns_ = to_index(u_.count) * to_index(v_.count);
  band_width_ = to_index(band_u_ * band_v_);
}

void LeastSquares::set_scale(double s_u, double s_v) {
  const double area = s_u * s_v;
  third_order_ = {EnergyTerm{area / std::pow(s_u, 6), 3, 0},
                  EnergyTerm{3 * area / (std::pow(s_u, 4) * s_v * s_v), 2, 1},
                  EnergyTerm{3 * area / (s_u * s_u * std::pow(s_v, 4)), 1, 2},
                  EnergyTerm{area / std::pow(s_v, 6), 0, 3}};
}

std::size_t LeastSquares::cell_at(const Vec2& uv) const {
  const double u = clamp_param(uv.x(), u_.knots.front(), u_.knots.back());
  const double v = clamp_param(uv.y(), v_.knots.front(), v_.knots.back());
  return to_index(u_.span_at(u) * v_.spans() + v_.span_at(v));
}

Result<BSplineSurface> LeastSquares::fit(std::span<const Vec3> points, std::span<const Vec2> params,
                                         double smoothing, double fairing_mm4, int threads) const {
  NormalEquations system = accumulate(points, params, threads);
  if (smoothing > 0) add_smoothing(system, smoothing, data_trace(system));
  if (fairing_mm4 > 0) add_energy(system, third_order_, [&](int, int) { return fairing_mm4; });
  return solve(system);
}

Result<BSplineSurface> LeastSquares::fit_weighted(std::span<const Vec3> points,
                                                  std::span<const Vec2> params,
                                                  std::span<const Eigen::Matrix3d> weights,
                                                  const Eigen::Matrix3d& energy_weight,
                                                  double smoothing, double fairing_mm4) const {
  // The data per cell as dense blocks, one packed w x w upper triangle per component of the
  // weights (xx, xy, xz, yy, yz, zz: the 3 x 3 blocks are symmetric), each updated from the
  // point's packed outer product in one contiguous run; one pass, in input order, so the sums do
  // not depend on the thread count. The energies' weights need what fit() takes from the unweighted
  // data: its trace and the points per quarter of each span (see add_smoothing), gathered in the
  // same pass.
  const std::size_t wu = to_index(u_.width());
  const std::size_t wv = to_index(v_.width());
  const std::size_t w = wu * wv;
  const std::size_t packed = w * (w + 1) / 2;  // the upper triangle, row by row
  const std::size_t nv = to_index(v_.count);
  std::array<double, (kMaxDegree + 1) * (kMaxDegree + 2) * (kMaxDegree + 1) * (kMaxDegree + 2) / 4>
      outer;  // this point's b_l b_m, packed
  constexpr std::array<std::array<std::size_t, 3>, 3> kComponent = {
      {{0, 1, 2}, {1, 3, 4}, {2, 4, 5}}};
  NormalEquations energy;
  energy.band.assign(unknowns_ * band_width_, 0.0);
  energy.rhs.assign(unknowns_, Vec3::Zero());
  energy.span_points.assign(4 * cells(), 0);
  double trace = 0;
  std::vector<int> slot_of_cell(cells(), -1);
  std::vector<std::size_t> cell_of_slot;
  std::vector<double> blocks;
  blocks.reserve(std::min(cells(), points.size()) * 6 * packed);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(3 * unknowns_));
  const auto global = [&](std::size_t cell, std::size_t l) {
    const auto a = static_cast<int>(cell / to_index(v_.spans()));
    const auto b = static_cast<int>(cell % to_index(v_.spans()));
    return (to_index(u_.first_basis[to_index(a)]) + l / wv) * nv +
           to_index(v_.first_basis[to_index(b)]) + l % wv;
  };
  std::array<double, kMaxDegree + 1> bu;
  std::array<double, kMaxDegree + 1> bv;
  std::array<double, (kMaxDegree + 1) * (kMaxDegree + 1)> product;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double u = clamp_param(params[i].x(), u_.knots.front(), u_.knots.back());
    const double v = clamp_param(params[i].y(), v_.knots.front(), v_.knots.back());
    const int eu = u_.span_at(u);
    const int ev = v_.span_at(v);
    u_.values(eu, u, bu.data());
    v_.values(ev, v, bv.data());
    for (std::size_t a = 0; a < wu; ++a) {
      for (std::size_t c = 0; c < wv; ++c) product[a * wv + c] = bu[a] * bv[c];
    }
    const std::size_t cell = to_index(eu * v_.spans() + ev);
    const bool upper_u = 2 * u > u_.breaks[to_index(eu)] + u_.breaks[to_index(eu) + 1];
    const bool upper_v = 2 * v > v_.breaks[to_index(ev)] + v_.breaks[to_index(ev) + 1];
    energy.span_points[4 * cell + (upper_u ? 2 : 0) + (upper_v ? 1 : 0)] += 1;
    int& slot = slot_of_cell[cell];
    if (slot < 0) {
      slot = static_cast<int>(cell_of_slot.size());
      cell_of_slot.push_back(cell);
      blocks.resize(blocks.size() + 6 * packed, 0.0);
    }
    const Eigen::Matrix3d& weight = weights[i];
    const std::array<double, 6> component = {weight(0, 0), weight(0, 1), weight(0, 2),
                                             weight(1, 1), weight(1, 2), weight(2, 2)};
    const Vec3 weighted = weight * points[i];
    double* block = blocks.data() + to_index(slot) * 6 * packed;
    for (std::size_t l = 0, at = 0; l < w; ++l) {
      const double bl = product[l];
      trace += bl * bl;
      rhs.segment<3>(static_cast<Eigen::Index>(3 * global(cell, l))) += bl * weighted;
      for (std::size_t m = l; m < w; ++m) outer[at++] = bl * product[m];
    }
    for (std::size_t k = 0; k < 6; ++k) {
      const double f = component[k];
      double* sums = block + k * packed;
      for (std::size_t t = 0; t < packed; ++t) sums[t] += f * outer[t];
    }
  }
  // The energies as fit() adds them (their weights from the unweighted data), without data.
  if (smoothing > 0) add_smoothing(energy, smoothing, trace);
  if (fairing_mm4 > 0) add_energy(energy, third_order_, [&](int, int) { return fairing_mm4; });

  // The lower triangle (what the factorisation reads): entry (3k + a, 3k' + c), k' >= k, goes
  // in as (3k' + c, 3k + a).
  // A small net's system is nearly full: summed straight into a dense matrix (no triplets to
  // gather, no ordering to find), a larger one as triplets of a sparse one.
  const auto n = static_cast<Eigen::Index>(3 * unknowns_);
  const bool dense = n <= kMaxDenseWeighted;
  Eigen::MatrixXd dense_matrix = Eigen::MatrixXd::Zero(dense ? n : 0, dense ? n : 0);
  std::vector<Eigen::Triplet<double>> entries;
  if (!dense) entries.reserve(9 * unknowns_ * band_width_);
  const auto add = [&](std::size_t k, std::size_t a, std::size_t k2, std::size_t c, double x) {
    if (x == 0 || (k2 == k && c < a)) return;
    const auto row = static_cast<Eigen::Index>(3 * k2 + c);
    const auto col = static_cast<Eigen::Index>(3 * k + a);
    if (dense) {
      dense_matrix(row, col) += x;
    } else {
      entries.emplace_back(row, col, x);
    }
  };
  for (std::size_t s = 0; s < cell_of_slot.size(); ++s) {
    const double* block = blocks.data() + s * 6 * packed;
    for (std::size_t l = 0, at = 0; l < w; ++l) {
      const std::size_t k = global(cell_of_slot[s], l);
      for (std::size_t m = l; m < w; ++m, ++at) {
        const std::size_t k2 = global(cell_of_slot[s], m);
        for (std::size_t a = 0; a < 3; ++a) {
          for (std::size_t c = 0; c < 3; ++c)
            add(k, a, k2, c, block[kComponent[a][c] * packed + at]);
        }
      }
    }
  }
  for (std::size_t k = 0; k < unknowns_; ++k) {
    const int i = static_cast<int>(k / nv);
    const int j = static_cast<int>(k % nv);
    for (int di = 0; di <= u_.degree; ++di) {
      for (int dj = di == 0 ? 0 : -v_.degree; dj <= v_.degree; ++dj) {
        const int i2 = i + di;
        const int j2 = j + dj;
        if (i2 >= u_.count || j2 < 0 || j2 >= v_.count) continue;
        const double value =
            energy.band[k * band_width_ + to_index((di + u_.degree) * band_v_ + dj + v_.degree)];
        if (value == 0) continue;
        const std::size_t k2 = to_index(i2) * nv + to_index(j2);
        for (std::size_t a = 0; a < 3; ++a) {
          for (std::size_t c = 0; c < 3; ++c) {
            add(k, a, k2, c,
                value * energy_weight(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(c)));
          }
        }
      }
    }
  }
  const auto not_definite = [&] {
    return fit_error("the weighted system of the ", u_.count, " x ", nv,
                     " control net is not definite");
  };
  Eigen::VectorXd solution;
  if (dense) {
    const Eigen::LLT<Eigen::MatrixXd, Eigen::Lower> llt(dense_matrix);
    if (llt.info() != Eigen::Success) return not_definite();
    solution = llt.solve(rhs);
  } else {
    Eigen::SparseMatrix<double> matrix(n, n);
    matrix.setFromTriplets(entries.begin(), entries.end());
    const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower> ldlt(matrix);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0)) return not_definite();
    solution = ldlt.solve(rhs);
  }
  if (!solution.allFinite()) return not_definite();
  std::vector<Vec3> net(unknowns_);
  for (std::size_t k = 0; k < unknowns_; ++k) {
    net[k] = solution.segment<3>(static_cast<Eigen::Index>(3 * k));
  }
  return BSplineSurface(u_.degree, v_.degree, u_.knots, v_.knots, u_.count, v_.count,
                        std::move(net));
}

LeastSquares::NormalEquations LeastSquares::accumulate(std::span<const Vec3> points,
                                                       std::span<const Vec2> params,
                                                       int threads) const {
  constexpr std::size_t kMaxBlocks = 16;
  constexpr std::size_t kPointsPerBlock = 4096;
  constexpr std::size_t kMaxPartialDoubles = std::size_t{1} << 23;  // 64 MB of partials
  const std::size_t w = cell_width();
  const std::size_t partial_doubles = cells() * w * (w + 3);
  const std::size_t by_memory = std::max<std::size_t>(1, kMaxPartialDoubles / partial_doubles);
  const std::size_t blocks = std::clamp((points.size() + kPointsPerBlock - 1) / kPointsPerBlock,
                                        std::size_t{1}, std::min(kMaxBlocks, by_memory));
  std::vector<CellSums> partial(blocks, CellSums(cells(), false, w));
  parallel_for_each(blocks, threads, [&](std::size_t b) {
    const std::size_t begin = points.size() * b / blocks;
    const std::size_t end = points.size() * (b + 1) / blocks;
    for (std::size_t i = begin; i < end; ++i) add_point(partial[b], points[i], params[i]);
  });
  // In block order, from zero (0 + x is x: the same sums as adding the blocks to the first).
  CellSums total(cells(), true, w);
  for (const CellSums& sums : partial) total.add(sums, w);
  return to_band(total);
}

void LeastSquares::add_point(CellSums& sums, const Vec3& point, const Vec2& uv) const {
  const double u = clamp_param(uv.x(), u_.knots.front(), u_.knots.back());
  const double v = clamp_param(uv.y(), v_.knots.front(), v_.knots.back());
  const int eu = u_.span_at(u);
  const int ev = v_.span_at(v);
  // Not zero-filled: only the first p+1, q+1 and (p+1)(q+1) entries are used, all written.
  std::array<double, kMaxDegree + 1> bu;
  std::array<double, kMaxDegree + 1> bv;
  std::array<double, (kMaxDegree + 1) * (kMaxDegree + 1)> product;
  u_.values(eu, u, bu.data());
  v_.values(ev, v, bv.data());
  const std::size_t wu = to_index(u_.width());
  const std::size_t wv = to_index(v_.width());
  const std::size_t w = wu * wv;
  for (std::size_t a = 0; a < wu; ++a) {
    for (std::size_t c = 0; c < wv; ++c) product[a * wv + c] = bu[a] * bv[c];
  }
  const std::size_t slot = sums.slot(to_index(eu * v_.spans() + ev), w);
  const bool upper_u = 2 * u > u_.breaks[to_index(eu)] + u_.breaks[to_index(eu) + 1];
  const bool upper_v = 2 * v > v_.breaks[to_index(ev)] + v_.breaks[to_index(ev) + 1];
  sums.points[4 * slot + (upper_u ? 2 : 0) + (upper_v ? 1 : 0)] += 1;
  double* matrix = sums.matrix.data() + slot * w * w;
  Vec3* rhs = sums.rhs.data() + slot * w;
  for (std::size_t l = 0; l < w; ++l) {
    const double bl = product[l];
    rhs[l] += bl * point;
    double* row = matrix + l * w;
    for (std::size_t m = l; m < w; ++m) row[m] += bl * product[m];
  }
}

LeastSquares::NormalEquations LeastSquares::to_band(const CellSums& sums) const {
  NormalEquations s;
  s.band.assign(unknowns_ * band_width_, 0.0);
  s.rhs.assign(unknowns_, Vec3::Zero());
  s.span_points = sums.points;
  const std::size_t wv = to_index(v_.width());
  const std::size_t w = cell_width();
  const std::size_t nv = to_index(v_.count);
  for (int a = 0; a < u_.spans(); ++a) {
    for (int b = 0; b < v_.spans(); ++b) {
      const std::size_t cell = to_index(a * v_.spans() + b);
      const std::size_t row0 = to_index(u_.first_basis[to_index(a)]);
      const std::size_t col0 = to_index(v_.first_basis[to_index(b)]);
      const double* matrix = sums.matrix.data() + cell * w * w;
      for (std::size_t l = 0; l < w; ++l) {
        const std::size_t k = (row0 + l / wv) * nv + col0 + l % wv;
        s.rhs[k] += sums.rhs[cell * w + l];
        double* row = s.band.data() + k * band_width_;
        for (std::size_t m = l; m < w; ++m) {
          row[band_offset(l / wv, l % wv, m / wv, m % wv)] += matrix[l * w + m];
        }
      }
    }
  }
  return s;
}

double LeastSquares::energy_trace(const Energy& energy) const {
  const auto traces = [](const Direction& d) {
    std::array<double, 4> t{};
    const auto w = to_index(d.width());
    for (const auto& g : d.gram)
      for (std::size_t r = 0; r < 4; ++r)
        for (std::size_t a = 0; a < w; ++a) t[r] += g[r][a * w + a];
    return t;
  };
  const std::array<double, 4> tu = traces(u_);
  const std::array<double, 4> tv = traces(v_);
  double sum = 0;
  for (const EnergyTerm& term : energy)
    sum += term.coefficient * tu[term.order_u] * tv[term.order_v];
  return sum;
}

void LeastSquares::add_energy(NormalEquations& s, const Energy& energy,
                              const std::function<double(int, int)>& weight) const {
  const std::size_t wu = to_index(u_.width());
  const std::size_t wv = to_index(v_.width());
  const std::size_t nv = to_index(v_.count);
  for (int a = 0; a < u_.spans(); ++a) {
    for (int b = 0; b < v_.spans(); ++b) {
      const double w = weight(a, b);
      if (!(w > 0)) continue;
      const auto& gu = u_.gram[to_index(a)];
      const auto& gv = v_.gram[to_index(b)];
      const std::size_t row0 = to_index(u_.first_basis[to_index(a)]);
      const std::size_t col0 = to_index(v_.first_basis[to_index(b)]);
      for (std::size_t a1 = 0; a1 < wu; ++a1) {
        for (std::size_t c1 = 0; c1 < wv; ++c1) {
          double* row = s.band.data() + ((row0 + a1) * nv + col0 + c1) * band_width_;
          for (std::size_t a2 = a1; a2 < wu; ++a2) {
            for (std::size_t c2 = a2 == a1 ? c1 : 0; c2 < wv; ++c2) {
              double value = 0;
              for (const EnergyTerm& term : energy) {
                value += term.coefficient * gu[term.order_u][a1 * wu + a2] *
                         gv[term.order_v][c1 * wv + c2];
              }
              row[band_offset(a1, c1, a2, c2)] += w * value;
            }
          }
        }
      }
    }
  }
}

double LeastSquares::data_trace(const NormalEquations& s) const {
  double trace = 0;
  for (std::size_t k = 0; k < unknowns_; ++k) trace += s.band[k * band_width_ + band_width_ / 2];
  return trace;
}

void LeastSquares::add_smoothing(NormalEquations& s, double smoothing, double data_trace) const {
  const double energy = energy_trace(third_order_);
  if (!(energy > 0) || !(data_trace > 0)) return;
  const double lambda = smoothing * data_trace / energy;
  const double enough = 4.0 * u_.width() * v_.width();
  // A floor keeps the system definite where a span's points still do not fix its shape
  // (two crossing profiles); it is far below anything a fit could see.
  constexpr double kFloor = 1e-12;
  add_energy(s, third_order_, [&](int a, int b) {
    const auto* quarters = s.span_points.data() + 4 * to_index(a * v_.spans() + b);
    const double count = 4.0 * *std::min_element(quarters, quarters + 4);
    return lambda * std::max(kFloor, std::clamp(1.0 - count / enough, 0.0, 1.0));
  });
}

Result<BSplineSurface> LeastSquares::solve(const NormalEquations& s) const {
  const int nv = v_.count;
  const auto n = static_cast<Eigen::Index>(unknowns_);
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(unknowns_ * band_width_);
  for (std::size_t k = 0; k < unknowns_; ++k) {
    const int i = static_cast<int>(k / to_index(nv));
    const int j = static_cast<int>(k % to_index(nv));
    for (int di = 0; di <= u_.degree; ++di) {
      for (int dj = di == 0 ? 0 : -v_.degree; dj <= v_.degree; ++dj) {
        const int i2 = i + di;
        const int j2 = j + dj;
        if (i2 >= u_.count || j2 < 0 || j2 >= nv) continue;
        const double value =
            s.band[k * band_width_ + to_index((di + u_.degree) * band_v_ + dj + v_.degree)];
        if (value == 0) continue;
        const auto row = static_cast<Eigen::Index>(k);
        const auto column = static_cast<Eigen::Index>(i2 * nv + j2);
        entries.emplace_back(row, column, value);
        if (column != row) entries.emplace_back(column, row, value);
      }
    }
  }
  Eigen::SparseMatrix<double> matrix(n, n);
  matrix.setFromTriplets(entries.begin(), entries.end());
  Eigen::MatrixX3d rhs(n, 3);
  for (Eigen::Index k = 0; k < n; ++k) rhs.row(k) = s.rhs[static_cast<std::size_t>(k)].transpose();
  const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(matrix);
  const auto not_determined = [&] {
    return fit_error("the points do not determine the ", u_.count, " x ", nv,
                     " control net (too few of them spread over the surface; add smoothing "
                     "or use a smaller net)");
  };
  if (ldlt.info() != Eigen::Success) return not_determined();
  const Eigen::VectorXd pivots = ldlt.vectorD();
  if (!(pivots.minCoeff() > 1e-14 * pivots.cwiseAbs().maxCoeff())) return not_determined();
  const Eigen::MatrixX3d solution = ldlt.solve(rhs);
  if (!solution.allFinite()) return not_determined();
  std::vector<Vec3> net(unknowns_);
  for (Eigen::Index k = 0; k < n; ++k)
    net[static_cast<std::size_t>(k)] = solution.row(k).transpose();
  return BSplineSurface(u_.degree, v_.degree, u_.knots, v_.knots, u_.count, v_.count,
                        std::move(net));
}

}  // namespace hullform::geometry::detail
