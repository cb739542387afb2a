#pragma once
// First-order footpoint hints for a moving scan (private to geometry): what the registration's
// aligners warm-start each projection from.

#include <algorithm>
#include <cstddef>
#include <vector>

#include "hullform/geometry/footpoint.hpp"

namespace hullform::geometry::detail {

// First-order footpoint prediction: when a point moves by dx from its footpoint's point, the
// footpoint moves by about (J^T J)^-1 J^T dx in the parameters (J = [S_u S_v]; the normal part
// of dx does not move it). J is tabulated on a grid over the domain and interpolated, which is
// all the accuracy a hint needs: Newton from a hint off by 1e-3 mm stops after one evaluation
// at a loose tolerance and after two at an exact one (from 0.2 mm off: three).
class HintCorrector {
 public:
  explicit HintCorrector(const FootpointSolver& design) : domain_(design.surface().domain()) {
    const auto nodes = [](std::size_t spans) { return std::max<std::size_t>(64, 8 * spans); };
    nu_ = nodes(design.surface().breakpoints_u().size() - 1);
    nv_ = nodes(design.surface().breakpoints_v().size() - 1);
    table_.resize((nu_ + 1) * (nv_ + 1), Eigen::Matrix<double, 2, 3>::Zero());
    for (std::size_t i = 0; i <= nu_; ++i) {
      for (std::size_t j = 0; j <= nv_; ++j) {
        const double fu = static_cast<double>(i) / static_cast<double>(nu_);
        const double fv = static_cast<double>(j) / static_cast<double>(nv_);
        const SurfaceDerivatives d =
            design.derivatives(domain_.u_min + (domain_.u_max - domain_.u_min) * fu,
                               domain_.v_min + (domain_.v_max - domain_.v_min) * fv);
        Eigen::Matrix<double, 3, 2> jacobian;
        jacobian << d.du, d.dv;
        const Eigen::Matrix2d gram = jacobian.transpose() * jacobian;
        // A degenerate spot (a pole) gets no correction: Newton starts from the old footpoint.
        if (gram.determinant() > 1e-12 * (gram.trace() * gram.trace() + 1e-300)) {
          table_[i * (nv_ + 1) + j] = gram.inverse() * jacobian.transpose();
        }
      }
    }
  }

  // The hint uv moved for a displacement dx of its point (non-finite hints stay as they are).
  [[nodiscard]] Vec2 correct(const Vec2& uv, const Vec3& dx) const {
    if (!uv.allFinite() || !dx.allFinite()) return uv;
    const auto locate = [](double x, double lo, double hi, std::size_t n, std::size_t& k) {
      const double f = std::clamp((x - lo) / (hi - lo) * static_cast<double>(n), 0.0,
                                  static_cast<double>(n) - 1e-9);
      k = static_cast<std::size_t>(f);
      return f - static_cast<double>(k);
    };
    std::size_t i = 0, j = 0;
    const double a = locate(uv.x(), domain_.u_min, domain_.u_max, nu_, i);
    const double b = locate(uv.y(), domain_.v_min, domain_.v_max, nv_, j);
    const auto at = [&](std::size_t p, std::size_t q) -> const Eigen::Matrix<double, 2, 3>& {
      return table_[p * (nv_ + 1) + q];
    };
    const Eigen::Matrix<double, 2, 3> m = (1 - a) * ((1 - b) * at(i, j) + b * at(i, j + 1)) +
                                          a * ((1 - b) * at(i + 1, j) + b * at(i + 1, j + 1));
    const Vec2 moved = uv + m * dx;
    return {std::clamp(moved.x(), domain_.u_min, domain_.u_max),
            std::clamp(moved.y(), domain_.v_min, domain_.v_max)};
  }

 private:
  ParamDomain domain_;
  std::size_t nu_ = 0, nv_ = 0;
  std::vector<Eigen::Matrix<double, 2, 3>> table_;
};

}  // namespace hullform::geometry::detail
