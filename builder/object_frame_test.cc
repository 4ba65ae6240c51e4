#include "builder/object_frame.h"

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

// A ring of cameras around an arbitrarily placed, rotated, scaled world.
struct RingScene {
  std::vector<Eigen::Vector3d> points;
  std::vector<Rigid3d> cams;
  std::vector<std::string> names;
  Sim3d world_from_truth;
};

RingScene MakeRing(int n) {
  RingScene s;
  s.world_from_truth.scale = 0.01;
  s.world_from_truth.rotation = AngleAxisDeg(70, {1, -2, 0.5});
  s.world_from_truth.translation = {3, -1, 2};
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(std::sin(i) * 40, std::cos(i * 1.3) * 30,
                            80 + 70 * std::sin(i * 0.7));
    s.points.push_back(s.world_from_truth * p);
  }
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    const Eigen::Vector3d eye(400 * std::cos(a), 400 * std::sin(a), 250);
    const Rigid3d cam_from_truth = LookAt(eye, {0, 0, 80}, {0, 0, 1});
    s.cams.push_back(s.world_from_truth.TransformCamFromSource(cam_from_truth));
    s.names.push_back("img" + std::to_string(i));
  }
  return s;
}

TEST(EstimateObjectFrame, RingAxisIsUp) {
  const RingScene s = MakeRing(24);
  ObjectFrameOptions options;
  const ObjectFrame f = EstimateObjectFrame(s.points, s.cams, s.names, options);
  EXPECT_EQ(f.up_source, "ring");
  EXPECT_LT(f.ring_flatness, 1e-6);
  // The object z axis is the truth's z axis, pointing up.
  const Eigen::Vector3d z_in_truth =
      s.world_from_truth.rotation.inverse() *
      (f.object_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ());
  EXPECT_GT(z_in_truth.z(), std::cos(0.01 * M_PI / 180));
  EXPECT_EQ(f.units, "unknown");
  EXPECT_DOUBLE_EQ(f.object_from_world.scale, 1.0);
  // The origin is the robust centre of the points.
  std::vector<double> zs;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : s.points) mean += f.object_from_world * p;
  mean /= s.points.size();
  EXPECT_LT(mean.head<2>().norm(), 0.2);
}

TEST(EstimateObjectFrame, KnownDistanceSetsScale) {
  const RingScene s = MakeRing(12);
  ObjectFrameOptions options;
  // img0 and img6 are opposite: 800 mm apart.
  options.known_distance = KnownDistance{"img0", "img6", 800, "mm"};
  const ObjectFrame f = EstimateObjectFrame(s.points, s.cams, s.names, options);
  EXPECT_EQ(f.units, "mm");
  EXPECT_NEAR(f.object_from_world.scale, 100.0, 1e-9);
  options.known_distance = KnownDistance{"img0", "nope", 800, "mm"};
  EXPECT_THROW(EstimateObjectFrame(s.points, s.cams, s.names, options),
               std::runtime_error);
}

TEST(EstimateObjectFrame, NonRingUsesCameraUp) {
  // Cameras along a line (not a ring): up comes from the cameras' up vector.
  std::vector<Eigen::Vector3d> points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  std::vector<Rigid3d> cams;
  std::vector<std::string> names;
  for (int i = 0; i < 5; ++i) {
    cams.push_back(LookAt({-2.0 + i, -5, 1}, {0, 0, 0}, {0, 0, 1}));
    names.push_back(std::to_string(i));
  }
  const ObjectFrame f =
      EstimateObjectFrame(points, cams, names, ObjectFrameOptions());
  EXPECT_EQ(f.up_source, "camera-up");
  const Eigen::Vector3d z =
      f.object_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ();
  EXPECT_GT(z.z(), 0.9);
}

}  // namespace
}  // namespace scm
