#include "detector/detector.h"

#include <cstdio>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "detector/card_fixture.h"
#include "tests/test_util.h"

namespace scm {
namespace {

using test::CardCamera;
using test::CardModel;
using test::CardPose;
using test::RenderCard;

class DetectorTest : public ::testing::Test {
 protected:
  const cv::Mat& texture_ = test::SharedCard().texture;
  const ObjectModel& model_ = test::SharedCard().model;
};

TEST_F(DetectorTest, FindsTheCardAtANewPose) {
  const CameraIntrinsics camera = CardCamera();
  const Detector detector({model_}, DetectorOptions());
  for (const Rigid3d& truth :
       {CardPose(25, 10, 450, -20, 10), CardPose(-30, -20, 380, 15, -10),
        CardPose(5, 90, 500)}) {
    const DetectionReport r =
        detector.Detect(RenderCard(texture_, truth, camera), camera);
    ASSERT_EQ(r.detections.size(), 1u);
    const Detection& d = r.detections[0];
    EXPECT_THAT(d.cam_from_object, test::PoseNear(truth, 1.0, 5.0));
    EXPECT_EQ(d.model_name, "card");
    EXPECT_GE(d.num_inliers, 30);
    EXPECT_EQ(d.inlier_pixels.size(), static_cast<size_t>(d.num_inliers));
    EXPECT_EQ(d.inlier_views.size(), d.inlier_pixels.size());
    EXPECT_GE(d.num_matches, d.num_gated);
    EXPECT_GE(d.num_gated, d.num_inliers);
    EXPECT_FALSE(d.tracked);
    EXPECT_GT(d.confidence, 0.5);
    EXPECT_NEAR(d.confidence, detector.Confidence(d), 1e-12);
    for (const char* stage : {"features", "match", "gate", "pose", "guided"})
      EXPECT_EQ(r.timing_ms.count(stage), 1u) << stage;
    EXPECT_GT(r.num_features, 100);
  }
}

TEST_F(DetectorTest, AnswersAbsentWithoutTheCard) {
  const CameraIntrinsics camera = CardCamera();
  const Detector detector({model_}, DetectorOptions());
  // Another texture of the same kind, and an empty and a flat frame.
  const cv::Mat other = test::CardTexture(99);
  EXPECT_TRUE(
      detector.Detect(RenderCard(other, CardPose(10, 0, 400), camera), camera)
          .detections.empty());
  EXPECT_TRUE(detector.Detect(cv::Mat(), camera).detections.empty());
  const cv::Mat flat(480, 640, CV_8UC3, cv::Scalar::all(90));
  const DetectionReport r = detector.Detect(flat, camera);
  EXPECT_TRUE(r.detections.empty());
  EXPECT_EQ(r.num_features, 0);
}

// Coarse first: a card at a usual distance is found from the coarse octave
// alone; a frame without it gets the finest octave too, and so does a card
// too small for the coarse octave, which is then found exactly as a search
// from the finest octave finds it.
TEST_F(DetectorTest, SearchesTheFinestOctaveOnlyWhenTheCoarseFindsNothing) {
  const CameraIntrinsics camera = CardCamera();
  const Detector detector({model_}, DetectorOptions());
  DetectorOptions finest_options;
  finest_options.coarse_first = DetectorOptions::CoarseFirst::kOff;
  const Detector finest({model_}, finest_options);
  DetectorOptions coarse_options;
  coarse_options.first_octave = 0;  // The coarse octave alone.
  const Detector coarse({model_}, coarse_options);

  const Rigid3d near = CardPose(10, 5, 420);
  DetectionReport r =
      detector.Detect(RenderCard(texture_, near, camera), camera);
  ASSERT_EQ(r.detections.size(), 1u);
  EXPECT_THAT(r.detections[0].cam_from_object, test::PoseNear(near, 1.0, 5.0));
  EXPECT_EQ(r.timing_ms.count("fine_features"), 0u);

  r = detector.Detect(RenderCard(test::CardTexture(99), near, camera), camera);
  EXPECT_TRUE(r.detections.empty());
  EXPECT_EQ(r.timing_ms.count("fine_features"), 1u);

  // Cards the coarse octave misses and the finest finds: the default
  // searches the finest octave too, and finds each as that search does.
  int small_cards = 0;
  for (double distance = 800; distance <= 2000; distance += 25) {
    const Rigid3d far = CardPose(10, 5, distance);
    const cv::Mat frame = RenderCard(texture_, far, camera);
    if (!coarse.Detect(frame, camera).detections.empty()) continue;
    const DetectionReport want = finest.Detect(frame, camera);
    if (want.detections.empty()) continue;
    ++small_cards;
    r = detector.Detect(frame, camera);
    EXPECT_EQ(r.timing_ms.count("fine_features"), 1u) << distance;
    ASSERT_EQ(r.detections.size(), 1u) << distance;
    EXPECT_THAT(r.detections[0].cam_from_object,
                test::PoseNear(want.detections[0].cam_from_object, 1e-9, 1e-9))
        << distance;
    EXPECT_THAT(r.detections[0].cam_from_object,
                test::PoseNear(far, 3.0, 0.03 * distance))
        << distance;
  }
  std::printf("cards only the finest octave finds: %d\n", small_cards);
  EXPECT_GE(small_cards, 2);
}

TEST_F(DetectorTest, FindsTwoInstancesWhenAsked) {
  const CameraIntrinsics camera = CardCamera();
  const Rigid3d left = CardPose(10, 0, 900, -120, 0);
  const Rigid3d right = CardPose(-10, 0, 900, 120, 0);
  const cv::Mat frame =
      RenderCard(texture_, right, camera, RenderCard(texture_, left, camera));
  DetectorOptions options;
  const Detector one({model_}, options);
  EXPECT_EQ(one.Detect(frame, camera).detections.size(), 1u);
  options.max_instances = 2;
  const Detector two({model_}, options);
  const DetectionReport r = two.Detect(frame, camera);
  ASSERT_EQ(r.detections.size(), 2u);
  int found_left = 0, found_right = 0;
  for (const Detection& d : r.detections) {
    found_left +=
        RotationAngleDeg(d.cam_from_object.rotation, left.rotation) < 2 &&
        (d.cam_from_object.translation - left.translation).norm() < 20;
    found_right +=
        RotationAngleDeg(d.cam_from_object.rotation, right.rotation) < 2 &&
        (d.cam_from_object.translation - right.translation).norm() < 20;
  }
  EXPECT_EQ(found_left, 1);
  EXPECT_EQ(found_right, 1);
  EXPECT_GE(r.detections[0].score, r.detections[1].score);
}

TEST_F(DetectorTest, MinConfidenceWithholdsWeakPoses) {
  const CameraIntrinsics camera = CardCamera();
  const cv::Mat frame = RenderCard(texture_, CardPose(20, 5, 450), camera);
  DetectorOptions options;
  options.min_confidence = 1.0;  // Nothing is that certain.
  EXPECT_TRUE(
      Detector({model_}, options).Detect(frame, camera).detections.empty());
}

TEST_F(DetectorTest, TracksSmallMovesLocallyAndFallsBackOnAJump) {
  const CameraIntrinsics camera = CardCamera();
  const Detector detector({model_}, DetectorOptions());
  const Rigid3d first = CardPose(10, 0, 450);
  const DetectionReport start =
      detector.Detect(RenderCard(texture_, first, camera), camera);
  ASSERT_EQ(start.detections.size(), 1u);

  // A small move: found near the previous pose, without a full detection.
  const Rigid3d near = CardPose(13, 2, 445, 5, 0);
  const DetectionReport tracked = detector.Track(
      RenderCard(texture_, near, camera), camera, start.detections);
  ASSERT_EQ(tracked.detections.size(), 1u);
  EXPECT_TRUE(tracked.detections[0].tracked);
  EXPECT_EQ(tracked.timing_ms.count("fallback"), 0u);
  EXPECT_THAT(tracked.detections[0].cam_from_object,
              test::PoseNear(near, 1.0, 5.0));

  // A jump beyond max_jump_deg: full detection answers, and is right.
  const Rigid3d jump = CardPose(-30, 40, 420);
  const DetectionReport jumped = detector.Track(
      RenderCard(texture_, jump, camera), camera, start.detections);
  ASSERT_EQ(jumped.detections.size(), 1u);
  EXPECT_FALSE(jumped.detections[0].tracked);
  EXPECT_EQ(jumped.timing_ms.count("fallback"), 1u);
  EXPECT_THAT(jumped.detections[0].cam_from_object,
              test::PoseNear(jump, 1.0, 5.0));

  // The card gone: absent, after a full detection.
  const cv::Mat empty(480, 640, CV_8UC3, cv::Scalar::all(110));
  const DetectionReport lost = detector.Track(empty, camera, start.detections);
  EXPECT_TRUE(lost.detections.empty());
  EXPECT_EQ(lost.timing_ms.count("fallback"), 1u);
}

TEST(WithinTrackingJump, BoundsRotationAndTranslation) {
  TrackingOptions options;  // 15 degrees, 15% of the distance.
  const Rigid3d a = CardPose(0, 0, 400);
  EXPECT_TRUE(WithinTrackingJump(a, CardPose(14, 0, 400), options));
  EXPECT_FALSE(WithinTrackingJump(a, CardPose(16, 0, 400), options));
  EXPECT_TRUE(WithinTrackingJump(a, CardPose(0, 0, 400, 59, 0), options));
  EXPECT_FALSE(WithinTrackingJump(a, CardPose(0, 0, 400, 61, 0), options));
}

TEST_F(DetectorTest, RefusesModelsWithDifferentFeatureOptions) {
  ObjectModel other = model_;
  other.name = "other";
  other.feature_options.num_octave_layers += 1;
  EXPECT_THROW(Detector({model_, other}, DetectorOptions()),
               std::invalid_argument);
  EXPECT_THROW(Detector({}, DetectorOptions()), std::invalid_argument);
  DetectorOptions bad;
  bad.max_ratio = 0;
  EXPECT_THROW(Detector({model_}, bad), std::invalid_argument);
}

TEST_F(DetectorTest, MatchesEachModelOfSeveral) {
  // The card and a second card with another texture: each found in its
  // own frame, named, and not in the other's.
  const CameraIntrinsics camera = CardCamera();
  const cv::Mat texture2 = test::CardTexture(23);
  ObjectModel second = CardModel(texture2, {CardPose(-15), CardPose(15)});
  second.name = "second";
  const Detector detector({model_, second}, DetectorOptions());
  const Rigid3d pose = CardPose(20, -10, 430);
  const DetectionReport r1 =
      detector.Detect(RenderCard(texture_, pose, camera), camera);
  const DetectionReport r2 =
      detector.Detect(RenderCard(texture2, pose, camera), camera);
  ASSERT_EQ(r1.detections.size(), 1u);
  ASSERT_EQ(r2.detections.size(), 1u);
  EXPECT_EQ(r1.detections[0].model_name, "card");
  EXPECT_EQ(r1.detections[0].model_index, 0);
  EXPECT_EQ(r2.detections[0].model_name, "second");
  EXPECT_EQ(r2.detections[0].model_index, 1);
  EXPECT_THAT(r2.detections[0].cam_from_object, test::PoseNear(pose, 1, 5));
  // Several models: from the finest octave at once by default (the other
  // model is absent, so the finest search would follow the coarse one),
  // exactly as coarse_first kOff; kOn searches coarse first as with one.
  EXPECT_EQ(r1.timing_ms.count("fine_features"), 0u);
  DetectorOptions off, on;
  off.coarse_first = DetectorOptions::CoarseFirst::kOff;
  on.coarse_first = DetectorOptions::CoarseFirst::kOn;
  const DetectionReport finest =
      Detector({model_, second}, off)
          .Detect(RenderCard(texture_, pose, camera), camera);
  ASSERT_EQ(finest.detections.size(), 1u);
  EXPECT_EQ(r1.num_features, finest.num_features);
  EXPECT_THAT(r1.detections[0].cam_from_object,
              test::PoseNear(finest.detections[0].cam_from_object, 1e-9, 1e-9));
  const DetectionReport coarse =
      Detector({model_, second}, on)
          .Detect(RenderCard(texture_, pose, camera), camera);
  EXPECT_EQ(coarse.timing_ms.count("fine_features"), 1u);
  ASSERT_EQ(coarse.detections.size(), 1u);
  EXPECT_EQ(coarse.detections[0].model_name, "card");
}

}  // namespace
}  // namespace scm
