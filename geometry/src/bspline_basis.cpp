#include "bspline_basis.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace hullform::geometry::detail {

// Problems with one knot vector, appended to `problems`.
void check_knots(const char* name, int degree, int count, const std::vector<double>& knots,
                 std::vector<std::string>& problems) {
  std::ostringstream out;
  const std::size_t expected = static_cast<std::size_t>(count + degree + 1);
  if (knots.size() != expected) {
    out << name << " has " << knots.size() << " values, expected " << expected
        << " (control points " << count << " + degree " << degree << " + 1)";
    problems.push_back(out.str());
    return;
  }
  for (std::size_t i = 0; i < knots.size(); ++i) {
    if (!std::isfinite(knots[i])) {
      out << name << "[" << i << "] is not finite";
      problems.push_back(out.str());
      return;
    }
    if (i > 0 && knots[i] < knots[i - 1]) {
      out << name << "[" << i << "] = " << knots[i] << " is less than the value before it";
      problems.push_back(out.str());
      return;
    }
  }
  const auto p = static_cast<std::size_t>(degree);
  for (std::size_t i = 1; i <= p; ++i) {
    if (knots[i] != knots[0] || knots[knots.size() - 1 - i] != knots.back()) {
      out << name << " is not clamped: the first and last " << degree + 1
          << " values must be equal";
      problems.push_back(out.str());
      return;
    }
  }
  if (!(knots.front() < knots.back())) {
    out << name << " spans no range (" << knots.front() << " .. " << knots.back() << ")";
    problems.push_back(out.str());
    return;
  }
  // Interior knots are indices p+1 .. count-1; each value repeats at most p times there.
  const std::size_t interior_end = static_cast<std::size_t>(count);
  for (std::size_t i = p + 1; i < interior_end;) {
    std::size_t j = i;
    while (j + 1 < interior_end && knots[j + 1] == knots[i]) ++j;
    const std::size_t multiplicity = j - i + 1;
    if (knots[i] == knots.front() || knots[i] == knots.back()) {
      out << name << " repeats its end value " << knots[i] << " more than " << degree + 1
          << " times";
      problems.push_back(out.str());
      return;
    }
    if (multiplicity > p) {
      out << name << " value " << knots[i] << " repeats " << multiplicity
          << " times inside the range; at most " << degree << " keeps the surface continuous";
      problems.push_back(out.str());
      return;
    }
    i = j + 1;
  }
}

int find_span(const std::vector<double>& knots, int degree, int count, double t) {
  const int last = count - 1;
  if (t >= knots[static_cast<std::size_t>(last + 1)]) {
    // The last parameter belongs to the last non-empty span.
    int span = last;
    while (span > degree &&
           knots[static_cast<std::size_t>(span)] >= knots[static_cast<std::size_t>(span + 1)]) {
      --span;
    }
    return span;
  }
  if (t <= knots[static_cast<std::size_t>(degree)]) {
    int span = degree;
    while (span < last &&
           knots[static_cast<std::size_t>(span + 1)] <= knots[static_cast<std::size_t>(degree)]) {
      ++span;
    }
    return span;
  }
  // upper_bound over knots[degree .. last+1]: first knot > t, span is the one before it.
  const auto begin = knots.begin() + degree;
  const auto end = knots.begin() + last + 2;
  const auto it = std::upper_bound(begin, end, t);
  return static_cast<int>(it - knots.begin()) - 1;
}

void basis_values(const std::vector<double>& knots, int degree, int span, double t,
                  BasisDerivatives& out) {
  std::array<double, kMaxDegree + 1> left{};
  std::array<double, kMaxDegree + 1> right{};
  auto& n = out.ders[0];
  n[0] = 1.0;
  for (int j = 1; j <= degree; ++j) {
    left[static_cast<std::size_t>(j)] = t - knots[static_cast<std::size_t>(span + 1 - j)];
    right[static_cast<std::size_t>(j)] = knots[static_cast<std::size_t>(span + j)] - t;
    double saved = 0.0;
    for (int r = 0; r < j; ++r) {
      const double denom =
          right[static_cast<std::size_t>(r + 1)] + left[static_cast<std::size_t>(j - r)];
      const double temp = n[static_cast<std::size_t>(r)] / denom;
      n[static_cast<std::size_t>(r)] = saved + right[static_cast<std::size_t>(r + 1)] * temp;
      saved = left[static_cast<std::size_t>(j - r)] * temp;
    }
    n[static_cast<std::size_t>(j)] = saved;
  }
  out.span = span;
}

void basis_derivatives(const std::vector<double>& knots, int degree, int span, double t, int order,
                       BasisDerivatives& out) {
  // The NURBS Book A2.3 with the triangular table ndu[j][r] (j: function, r: knot difference).
  constexpr int kN = kMaxDegree + 1;
  double ndu[kN][kN];
  std::array<double, kN> left{};
  std::array<double, kN> right{};
  const auto p = static_cast<std::size_t>(degree);
  ndu[0][0] = 1.0;
  for (std::size_t j = 1; j <= p; ++j) {
    left[j] = t - knots[static_cast<std::size_t>(span) + 1 - j];
    right[j] = knots[static_cast<std::size_t>(span) + j] - t;
    double saved = 0.0;
    for (std::size_t r = 0; r < j; ++r) {
      ndu[j][r] = right[r + 1] + left[j - r];
      const double temp = ndu[r][j - 1] / ndu[j][r];
      ndu[r][j] = saved + right[r + 1] * temp;
      saved = left[j - r] * temp;
    }
    ndu[j][j] = saved;
  }
  for (std::size_t j = 0; j <= p; ++j) out.ders[0][j] = ndu[j][p];
  const int max_order = std::min(order, degree);
  for (int k = max_order + 1; k <= 3; ++k) {
    for (std::size_t j = 0; j <= p; ++j) out.ders[static_cast<std::size_t>(k)][j] = 0.0;
  }
  double a[2][kN];
  for (int r = 0; r <= degree; ++r) {
    int s1 = 0;
    int s2 = 1;
    a[0][0] = 1.0;
    for (int k = 1; k <= max_order; ++k) {
      double d = 0.0;
      const int rk = r - k;
      const int pk = degree - k;
      if (r >= k) {
        a[s2][0] = a[s1][0] / ndu[pk + 1][rk];
        d = a[s2][0] * ndu[rk][pk];
      }
      const int j1 = (rk >= -1) ? 1 : -rk;
      const int j2 = (r - 1 <= pk) ? k - 1 : degree - r;
      for (int j = j1; j <= j2; ++j) {
        a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][rk + j];
        d += a[s2][j] * ndu[rk + j][pk];
      }
      if (r <= pk) {
        a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
        d += a[s2][k] * ndu[r][pk];
      }
      out.ders[static_cast<std::size_t>(k)][static_cast<std::size_t>(r)] = d;
      std::swap(s1, s2);
    }
  }
  double factor = degree;
  for (int k = 1; k <= max_order; ++k) {
    for (std::size_t j = 0; j <= p; ++j) out.ders[static_cast<std::size_t>(k)][j] *= factor;
    factor *= degree - k;
  }
  out.span = span;
}

}  // namespace hullform::geometry::detail
