#include "detector/smoothing.h"

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

TEST(PoseSmoother, ConstantPoseStaysAndStepsConverge) {
  PoseSmoother s(0.5);
  const Rigid3d a(AngleAxisDeg(10, {0, 1, 0}), Eigen::Vector3d(0, 0, 500));
  EXPECT_THAT(s.Update(0, a), test::PoseNear(a, 1e-9, 1e-9));
  EXPECT_THAT(s.Update(0, a), test::PoseNear(a, 1e-9, 1e-9));
  // A step of 40 degrees and 100 mm: half way after one frame, along the
  // rotation geodesic (the axis of the step), then converging.
  const Rigid3d b(AngleAxisDeg(50, {0, 1, 0}), Eigen::Vector3d(100, 0, 500));
  const Rigid3d half = s.Update(0, b);
  EXPECT_NEAR(RotationAngleDeg(half.rotation, a.rotation), 20, 1e-6);
  EXPECT_NEAR(RotationAngleDeg(half.rotation, b.rotation), 20, 1e-6);
  EXPECT_NEAR(half.translation.x(), 50, 1e-9);
  Rigid3d last = half;
  for (int i = 0; i < 30; ++i) last = s.Update(0, b);
  EXPECT_THAT(last, test::PoseNear(b, 1e-6, 1e-6));
  EXPECT_NEAR(last.rotation.norm(), 1, 1e-12);
}

TEST(PoseSmoother, KeysAreIndependentAndResetStartsAfresh) {
  PoseSmoother s(0.25);
  const Rigid3d a(AngleAxisDeg(0, {0, 0, 1}), Eigen::Vector3d(0, 0, 300));
  const Rigid3d b(AngleAxisDeg(90, {0, 0, 1}), Eigen::Vector3d(0, 50, 300));
  s.Update(0, a);
  EXPECT_THAT(s.Update(1, b), test::PoseNear(b, 1e-9, 1e-9));
  s.Reset(0);
  EXPECT_THAT(s.Update(0, b), test::PoseNear(b, 1e-9, 1e-9));
  EXPECT_THROW(PoseSmoother(0), std::invalid_argument);
  EXPECT_THROW(PoseSmoother(1.5), std::invalid_argument);
  PoseSmoother none(1.0);
  none.Update(0, a);
  EXPECT_THAT(none.Update(0, b), test::PoseNear(b, 1e-9, 1e-9));
}

}  // namespace
}  // namespace scm
