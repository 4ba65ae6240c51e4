#pragma once

// Tracking through a sequence by optical flow: the previous frame's inlier
// keypoints are followed by pyramidal Lucas-Kanade flow into the new frame
// (kept where the flow back lands within max_forward_backward_px of the
// start), and each object's pose is estimated and verified again from
// those 2D-3D correspondences alone - no feature extraction. Every
// refresh_every frames, or when an object keeps too few points or its pose
// fails verification or jumps (TrackingOptions), the frame goes to
// Detector::Track (SIFT near the previous poses, full detection when an object
// is lost), which also renews the points.

#include <vector>

#include <opencv2/core.hpp>

#include "common/camera.h"
#include "detector/detector.h"

namespace scm {

struct FlowTrackingOptions {
  bool enabled = true;     // false: every frame goes to Detector::Track.
  int refresh_every = 10;  // A Detector::Track at least every N frames.
  int window_px = 21;      // Lucas-Kanade window (odd), pixels.
  int pyramid_levels = 3;
  double max_forward_backward_px = 1.0;
  // An object followed by fewer points goes to Detector::Track.
  int min_points = 20;
  // So does one whose pose keeps fewer inliers than this fraction of those
  // its last Detector::Track frame found: points lost to the changing view
  // leave a pose on a few, which drifts (measured on the squirrel
  // turntable's views in order: two flow poses 7-8 degrees off, on 26-29 of
  // 110 inliers, at a mean error under 1 px).
  double min_kept_fraction = 0.5;
  // After a frame whose SIFT search near the previous poses failed (the
  // object moved or turned further than that search follows), the next
  // frames without flow go straight to full detection - 1, 2, 4, ... for
  // that many failures in a row, at most this many - before the local
  // search is tried again; a success starts the count afresh. On views
  // 10-30 degrees apart most local searches fail, and each cost more than
  // the full detection it ended in. 0: always try it.
  int max_skipped_local_searches = 8;

  void Check() const;
};

// Stateful: one per sequence. Not thread-safe.
class SequenceTracker {
 public:
  // `detector` must outlive the tracker.
  SequenceTracker(const Detector& detector, const FlowTrackingOptions& options);

  // The detections in the sequence's next frame. Timing stages: "flow" and
  // "pose" for frames tracked by flow (their detections have `flow` set);
  // Detector::Track's otherwise, or Detector::Detect's and "local_skipped"
  // while the local search is skipped (max_skipped_local_searches). Never
  // throws for image content.
  DetectionReport Next(const cv::Mat& image, const CameraIntrinsics& camera);

  // Forgets the sequence (after a frame that failed to decode, say): the
  // next frame starts from a full detection.
  void Reset();

  // Frames answered by flow and by Detector::Track so far.
  int flow_frames() const { return flow_frames_; }
  int detector_frames() const { return detector_frames_; }

 private:
  // Flow for every previous detection; false when one of them fails.
  bool TrackByFlow(const cv::Mat& gray, const CameraIntrinsics& camera,
                   DetectionReport* report);

  const Detector& detector_;
  FlowTrackingOptions options_;
  cv::Mat previous_gray_;
  // Lucas-Kanade image pyramids (cv::buildOpticalFlowPyramid) of the
  // previous frame (empty until a flow needs it) and of this one.
  std::vector<cv::Mat> previous_pyramid_, pyramid_;
  std::vector<Detection> previous_;
  // For each of previous_, the inliers of its last Detector::Track frame.
  std::vector<int> detected_inliers_;
  int since_refresh_ = 0;
  // Local searches failed in a row, and frames left to skip it for.
  int local_failures_ = 0, skip_local_ = 0;
  int flow_frames_ = 0, detector_frames_ = 0;
};

}  // namespace scm
