#include "detector/flow_tracker.h"

#include <algorithm>
#include <stdexcept>

#include <opencv2/video/tracking.hpp>

#include "common/image_io.h"
#include "common/options_check.h"
#include "common/timing.h"

namespace scm {
namespace {

using timing::Clock;
using timing::Ms;

}  // namespace

void FlowTrackingOptions::Check() const {
  const char* s = "flow tracking";
  RequireOption(refresh_every >= 1, s, "refresh_every", refresh_every, ">= 1");
  RequireOption(window_px >= 5 && window_px % 2 == 1, s, "window_px", window_px,
                "odd and >= 5");
  RequireOption(pyramid_levels >= 0 && pyramid_levels <= 8, s, "pyramid_levels",
                pyramid_levels, "in [0, 8]");
  RequireOption(max_forward_backward_px > 0, s, "max_forward_backward_px",
                max_forward_backward_px, "> 0");
  RequireOption(min_points >= 4, s, "min_points", min_points, ">= 4");
  RequireOption(min_kept_fraction >= 0 && min_kept_fraction <= 1, s,
                "min_kept_fraction", min_kept_fraction, "in [0, 1]");
  RequireOption(max_skipped_local_searches >= 0, s,
                "max_skipped_local_searches", max_skipped_local_searches,
                ">= 0");
}

SequenceTracker::SequenceTracker(const Detector& detector,
                                 const FlowTrackingOptions& options)
    : detector_(detector), options_(options) {
  options_.Check();
}

void SequenceTracker::Reset() {
  previous_gray_.release();
  previous_pyramid_.clear();
  previous_.clear();
  detected_inliers_.clear();
  since_refresh_ = 0;
  local_failures_ = skip_local_ = 0;
}

bool SequenceTracker::TrackByFlow(const cv::Mat& gray,
                                  const CameraIntrinsics& camera,
                                  DetectionReport* report) {
  const PoseOptions& pose_options = detector_.options().pose;
  const cv::Size window(options_.window_px, options_.window_px);
  const cv::TermCriteria stop(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                              30, 0.01);
  double flow_ms = 0, pose_ms = 0;
  // Both frames' pyramids once for every object and both directions; the
  // previous frame's is kept from its own flow when it had one.
  auto t_pyramid = Clock::now();
  if (previous_pyramid_.empty()) {
    cv::buildOpticalFlowPyramid(previous_gray_, previous_pyramid_, window,
                                options_.pyramid_levels);
  }
  cv::buildOpticalFlowPyramid(gray, pyramid_, window, options_.pyramid_levels);
  flow_ms += Ms(t_pyramid);
  for (size_t k = 0; k < previous_.size(); ++k) {
    const Detection& prev = previous_[k];
    if (static_cast<int>(prev.inlier_pixels.size()) < options_.min_points)
      return false;
    auto t0 = Clock::now();
    std::vector<cv::Point2f> from, to, back;
    for (const Eigen::Vector2f& p : prev.inlier_pixels)
      from.emplace_back(p.x(), p.y());
    std::vector<uchar> ok, ok_back;
    std::vector<float> err;
    cv::calcOpticalFlowPyrLK(previous_pyramid_, pyramid_, from, to, ok, err,
                             window, options_.pyramid_levels, stop);
    cv::calcOpticalFlowPyrLK(pyramid_, previous_pyramid_, to, back, ok_back,
                             err, window, options_.pyramid_levels, stop);
    const ObjectModel& model = detector_.models().at(prev.model_index);
    std::vector<Eigen::Vector3d> points, views;
    std::vector<Eigen::Vector2d> pixels;
    std::vector<int> rows;
    for (size_t i = 0; i < from.size(); ++i) {
      if (!ok[i] || !ok_back[i]) continue;
      const double fb =
          std::hypot(back[i].x - from[i].x, back[i].y - from[i].y);
      if (!(fb <= options_.max_forward_backward_px)) continue;
      if (to[i].x < 0 || to[i].y < 0 || to[i].x > gray.cols - 1 ||
          to[i].y > gray.rows - 1)
        continue;
      const ModelView& v = model.views.at(prev.inlier_views[i]);
      points.push_back(model.points[v.point_index].cast<double>());
      views.push_back(v.direction.cast<double>());
      pixels.emplace_back(to[i].x, to[i].y);
      rows.push_back(prev.inlier_views[i]);
    }
    flow_ms += Ms(t0);
    if (static_cast<int>(points.size()) < options_.min_points) return false;
    t0 = Clock::now();
    const PoseReport pose =
        EstimateVerifiedPose(points, pixels, views, camera, pose_options);
    pose_ms += Ms(t0);
    // A pose that jumps from the previous one (TrackingOptions), keeps
    // under min_kept_fraction of its last SIFT frame's inliers, or is below
    // the detector's min_confidence, goes to the detector. The local
    // search's inlier and error bars are not applied: these points are the
    // previous frame's verified inliers, followed, not fresh matches (an
    // error bar of 1 px also stopped the drift on the squirrel's views in
    // order, but sent half the frames of a smooth rendered turntable to
    // SIFT; the kept fraction alone stops the poses that drifted past 5
    // degrees there).
    const TrackingOptions& tracking = detector_.options().tracking;
    if (!pose.success ||
        pose.num_inliers <
            options_.min_kept_fraction * detected_inliers_.at(k) ||
        !WithinTrackingJump(prev.cam_from_object, pose.cam_from_object,
                            tracking))
      return false;
    Detection det;
    det.model_index = prev.model_index;
    det.model_name = prev.model_name;
    det.num_matches = det.num_gated = static_cast<int>(points.size());
    CopyPoseFigures(pose, &det);
    det.tracked = det.flow = true;
    det.confidence = detector_.Confidence(det);
    if (det.confidence < detector_.options().min_confidence) return false;
    for (size_t i = 0; i < points.size(); ++i) {
      if (!pose.inlier_mask[i]) continue;
      det.inlier_pixels.emplace_back(static_cast<float>(pixels[i].x()),
                                     static_cast<float>(pixels[i].y()));
      det.inlier_views.push_back(rows[i]);
    }
    report->detections.push_back(det);
  }
  report->timing_ms["flow"] = flow_ms;
  report->timing_ms["pose"] = pose_ms;
  return true;
}

DetectionReport SequenceTracker::Next(const cv::Mat& image,
                                      const CameraIntrinsics& camera) {
  cv::Mat gray;
  try {
    if (!image.empty()) gray = ToGray8(image);
  } catch (const std::exception&) {
    gray.release();  // An unusable layout: as an empty frame.
  }
  DetectionReport report;
  const bool flow = options_.enabled && !previous_.empty() &&
                    since_refresh_ + 1 < options_.refresh_every &&
                    !gray.empty() && gray.size() == previous_gray_.size();
  pyramid_.clear();
  if (flow && TrackByFlow(gray, camera, &report)) {
    ++since_refresh_;
    ++flow_frames_;
  } else {
    if (skip_local_ > 0 && !previous_.empty()) {
      --skip_local_;
      report = detector_.Detect(image, camera);
      report.timing_ms["local_skipped"] = 0;
    } else {
      const bool local = !previous_.empty() && !image.empty();
      report = detector_.Track(image, camera, previous_);
      if (local && report.timing_ms.count("fallback")) {
        local_failures_ = std::min(local_failures_ + 1, 30);
        skip_local_ = std::min(options_.max_skipped_local_searches,
                               1 << (local_failures_ - 1));
      } else if (local) {
        local_failures_ = 0;
      }
    }
    since_refresh_ = 0;
    ++detector_frames_;
    detected_inliers_.clear();
    for (const Detection& d : report.detections)
      detected_inliers_.push_back(d.num_inliers);
  }
  previous_ = report.detections;
  previous_gray_ = gray;
  // This frame's pyramid, when its flow built one, serves the next frame.
  previous_pyramid_.swap(pyramid_);
  pyramid_.clear();
  return report;
}

}  // namespace scm
