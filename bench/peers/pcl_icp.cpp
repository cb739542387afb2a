// PCL's point-to-plane ICP for bench/registration, in its own translation unit: PCL's headers
// are heavy and not warning-clean, and nothing else in the bench should see them.

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/default_convergence_criteria.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/transformation_estimation_point_to_plane_lls.h>
#include <pcl/search/kdtree.h>

#include <chrono>

#include "peer_icp.hpp"

namespace hullform::bench {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// The scan has no normals; it is a PointNormal cloud only because PCL's ICP instantiates its
// reciprocal search, which needs source and target of one point type. The normals stay zero
// and unused (point-to-plane takes the target's).
pcl::PointCloud<pcl::PointNormal>::Ptr source_cloud(std::span<const geometry::Vec3> scan) {
  auto cloud = pcl::make_shared<pcl::PointCloud<pcl::PointNormal>>();
  cloud->reserve(scan.size());
  for (const auto& p : scan) {
    pcl::PointNormal point;
    point.x = static_cast<float>(p.x());
    point.y = static_cast<float>(p.y());
    point.z = static_cast<float>(p.z());
    point.normal_x = point.normal_y = point.normal_z = 0.0f;
    cloud->push_back(point);
  }
  return cloud;
}

pcl::PointCloud<pcl::PointNormal>::Ptr target_cloud(const PeerTarget& target) {
  auto cloud = pcl::make_shared<pcl::PointCloud<pcl::PointNormal>>();
  cloud->reserve(target.points.size());
  for (std::size_t i = 0; i < target.points.size(); ++i) {
    const auto& p = target.points[i];
    const auto& n = target.normals[i];
    pcl::PointNormal point;
    point.x = static_cast<float>(p.x());
    point.y = static_cast<float>(p.y());
    point.z = static_cast<float>(p.z());
    point.normal_x = static_cast<float>(n.x());
    point.normal_y = static_cast<float>(n.y());
    point.normal_z = static_cast<float>(n.z());
    cloud->push_back(point);
  }
  return cloud;
}

// PCL keeps the iteration count to itself (protected); this reads it.
class CountedIcp : public pcl::IterativeClosestPoint<pcl::PointNormal, pcl::PointNormal> {
 public:
  [[nodiscard]] int iterations() const { return nr_iterations_; }
};

}  // namespace

PeerIcpRun pcl_point_to_plane_icp(std::span<const geometry::Vec3> scan, const PeerTarget& target,
                                  const Eigen::Isometry3d& design_from_scan_guess,
                                  const PeerIcpSettings& settings) {
  using PointToPlane = pcl::registration::TransformationEstimationPointToPlaneLLS<pcl::PointNormal,
                                                                                  pcl::PointNormal>;
  using Criteria = pcl::registration::DefaultConvergenceCriteria<float>;

  PeerIcpRun run;
  run.available = true;
  const auto source = source_cloud(scan);
  const auto design = target_cloud(target);

  // The tree is built here, once, and handed to the ICP with force_no_recompute so that the
  // ICP's own time is the iterations alone.
  const auto build_start = Clock::now();
  auto tree = pcl::make_shared<pcl::search::KdTree<pcl::PointNormal>>();
  tree->setInputCloud(design);
  run.target_build_ms = ms_since(build_start);

  CountedIcp icp;
  icp.setTransformationEstimation(pcl::make_shared<PointToPlane>());
  icp.setInputSource(source);
  icp.setInputTarget(design);
  icp.setSearchMethodTarget(tree, true);
  icp.setMaxCorrespondenceDistance(settings.max_correspondence_mm);
  icp.setMaximumIterations(settings.max_iterations);
  icp.setTransformationEpsilon(settings.pcl_translation_sq_mm2);
  icp.setTransformationRotationEpsilon(settings.pcl_rotation_cosine);
  icp.setEuclideanFitnessEpsilon(settings.pcl_relative_mse);

  pcl::PointCloud<pcl::PointNormal> aligned;
  const Eigen::Matrix4f guess = design_from_scan_guess.matrix().cast<float>();
  const auto icp_start = Clock::now();
  icp.align(aligned, guess);
  run.icp_ms = ms_since(icp_start);

  run.ok = true;
  run.design_from_scan.matrix() = icp.getFinalTransformation().cast<double>();
  run.iterations = icp.iterations();
  const auto criteria = icp.getConvergeCriteria();
  const auto state =
      criteria ? criteria->getConvergenceState() : Criteria::CONVERGENCE_CRITERIA_NOT_CONVERGED;
  run.converged = state == Criteria::CONVERGENCE_CRITERIA_TRANSFORM ||
                  state == Criteria::CONVERGENCE_CRITERIA_ABS_MSE ||
                  state == Criteria::CONVERGENCE_CRITERIA_REL_MSE;
  switch (state) {
    case Criteria::CONVERGENCE_CRITERIA_TRANSFORM:
      run.note = "stopped: step below epsilon";
      break;
    case Criteria::CONVERGENCE_CRITERIA_ABS_MSE:
      run.note = "stopped: MSE change (absolute)";
      break;
    case Criteria::CONVERGENCE_CRITERIA_REL_MSE:
      run.note = "stopped: MSE change (relative)";
      break;
    case Criteria::CONVERGENCE_CRITERIA_ITERATIONS:
      run.note = "stopped: iteration cap";
      break;
    case Criteria::CONVERGENCE_CRITERIA_NO_CORRESPONDENCES:
      run.note = "no correspondences";
      break;
    default:
      run.note = "stopped: other";
      break;
  }
  return run;
}

}  // namespace hullform::bench
