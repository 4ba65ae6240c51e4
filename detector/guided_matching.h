#pragma once

#include <vector>

#include "common/camera.h"
#include "common/features.h"
#include "common/model.h"
#include "common/nearest_neighbors.h"
#include "common/rigid3.h"

namespace scm {

struct GuidedMatchingOptions {
  bool enabled = true;
  // A seed pose from this few RANSAC inliers starts guided matching.
  int min_seed_inliers = 6;
  double radius_px = 5;    // Search radius around each projected point.
  double max_ratio = 0.8;  // Ratio test among the keypoints in the radius.
  // Points whose view vector is further than this from the seed camera's
  // direction are not projected (their surface faces away).
  double max_view_angle_deg = 80;

  void Check() const;
};

struct GuidedMatch {
  int keypoint = 0;
  int view = 0;  // Row of the model's views / descriptors.
};

// Matching guided by a pose: each model representative that faces the
// camera is projected into the frame and matched to the keypoints within
// radius_px, with a ratio test among them. A match must also be among the
// keypoint's two nearest model descriptors overall (`nearest`, from the
// frame's index search, one per keypoint), so a nearby but poor descriptor
// is never taken; with `nearest` empty (tracking, where the prediction is
// recent) only the local ratio test applies. One match per keypoint and per
// model point (the lowest descriptor distance wins). `predicted_points`,
// when given, receives how many model points the pose puts in the frame
// facing the camera (the matches' denominator: a right pose finds many of
// them, a pose of the wrong object few).
std::vector<GuidedMatch> MatchGuidedByPose(
    const ObjectModel& model, int model_row_offset, const FeatureSet& features,
    const std::vector<NearestTwo>& nearest, const Rigid3d& cam_from_object,
    const CameraIntrinsics& camera, const GuidedMatchingOptions& options,
    int* predicted_points = nullptr);

// The model's views that face the camera under a pose (as
// MatchGuidedByPose projects them) and where, within radius_px of the
// frame, in view order.
struct PredictedView {
  int view = 0;
  Eigen::Vector2d pixel;
};
std::vector<PredictedView> PredictViews(const ObjectModel& model,
                                        const Rigid3d& cam_from_object,
                                        const CameraIntrinsics& camera,
                                        const GuidedMatchingOptions& options);

// Two poses of different models on one object (alike objects: a shared
// label): which one the frame's descriptors support where both predict
// their surface. Every keypoint that both poses predict a model point
// within radius_px of is compared with the nearest such descriptor of
// each model; it votes for the one clearly closer (squared distance ratio
// below max_ratio^2) and for neither otherwise. A shared label gives
// near-equal distances and no votes; where the objects differ (another
// depth, other labels) the right model's descriptors match and the
// other's do not. Only keypoints both poses explain take part, so neither
// the models' point densities nor a hole in one model's points decide.
struct PoseVotes {
  int a = 0;
  int b = 0;
};
PoseVotes VoteBetweenPoses(const ObjectModel& model_a, const Rigid3d& pose_a,
                           const ObjectModel& model_b, const Rigid3d& pose_b,
                           const FeatureSet& features,
                           const CameraIntrinsics& camera,
                           const GuidedMatchingOptions& options);

}  // namespace scm
