#pragma once

// Stereo (issue 24): a calibrated second camera measures each point's
// distance by triangulation, which a single image measures worst. The
// monocular pose finds the object and its inliers; each inlier is found in
// the right frame along its epipolar line, within a range of depths about
// the monocular pose's: by its SIFT descriptor among the right frame's
// keypoints there and, for the inliers no descriptor finds, by the image
// patch around it (pyramidal Lucas-Kanade from where the pose puts it,
// checked back to the left frame). The pairs are triangulated with their
// uncertainty, the model points are fitted to the triangulated ones
// (RANSAC over three-point samples, Umeyama's rigid fit, residuals in
// standard deviations of each point's uncertainty), and the pose is
// refined with the reprojection errors in both images, then again with the
// model points it puts facing the right camera matched there (guided
// matching). With too few triangulated points the monocular pose stays.

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "common/camera.h"
#include "common/features.h"
#include "common/model.h"
#include "common/rigid3.h"
#include "detector/detector.h"
#include "detector/guided_matching.h"

namespace scm {

struct StereoOptions {
  // Millimetres per model unit (1 for a model in millimetres); the rig's T
  // is in millimetres.
  double mm_per_unit = 1;
  // A right keypoint this near (ideal pixels) an inlier's epipolar segment
  // is a candidate for it.
  double epipolar_px = 2.0;
  // The segment: depths from the monocular pose's / depth_range to its
  // * depth_range.
  double depth_range = 1.5;
  // The nearest candidate's descriptor distance must be below max_ratio
  // times the second nearest's, and below max_distance (RootSIFT units:
  // 512 is the descriptors' norm).
  double max_ratio = 0.8;
  double max_distance = 380;
  // Patch matching: the window (pixels), pyramid levels, and the most a
  // patch may move when tracked back to the left frame (pixels).
  int patch_window_px = 21;
  int patch_levels = 2;
  double max_back_px = 0.5;
  // Keypoint position noise (pixels) and the model points' own (mm), for
  // each triangulated point's uncertainty.
  double pixel_sigma = 0.5;
  double model_sigma_mm = 0.5;
  // A triangulated point within this many standard deviations of the
  // fitted model point is an inlier of the 3D fit.
  double inlier_sigma = 3.5;
  // Fewer 3D inliers: the monocular pose is kept.
  int min_points = 6;
  int ransac_iterations = 500;
  // Ceres iterations of the two-image refinement.
  int max_iterations = 30;
  // The right frame is searched this far around the object's predicted
  // box there.
  int roi_margin_px = 24;
  // After the first refinement, the model points the pose puts facing the
  // right camera are matched there (guided matching, its local ratio test)
  // and join the refinement; enabled = false: not.
  // Their reprojection errors count as of a standard deviation of their
  // keypoint's scale (Gaussian sigma, pixels) over pixel_scale, at least 1.
  double pixel_scale = 2;
  GuidedMatchingOptions guided = [] {
    GuidedMatchingOptions g;
    g.radius_px = 1.5;
    g.max_ratio = 0.7;
    return g;
  }();

  void Check() const;
};

// A point triangulated from a left and a right pixel (as detected, lens
// distortion included), in the left camera's frame, millimetres, with its
// covariance from the pixels' noise.
struct TriangulatedPoint {
  bool ok = false;  // In front of both cameras, the rays not parallel.
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  // Standard deviations along the left camera's ray and across it.
  double sigma_along_mm = 0, sigma_across_mm = 0;
};
TriangulatedPoint TriangulateStereo(const StereoCalibration& rig,
                                    const Eigen::Vector2d& left_pixel,
                                    const Eigen::Vector2d& right_pixel,
                                    double pixel_sigma);

struct StereoReport {
  bool refined = false;       // The pose was refined with the right frame.
  int num_matches = 0;        // Inliers found in the right frame, triangulated.
  int num_inliers = 0;        // Of those, inliers of the 3D fit.
  int num_guided = 0;         // Model points matched in the right frame alone.
  double rms_mm = 0;          // Their 3D distance to the refined pose's points.
  double reproj_left_px = 0;  // RMS reprojection errors after refinement
  double reproj_right_px = 0;  // (left: all inliers; right: the 3D ones
                               // and the guided ones).
  Rigid3d cam_from_object;     // Refined (or the input pose).
};

// Where in the right frame (width x height) the detection's inliers can
// lie at the depths StereoOptions searches; empty when nowhere.
cv::Rect RightSearchRegion(const ObjectModel& model, const Detection& detection,
                           const StereoCalibration& rig,
                           const StereoOptions& options);

// A stereo pair's frames (8-bit grey; either may be empty: no patch
// matching) and, optionally, the right frame's SIFT features (extracted
// with the model's options).
struct StereoFrames {
  cv::Mat left, right;
  const FeatureSet* right_features = nullptr;
};

// Refines a detection's pose (its camera is rig.left, rig.right the right
// frame's).
StereoReport RefineWithStereo(const ObjectModel& model,
                              const Detection& detection,
                              const StereoFrames& frames,
                              const StereoCalibration& rig,
                              const StereoOptions& options);

}  // namespace scm
