#include "detector/pose.h"

#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

struct Correspondences {
  std::vector<Eigen::Vector3d> points, views;
  std::vector<Eigen::Vector2d> pixels;
  std::vector<bool> is_outlier;
};

// Points on a 150 mm box seen from 500 mm, with pixel noise and a fraction
// of planted outliers (random pixels).
Correspondences Make(const Rigid3d& cam_from_object,
                     const CameraIntrinsics& cam, int n,
                     double outlier_fraction, double noise_px) {
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> u(-75, 75), ux(0, cam.width),
      uy(0, cam.height);
  std::normal_distribution<double> noise(0, noise_px);
  Correspondences c;
  const Eigen::Vector3d centre = cam_from_object.SourceCentreOfTarget();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    c.points.push_back(p);
    c.views.push_back((centre - p).normalized());
    const bool outlier = i < outlier_fraction * n;
    c.is_outlier.push_back(outlier);
    if (outlier) {
      c.pixels.emplace_back(ux(rng), uy(rng));
    } else {
      c.pixels.push_back(cam.Project(cam_from_object * p) +
                         Eigen::Vector2d(noise(rng), noise(rng)));
    }
  }
  return c;
}

const CameraIntrinsics kCamera = [] {
  CameraIntrinsics c = CameraIntrinsics::Pinhole(640, 480, 600);
  c.distortion = {-0.1, 0.02, 0, 0, 0};
  return c;
}();

const Rigid3d kTruth(AngleAxisDeg(35, {0.3, 1, -0.2}),
                     Eigen::Vector3d(20, -10, 500));

TEST(EstimateVerifiedPose, ExactData) {
  const Correspondences c = Make(kTruth, kCamera, 60, 0.0, 0.0);
  const PoseReport r =
      EstimateVerifiedPose(c.points, c.pixels, c.views, kCamera, PoseOptions());
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_THAT(r.cam_from_object, test::PoseNear(kTruth, 1e-6, 1e-5));
  EXPECT_EQ(r.num_inliers, 60);
  EXPECT_LT(r.mean_reproj_px, 1e-6);
}

TEST(EstimateVerifiedPose, PlantedOutliersRecoverPoseAndMask) {
  const Correspondences c = Make(kTruth, kCamera, 200, 0.6, 0.5);
  const PoseReport r =
      EstimateVerifiedPose(c.points, c.pixels, c.views, kCamera, PoseOptions());
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_THAT(r.cam_from_object, test::PoseNear(kTruth, 0.3, 1.5));
  int true_inliers_found = 0, outliers_accepted = 0;
  for (size_t i = 0; i < c.points.size(); ++i) {
    if (c.is_outlier[i]) {
      outliers_accepted += r.inlier_mask[i];
    } else {
      true_inliers_found += r.inlier_mask[i];
    }
  }
  EXPECT_GE(true_inliers_found, 78);  // Of 80.
  EXPECT_LE(outliers_accepted, 2);    // Random pixels rarely land within 3 px.
}

TEST(EstimateVerifiedPose, RejectsWrongSideAndDegenerateInput) {
  // View vectors pointing away from the camera: the surfaces face away.
  Correspondences c = Make(kTruth, kCamera, 60, 0.0, 0.3);
  for (auto& v : c.views) v = -v;
  PoseReport r =
      EstimateVerifiedPose(c.points, c.pixels, c.views, kCamera, PoseOptions());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.reason, "the camera is behind the matched surfaces");
  // All outliers: no pose.
  const Correspondences junk = Make(kTruth, kCamera, 100, 1.0, 0.0);
  r = EstimateVerifiedPose(junk.points, junk.pixels, junk.views, kCamera,
                           PoseOptions());
  EXPECT_FALSE(r.success);
  // Too few correspondences.
  const Correspondences few = Make(kTruth, kCamera, 8, 0.0, 0.0);
  EXPECT_FALSE(EstimateVerifiedPose(few.points, few.pixels, few.views, kCamera,
                                    PoseOptions())
                   .success);
  EXPECT_THROW(EstimateVerifiedPose(few.points, {}, {}, kCamera, PoseOptions()),
               std::invalid_argument);
}

}  // namespace
}  // namespace scm
