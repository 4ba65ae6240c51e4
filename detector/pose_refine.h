#pragma once

#include <vector>

#include <Eigen/Core>

#include "common/rigid3.h"

namespace scm {

// Pinhole projection without distortion: pixels given to the functions below
// are ideal (undistorted) pixel coordinates.
struct PinholeK {
  double fx = 1, fy = 1, cx = 0, cy = 0;
};

struct RefinementOptions {
  // Scale of the Cauchy loss on the reprojection error, pixels: residuals
  // well below it count as squares, far above it barely at all, so outliers
  // left among the correspondences do not pull the pose.
  double loss_scale_px = 1.0;
  int max_iterations = 30;
};

struct RefinementSummary {
  double initial_cost = 0;  // Robust cost before and after, in Ceres'
  double final_cost = 0;    // convention (half the sum of rho(r^2)).
  int iterations = 0;
  bool usable = false;  // Ceres reported a usable solution.
};

// The robust reprojection cost of a pose over the correspondences; points
// behind the camera cost as much as a far outlier.
double RobustReprojectionCost(const std::vector<Eigen::Vector3d>& points,
                              const std::vector<Eigen::Vector2d>& pixels,
                              const PinholeK& k, const Rigid3d& cam_from_object,
                              double loss_scale_px);

// Refines the 6-DoF pose (angle-axis and translation) by Levenberg-Marquardt
// in Ceres, minimising the Cauchy-robustified reprojection error of all
// correspondences, with automatic derivatives. Leaves the pose unchanged
// when Ceres fails.
RefinementSummary RefinePoseCeres(const std::vector<Eigen::Vector3d>& points,
                                  const std::vector<Eigen::Vector2d>& pixels,
                                  const PinholeK& k,
                                  const RefinementOptions& options,
                                  Rigid3d* cam_from_object);

// A measured depth of correspondence `index`: the camera-frame z of its
// point, with its standard deviation, in the points' units.
struct DepthObservation {
  int index = 0;
  double z = 0;
  double sigma = 1;
};

// RefinePoseCeres with depth: the reprojection errors (pixels, Cauchy at
// loss_scale_px) and, for the observed correspondences, the depth error in
// standard deviations (Cauchy at 1), one problem. Leaves the pose
// unchanged when Ceres fails.
RefinementSummary RefinePoseWithDepthCeres(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k,
    const std::vector<DepthObservation>& depths,
    const RefinementOptions& options, Rigid3d* cam_from_object);

// A measured surface point `target` (camera frame) that model point
// `point` with normal `normal` (object frame) lies on: the residual is the
// point's distance from the plane through target along the normal, in
// standard deviations (sigma, the points' units).
struct PlaneObservation {
  Eigen::Vector3d point, normal, target;
  double sigma = 1;
};

// RefinePoseCeres with point-to-plane distances (Cauchy at 1 standard
// deviation) beside the reprojection errors, one problem (ICP's step with
// its pairs fixed). Leaves the pose unchanged when Ceres fails.
RefinementSummary RefinePoseWithPlanesCeres(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k,
    const std::vector<PlaneObservation>& planes,
    const RefinementOptions& options, Rigid3d* cam_from_object);

// A second camera's view of model points (a stereo rig's right camera):
// x_second = second_from_first * x_cam, in the points' units; pixels[i]
// (ideal) observes points[i], with a standard deviation of sigma_px[i]
// pixels (1 where sigma_px is shorter).
struct SecondViewObservations {
  Rigid3d second_from_first;
  PinholeK k;
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  std::vector<double> sigma_px;
};

// RefinePoseCeres over both cameras of a rig: the first camera's
// reprojection errors and the second's, one problem, the same Cauchy loss.
// Leaves the pose unchanged when Ceres fails.
RefinementSummary RefinePoseStereoCeres(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k,
    const SecondViewObservations& second, const RefinementOptions& options,
    Rigid3d* cam_from_object);

// First-order uncertainty of a pose from its inliers: the covariance
// sigma^2 (J^T J)^-1 of a small rotation (camera frame) and translation,
// with sigma the inliers' RMS reprojection error (at least 0.5 px, so
// exact synthetic data does not look infinitely certain).
struct PoseUncertainty {
  double rotation_deg = 0;  // Standard deviation along the worst axis.
  double translation = 0;   // Same, in model units.
  double depth_ratio = 0;   // Translation std / distance to the camera.
  bool valid = false;       // False for a degenerate (rank-deficient) fit.
};
PoseUncertainty EstimatePoseUncertainty(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k,
    const Rigid3d& cam_from_object);

}  // namespace scm
