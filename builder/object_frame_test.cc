#include "builder/object_frame.h"

#include <random>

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

// Points on the visible faces of a 120 x 90 x 160 mm box standing at the
// truth origin, in the ring scene's world.
std::vector<Eigen::Vector3d> BoxPoints(const Sim3d& world_from_truth) {
  std::vector<Eigen::Vector3d> points;
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 4000; ++i) {
    const int face = i % 5;
    // One draw per statement: argument evaluation order differs between
    // compilers.
    Eigen::Vector3d p;
    p.x() = -60 + 120 * u(rng);
    p.y() = -45 + 90 * u(rng);
    p.z() = 160 * u(rng);
    if (face == 0) p.x() = -60;
    if (face == 1) p.x() = 60;
    if (face == 2) p.y() = -45;
    if (face == 3) p.y() = 45;
    if (face == 4) p.z() = 160;
    points.push_back(world_from_truth * p);
  }
  return points;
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

TEST(EstimateObjectFrame, WithoutARingATablePlaneGivesUp) {
  // Hand-held photos at scattered heights and tilts (no ring, camera up
  // vectors off by up to 20 degrees) of a box on a table.
  Sim3d world_from_truth;
  world_from_truth.scale = 0.02;
  world_from_truth.rotation = AngleAxisDeg(50, {2, 1, -1});
  world_from_truth.translation = {1, 2, 3};
  std::vector<Eigen::Vector3d> points = BoxPoints(world_from_truth);
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 3000; ++i) {  // The table, with 0.3 mm noise.
    points.push_back(world_from_truth *
                     Eigen::Vector3d(400 * u(rng), 400 * u(rng), 0.3 * u(rng)));
  }
  std::vector<Rigid3d> cams;
  std::vector<std::string> names;
  for (int i = 0; i < 15; ++i) {
    const double a = 0.4 * i + 0.3 * u(rng);
    const Eigen::Vector3d eye(450 * std::cos(a), 450 * std::sin(a),
                              250 + 200 * u(rng));
    const Eigen::Vector3d tilted_up =
        (Eigen::Vector3d(0, 0, 1) + 0.35 * Eigen::Vector3d(u(rng), u(rng), 0))
            .normalized();
    cams.push_back(world_from_truth.TransformCamFromSource(
        LookAt(eye, {0, 0, 80}, tilted_up)));
    names.push_back("img" + std::to_string(i));
  }
  const ObjectFrame f =
      EstimateObjectFrame(points, cams, names, ObjectFrameOptions());
  EXPECT_EQ(f.up_source, "plane");
  const Eigen::Vector3d z_in_truth =
      world_from_truth.rotation.inverse() *
      (f.object_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ());
  EXPECT_GT(z_in_truth.z(), std::cos(0.2 * M_PI / 180));
  // Without the table the same cameras fall back to their up vectors.
  points.resize(4000);
  EXPECT_EQ(
      EstimateObjectFrame(points, cams, names, ObjectFrameOptions()).up_source,
      "camera-up");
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

TEST(EstimateObjectFrame, ObjectSizeSetsScaleFromTheLongestExtent) {
  RingScene s = MakeRing(24);
  s.points = BoxPoints(s.world_from_truth);
  ObjectFrameOptions options;
  options.object_size = 160;
  const ObjectFrame f = EstimateObjectFrame(s.points, s.cams, s.names, options);
  EXPECT_EQ(f.units, "mm");
  EXPECT_EQ(f.scale_source, "object-size 160 mm");
  // Percentiles of evenly spread surface points: within 1%.
  EXPECT_NEAR(f.object_from_world.scale, 100.0, 1.0);
  EXPECT_NEAR(f.extents(0), 160, 1e-9);
  EXPECT_NEAR(f.extents(1), 120, 1.5);
  EXPECT_NEAR(f.extents(2), 90, 1.5);
  // A box lying down (its 160 mm side horizontal, turned 30 degrees): the
  // scale comes from the footprint's length.
  RingScene lying = MakeRing(24);
  lying.points.clear();
  for (const Eigen::Vector3d& p : BoxPoints(Sim3d())) {
    const Eigen::Vector3d q = AngleAxisDeg(30, {0, 0, 1}) *
                              Eigen::Vector3d(p.z() - 80, p.y(), p.x() + 60);
    lying.points.push_back(lying.world_from_truth * q);
  }
  const ObjectFrame g =
      EstimateObjectFrame(lying.points, lying.cams, lying.names, options);
  EXPECT_NEAR(g.object_from_world.scale, 100.0, 1.0);
  EXPECT_NEAR(g.extents(1), 120, 1.5);
}

TEST(EstimateObjectFrame, RingRadiusSetsScale) {
  const RingScene s = MakeRing(24);
  ObjectFrameOptions options;
  options.ring_radius = 400;  // MakeRing's cameras circle at 400 mm.
  const ObjectFrame f = EstimateObjectFrame(s.points, s.cams, s.names, options);
  EXPECT_EQ(f.units, "mm");
  EXPECT_NEAR(f.object_from_world.scale, 100.0, 1e-6);
  EXPECT_NEAR(f.ring_radius, 400, 1e-6);
  // A partial ring (half a turn) still defines the circle.
  RingScene part = MakeRing(40);
  part.cams.resize(20);
  part.names.resize(20);
  const ObjectFrame g =
      EstimateObjectFrame(part.points, part.cams, part.names, options);
  EXPECT_EQ(g.up_source, "ring");
  EXPECT_NEAR(g.object_from_world.scale, 100.0, 1e-4);
  // No ring: a clear error.
  std::vector<Rigid3d> line;
  std::vector<std::string> names;
  for (int i = 0; i < 5; ++i) {
    line.push_back(LookAt({-2.0 + i, -5, 1}, {0, 0, 0}, {0, 0, 1}));
    names.push_back(std::to_string(i));
  }
  try {
    EstimateObjectFrame(s.points, line, names, options);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("do not form a ring"),
              std::string::npos);
  }
  options.object_size = 100;  // Two scales.
  EXPECT_THROW(EstimateObjectFrame(s.points, s.cams, s.names, options),
               std::invalid_argument);
}

}  // namespace
}  // namespace scm
