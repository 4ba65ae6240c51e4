#include "detector/posit.h"

#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "common/rigid3.h"
#include "tests/test_util.h"

namespace scm {
namespace {

// Points of an object about 10 units across, seen from `cam_from_object`,
// in normalized image coordinates.
std::vector<Eigen::Vector2d> Normalized(const std::vector<Eigen::Vector3d>& pts,
                                        const Rigid3d& cam_from_object) {
  std::vector<Eigen::Vector2d> out;
  for (const Eigen::Vector3d& p : pts) {
    const Eigen::Vector3d c = cam_from_object * p;
    out.emplace_back(c.x() / c.z(), c.y() / c.z());
  }
  return out;
}

std::vector<Eigen::Vector3d> BoxPoints(std::mt19937* rng, int n) {
  std::uniform_real_distribution<double> u(-5, 5);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) pts.emplace_back(u(*rng), u(*rng), u(*rng));
  return pts;
}

TEST(Posit, RecoversThePoseFromExactPoints) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> angle(-3.14, 3.14), height(-20, 20);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d eye(60 * std::cos(angle(rng)),
                              60 * std::sin(angle(rng)), height(rng));
    const Rigid3d truth = LookAt(eye, {0, 0, 0}, {0, 0, 1});
    const std::vector<Eigen::Vector3d> pts = BoxPoints(&rng, 12);
    const std::optional<Rigid3d> pose = Posit(pts, Normalized(pts, truth));
    ASSERT_TRUE(pose.has_value()) << trial;
    EXPECT_LT(RotationAngleDeg(pose->rotation, truth.rotation), 0.01) << trial;
    EXPECT_LT((pose->translation - truth.translation).norm(), 1e-3 * 60)
        << trial;
  }
}

TEST(Posit, NoisyPointsGiveANearbyPose) {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 0.5 / 800);  // 0.5 px at f 800.
  const Rigid3d truth = LookAt({40, -30, 20}, {0, 0, 0}, {0, 0, 1});
  const std::vector<Eigen::Vector3d> pts = BoxPoints(&rng, 40);
  std::vector<Eigen::Vector2d> image = Normalized(pts, truth);
  for (Eigen::Vector2d& p : image) p += Eigen::Vector2d(noise(rng), noise(rng));
  const std::optional<Rigid3d> pose = Posit(pts, image);
  ASSERT_TRUE(pose.has_value());
  EXPECT_LT(RotationAngleDeg(pose->rotation, truth.rotation), 1.0);
  EXPECT_LT((pose->translation - truth.translation).norm(),
            0.02 * truth.translation.norm());
}

TEST(Posit, RefusesDegenerateInput) {
  const Rigid3d truth = LookAt({40, -30, 20}, {0, 0, 0}, {0, 0, 1});
  // Too few points.
  std::vector<Eigen::Vector3d> three = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_FALSE(Posit(three, Normalized(three, truth)).has_value());
  // Coplanar points (POSIT needs depth in the object).
  std::vector<Eigen::Vector3d> flat;
  for (int i = 0; i < 10; ++i) flat.emplace_back(i % 4, i / 4, 0);
  EXPECT_FALSE(Posit(flat, Normalized(flat, truth)).has_value());
  // Sizes that differ.
  std::vector<Eigen::Vector3d> pts = {
      {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  std::vector<Eigen::Vector2d> two = {{0, 0}, {0.1, 0}};
  EXPECT_FALSE(Posit(pts, two).has_value());
}

}  // namespace
}  // namespace scm
