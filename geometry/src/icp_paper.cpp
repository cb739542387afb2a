// The paper's registration (Park, Shin & Ko 2007 §5.1.3-5.1.4): Besl & McKay's point-to-point
// ICP, each step Horn's closed-form absolute orientation (Eqs. 6-11).

#include <Eigen/Eigenvalues>
#include <limits>

#include "aligner.hpp"

namespace hullform::geometry {
namespace detail {

Refinement Aligner::refine_paper(Eigen::Isometry3d t) {
  Refinement fit;
  double previous = std::numeric_limits<double>::infinity();
  std::vector<Vec3> targets(scan_.size());
  while (fit.iterations < options_.max_iterations * 20) {
    project(t);
    const std::vector<double> w = weights();
    for (std::size_t i = 0; i < scan_.size(); ++i) targets[i] = footpoints_[i].point;
    t = horn_rigid_transform(scan_, targets, w);
    ++fit.iterations;
    double sum = 0, count = 0;
    for (std::size_t i = 0; i < scan_.size(); ++i) {
      sum += w[i] * (t * scan_[i] - targets[i]).squaredNorm();
      count += w[i];
    }
    const double d = count > 0 ? sum / count : 0.0;
    if (previous - d < options_.paper_tau_mm2) {
      fit.converged = true;
      break;
    }
    previous = d;
  }
  project(t);
  fit.pose = t;
  return fit;
}

}  // namespace detail

Eigen::Isometry3d horn_rigid_transform(std::span<const Vec3> from, std::span<const Vec3> to,
                                       std::span<const double> weights) {
  HF_EXPECTS(from.size() == to.size() && !from.empty());
  HF_EXPECTS(weights.empty() || weights.size() == from.size());
  Vec3 cf = Vec3::Zero(), ct = Vec3::Zero();
  double total = 0;
  for (std::size_t i = 0; i < from.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    cf += w * from[i];
    ct += w * to[i];
    total += w;
  }
  HF_EXPECTS(total > 0);
  cf /= total;
  ct /= total;
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();  // cross-covariance, paper Eq. 8
  for (std::size_t i = 0; i < from.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    m += w * (from[i] - cf) * (to[i] - ct).transpose();
  }
  // Horn's symmetric 4x4 matrix (paper Eq. 10); its top eigenvector is the rotation quaternion.
  Eigen::Matrix4d n;
  const double sxx = m(0, 0), sxy = m(0, 1), sxz = m(0, 2);
  const double syx = m(1, 0), syy = m(1, 1), syz = m(1, 2);
  const double szx = m(2, 0), szy = m(2, 1), szz = m(2, 2);
  n << sxx + syy + szz, syz - szy, szx - sxz, sxy - syx,  //
      syz - szy, sxx - syy - szz, sxy + syx, szx + sxz,   //
      szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy,  //
      sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(n);
  const Eigen::Vector4d q = solver.eigenvectors().col(3);
  const Eigen::Quaterniond rotation(q(0), q(1), q(2), q(3));
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = rotation.normalized().toRotationMatrix();
  t.translation() = ct - t.linear() * cf;
  return t;
}

}  // namespace hullform::geometry
