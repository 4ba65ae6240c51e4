#include "detector/sinks.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/file_util.h"
#include "tests/test_util.h"

namespace scm {
namespace {

TEST(Sinks, BopCsvAndOverlay) {
  test::TempDir dir;
  ObjectModel model;
  model.name = "box";
  model.bbox_min = {-50, -50, 0};
  model.bbox_max = {50, 50, 100};
  Detection d;
  d.model_index = 0;
  d.model_name = "box";
  d.cam_from_object = LookAt({300, -300, 250}, {0, 0, 50}, {0, 0, 1});
  d.num_inliers = 42;
  d.score = 0.75;
  d.confidence = 0.875;
  {
    // A model in centimetres with BOP object id 5.
    BopCsvSink bop(dir.File("r.csv"), {BopObject{5, 10.0}});
    bop.Write(48, 39, {d}, 0.05);
  }
  // The BOP toolkit's format: a header, then scene_id,im_id,obj_id,score,
  // R (9 values, row-major, space-separated), t (3 values, millimetres),
  // time (seconds for the image).
  std::istringstream csv(ReadFileBytes(dir.File("r.csv")));
  std::string header, row;
  std::getline(csv, header);
  std::getline(csv, row);
  EXPECT_EQ(header, "scene_id,im_id,obj_id,score,R,t,time");
  EXPECT_EQ(row.rfind("48,39,5,0.875000,", 0), 0u) << row;
  std::vector<std::string> fields;
  std::stringstream split(row);
  for (std::string f; std::getline(split, f, ',');) fields.push_back(f);
  ASSERT_EQ(fields.size(), 7u) << row;
  std::istringstream rs(fields[4]), ts(fields[5]);
  const Eigen::Matrix3d r = d.cam_from_object.RotationMatrix();
  for (int i = 0; i < 9; ++i) {
    double v;
    ASSERT_TRUE(rs >> v);
    EXPECT_NEAR(v, r(i / 3, i % 3), 1e-8);
  }
  for (int i = 0; i < 3; ++i) {
    double v;
    ASSERT_TRUE(ts >> v);
    EXPECT_NEAR(v, 10.0 * d.cam_from_object.translation[i], 1e-5);
  }
  EXPECT_EQ(fields[6], "0.050000");

  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(640, 480, 600);
  const cv::Mat blank(480, 640, CV_8UC3, cv::Scalar(0, 0, 0));
  const std::vector<ObjectModel> models = {model};
  const cv::Mat drawn = DrawDetections(blank, cam, {d}, models);
  // The box's top-front corner is drawn (yellow edges pass through it).
  const Eigen::Vector2d corner =
      cam.Project(d.cam_from_object * Eigen::Vector3d(50, -50, 100));
  const cv::Vec3b px =
      drawn.at<cv::Vec3b>(cvRound(corner.y()), cvRound(corner.x()));
  EXPECT_GT(px[1], 100);
  EXPECT_GT(px[2], 100);
  // A frame without a detection is marked (top-left), nothing else drawn.
  const cv::Mat none = DrawDetections(blank, cam, {}, models);
  EXPECT_GT(cv::countNonZero(none(cv::Rect(0, 0, 200, 40)).reshape(1)), 50);
  EXPECT_EQ(cv::countNonZero(none(cv::Rect(0, 60, 640, 420)).reshape(1)), 0);
  // The inliers are drawn (green dots).
  Detection with_inliers = d;
  with_inliers.inlier_pixels = {{100, 400}, {500, 420}};
  const cv::Mat dots = DrawDetections(blank, cam, {with_inliers}, models);
  EXPECT_GT(dots.at<cv::Vec3b>(400, 100)[1], 150);
  EXPECT_GT(dots.at<cv::Vec3b>(420, 500)[1], 150);
  // Tracked and flow poses are labelled as such.
  Detection flow = d;
  flow.flow = true;
  EXPECT_GT(
      cv::norm(DrawDetections(blank, cam, {flow}, models), drawn, cv::NORM_INF),
      0);

  OverlaySink overlay(dir.File("ovl"), &models);
  overlay.Write("frame_0001.png", blank, cam, {d});
  EXPECT_TRUE(FileExists(dir.File("ovl/frame_0001.png")));
  // An extension that is no overlay format is refused, not made a folder.
  EXPECT_THROW(OverlaySink(dir.File("x.gif"), &models), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(dir.File("x.gif")));
  // Other dotted names, and existing folders, are folders.
  OverlaySink dotted(dir.File("2024.05"), &models);
  EXPECT_TRUE(std::filesystem::is_directory(dir.File("2024.05")));
  std::filesystem::create_directory(dir.File("shots.png"));
  EXPECT_NO_THROW(OverlaySink(dir.File("shots.png"), &models));
}

TEST(Sinks, LabelStaysInsideTheImage) {
  ObjectModel model;
  model.name = "box";
  model.bbox_min = {-50, -50, 0};
  model.bbox_max = {50, 50, 100};
  Detection d;
  d.model_name = "box";
  // Seen from below and close: the box's top is above the image.
  d.cam_from_object = LookAt({0, -160, 50}, {0, 0, 50}, {0, 0, 1});
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(640, 480, 600);
  const cv::Mat blank(480, 640, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Mat drawn = DrawDetections(blank, cam, {d}, {model});
  // The label's dark backing lies in the image: some row near the top is
  // mostly darkened.
  int dark_rows = 0;
  for (int y = 0; y < 60; ++y) {
    cv::Mat gray;
    cv::cvtColor(drawn.row(y), gray, cv::COLOR_BGR2GRAY);
    dark_rows += cv::countNonZero(gray < 120) > 100;
  }
  EXPECT_GT(dark_rows, 5);
  if (const char* out = std::getenv("SCM_SINKS_TEST_IMAGE"))
    cv::imwrite(out, drawn);
}

TEST(Sinks, BoxIsTheRobustExtentOfThePoints) {
  ObjectModel model;
  for (int i = 0; i < 1000; ++i) {
    model.points.emplace_back((i % 10) / 9.0f, (i / 10 % 10) / 9.0f,
                              (i / 100) / 9.0f);
  }
  for (int i = 0; i < 5; ++i) model.points.emplace_back(100.0f, -80.0f, 60.0f);
  model.bbox_min = {0, -80, 0};
  model.bbox_max = {100, 1, 60};
  const auto [lo, hi] = RobustExtent(model);
  for (int a = 0; a < 3; ++a) {
    EXPECT_GE(lo[a], -1e-6);
    EXPECT_LE(hi[a], 1 + 1e-6);
    EXPECT_GT(hi[a] - lo[a], 0.7);
  }
}

TEST(Bop, ImageIdFromTheFileName) {
  EXPECT_EQ(BopImageId("000039.jpg"), 39);
  EXPECT_EQ(BopImageId("frame_0039.png"), 39);
  EXPECT_EQ(BopImageId("39"), 39);  // A video's frame.
  EXPECT_EQ(BopImageId("cam2_000007.png"), 7);
  EXPECT_EQ(BopImageId("mug.png"), std::nullopt);
  EXPECT_EQ(BopImageId("99999999999999.png"), std::nullopt);
}

TEST(Bop, SceneIdFromTheFolder) {
  test::TempDir dir;
  const std::filesystem::path rgb =
      std::filesystem::path(dir.path()) / "test" / "000048" / "rgb";
  std::filesystem::create_directories(rgb);
  EXPECT_EQ(BopSceneId(rgb.string()), 48);
  EXPECT_EQ(BopSceneId(rgb.string() + "/"), 48);
  EXPECT_EQ(BopSceneId((rgb / "000039.png").string()), 48);
  EXPECT_EQ(BopSceneId(rgb.parent_path().string()), 48);
  EXPECT_EQ(BopSceneId(dir.path()), std::nullopt);
}

TEST(Bop, ObjectIdsAndMillimetres) {
  ObjectModel a, b;
  a.name = "obj_000005";
  a.units = "mm";
  b.name = "mug";
  b.units = "unknown";
  // The id from the name, millimetres from the units.
  std::vector<BopObject> o = ResolveBopObjects({a}, {"a.scm"}, {}, 0);
  ASSERT_EQ(o.size(), 1u);
  EXPECT_EQ(o[0].obj_id, 5);
  EXPECT_EQ(o[0].mm_per_unit, 1.0);
  // No number in the name, no metric units: refused, saying what to give.
  try {
    ResolveBopObjects({a, b}, {"a.scm", "models/mug.scm"}, {}, 0);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--obj-id mug=ID"), std::string::npos)
        << e.what();
  }
  try {
    ResolveBopObjects({b}, {"mug.scm"}, {"mug=3"}, 0);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--bop-mm-per-unit"),
              std::string::npos)
        << e.what();
  }
  o = ResolveBopObjects({a, b}, {"a.scm", "mug.scm"}, {"mug=3"}, 2.5);
  EXPECT_EQ(o[1].obj_id, 3);
  EXPECT_EQ(o[1].mm_per_unit, 2.5);
  EXPECT_EQ(o[0].mm_per_unit, 1.0);  // Metric units win.
  EXPECT_THROW(ResolveBopObjects({a, b}, {"a.scm", "mug.scm"}, {"mug=5"}, 1),
               std::invalid_argument);  // Two models with id 5.
  EXPECT_THROW(ResolveBopObjects({b}, {"mug.scm"}, {"mug=x"}, 1),
               std::invalid_argument);
  // A NAME that matches no model (a typo) is refused, not ignored.
  EXPECT_THROW(ResolveBopObjects({a}, {"a.scm"}, {"obj_00005=7"}, 1),
               std::invalid_argument);
}

}  // namespace
}  // namespace scm
