#include "detector/depth.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "detector/card_fixture.h"
#include "tests/test_util.h"

namespace scm {
namespace {

using test::CardCamera;
using test::CardDepth;
using test::CardPose;
using test::RenderCard;

class DepthTest : public ::testing::Test {
 protected:
  Detection DetectCard(const Rigid3d& truth) {
    const Detector detector({model_}, DetectorOptions());
    const DetectionReport r =
        detector.Detect(RenderCard(texture_, truth, camera_), camera_);
    EXPECT_EQ(r.detections.size(), 1u);
    return r.detections.empty() ? Detection() : r.detections[0];
  }

  const cv::Mat& texture_ = test::SharedCard().texture;
  const ObjectModel& model_ = test::SharedCard().model;
  const CameraIntrinsics camera_ = CardCamera();
};

TEST_F(DepthTest, RecoversAPosePerturbedAlongTheViewingAxis) {
  auto& rng = test::TestRng();
  const Rigid3d truth = CardPose(20, 10, 450, -15, 10);
  Detection det = DetectCard(truth);
  ASSERT_GT(det.num_inliers, 20);
  const cv::Mat depth =
      CardDepth(truth, camera_, /*noise_mm=*/0.5, /*wall_mm=*/900, rng);
  // The monocular pose moved 2% along its ray (9 mm), its direction kept:
  // what a single image measures worst.
  det.cam_from_object.translation *= 1.02;
  const DepthReport r = RefineWithDepth(
      model_, det, depth, camera_, GuidedMatchingOptions(), DepthOptions());
  EXPECT_TRUE(r.refined);
  EXPECT_FALSE(r.rejected);
  EXPECT_GE(r.num_points, 20);
  EXPECT_THAT(r.cam_from_object, test::PoseNear(truth, 0.1, 1.0));
  EXPECT_LT(r.depth_rms_mm, 1.5);
  EXPECT_LT(r.reproj_rms_px, 1.0);
  EXPECT_GT(r.num_checked, 100);
  EXPECT_LT(r.FreeSpaceFraction(), 0.05);
}

TEST_F(DepthTest, IcpOnTheSurfaceRecoversAPerturbedPose) {
  // The model with its fused surface (the card's plane every 3 mm), a
  // noisy depth frame, and the monocular pose moved 3% along its ray and
  // tilted 1 degree: point-to-plane ICP brings it back.
  auto& rng = test::TestRng();
  ObjectModel model = model_;
  model.surface = test::CardSurface(3);
  const Rigid3d truth = CardPose(25, -10, 470, 12, -8);
  const Detection found = DetectCard(truth);
  ASSERT_GT(found.num_inliers, 20);
  const cv::Mat depth =
      CardDepth(truth, camera_, /*noise_mm=*/1.0, /*wall_mm=*/1200, rng);
  Detection det = found;
  det.cam_from_object.translation *= 1.03;
  det.cam_from_object.rotation =
      det.cam_from_object.rotation * AngleAxisDeg(1, Eigen::Vector3d(1, 1, 0));
  const DepthReport r = RefineWithDepth(
      model, det, depth, camera_, GuidedMatchingOptions(), DepthOptions());
  EXPECT_TRUE(r.refined);
  EXPECT_TRUE(r.surface);
  EXPECT_GT(r.num_points, 500);
  EXPECT_THAT(r.cam_from_object, test::PoseNear(truth, 0.1, 1.0));
  EXPECT_LT(r.depth_rms_mm, 1.5);  // The sensor's noise.
  EXPECT_FALSE(r.rejected);
  // Without the surface (or told not to use it), the inliers' depths.
  DepthOptions sparse;
  sparse.use_surface = false;
  const DepthReport s = RefineWithDepth(model, det, depth, camera_,
                                        GuidedMatchingOptions(), sparse);
  EXPECT_TRUE(s.refined);
  EXPECT_FALSE(s.surface);
  EXPECT_LE(s.num_points, found.num_inliers);
}

TEST_F(DepthTest, UnregisteredDepthIsMappedOntoTheColourFrame) {
  // A depth camera of half the resolution, 25 mm beside the colour camera
  // and turned 2 degrees: its frame mapped onto the colour frame agrees
  // with the colour camera's own view of the card, and refines the pose.
  auto& rng = test::TestRng();
  StereoCalibration rig;
  rig.left = camera_;
  rig.right = CameraIntrinsics::Pinhole(320, 240, 290);
  rig.right_from_left = Rigid3d(AngleAxisDeg(2, Eigen::Vector3d(0, 1, 0.2)),
                                Eigen::Vector3d(-25, 1, 2));
  const Rigid3d truth = CardPose(15, 5, 460, -10, 6);
  const cv::Mat sensor = CardDepth(rig.right_from_left * truth, rig.right,
                                   /*noise_mm=*/0, /*wall_mm=*/0, rng);
  const cv::Mat registered = RegisterDepthToColour(sensor, rig);
  ASSERT_EQ(registered.size(), cv::Size(camera_.width, camera_.height));
  const cv::Mat direct = CardDepth(truth, camera_, 0, 0, rng);
  int card = 0, covered = 0;
  std::vector<double> diff;
  for (int y = 0; y < direct.rows; ++y)
    for (int x = 0; x < direct.cols; ++x) {
      const float d = direct.at<float>(y, x), r = registered.at<float>(y, x);
      if (!(d > 0)) continue;
      ++card;
      if (!(r > 0)) continue;
      ++covered;
      diff.push_back(std::abs(r - d));
    }
  ASSERT_GT(card, 10000);
  EXPECT_GT(covered, 0.95 * card);  // Off the card's border, no gaps.
  std::nth_element(diff.begin(), diff.begin() + diff.size() / 2, diff.end());
  EXPECT_LT(diff[diff.size() / 2], 0.5);  // mm: the card's depth itself.
  Detection det = DetectCard(truth);
  det.cam_from_object.translation *= 1.02;
  const DepthReport r =
      RefineWithDepth(model_, det, registered, camera_, GuidedMatchingOptions(),
                      DepthOptions());
  EXPECT_TRUE(r.refined);
  EXPECT_THAT(r.cam_from_object, test::PoseNear(truth, 0.2, 1.0));
}

TEST_F(DepthTest, FreeSpaceRejectsAPoseInFrontOfTheSurface) {
  auto& rng = test::TestRng();
  const Rigid3d truth = CardPose(-15, 0, 430);
  Detection det = DetectCard(truth);
  const cv::Mat depth = CardDepth(truth, camera_, 0.5, 900, rng);
  // The right pose passes.
  DepthOptions no_refine;
  no_refine.min_points = 1000000;  // Only the check.
  const DepthReport right = RefineWithDepth(model_, det, depth, camera_,
                                            GuidedMatchingOptions(), no_refine);
  EXPECT_FALSE(right.rejected);
  EXPECT_LT(right.FreeSpaceFraction(), 0.05);
  // 5 cm towards the camera: the sensor sees the card behind where the
  // pose puts it.
  det.cam_from_object.translation -=
      50 * det.cam_from_object.translation.normalized();
  const DepthReport front = RefineWithDepth(model_, det, depth, camera_,
                                            GuidedMatchingOptions(), no_refine);
  EXPECT_TRUE(front.rejected);
  EXPECT_GT(front.FreeSpaceFraction(), 0.9);
  // An occluder in front of the card (nearer depth) is not free space.
  cv::Mat occluded = depth.clone();
  occluded(cv::Rect(0, 0, 640, 300)).setTo(cv::Scalar(200));
  const DepthReport behind =
      RefineWithDepth(model_, DetectCard(truth), occluded, camera_,
                      GuidedMatchingOptions(), no_refine);
  EXPECT_FALSE(behind.rejected);
}

TEST_F(DepthTest, NoDepthLeavesThePose) {
  const Rigid3d truth = CardPose(10, 0, 440);
  const Detection det = DetectCard(truth);
  const cv::Mat none = cv::Mat::zeros(camera_.height, camera_.width, CV_32F);
  const DepthReport r = RefineWithDepth(
      model_, det, none, camera_, GuidedMatchingOptions(), DepthOptions());
  EXPECT_FALSE(r.refined);
  EXPECT_FALSE(r.rejected);
  EXPECT_EQ(r.num_checked, 0);
  EXPECT_THAT(r.cam_from_object, test::PoseNear(det.cam_from_object, 0, 0));
}

TEST(ReadDepthFrame, SixteenBitScaledAndErrorsNamed) {
  test::TempDir dir;
  cv::Mat raw(4, 5, CV_16UC1, cv::Scalar(0));
  raw.at<uint16_t>(1, 2) = 4500;
  ASSERT_TRUE(cv::imwrite(dir.File("d.png"), raw));
  const cv::Mat mm = ReadDepthFrame(dir.File("d.png"), 0.1);
  ASSERT_EQ(mm.type(), CV_32FC1);
  EXPECT_FLOAT_EQ(mm.at<float>(1, 2), 450.0f);
  EXPECT_EQ(mm.at<float>(0, 0), 0.0f);
  cv::Mat eight(4, 5, CV_8UC1, cv::Scalar(3));
  ASSERT_TRUE(cv::imwrite(dir.File("e.png"), eight));
  try {
    ReadDepthFrame(dir.File("e.png"), 1);
    FAIL() << "an 8-bit depth frame was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("e.png"), std::string::npos);
  }
  EXPECT_THROW(ReadDepthFrame(dir.File("missing.png"), 1), std::runtime_error);
  EXPECT_THROW(ReadDepthFrame(dir.File("d.png"), 0), std::invalid_argument);
}

}  // namespace
}  // namespace scm
