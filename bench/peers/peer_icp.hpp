#pragma once
/// \file
/// The peers of bench/registration: PCL's and Open3D's point-to-plane ICP, behind plain types so
/// that neither PCL's headers nor Python leak into the bench program. Both register a scan (the
/// source) to a dense sampling of the design with analytic normals (the target), from a given
/// pre-alignment, and report the pose they found and what it cost.

#include <span>
#include <string>

#include "hullform/geometry/types.hpp"

namespace hullform::bench {

/// The design sampled densely: points and their unit normals, in the design frame.
struct PeerTarget {
  std::span<const geometry::Vec3> points;
  std::span<const geometry::Vec3> normals;
};

/// What a user tunes on an ICP. The same values go to both peers.
struct PeerIcpSettings {
  double max_correspondence_mm = 250.0;
  int max_iterations = 100;
  /// PCL: converged when the step's translation² ≤ this (mm²) and its rotation cosine ≥
  /// pcl_rotation_cosine, or the correspondences' mean squared distance changes by less than
  /// pcl_relative_mse of itself.
  double pcl_translation_sq_mm2 = 1e-6;
  double pcl_rotation_cosine = 1.0 - 1e-10;
  double pcl_relative_mse = 1e-6;
  /// Open3D: converged when fitness and inlier RMSE (mm) both change by less than these (Open3D
  /// calls them relative; its ICP compares absolute differences).
  double open3d_fitness_change = 1e-6;
  double open3d_rmse_change_mm = 1e-6;
};

/// One peer's run. `available` false: the peer is missing, `note` says why and how to get it.
struct PeerIcpRun {
  bool available = false;
  bool ok = false;   ///< it ran and returned a pose
  std::string note;  ///< missing / failure reason, or what the peer reported
  Eigen::Isometry3d design_from_scan = Eigen::Isometry3d::Identity();
  int iterations = -1;               ///< -1: the peer does not say
  bool converged = false;            ///< stopped by its convergence test, not the iteration cap
  double icp_ms = 0.0;               ///< wall time of the registration call alone
  double target_build_ms = 0.0;      ///< wall time of building the target's search tree
  bool target_build_in_icp = false;  ///< the call builds the tree itself (included in icp_ms)
};

/// PCL IterativeClosestPoint with TransformationEstimationPointToPlaneLLS. Defined only when the
/// bench is built with PCL (HULLFORM_HAVE_PCL).
[[nodiscard]] PeerIcpRun pcl_point_to_plane_icp(std::span<const geometry::Vec3> scan,
                                                const PeerTarget& target,
                                                const Eigen::Isometry3d& design_from_scan_guess,
                                                const PeerIcpSettings& settings);

/// Open3D registration_icp with TransformationEstimationPointToPlane, run as
/// `python bench/peers/open3d_icp.py` on PLY files in a temporary directory. A Python without
/// open3d gives available = false.
[[nodiscard]] PeerIcpRun open3d_point_to_plane_icp(std::span<const geometry::Vec3> scan,
                                                   const PeerTarget& target,
                                                   const Eigen::Isometry3d& design_from_scan_guess,
                                                   const PeerIcpSettings& settings);

}  // namespace hullform::bench
