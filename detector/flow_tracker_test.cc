#include "detector/flow_tracker.h"

#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "detector/card_fixture.h"
#include "tests/test_util.h"

namespace scm {
namespace {

using test::CardCamera;
using test::CardPose;
using test::RenderCard;

class SequenceTrackerTest : public ::testing::Test {
 protected:
  const cv::Mat& texture_ = test::SharedCard().texture;
  const ObjectModel& model_ = test::SharedCard().model;
};

TEST_F(SequenceTrackerTest, FollowsASmoothSequenceByFlow) {
  const CameraIntrinsics camera = CardCamera();
  const Detector detector({model_}, DetectorOptions());
  FlowTrackingOptions options;
  options.refresh_every = 100;  // Flow alone after the first frame.
  SequenceTracker tracker(detector, options);
  const int frames = 8;
  for (int i = 0; i < frames; ++i) {
    const Rigid3d truth = CardPose(5 + 1.5 * i, i, 440 - 3 * i, 2 * i, 0);
    const DetectionReport r =
        tracker.Next(RenderCard(texture_, truth, camera), camera);
    ASSERT_EQ(r.detections.size(), 1u) << "frame " << i;
    const Detection& d = r.detections[0];
    EXPECT_THAT(d.cam_from_object, test::PoseNear(truth, 1.0, 5.0))
        << "frame " << i;
    EXPECT_EQ(d.flow, i > 0) << "frame " << i;
    if (i > 0) {
      EXPECT_EQ(r.timing_ms.count("flow"), 1u);
    }
  }
  EXPECT_EQ(tracker.detector_frames(), 1);
  EXPECT_EQ(tracker.flow_frames(), frames - 1);
}

TEST_F(SequenceTrackerTest, RefreshesEveryNFrames) {
  const CameraIntrinsics camera = CardCamera();
  const Detector detector({model_}, DetectorOptions());
  FlowTrackingOptions options;
  options.refresh_every = 3;
  SequenceTracker tracker(detector, options);
  for (int i = 0; i < 7; ++i) {
    const Rigid3d truth = CardPose(10 + i, 0, 440);
    ASSERT_EQ(tracker.Next(RenderCard(texture_, truth, camera), camera)
                  .detections.size(),
              1u);
  }
  // A Detector::Track at least every third frame: frames 0, 3 and 6; flow
  // answers the others.
  EXPECT_EQ(tracker.detector_frames(), 3);
  EXPECT_EQ(tracker.flow_frames(), 4);
}

// When most of the card is covered, flow keeps under half of the points its
// detector frame found: the frame goes to the detector, unless the kept
// fraction is not asked for.
TEST_F(SequenceTrackerTest, LosingHalfThePointsGoesToTheDetector) {
  const CameraIntrinsics camera = CardCamera();
  const Detector detector({model_}, DetectorOptions());
  const Rigid3d pose = CardPose(10, 0, 440);
  const cv::Mat whole = RenderCard(texture_, pose, camera);
  // Covered by another textured card (a blank cover would also hide the
  // card from the detector: its surface support, surface_support.h).
  cv::Mat covered = whole.clone();
  const cv::Rect cover(150, 0, 215, 480);
  cv::Mat other;
  cv::resize(test::CardTexture(/*seed=*/99), other, cover.size());
  other.copyTo(covered(cover));
  for (double fraction : {0.5, 0.0}) {
    FlowTrackingOptions options;
    options.min_kept_fraction = fraction;
    SequenceTracker tracker(detector, options);
    ASSERT_EQ(tracker.Next(whole, camera).detections.size(), 1u);
    const DetectionReport r = tracker.Next(covered, camera);
    ASSERT_EQ(r.detections.size(), 1u) << fraction;
    EXPECT_THAT(r.detections[0].cam_from_object,
                test::PoseNear(pose, 1.0, 5.0));
    EXPECT_EQ(r.detections[0].flow, fraction == 0.0) << fraction;
  }
}

TEST_F(SequenceTrackerTest, AJumpOrALostCardGoesToTheDetector) {
  const CameraIntrinsics camera = CardCamera();
  const Detector detector({model_}, DetectorOptions());
  SequenceTracker tracker(detector, FlowTrackingOptions());
  const Rigid3d a = CardPose(10, 0, 440);
  ASSERT_EQ(
      tracker.Next(RenderCard(texture_, a, camera), camera).detections.size(),
      1u);
  // A 45 degree jump: flow cannot follow it; the detector's answer is the
  // right pose (never a weak local fit near the old one).
  const Rigid3d jump = CardPose(-25, 35, 420, -10, 5);
  const DetectionReport r =
      tracker.Next(RenderCard(texture_, jump, camera), camera);
  ASSERT_EQ(r.detections.size(), 1u);
  EXPECT_FALSE(r.detections[0].flow);
  EXPECT_THAT(r.detections[0].cam_from_object, test::PoseNear(jump, 1.0, 5.0));
  // The card gone: absent, and the next frame starts afresh.
  const cv::Mat empty(480, 640, CV_8UC3, cv::Scalar::all(110));
  EXPECT_TRUE(tracker.Next(empty, camera).detections.empty());
  const DetectionReport back =
      tracker.Next(RenderCard(texture_, a, camera), camera);
  ASSERT_EQ(back.detections.size(), 1u);
  EXPECT_FALSE(back.detections[0].flow);
  EXPECT_THAT(back.detections[0].cam_from_object, test::PoseNear(a, 1.0, 5.0));
}

// Jumps frame after frame: after each failed local search the next frames
// go straight to full detection, 1, then 2, then 4 of them; every answer
// is the right pose.
TEST_F(SequenceTrackerTest, FailedLocalSearchesAreSkippedForAWhile) {
  const CameraIntrinsics camera = CardCamera();
  const Detector detector({model_}, DetectorOptions());
  FlowTrackingOptions options;
  options.enabled = false;  // Every frame to Detector::Track.
  SequenceTracker tracker(detector, options);
  const Rigid3d a = CardPose(10, 0, 440), b = CardPose(-25, 35, 420, -10, 5);
  std::vector<int> local, skipped;
  for (int i = 0; i < 10; ++i) {
    const Rigid3d& truth = i % 2 ? b : a;
    const DetectionReport r =
        tracker.Next(RenderCard(texture_, truth, camera), camera);
    ASSERT_EQ(r.detections.size(), 1u) << "frame " << i;
    EXPECT_THAT(r.detections[0].cam_from_object,
                test::PoseNear(truth, 1.0, 5.0))
        << "frame " << i;
    if (r.timing_ms.count("fallback")) local.push_back(i);
    if (r.timing_ms.count("local_skipped")) skipped.push_back(i);
  }
  EXPECT_EQ(local, (std::vector<int>{1, 3, 6}));
  EXPECT_EQ(skipped, (std::vector<int>{2, 4, 5, 7, 8, 9}));

  // Off: every frame's local search is tried (and fails).
  options.max_skipped_local_searches = 0;
  SequenceTracker always(detector, options);
  int tried = 0;
  for (int i = 0; i < 6; ++i) {
    const DetectionReport r =
        always.Next(RenderCard(texture_, i % 2 ? b : a, camera), camera);
    tried += static_cast<int>(r.timing_ms.count("fallback"));
  }
  EXPECT_EQ(tried, 5);
}

TEST_F(SequenceTrackerTest, ResetForgetsTheSequence) {
  const CameraIntrinsics camera = CardCamera();
  const Detector detector({model_}, DetectorOptions());
  SequenceTracker tracker(detector, FlowTrackingOptions());
  const cv::Mat frame = RenderCard(texture_, CardPose(10, 0, 440), camera);
  ASSERT_EQ(tracker.Next(frame, camera).detections.size(), 1u);
  tracker.Reset();
  const DetectionReport r = tracker.Next(frame, camera);
  ASSERT_EQ(r.detections.size(), 1u);
  EXPECT_FALSE(r.detections[0].flow);
  EXPECT_EQ(tracker.detector_frames(), 2);
  // Undecodable content never throws: an empty frame is absent.
  EXPECT_TRUE(tracker.Next(cv::Mat(), camera).detections.empty());
}

TEST(FlowTrackingOptions, CheckRefusesBadValues) {
  FlowTrackingOptions o;
  EXPECT_NO_THROW(o.Check());
  o.window_px = 20;  // Must be odd.
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = FlowTrackingOptions();
  o.refresh_every = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = FlowTrackingOptions();
  o.max_skipped_local_searches = -1;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace scm
