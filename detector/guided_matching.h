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

}  // namespace scm
