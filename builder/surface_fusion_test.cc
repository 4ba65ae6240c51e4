#include "builder/surface_fusion.h"

#include <cmath>
#include <map>

#include <gtest/gtest.h>

#include "detector/card_fixture.h"
#include "tests/test_util.h"

namespace scm {
namespace {

using test::CardCamera;
using test::CardDepth;
using test::CardPose;

// The card seen by three training cameras with depth frames (1 mm noise,
// a wall 900 mm away behind it): the fused surface is the card's plane,
// its normals towards the cameras, one point per cell, and nothing of the
// wall (outside the model's box).
TEST(FuseSurface, TheCardsPlaneFromThreeDepthFrames) {
  ObjectModel model;
  model.units = "mm";
  model.bbox_min = Eigen::Vector3f(-100, -100, -1);
  model.bbox_max = Eigen::Vector3f(100, 100, 1);
  const CameraIntrinsics camera = CardCamera();
  for (const Rigid3d& pose :
       {CardPose(-20, 0, 420), CardPose(0, 15, 450), CardPose(20, -5, 400)})
    model.cameras.push_back(
        {"c" + std::to_string(model.cameras.size()), pose, camera});
  auto& rng = test::TestRng();
  std::map<std::string, cv::Mat> depths;
  for (const ModelCamera& c : model.cameras)
    depths[c.name] = CardDepth(c.cam_from_object, camera, 1.0, 900, rng);
  // The third camera's mask leaves out the card's left half.
  cv::Mat mask(camera.height, camera.width, CV_8UC1, cv::Scalar(255));
  mask(cv::Rect(0, 0, 320, camera.height)).setTo(0);
  SurfaceFusionOptions options;
  SurfaceFusionReport report;
  const SurfaceCloud cloud = FuseSurface(
      model, 1.0, [&](const std::string& n) { return depths.at(n); },
      [&](const std::string& n) { return n == "c2" ? mask : cv::Mat(); },
      options, &report);
  EXPECT_EQ(report.num_photos, 3);
  EXPECT_NO_THROW(cloud.Check());
  EXPECT_FLOAT_EQ(cloud.spacing, 3.0f);
  // The card's 200 x 200 mm in 3 mm cells (the edge cells lack neighbours
  // or a second photo).
  EXPECT_GT(cloud.points.size(), 3000u);
  EXPECT_LT(cloud.points.size(), 4700u);
  double worst_z = 0, sq_z = 0, worst_normal = 0;
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    worst_z = std::max(worst_z, std::abs(double(cloud.points[i].z())));
    sq_z += double(cloud.points[i].z()) * cloud.points[i].z();
    worst_normal = std::max(
        worst_normal, double(std::acos(std::min(1.f, -cloud.normals[i].z()))));
  }
  // 1 mm noise per sample, a dozen samples a cell (at least two).
  EXPECT_LT(std::sqrt(sq_z / cloud.points.size()), 0.5);
  EXPECT_LT(worst_z, 2.5);
  EXPECT_LT(worst_normal * 180 / M_PI, 15.0);  // Towards the cameras (-z).
  // No two points closer than half a cell (a plane on a cell boundary).
  for (size_t i = 0; i < cloud.points.size(); i += 37) {
    for (size_t j = 0; j < cloud.points.size(); ++j) {
      if (j != i) {
        ASSERT_GE((cloud.points[i] - cloud.points[j]).norm(), 1.5f) << i;
      }
    }
  }
  // Photos without depth frames take no part; a depth frame of another
  // size is an error naming the photo.
  const SurfaceCloud none = FuseSurface(
      model, 1.0, [](const std::string&) { return cv::Mat(); },
      [](const std::string&) { return cv::Mat(); }, options, &report);
  EXPECT_TRUE(none.empty());
  EXPECT_EQ(report.num_photos, 0);
  try {
    FuseSurface(
        model, 1.0,
        [](const std::string&) { return cv::Mat(10, 10, CV_32F, 500.0f); },
        [](const std::string&) { return cv::Mat(); }, options, &report);
    ADD_FAILURE() << "a depth frame of another size was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("c0"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace scm
