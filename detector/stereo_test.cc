#include "detector/stereo.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "common/image_io.h"
#include "detector/card_fixture.h"
#include "tests/test_util.h"

namespace scm {
namespace {

using test::CardCamera;
using test::CardPose;
using test::RenderCard;

// A rig of two card cameras, the right one `baseline` mm to the right and
// turned 2 degrees towards the left one's line of sight.
StereoCalibration CardRig(double baseline, double right_k1 = 0) {
  StereoCalibration rig;
  rig.left = rig.right = CardCamera();
  rig.right.distortion[0] = right_k1;
  const Eigen::Quaterniond r = AngleAxisDeg(2, Eigen::Vector3d::UnitY());
  rig.right_from_left = Rigid3d(r, -(r * Eigen::Vector3d(baseline, 0, 0)));
  return rig;
}

TEST(TriangulateStereo, ErrorWithinThePredictedUncertainty) {
  // Points at 0.4-1.2 m seen by both cameras (the right one with barrel
  // distortion), their pixels with Gaussian noise: the errors follow the
  // predicted covariance (a chi-square of 3 degrees of freedom has mean 3),
  // and along the ray they are as large as predicted.
  const StereoCalibration rig = CardRig(60, -0.08);
  auto& rng = test::TestRng();
  const double sigma = 0.5;
  std::normal_distribution<double> noise(0, sigma);
  std::uniform_real_distribution<double> u(-1, 1), z(400, 1200);
  double chi2 = 0, along_sq = 0, predicted_sq = 0, ratio_min = 1e9;
  int n = 0;
  while (n < 2000) {
    const double depth = z(rng);
    const Eigen::Vector3d x(u(rng) * 0.35 * depth, u(rng) * 0.3 * depth, depth);
    const Eigen::Vector3d xr = rig.right_from_left * x;
    const Eigen::Vector2d l = rig.left.Project(x), r = rig.right.Project(xr);
    if (r.x() < 0 || r.x() > 639 || r.y() < 0 || r.y() > 479) continue;
    const TriangulatedPoint t =
        TriangulateStereo(rig, l + Eigen::Vector2d(noise(rng), noise(rng)),
                          r + Eigen::Vector2d(noise(rng), noise(rng)), sigma);
    ASSERT_TRUE(t.ok);
    const Eigen::Vector3d e = t.point - x;
    chi2 += e.dot(t.covariance.inverse() * e);
    along_sq += std::pow(e.dot(x.normalized()), 2);
    predicted_sq += t.sigma_along_mm * t.sigma_along_mm;
    ratio_min = std::min(ratio_min, t.sigma_along_mm / t.sigma_across_mm);
    ++n;
  }
  EXPECT_NEAR(chi2 / n, 3.0, 0.35);
  EXPECT_NEAR(std::sqrt(along_sq / predicted_sq), 1.0, 0.1);
  // Depth is the weak direction: along the ray at least 3x across it.
  EXPECT_GT(ratio_min, 3.0);
}

TEST(TriangulateStereo, RefusesPointsBehindACamera) {
  const StereoCalibration rig = CardRig(60);
  // Rays that diverge (the right pixel left of where infinity projects).
  const Eigen::Vector2d l(320, 240);
  const Eigen::Vector2d inf = rig.right.ProjectIdeal(
      rig.right_from_left.rotation * rig.left.Unproject(l));
  EXPECT_FALSE(TriangulateStereo(rig, l, inf + Eigen::Vector2d(30, 0), 0.5).ok);
  EXPECT_TRUE(TriangulateStereo(rig, l, inf - Eigen::Vector2d(30, 0), 0.5).ok);
}

class StereoTest : public ::testing::Test {
 protected:
  Detection DetectCard(const cv::Mat& frame) {
    const Detector detector({model_}, DetectorOptions());
    const DetectionReport r = detector.Detect(frame, rig_.left);
    EXPECT_EQ(r.detections.size(), 1u);
    return r.detections.empty() ? Detection() : r.detections[0];
  }
  FeatureSet RightFeatures(const cv::Mat& right, const Detection& d) {
    ExtractionRegion region;
    region.roi = RightSearchRegion(model_, d, rig_, StereoOptions());
    EXPECT_FALSE(region.roi.empty());
    return ExtractFeatures(right, model_.feature_options, region);
  }
  // The frames by patches alone, or by descriptors alone.
  static StereoFrames Patches(const cv::Mat& left, const cv::Mat& right) {
    StereoFrames f;
    f.left = ToGray8(left);
    f.right = ToGray8(right);
    return f;
  }
  static StereoFrames Descriptors(const FeatureSet* features) {
    StereoFrames f;
    f.right_features = features;
    return f;
  }

  const cv::Mat& texture_ = test::SharedCard().texture;
  const ObjectModel& model_ = test::SharedCard().model;
  const StereoCalibration rig_ = CardRig(80);
};

TEST_F(StereoTest, RecoversAPosePerturbedAlongTheViewingAxis) {
  const Rigid3d truth = CardPose(20, 10, 450, -15, 10);
  const cv::Mat left = RenderCard(texture_, truth, rig_.left);
  Detection det = DetectCard(left);
  ASSERT_GT(det.num_inliers, 20);
  const cv::Mat right =
      RenderCard(texture_, rig_.right_from_left * truth, rig_.right);
  // The monocular pose moved 3% along its ray (13 mm), its direction kept:
  // what a single image measures worst.
  det.cam_from_object.translation *= 1.03;
  const FeatureSet features = RightFeatures(right, det);
  // By patches (from where the moved pose puts each point), and by
  // descriptors alone.
  for (const StereoFrames& frames :
       {Patches(left, right), Descriptors(&features)}) {
    const StereoReport r =
        RefineWithStereo(model_, det, frames, rig_, StereoOptions());
    SCOPED_TRACE(frames.left.empty() ? "descriptors" : "patches");
    EXPECT_TRUE(r.refined);
    EXPECT_GE(r.num_matches, 0.6 * det.num_inliers);
    EXPECT_GE(r.num_inliers, 0.8 * r.num_matches);
    EXPECT_THAT(r.cam_from_object, test::PoseNear(truth, 0.2, 1.0));
    EXPECT_LT(r.reproj_left_px, 1.0);
    EXPECT_LT(r.reproj_right_px, 1.0);
    EXPECT_LT(r.rms_mm, 3.0);
  }
}

TEST_F(StereoTest, KeepsTheMonocularPoseWhenTheRightFrameShowsNothing) {
  const Rigid3d truth = CardPose(-10, 0, 500);
  const cv::Mat left = RenderCard(texture_, truth, rig_.left);
  const Detection det = DetectCard(left);
  ASSERT_GT(det.num_inliers, 20);
  // Another texture where the card should be.
  const cv::Mat other = test::CardTexture(99);
  const cv::Mat right =
      RenderCard(other, rig_.right_from_left * truth, rig_.right);
  const FeatureSet features = RightFeatures(right, det);
  StereoFrames both = Patches(left, right);
  both.right_features = &features;
  for (const StereoFrames& frames :
       {Patches(left, right), Descriptors(&features), both}) {
    const StereoReport r =
        RefineWithStereo(model_, det, frames, rig_, StereoOptions());
    EXPECT_FALSE(r.refined);
    EXPECT_LT(r.num_inliers, StereoOptions().min_points);
    EXPECT_THAT(r.cam_from_object, test::PoseNear(det.cam_from_object, 0, 0));
  }
}

TEST(StereoOptions, RejectsValuesOutOfRange) {
  StereoOptions o;
  EXPECT_NO_THROW(o.Check());
  o.depth_range = 1;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = StereoOptions();
  o.min_points = 2;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace scm
