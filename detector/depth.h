#pragma once

// RGB-D (issue 24): a depth frame registered to the colour frame gives the
// pose what a single image measures worst, the distance along the viewing
// axis, and metric evidence against a wrong pose. The SIFT pose is the
// start; its inliers' measured depths join their reprojection errors in one
// robust refinement (the model's sparse points: no dense cloud is needed),
// and the model points the pose predicts facing the camera are checked
// against the measured surface: where the sensor sees farther than the
// object's surface would be, the object is not there (free space).

#include <string>

#include <opencv2/core.hpp>

#include "common/camera.h"
#include "common/image_io.h"  // ReadDepthFrame.
#include "common/model.h"
#include "common/rigid3.h"
#include "detector/detector.h"

namespace scm {

struct DepthOptions {
  // Millimetres per model unit (1 for a model in millimetres).
  double mm_per_unit = 1;
  // The depth noise the refinement expects: a standard deviation of
  // noise_mm_at_1m at 1 m, growing with the square of the distance (a
  // structured-light or stereo sensor), at least min_sigma_mm.
  double noise_mm_at_1m = 1.5;
  double min_sigma_mm = 0.5;
  // An inlier whose measured depth differs from the pose's by more than
  // this many standard deviations (after the median offset is removed) is
  // not on the object's surface there (an occluder's edge, a hole): left
  // out of the depth term.
  double gate_sigma = 4;
  // Fewer inliers with depth: the pose is not refined.
  int min_points = 6;
  // Free space: a predicted surface point whose measured depth is farther
  // than the pose's by more than free_space_mm plus gate_sigma standard
  // deviations counts against the pose; with at least min_checked points
  // checked and more than max_free_space_fraction of them against it, the
  // pose is rejected.
  double free_space_mm = 10;
  int min_checked = 20;
  double max_free_space_fraction = 0.25;
  // Ceres iterations of the joint refinement.
  int max_iterations = 30;
  // The inliers' median measured / predicted depth must lie within this of
  // 1 for the pose to be refined: further, the depth frames do not fit the
  // model's scale (a wrong --depth-scale, model units or registration).
  double max_scale_change = 0.15;
  // With the model's fused surface (ObjectModel::surface): point-to-plane
  // ICP instead of the inliers' depths: the surface points the pose puts
  // facing the camera (at most max_surface_points of them, evenly taken)
  // paired with the depth measured where they project, icp_iterations
  // rounds of pairing and refinement; use_surface = false: the inliers'
  // depths even so.
  bool use_surface = true;
  int icp_iterations = 4;
  int max_surface_points = 1500;

  void Check() const;
};

struct DepthReport {
  bool refined = false;      // The pose was refined with depth.
  bool rejected = false;     // Free space says the object is not there.
  int num_points = 0;        // Inliers whose depth entered the refinement
                             // (or surface points, with the surface).
  bool surface = false;      // Refined against the model's surface (ICP).
  double depth_rms_mm = 0;   // Their depth residuals after refinement.
  double reproj_rms_px = 0;  // The inliers' reprojection error after it.
  int num_checked = 0;       // Predicted points with a measured depth.
  int num_free_space = 0;    // Of those, seen through.
  // The inliers' median measured / predicted depth before refinement (1
  // when none had a depth).
  double scale_ratio = 1;
  Rigid3d cam_from_object;  // Refined (or the input pose).

  double FreeSpaceFraction() const {
    return num_checked ? static_cast<double>(num_free_space) / num_checked : 0;
  }
};

// A depth frame of a depth camera that is not registered to the colour
// camera, mapped onto the colour camera's pixels: `rig` holds the colour
// camera as its left camera and the depth camera as its right one
// (right_from_left = depth_from_colour, millimetres), as a stereo
// calibration of the two gives it. Each depth pixel is lifted to 3D,
// moved into the colour camera and projected (lens distortion included);
// where several land on one pixel the nearest wins, and each fills the
// colour pixels its footprint covers, so a coarser depth camera leaves no
// gaps.
// Returns the colour frame's size (rig.left), CV_32F millimetres, 0 = none.
cv::Mat RegisterDepthToColour(const cv::Mat& depth_mm,
                              const StereoCalibration& rig);

// The standard deviation of a depth measurement at z_mm under `options`.
double DepthSigmaMm(double z_mm, const DepthOptions& options);

// Refines a detection's pose with a depth frame (`depth_mm`, CV_32F, 0 =
// none, the size of the colour frame `camera` describes) and checks it
// against free space. `predict` says which model points face the camera
// (guided matching's view angle).
DepthReport RefineWithDepth(const ObjectModel& model,
                            const Detection& detection, const cv::Mat& depth_mm,
                            const CameraIntrinsics& camera,
                            const GuidedMatchingOptions& predict,
                            const DepthOptions& options);

}  // namespace scm
