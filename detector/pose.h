#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/camera.h"
#include "common/rigid3.h"
#include "detector/ransac.h"

namespace scm {

// Minimal solvers inside RANSAC.
enum class PnpSolver {
  kAp3p,   // Ke & Roumeliotis, CVPR 2017 (OpenCV's), 4-point samples.
  kP3p,    // Gao et al., PAMI 2003 (OpenCV's), 4-point samples.
  kEpnp,   // Lepetit et al., IJCV 2009 (OpenCV's), 5-point samples.
  kPosit,  // DeMenthon & Davis, IJCV 1995 (posit.h), 4-point samples.
  // Grunert's P3P (p3p.h) in the project's own RANSAC loop, 3-point
  // samples, every solution scored: OpenCV's loop costs ~20 us an
  // iteration in its matrix handling, this one a few.
  kGrunert,
};
// Refinement of the RANSAC pose.
enum class PoseRefinement {
  kCeres,  // All correspondences, Cauchy loss (pose_refine.h).
  kLm,     // OpenCV's solvePnPRefineLM on the RANSAC inliers, squared loss.
  kNone
};
const char* ToString(PnpSolver solver);
const char* ToString(PoseRefinement refinement);
// Parse "ap3p" | "p3p" | "epnp" | "posit" | "grunert" and "ceres" | "lm" |
// "none"; false for anything else.
bool ParsePnpSolver(const std::string& name, PnpSolver* solver);
bool ParsePoseRefinement(const std::string& name, PoseRefinement* refinement);

struct PoseOptions {
  // Grunert's in the project's loop: the detections of OpenCV's AP3P at a
  // tenth of the pose stage's time on catalog frames, where most models are
  // absent and run RANSAC to its bound (docs/experiments.md, 2026-12-22,
  // "the default solver").
  PnpSolver solver = PnpSolver::kGrunert;
  PoseRefinement refinement = PoseRefinement::kCeres;
  double robust_loss_px = 1.0;  // Cauchy scale of the Ceres refinement.
  // A (nearly) planar set of inliers has two poses that explain it almost
  // equally well (the mirror ambiguity, Schweighofer & Pinz, PAMI 2006):
  // refine both and keep the one with the lower robust cost.
  bool resolve_planar_ambiguity = true;
  // When the two planar solutions explain the matches almost equally well
  // (their robust costs differ by less than this per inlier, in squared
  // pixels / 2 for small residuals) the pose is ambiguous and rejected
  // rather than guessed.
  double min_ambiguity_margin = 0.05;
  // The same on the chosen pose's inliers alone (the other matches must
  // not decide): the alternative's RMS reprojection error over them at
  // most this many times the chosen pose's is ambiguous too.
  double min_ambiguity_rms_ratio = 1.15;
  // No single stray match may decide between the two planar poses: the
  // candidates are compared again without the on-plane keypoints that
  // favour the best most, this many, and that ratio leaves out as many.
  int ambiguity_leave_out = 1;
  // Off: an ambiguous pose passes verification (a seed for guided
  // matching, which tries both poses).
  bool reject_ambiguous = true;
  // The consensus search: OpenCV's loop for ap3p, p3p and epnp (its
  // sampler's seed is fixed), the project's (ransac.h) for grunert and
  // posit.
  RansacOptions ransac;
  double inlier_reproj_error_px = 3.0;  // Inliers after refinement, pixels.
  // Verification.
  int min_inliers = 12;
  double min_inlier_ratio = 0.1;  // Inliers / gated matches.
  double max_mean_reproj_error_px = 2.0;
  // The estimated viewing direction must agree with the inliers' view
  // vectors: their mean angle to it at most this (the surfaces face us).
  double max_view_angle_deg = 75;
  // A pose this uncertain (first-order rotation standard deviation,
  // degrees) is no detection: few, clustered inliers.
  double max_rotation_std_deg = 3;

  void Check() const;
};

// The pose of an object from 2D-3D correspondences, verified.
struct PoseReport {
  bool success = false;
  std::string reason;  // Why verification failed (for diagnostics).
  int num_correspondences = 0;
  int num_ransac_inliers = 0;  // RANSAC's consensus, before refinement.
  // Every inlier of the final pose lies in front of the camera.
  bool inliers_in_front = true;
  Rigid3d cam_from_object;
  std::vector<bool> inlier_mask;  // Per correspondence, under the final pose.
  int num_inliers = 0;
  double mean_reproj_px = 0;
  double mean_view_angle_deg = 0;  // Inliers' view vectors vs the camera.
  double score = 0;                // In [0, 1].
  // Robust cost (pose_refine.h) of the chosen pose over the
  // correspondences the candidates were compared on (all of them; the
  // RANSAC inliers when there were two planar candidates), and of the best
  // distinct alternative candidate (a different planar solution; 0 when
  // there was none).
  double cost = 0;
  double alternative_cost = 0;
  // That alternative, refined (the other planar solution), when there was
  // one.
  std::optional<Rigid3d> alternative_pose;
  // The alternative's RMS reprojection error over the chosen pose's
  // inliers, divided by the chosen pose's, both without the
  // ambiguity_leave_out keypoints that favour the chosen pose most (0 when
  // there was no alternative).
  double alternative_rms_ratio = 0;
  int refinement_iterations = 0;
  // First-order standard deviations of the chosen pose (pose_refine.h).
  double rotation_std_deg = 0;
  double translation_std_ratio = 0;  // Of the camera-object distance.
};

// The pose of an object from 2D-3D correspondences, in two stages that can
// run apart: EstimatePose finds and measures the pose, VerifyPose decides
// whether it is a detection. A caller that verifies the same
// correspondences under several thresholds (the detector: a strict pose,
// else a loose seed for guided matching) estimates once.
//
// EstimatePose: PnP-RANSAC with the chosen minimal solver (OpenCV's RANSAC,
// whose state is fixed, or the project's seeded loop, ransac.h; both adapt
// the iteration count to what a pose with `min_support` inliers needs),
// candidate poses (the RANSAC pose and, for nearly planar inlier sets, its
// mirror pose and both exact planar solutions), each refined (Ceres with a
// robust loss by default), the lowest-cost one kept, then its inliers,
// errors, view angles, uncertainty and the planar alternative's error
// ratio. It stops early (reason set, success false) with fewer than
// `min_support` correspondences or RANSAC inliers. `pixels` are distorted
// pixel coordinates; `camera` supplies K and distortion (pixels are
// undistorted first). The report's success is always false.
PoseReport EstimatePose(const std::vector<Eigen::Vector3d>& points,
                        const std::vector<Eigen::Vector2d>& pixels,
                        const std::vector<Eigen::Vector3d>& view_directions,
                        const CameraIntrinsics& camera,
                        const PoseOptions& options, int min_support);

// VerifyPose: enough correspondences, RANSAC inliers and final inliers
// (options.min_inliers), every inlier in front of the camera, no planar
// ambiguity, a certain enough rotation, the inlier ratio, the mean
// reprojection error, and - when view directions were given - the camera
// on the side of the surfaces the inliers were seen from. Sets success,
// reason and score; the estimate must have been made with min_support at
// most options.min_inliers.
PoseReport VerifyPose(PoseReport estimate, const PoseOptions& options);

// EstimatePose with min_support = options.min_inliers, then VerifyPose.
PoseReport EstimateVerifiedPose(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels,
    const std::vector<Eigen::Vector3d>& view_directions,
    const CameraIntrinsics& camera, const PoseOptions& options);

}  // namespace scm
