#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/camera.h"
#include "common/rigid3.h"

namespace scm {

struct PoseOptions {
  double ransac_reproj_px = 4.0;  // RANSAC inlier threshold, pixels.
  int ransac_iterations = 2000;
  double ransac_confidence = 0.999;
  double inlier_reproj_px = 3.0;  // Inliers after refinement, pixels.
  // Verification.
  int min_inliers = 12;
  double min_inlier_ratio = 0.1;  // Inliers / gated matches.
  double max_mean_reproj_px = 2.0;
  // The estimated viewing direction must agree with the inliers' view
  // vectors: their mean angle to it at most this (the surfaces face us).
  double max_view_angle_deg = 75;

  void Check() const;
};

// The pose of an object from 2D-3D correspondences, verified.
struct PoseReport {
  bool success = false;
  std::string reason;  // Why verification failed (for diagnostics).
  Rigid3d cam_from_object;
  std::vector<bool> inlier_mask;  // Per correspondence, under the final pose.
  int num_inliers = 0;
  double mean_reproj_px = 0;
  double mean_view_angle_deg = 0;  // Inliers' view vectors vs the camera.
  double score = 0;                // In [0, 1].
};

// PnP-RANSAC with AP3P minimal samples (Ke & Roumeliotis, "An Efficient
// Algebraic Solution to the Perspective-Three-Point Problem", CVPR 2017) as
// OpenCV implements it (its RANSAC state is fixed, so results repeat), then
// Levenberg-Marquardt refinement on the inliers, then verification: enough
// inliers, inlier ratio, mean reprojection error, every inlier in front of
// the camera, and - when view_directions are given - the camera on the side
// of the surfaces the inliers were seen from. `pixels` are distorted pixel
// coordinates; `camera` supplies K and distortion.
PoseReport EstimateVerifiedPose(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels,
    const std::vector<Eigen::Vector3d>& view_directions,
    const CameraIntrinsics& camera, const PoseOptions& options);

}  // namespace scm
