#include "detector/p3p.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

namespace scm {
namespace {

Rigid3d RandomPose(std::mt19937* rng) {
  std::normal_distribution<double> g(0, 1);
  const Eigen::Quaterniond q =
      Eigen::Quaterniond(g(*rng), g(*rng), g(*rng), g(*rng)).normalized();
  return Rigid3d(
      q, Eigen::Vector3d(0.3 * g(*rng), 0.3 * g(*rng), 4 + std::abs(g(*rng))));
}

// Three points in front of the camera, their object coordinates under the
// pose: every solution maps them onto their bearings, and one of them is
// the pose.
TEST(SolveP3P, RecoversRandomPoses) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  int found = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const Rigid3d truth = RandomPose(&rng);
    Eigen::Vector3d points[3], bearings[3];
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d cam(u(rng), u(rng), 4 + u(rng));
      bearings[i] = cam.normalized();
      points[i] = truth.Inverse() * cam;
    }
    const std::vector<Rigid3d> poses = SolveP3P(points, bearings);
    ASSERT_LE(poses.size(), 4u);
    bool match = false;
    for (const Rigid3d& p : poses) {
      for (int i = 0; i < 3; ++i) {
        const Eigen::Vector3d c = p * points[i];
        ASSERT_GT(c.z(), 0);
        EXPECT_LT((c.normalized() - bearings[i]).norm(), 1e-6);
      }
      const double angle =
          p.rotation.angularDistance(truth.rotation) * 180 / M_PI;
      if (angle < 1e-4 && (p.translation - truth.translation).norm() < 1e-5) {
        match = true;
      }
    }
    found += match;
  }
  // Near-degenerate draws (nearly collinear points, a double root) may
  // lose the true solution to rounding; almost none do.
  EXPECT_GE(found, 495);
}

TEST(SolveP3P, DegenerateInput) {
  Eigen::Vector3d same[3] = {Eigen::Vector3d(0, 0, 5), Eigen::Vector3d(0, 0, 5),
                             Eigen::Vector3d(1, 0, 5)};
  Eigen::Vector3d bearings[3] = {Eigen::Vector3d(0, 0, 1),
                                 Eigen::Vector3d(0, 0, 1),
                                 Eigen::Vector3d(1, 0, 5).normalized()};
  EXPECT_TRUE(SolveP3P(same, bearings).empty());
  Eigen::Vector3d line[3] = {Eigen::Vector3d(0, 0, 5), Eigen::Vector3d(1, 0, 5),
                             Eigen::Vector3d(2, 0, 5)};
  const Eigen::Vector3d lb[3] = {line[0].normalized(), line[1].normalized(),
                                 line[2].normalized()};
  for (const Rigid3d& p : SolveP3P(line, lb)) {
    EXPECT_TRUE(p.translation.allFinite());
  }
}

}  // namespace
}  // namespace scm
