#include "common/rigid3.h"

#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

Rigid3d RandomPose() {
  std::normal_distribution<double> n(0, 1);
  auto& rng = test::TestRng();
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return Rigid3d(q.normalized(), Eigen::Vector3d(n(rng), n(rng), n(rng)));
}

TEST(Rigid3d, ComposeAndInverse) {
  for (int i = 0; i < 100; ++i) {
    const Rigid3d a_from_b = RandomPose();
    const Rigid3d b_from_c = RandomPose();
    const Eigen::Vector3d x(0.3, -1.2, 2.5);
    const Rigid3d a_from_c = a_from_b * b_from_c;
    EXPECT_LT((a_from_c * x - a_from_b * (b_from_c * x)).norm(), 1e-12);
    EXPECT_THAT(a_from_b * a_from_b.Inverse(),
                test::PoseNear(Rigid3d(), 1e-9, 1e-12));
    EXPECT_LT((a_from_b.Inverse() * (a_from_b * x) - x).norm(), 1e-12);
    const Eigen::Matrix<double, 3, 4> m = a_from_b.ToMatrix();
    EXPECT_LT((m * x.homogeneous() - a_from_b * x).norm(), 1e-12);
  }
}

TEST(Rigid3d, CameraCentre) {
  const Rigid3d cam_from_world = LookAt({1, 2, 3}, {0, 0, 0}, {0, 0, 1});
  EXPECT_LT(
      (cam_from_world.SourceCentreOfTarget() - Eigen::Vector3d(1, 2, 3)).norm(),
      1e-12);
  // The target is straight ahead.
  const Eigen::Vector3d target_in_cam =
      cam_from_world * Eigen::Vector3d(0, 0, 0);
  EXPECT_NEAR(target_in_cam.x(), 0, 1e-12);
  EXPECT_NEAR(target_in_cam.y(), 0, 1e-12);
  EXPECT_NEAR(target_in_cam.z(), std::sqrt(14.0), 1e-12);
  // World up points to image "up" (negative y).
  const Eigen::Vector3d up_in_cam =
      cam_from_world.rotation * Eigen::Vector3d(0, 0, 1);
  EXPECT_LT(up_in_cam.y(), 0);
}

TEST(RotationAngleDeg, Geodesic) {
  const Eigen::Vector3d axis(1, 2, -1);
  EXPECT_NEAR(RotationAngleDeg(AngleAxisDeg(37.5, axis)), 37.5, 1e-10);
  EXPECT_NEAR(RotationAngleDeg(AngleAxisDeg(180, axis)), 180, 1e-10);
  EXPECT_NEAR(RotationAngleDeg(AngleAxisDeg(-90, axis)), 90, 1e-10);
  EXPECT_NEAR(RotationAngleDeg(AngleAxisDeg(1e-6, axis)), 1e-6, 1e-12);
  const Eigen::Quaterniond a = AngleAxisDeg(10, axis);
  const Eigen::Quaterniond b = AngleAxisDeg(25, axis);
  EXPECT_NEAR(RotationAngleDeg(a, b), 15, 1e-10);
  // q and -q are the same rotation.
  Eigen::Quaterniond neg(-b.w(), -b.x(), -b.y(), -b.z());
  EXPECT_NEAR(RotationAngleDeg(b, neg), 0, 1e-6);
}

TEST(Umeyama, ExactSimilarity) {
  Sim3d truth;
  truth.scale = 2.7;
  truth.rotation = AngleAxisDeg(63, {0.2, -1, 0.4});
  truth.translation = {1, -3, 0.5};
  std::vector<Eigen::Vector3d> src, dst;
  std::normal_distribution<double> n(0, 1);
  for (int i = 0; i < 20; ++i) {
    src.emplace_back(n(test::TestRng()), n(test::TestRng()),
                     n(test::TestRng()));
    dst.push_back(truth * src.back());
  }
  const auto sim = EstimateSim3dUmeyama(src, dst);
  ASSERT_TRUE(sim.has_value());
  EXPECT_NEAR(sim->scale, truth.scale, 1e-12);
  EXPECT_NEAR(RotationAngleDeg(sim->rotation, truth.rotation), 0, 1e-6);
  EXPECT_LT((sim->translation - truth.translation).norm(), 1e-10);
  EXPECT_LT(AlignmentRmsError(*sim, src, dst), 1e-10);
  // Inverse maps back.
  EXPECT_LT((sim->Inverse() * dst[3] - src[3]).norm(), 1e-10);
}

TEST(Umeyama, NoisyPoints) {
  Sim3d truth;
  truth.scale = 0.35;
  truth.rotation = AngleAxisDeg(-140, {1, 1, 1});
  truth.translation = {10, 0, -2};
  std::vector<Eigen::Vector3d> src, dst;
  std::normal_distribution<double> n(0, 1), noise(0, 0.01);
  auto& rng = test::TestRng();
  for (int i = 0; i < 500; ++i) {
    src.emplace_back(n(rng), n(rng), n(rng));
    dst.push_back(truth * src.back() +
                  Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  }
  const auto sim = EstimateSim3dUmeyama(src, dst);
  ASSERT_TRUE(sim.has_value());
  EXPECT_NEAR(sim->scale, truth.scale, 0.01 * truth.scale);
  EXPECT_LT(RotationAngleDeg(sim->rotation, truth.rotation), 0.5);
  EXPECT_LT((sim->translation - truth.translation).norm(), 0.01);
  // The residual is the noise level (sqrt(3) * 0.01 for 3-D noise).
  EXPECT_NEAR(AlignmentRmsError(*sim, src, dst), std::sqrt(3.0) * 0.01, 0.003);
  // Rigid fit keeps scale 1.
  const auto rigid = EstimateSim3dUmeyama(src, dst, /*estimate_scale=*/false);
  ASSERT_TRUE(rigid.has_value());
  EXPECT_EQ(rigid->scale, 1.0);
}

TEST(Umeyama, Degenerate) {
  std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}};
  EXPECT_FALSE(EstimateSim3dUmeyama(line, line).has_value());
  std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_FALSE(EstimateSim3dUmeyama(two, two).has_value());
  EXPECT_THROW(EstimateSim3dUmeyama(line, two), std::invalid_argument);
}

TEST(Sim3d, TransformsCameraPoses) {
  Sim3d target_from_source;
  target_from_source.scale = 4.0;
  target_from_source.rotation = AngleAxisDeg(30, {0, 0, 1});
  target_from_source.translation = {1, 2, 3};
  const Rigid3d cam_from_source = RandomPose();
  const Rigid3d cam_from_target =
      target_from_source.TransformCamFromSource(cam_from_source);
  // A source point and its target image land on the same camera ray, at a
  // depth scaled by s.
  const Eigen::Vector3d x_source(0.4, -0.1, 2.0);
  const Eigen::Vector3d a = cam_from_source * x_source;
  const Eigen::Vector3d b = cam_from_target * (target_from_source * x_source);
  EXPECT_LT((b - 4.0 * a).norm(), 1e-10);
}

TEST(RollPitchYaw, IsRzRyRxOfTheMatrix) {
  // By hand: yaw 90 about z turns x onto y; then pitch and roll 0.
  const Eigen::Vector3d yaw_only = RollPitchYawDeg(
      AngleAxisDeg(90, Eigen::Vector3d::UnitZ()).toRotationMatrix());
  EXPECT_NEAR(yaw_only.x(), 0, 1e-9);
  EXPECT_NEAR(yaw_only.y(), 0, 1e-9);
  EXPECT_NEAR(yaw_only.z(), 90, 1e-9);
  // Pitch 30 about y: R(2, 0) = -sin(30 degrees).
  const Eigen::Matrix3d pitch = FromRollPitchYawDeg({0, 30, 0});
  EXPECT_NEAR(pitch(2, 0), -0.5, 1e-12);
  // Random angles round-trip, and the matrix is the product of the three
  // elementary rotations in the documented order (not another order).
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> angle(-179, 179), tilt(-89, 89);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d rpy(angle(rng), tilt(rng), angle(rng));
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(rpy.z() * M_PI / 180, Eigen::Vector3d::UnitZ())
            .toRotationMatrix() *
        Eigen::AngleAxisd(rpy.y() * M_PI / 180, Eigen::Vector3d::UnitY())
            .toRotationMatrix() *
        Eigen::AngleAxisd(rpy.x() * M_PI / 180, Eigen::Vector3d::UnitX())
            .toRotationMatrix();
    EXPECT_TRUE(r.isApprox(FromRollPitchYawDeg(rpy), 1e-12));
    const Eigen::Vector3d back = RollPitchYawDeg(r);
    EXPECT_NEAR(back.x(), rpy.x(), 1e-7);
    EXPECT_NEAR(back.y(), rpy.y(), 1e-7);
    EXPECT_NEAR(back.z(), rpy.z(), 1e-7);
  }
  // Gimbal lock: pitch 90; the matrix is still reproduced.
  const Eigen::Matrix3d locked = FromRollPitchYawDeg({20, 90, 50});
  const Eigen::Vector3d l = RollPitchYawDeg(locked);
  EXPECT_NEAR(l.y(), 90, 1e-6);
  EXPECT_TRUE(FromRollPitchYawDeg(l).isApprox(locked, 1e-9));
}

}  // namespace
}  // namespace scm
