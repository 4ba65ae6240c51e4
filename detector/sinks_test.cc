#include "detector/sinks.h"

#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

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
  {
    BopCsvSink bop(dir.File("r.csv"));
    bop.Write(0, 7, {d}, 0.05);
  }
  std::istringstream csv(ReadFileBytes(dir.File("r.csv")));
  std::string header, row;
  std::getline(csv, header);
  std::getline(csv, row);
  EXPECT_EQ(header, "scene_id,im_id,obj_id,score,R,t,time");
  EXPECT_EQ(row.rfind("0,7,1,0.750000,", 0), 0u) << row;
  int commas = 0;
  for (char c : row) commas += c == ',';
  EXPECT_EQ(commas, 6);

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
  EXPECT_EQ(
      cv::norm(DrawDetections(blank, cam, {}, models), blank, cv::NORM_INF), 0);

  OverlaySink overlay(dir.File("ovl"), &models);
  overlay.Write("frame_0001.png", blank, cam, {d});
  EXPECT_TRUE(FileExists(dir.File("ovl/frame_0001.png")));
}

}  // namespace
}  // namespace scm
