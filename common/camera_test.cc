#include "common/camera.h"

#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "tests/test_util.h"

namespace scm {
namespace {

CameraIntrinsics DistortedCamera() {
  CameraIntrinsics c;
  c.width = 640;
  c.height = 480;
  c.fx = 610.5;
  c.fy = 608.25;
  c.cx = 321.7;
  c.cy = 238.4;
  c.distortion = {-0.21, 0.07, 0.0012, -0.0008, -0.011};
  return c;
}

TEST(CameraIntrinsics, ProjectUnprojectRoundTrip) {
  const CameraIntrinsics cam = DistortedCamera();
  std::uniform_real_distribution<double> u(-0.5, 0.5), z(0.5, 5.0);
  for (int i = 0; i < 1000; ++i) {
    const double depth = z(test::TestRng());
    const Eigen::Vector3d p(u(test::TestRng()) * depth,
                            u(test::TestRng()) * depth, depth);
    const Eigen::Vector2d px = cam.Project(p);
    const Eigen::Vector3d ray = cam.Unproject(px);
    EXPECT_NEAR(ray.z(), 1.0, 1e-15);
    EXPECT_LT((ray * depth - p).norm(), 1e-9 * depth);
  }
}

TEST(CameraIntrinsics, ProjectMatchesOpenCv) {
  const CameraIntrinsics cam = DistortedCamera();
  std::vector<cv::Point3d> points;
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (int i = 0; i < 200; ++i) {
    points.emplace_back(u(test::TestRng()), u(test::TestRng()), 1.3);
  }
  cv::Mat k =
      (cv::Mat_<double>(3, 3) << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  cv::Mat dist(cam.distortion.size(), 1, CV_64F,
               const_cast<double*>(cam.distortion.data()));
  std::vector<cv::Point2d> projected;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k, dist,
                    projected);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d px =
        cam.Project({points[i].x, points[i].y, points[i].z});
    EXPECT_NEAR(px.x(), projected[i].x, 1e-9);
    EXPECT_NEAR(px.y(), projected[i].y, 1e-9);
  }
  // And UndistortPixel agrees with OpenCV's undistortPoints run to
  // convergence.
  std::vector<cv::Point2d> ideal;
  cv::undistortPoints(projected, ideal, k, dist, cv::noArray(), k,
                      cv::TermCriteria(cv::TermCriteria::COUNT, 200, 0));
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d px =
        cam.UndistortPixel({projected[i].x, projected[i].y});
    EXPECT_NEAR(px.x(), ideal[i].x, 1e-6);
    EXPECT_NEAR(px.y(), ideal[i].y, 1e-6);
  }
}

TEST(CameraIntrinsics, NoDistortionIsIdentityUndistort) {
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(640, 480, 500);
  EXPECT_FALSE(cam.HasDistortion());
  EXPECT_DOUBLE_EQ(cam.cx, 319.5);
  const Eigen::Vector2d px(12.25, 400.5);
  EXPECT_LT((cam.UndistortPixel(px) - px).norm(), 1e-12);
}

TEST(CameraIntrinsics, RescaleKeepsRays) {
  const CameraIntrinsics cam = DistortedCamera();
  const CameraIntrinsics half = cam.Rescaled(320, 240);
  EXPECT_DOUBLE_EQ(half.fx, cam.fx / 2);
  // A pixel's footprint maps to the same ray: the centre of the top-left 2x2
  // block of the full image (0.5, 0.5) is pixel (0, 0) of the half image.
  const Eigen::Vector3d a = cam.Unproject({0.5, 0.5});
  const Eigen::Vector3d b = half.Unproject({0.0, 0.0});
  EXPECT_LT((a - b).norm(), 1e-12);
  const CameraIntrinsics back = half.Rescaled(640, 480);
  EXPECT_NEAR(back.cx, cam.cx, 1e-12);
  EXPECT_NEAR(back.cy, cam.cy, 1e-12);
}

TEST(CameraIntrinsics, CheckRejectsBadValues) {
  CameraIntrinsics cam = DistortedCamera();
  EXPECT_NO_THROW(cam.Check());
  cam.fx = -1;
  EXPECT_THROW(cam.Check(), std::invalid_argument);
  cam = DistortedCamera();
  cam.width = 0;
  EXPECT_THROW(cam.Check(), std::invalid_argument);
  cam = DistortedCamera();
  cam.distortion[2] = std::nan("");
  EXPECT_THROW(cam.Check(), std::invalid_argument);
}

// A file as OpenCV's calibration sample (calib.cpp) writes it, through
// OpenCV's own FileStorage.
void WriteOpenCvStyleCalibration(const std::string& path,
                                 const CameraIntrinsics& cam, bool row_dist) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  fs << "calibration_time"
     << "Mon Dec 14 12:00:00 2026";
  fs << "nr_of_frames" << 25;
  fs << "image_width" << cam.width;
  fs << "image_height" << cam.height;
  fs << "board_width" << 9;
  fs << "board_height" << 6;
  fs << "square_size" << 0.025;
  fs << "flags" << 0;
  cv::Mat k =
      (cv::Mat_<double>(3, 3) << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  fs << "camera_matrix" << k;
  cv::Mat dist(row_dist ? 1 : 5, row_dist ? 5 : 1, CV_64F);
  for (int i = 0; i < 5; ++i) dist.at<double>(i) = cam.distortion[i];
  fs << "distortion_coefficients" << dist;
  fs << "avg_reprojection_error" << 0.21;
}

TEST(Calibration, ReadsOpenCvFileAndRoundTrips) {
  test::TempDir dir;
  const CameraIntrinsics cam = DistortedCamera();
  for (const char* ext : {"yaml", "xml", "json"}) {
    for (bool row : {false, true}) {
      const std::string opencv_file = dir.File(std::string("cv.") + ext);
      WriteOpenCvStyleCalibration(opencv_file, cam, row);
      const CameraIntrinsics read = ReadCalibration(opencv_file);
      EXPECT_EQ(read.width, 640);
      EXPECT_EQ(read.height, 480);
      EXPECT_DOUBLE_EQ(read.fx, cam.fx);
      EXPECT_DOUBLE_EQ(read.fy, cam.fy);
      EXPECT_DOUBLE_EQ(read.cx, cam.cx);
      EXPECT_DOUBLE_EQ(read.cy, cam.cy);
      for (int i = 0; i < 5; ++i) {
        EXPECT_DOUBLE_EQ(read.distortion[i], cam.distortion[i]);
      }
      // Ours, read back by OpenCV itself.
      const std::string ours = dir.File(std::string("ours.") + ext);
      WriteCalibration(ours, read);
      cv::FileStorage fs(ours, cv::FileStorage::READ);
      ASSERT_TRUE(fs.isOpened());
      cv::Mat k, d;
      fs["camera_matrix"] >> k;
      fs["distortion_coefficients"] >> d;
      EXPECT_EQ(static_cast<int>(fs["image_width"]), 640);
      EXPECT_EQ(static_cast<int>(fs["image_height"]), 480);
      EXPECT_DOUBLE_EQ(k.at<double>(0, 0), cam.fx);
      EXPECT_DOUBLE_EQ(k.at<double>(1, 2), cam.cy);
      EXPECT_DOUBLE_EQ(d.at<double>(4), cam.distortion[4]);
    }
  }
}

void ExpectReadFails(const std::string& path, const std::string& fragment) {
  try {
    ReadCalibration(path);
    ADD_FAILURE() << "no error for " << path;
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
  }
}

TEST(Calibration, ClearErrors) {
  test::TempDir dir;
  ExpectReadFails(dir.File("missing.yaml"), "not found");

  const std::string garbage = dir.File("garbage.yaml");
  std::ofstream(garbage) << "%YAML:1.0\n{{{ not yaml [[\n";
  ExpectReadFails(garbage, "parse");

  const std::string no_k = dir.File("no_k.yaml");
  {
    cv::FileStorage fs(no_k, cv::FileStorage::WRITE);
    fs << "image_width" << 640 << "image_height" << 480;
  }
  ExpectReadFails(no_k, "camera_matrix");

  const std::string rational = dir.File("rational.yaml");
  {
    cv::FileStorage fs(rational, cv::FileStorage::WRITE);
    fs << "image_width" << 640 << "image_height" << 480;
    fs << "camera_matrix"
       << cv::Mat(cv::Matx33d(500, 0, 320, 0, 500, 240, 0, 0, 1));
    fs << "distortion_coefficients"
       << cv::Mat(cv::Matx<double, 8, 1>(0.1, 0, 0, 0, 0, 0.3, 0, 0));
  }
  ExpectReadFails(rational, "non-zero");

  const std::string bad_focal = dir.File("bad_focal.yaml");
  {
    cv::FileStorage fs(bad_focal, cv::FileStorage::WRITE);
    fs << "image_width" << 640 << "image_height" << 480;
    fs << "camera_matrix"
       << cv::Mat(cv::Matx33d(0, 0, 320, 0, 500, 240, 0, 0, 1));
  }
  ExpectReadFails(bad_focal, "focal");
}

TEST(Calibration, ForAnImageOfAnotherSize) {
  CameraIntrinsics c = CameraIntrinsics::Pinhole(800, 600, 1441.6);
  std::string note = "stale";
  // The same size: the calibration itself, nothing to say.
  CameraIntrinsics same = CalibrationForImage(c, 800, 600, "calib.yaml", &note);
  EXPECT_EQ(same.fx, c.fx);
  EXPECT_TRUE(note.empty());
  // Half the size: rescaled, and said.
  CameraIntrinsics half = CalibrationForImage(c, 400, 300, "calib.yaml", &note);
  EXPECT_NEAR(half.fx, 720.8, 1e-9);
  EXPECT_NEAR(half.fy, 720.8, 1e-9);
  EXPECT_NE(note.find("calib.yaml"), std::string::npos) << note;
  EXPECT_NE(note.find("800x600"), std::string::npos) << note;
  EXPECT_NE(note.find("400x300"), std::string::npos) << note;
  // Another aspect ratio (the issue's 800x500 calibration on 800x600 photos,
  // which was stretched to fy 1729.9): refused, both sizes named.
  CameraIntrinsics wide = CameraIntrinsics::Pinhole(800, 500, 1441.6);
  try {
    CalibrationForImage(wide, 800, 600, "calib.yaml", &note);
    FAIL() << "a calibration of another aspect ratio was accepted";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("800x500"), std::string::npos) << what;
    EXPECT_NE(what.find("800x600"), std::string::npos) << what;
  }
  // Within 1% (a 1920x1080 calibration on 1280x722 frames) is a rescale.
  CameraIntrinsics hd = CameraIntrinsics::Pinhole(1920, 1080, 1500);
  EXPECT_NO_THROW(CalibrationForImage(hd, 1280, 722, "hd.yaml"));
}

TEST(Calibration, DescribesItself) {
  CameraIntrinsics c = CameraIntrinsics::Pinhole(800, 600, 1441.6);
  EXPECT_EQ(DescribeIntrinsics(c),
            "800x600, fx 1441.6 fy 1441.6, cx 399.5 cy 299.5, no distortion");
  c.distortion = {-0.1, 0.01, 0, 0, 0};
  EXPECT_EQ(DescribeIntrinsics(c),
            "800x600, fx 1441.6 fy 1441.6, cx 399.5 cy 299.5, distortion "
            "-0.1 0.01 0 0 0");
}

}  // namespace
}  // namespace scm

namespace scm {
namespace {

void ExpectStereoFails(const std::string& contents, const std::string& what) {
  try {
    ParseStereoCalibration(contents, "rig.yaml");
    ADD_FAILURE() << "accepted: " << what;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("rig.yaml"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

// A rig in OpenCV's FileStorage with the given key names.
std::string RigFile(const char* k1, const char* k2, const cv::Mat& r,
                    const cv::Mat& t, bool size = true) {
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                  cv::FileStorage::FORMAT_YAML);
  if (size) fs << "image_width" << 640 << "image_height" << 480;
  fs << k1 << cv::Mat(cv::Matx33d(600, 0, 320, 0, 601, 240, 0, 0, 1));
  fs << k2 << cv::Mat(cv::Matx33d(610, 0, 318, 0, 611, 242, 0, 0, 1));
  fs << "D2" << cv::Mat(cv::Matx<double, 5, 1>(-0.1, 0.02, 0, 0, 0));
  fs << "R" << r << "T" << t;
  return fs.releaseAndGetString();
}

TEST(StereoCalibration, ReadsOpenCvNamesAndRoundTrips) {
  const Eigen::Quaterniond q = AngleAxisDeg(3, Eigen::Vector3d(0.1, 1, 0));
  const Eigen::Matrix3d rm = q.toRotationMatrix();
  cv::Mat r(3, 3, CV_64F), t = (cv::Mat_<double>(3, 1) << -120, 1.5, -2);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.at<double>(i, j) = rm(i, j);
  for (const auto& [k1, k2] : {std::pair<const char*, const char*>{"M1", "M2"},
                               {"K1", "K2"},
                               {"cameraMatrix1", "cameraMatrix2"}}) {
    const StereoCalibration s =
        ParseStereoCalibration(RigFile(k1, k2, r, t), "rig.yaml");
    EXPECT_EQ(s.left.width, 640);
    EXPECT_EQ(s.right.height, 480);
    EXPECT_DOUBLE_EQ(s.left.fy, 601);
    EXPECT_DOUBLE_EQ(s.right.fx, 610);
    EXPECT_DOUBLE_EQ(s.right.distortion[0], -0.1);
    EXPECT_FALSE(s.left.HasDistortion());
    EXPECT_LT(RotationAngleDeg(s.right_from_left.rotation, q), 1e-9);
    EXPECT_DOUBLE_EQ(s.right_from_left.translation.x(), -120);
  }
  test::TempDir dir;
  StereoCalibration rig = ParseStereoCalibration(RigFile("M1", "M2", r, t), "");
  WriteStereoCalibration(dir.File("rig.yaml"), rig);
  const StereoCalibration back = ReadStereoCalibration(dir.File("rig.yaml"));
  EXPECT_DOUBLE_EQ(back.right.cx, 318);
  EXPECT_DOUBLE_EQ(back.right.distortion[1], 0.02);
  EXPECT_LT(RotationAngleDeg(back.right_from_left.rotation, q), 1e-9);
  EXPECT_LT((back.right_from_left.translation - rig.right_from_left.translation)
                .norm(),
            1e-12);
}

TEST(StereoCalibration, ClearErrors) {
  const cv::Mat r = cv::Mat::eye(3, 3, CV_64F);
  const cv::Mat t = (cv::Mat_<double>(3, 1) << -60, 0, 0);
  ExpectStereoFails(RigFile("A1", "M2", r, t), "'M1'");
  ExpectStereoFails(RigFile("M1", "B2", r, t), "'M2'");
  ExpectStereoFails(RigFile("M1", "M2", r, t, /*size=*/false), "image_width");
  ExpectStereoFails(RigFile("M1", "M2", 2 * r, t), "not a rotation");
  ExpectStereoFails(RigFile("M1", "M2", -r, t), "not a rotation");
  ExpectStereoFails(RigFile("M1", "M2", r, cv::Mat::zeros(3, 1, CV_64F)),
                    "zero");
  ExpectStereoFails(RigFile("M1", "M2", r, cv::Mat::zeros(2, 1, CV_64F)),
                    "'T'");
  ExpectStereoFails(RigFile("M1", "M2", cv::Mat::eye(3, 1, CV_64F), t), "'R'");
  ExpectStereoFails("%YAML:1.0\nimage_width: 640\n", "'M1'");
  EXPECT_THROW(ReadStereoCalibration("/nonexistent/rig.yaml"),
               std::runtime_error);
}

}  // namespace
}  // namespace scm
