#include "detector/detection_stream.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/detection_record.h"
#include "common/features.h"
#include "detector/confidence.h"
#include "tests/test_util.h"

namespace scm {
namespace {

constexpr int kWidth = 640, kHeight = 480;
constexpr double kDistance = 500;  // Of the plane from the camera, mm.
const CameraIntrinsics kCamera =
    CameraIntrinsics::Pinhole(kWidth, kHeight, /*focal_px=*/600);

// A textured picture: random filled shapes on a mid-grey ground.
cv::Mat Texture() {
  cv::RNG rng(21);
  cv::Mat image(kHeight, kWidth, CV_8UC1, cv::Scalar(128));
  for (int i = 0; i < 220; ++i) {
    const cv::Point c(rng.uniform(0, kWidth), rng.uniform(0, kHeight));
    const cv::Scalar colour(rng.uniform(0, 256));
    if (i % 2) {
      cv::circle(image, c, rng.uniform(4, 30), colour, cv::FILLED);
    } else {
      cv::rectangle(image, c,
                    c + cv::Point(rng.uniform(5, 50), rng.uniform(5, 50)),
                    colour, cv::FILLED);
    }
  }
  return image;
}

// The picture as a planar object facing the camera kDistance away: each of
// its features becomes a point of the plane z = 0, seen from the camera.
ObjectModel PlanarModel(const cv::Mat& image) {
  ObjectModel model;
  model.name = "poster";
  model.units = "mm";
  const FeatureSet features = ExtractFeatures(image, model.feature_options);
  const Rigid3d cam_from_object(Eigen::Quaterniond::Identity(),
                                Eigen::Vector3d(0, 0, kDistance));
  const Eigen::Vector3d centre = cam_from_object.SourceCentreOfTarget();
  model.descriptors = features.descriptors;
  for (size_t i = 0; i < features.size(); ++i) {
    const Keypoint& kp = features.keypoints[i];
    const Eigen::Vector3f p(
        static_cast<float>((kp.x - kCamera.cx) / kCamera.fx * kDistance),
        static_cast<float>((kp.y - kCamera.cy) / kCamera.fy * kDistance), 0);
    model.points.push_back(p);
    PointStats stats;
    stats.track_length = 3;
    stats.reproj_error_px = 0.5;
    model.stats.push_back(stats);
    ModelView view;
    view.point_index = static_cast<uint32_t>(i);
    view.direction = (centre - p.cast<double>()).normalized().cast<float>();
    model.views.push_back(view);
  }
  model.bbox_min = Eigen::Vector3f(-300, -250, 0);
  model.bbox_max = Eigen::Vector3f(300, 250, 0);
  model.cameras.push_back({"train.png", cam_from_object, kCamera});
  model.Check();
  return model;
}

// A folder of frames: the picture, the picture moved by a few pixels, a
// frame without it, and a file that is no image.
class DetectionStreamTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const cv::Mat image = Texture();
    model_ = PlanarModel(image);
    cv::imwrite(dir_.File("f0.png"), image);
    cv::Mat moved;
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 6, 0, 1, -4);
    cv::warpAffine(image, moved, shift, image.size(), cv::INTER_LINEAR,
                   cv::BORDER_REPLICATE);
    cv::imwrite(dir_.File("f1.png"), moved);
    cv::imwrite(dir_.File("f2.png"),
                cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(90)));
    std::ofstream(dir_.File("f3.png")) << "not a picture";
  }

  // Runs a stream over the folder; its lines, parsed.
  std::vector<FrameRecord> Run(const DetectionStreamOptions& options,
                               DetectionStreamSummary* summary = nullptr,
                               bool* ok = nullptr,
                               const std::string& input = "") {
    const Detector detector({model_}, DetectorOptions());
    std::ostringstream jsonl;
    DetectionStreamSinks sinks;
    sinks.jsonl = &jsonl;
    sinks.log = &log_;
    DetectionStream stream(detector, options, sinks);
    const std::unique_ptr<FrameSource> source =
        OpenFrameSource(input.empty() ? dir_.path().string() : input);
    const bool run_ok = stream.Run(source.get());
    if (ok) *ok = run_ok;
    if (summary) *summary = stream.summary();
    std::vector<FrameRecord> lines;
    std::istringstream in(jsonl.str());
    for (std::string line; std::getline(in, line);)
      lines.push_back(ParseJsonLine(line));
    return lines;
  }

  static DetectionStreamOptions WithCalibration(const CameraIntrinsics& c) {
    DetectionStreamOptions options;
    options.camera.calibration = c;
    options.camera.calibration_path = "camera.yaml";
    return options;
  }

  test::TempDir dir_;
  ObjectModel model_;
  std::ostringstream log_;
};

TEST_F(DetectionStreamTest, Nominal) {
  DetectionStreamSummary summary;
  const std::vector<FrameRecord> lines =
      Run(WithCalibration(kCamera), &summary);
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0].frame, "f0.png");
  ASSERT_EQ(lines[0].detections.size(), 1u);
  const DetectionRecord& d = lines[0].detections[0];
  EXPECT_EQ(d.model, "poster");
  EXPECT_EQ(d.units, "mm");
  EXPECT_EQ(d.confidence_features.size(),
            static_cast<size_t>(kNumConfidenceFeatures));
  EXPECT_THAT(d.cam_from_object,
              test::PoseNear(Rigid3d(Eigen::Quaterniond::Identity(),
                                     Eigen::Vector3d(0, 0, kDistance)),
                             0.5, 0.01 * kDistance));
  EXPECT_TRUE(lines[0].error.empty());
  EXPECT_GT(lines[0].num_features, 0);
  EXPECT_TRUE(lines[0].timing_ms.count("total"));
  // Moved by (6, -4) px: the plane moved by that many pixels' worth.
  ASSERT_EQ(lines[1].detections.size(), 1u);
  const Eigen::Vector3d t = lines[1].detections[0].cam_from_object.translation;
  EXPECT_NEAR(t.x(), 6 / kCamera.fx * kDistance, 1.0);
  EXPECT_NEAR(t.y(), -4 / kCamera.fy * kDistance, 1.0);
  EXPECT_TRUE(lines[2].detections.empty());
  EXPECT_TRUE(lines[2].error.empty());
  EXPECT_FALSE(lines[3].error.empty());  // Not a picture.
  EXPECT_TRUE(lines[3].timing_ms.empty());
  EXPECT_EQ(summary.processed, 4);
  EXPECT_EQ(summary.errors, 1);
  EXPECT_EQ(summary.found, std::vector<int>({2}));
  EXPECT_EQ(log_.str(), "");
}

TEST_F(DetectionStreamTest, DepthFramesRefineAndCheckThePoses) {
  // The poster measured at 520 mm in f0 (the monocular pose says 500: the
  // model's scale) and at 500 in f1; f2 has no depth frame.
  test::TempDir depth_dir;
  cv::imwrite(depth_dir.File("f0.png"),
              cv::Mat(kHeight, kWidth, CV_16UC1, cv::Scalar(5200)));
  cv::imwrite(depth_dir.File("f1.png"),
              cv::Mat(kHeight, kWidth, CV_16UC1, cv::Scalar(5000)));
  DetectionStreamOptions options = WithCalibration(kCamera);
  options.depth_dir = depth_dir.path().string();
  options.depth_scale = 0.1;
  DetectionStreamSummary summary;
  const std::vector<FrameRecord> lines = Run(options, &summary);
  ASSERT_EQ(lines.size(), 4u);
  ASSERT_EQ(lines[0].detections.size(), 1u);
  const DetectionRecord& d = lines[0].detections[0];
  ASSERT_TRUE(d.depth.has_value());
  EXPECT_GT(d.depth->points, 20);
  EXPECT_LT(d.depth->rms_mm, 1.0);
  EXPECT_LT(d.depth->free_space, 0.05);
  EXPECT_NEAR(d.cam_from_object.translation.z(), 520, 1.0);
  EXPECT_TRUE(lines[0].timing_ms.count("depth"));
  ASSERT_EQ(lines[1].detections.size(), 1u);
  EXPECT_NEAR(lines[1].detections[0].cam_from_object.translation.z(), 500, 1.0);
  // No depth frame: an error line naming it.
  EXPECT_NE(lines[2].error.find("f2.png"), std::string::npos) << lines[2].error;
  EXPECT_NE(lines[2].error.find("depth"), std::string::npos);
  EXPECT_EQ(summary.errors, 2);  // f2's depth, f3 no picture.
  // The poster 5 cm nearer than the sensor sees it, everywhere: free
  // space, no pose.
  cv::imwrite(depth_dir.File("f0.png"),
              cv::Mat(kHeight, kWidth, CV_16UC1, cv::Scalar(5600)));
  options.depth.min_points = 1000;  // The check alone.
  EXPECT_TRUE(Run(options)[0].detections.empty());
  // The wrong depth scale (BOP's 1 for 0.1): ten times too far, not
  // refined, said once; the sensor then sees through every pose.
  options.depth.min_points = DepthOptions().min_points;
  options.depth_scale = 1;
  log_.str("");
  EXPECT_TRUE(Run(options)[0].detections.empty());
  EXPECT_NE(log_.str().find("--depth-scale"), std::string::npos) << log_.str();
  options.depth_scale = 0.1;
  // A model without metric units cannot be compared with depth.
  model_.units = "unknown";
  EXPECT_THROW(Run(options), std::invalid_argument);
  options.depth_mm_per_unit = 1.0;
  EXPECT_NO_THROW(Run(options));
}

TEST_F(DetectionStreamTest, UnregisteredDepthFramesWithTheirRig) {
  // A 320x240 depth camera 20 mm beside the colour camera sees the poster
  // at 520 mm: mapped onto the colour frames, it refines the pose as a
  // registered frame would; without the rig, another size is an error.
  test::TempDir depth_dir;
  for (const char* name : {"f0.png", "f1.png", "f2.png"})
    cv::imwrite(depth_dir.File(name),
                cv::Mat(240, 320, CV_16UC1, cv::Scalar(5200)));
  DetectionStreamOptions options = WithCalibration(kCamera);
  options.depth_dir = depth_dir.path().string();
  options.depth_scale = 0.1;
  std::vector<FrameRecord> lines = Run(options);
  EXPECT_NE(lines[0].error.find("registered"), std::string::npos)
      << lines[0].error;
  StereoCalibration rig;
  rig.left = kCamera;
  rig.right = CameraIntrinsics::Pinhole(320, 240, 300);
  rig.right_from_left =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-20, 0, 0));
  options.depth_rig = rig;
  options.depth_rig_path = "rig.yaml";
  lines = Run(options);
  ASSERT_EQ(lines.size(), 4u);
  ASSERT_EQ(lines[0].detections.size(), 1u) << lines[0].error;
  ASSERT_TRUE(lines[0].detections[0].depth.has_value());
  EXPECT_GT(lines[0].detections[0].depth->points, 20);
  EXPECT_NEAR(lines[0].detections[0].cam_from_object.translation.z(), 520, 1.0);
}

TEST_F(DetectionStreamTest, StereoFramesRefineThePoses) {
  // A rectified rig with a 50 mm baseline: the poster, 500 mm away, is 60
  // pixels further left in the right frames. f2 has no right frame.
  StereoCalibration rig;
  rig.left = rig.right = kCamera;
  rig.right_from_left =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-50, 0, 0));
  test::TempDir right_dir, side_by_side;
  for (const char* name : {"f0.png", "f1.png"}) {
    const cv::Mat left = cv::imread(dir_.File(name), cv::IMREAD_GRAYSCALE);
    cv::Mat right, both;
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, -60, 0, 1, 0);
    cv::warpAffine(left, right, shift, left.size(), cv::INTER_LINEAR,
                   cv::BORDER_REPLICATE);
    cv::imwrite(right_dir.File(name), right);
    cv::hconcat(left, right, both);
    cv::imwrite(side_by_side.File(name), both);
  }
  DetectionStreamOptions options = WithCalibration(kCamera);
  options.stereo = rig;
  options.stereo_path = "rig.yaml";
  options.right_dir = right_dir.path().string();
  DetectionStreamSummary summary;
  std::vector<FrameRecord> lines = Run(options, &summary);
  ASSERT_EQ(lines.size(), 4u);
  for (int f : {0, 1}) {
    ASSERT_EQ(lines[f].detections.size(), 1u) << f;
    const DetectionRecord& d = lines[f].detections[0];
    ASSERT_TRUE(d.stereo.has_value());
    EXPECT_TRUE(d.stereo->refined);
    EXPECT_GT(d.stereo->inliers, 20);
    EXPECT_LT(d.stereo->reproj_right_px, 1.0);
    EXPECT_NEAR(d.cam_from_object.translation.z(), 500, 1.0);
    EXPECT_TRUE(lines[f].timing_ms.count("stereo"));
  }
  EXPECT_NE(lines[2].error.find("f2.png"), std::string::npos) << lines[2].error;
  EXPECT_NE(lines[2].error.find("stereo"), std::string::npos);
  EXPECT_EQ(summary.errors, 2);  // f2's right frame, f3 no picture.
  // The same pairs side by side.
  options.right_dir.clear();
  options.side_by_side = true;
  lines = Run(options, nullptr, nullptr, side_by_side.path().string());
  ASSERT_EQ(lines.size(), 2u);
  for (const FrameRecord& line : lines) {
    ASSERT_EQ(line.detections.size(), 1u) << line.frame;
    ASSERT_TRUE(line.detections[0].stereo.has_value());
    EXPECT_TRUE(line.detections[0].stereo->refined);
    EXPECT_NEAR(line.detections[0].cam_from_object.translation.z(), 500, 1.0);
  }
  // Right frames need a rig, a rig right frames; a model without units
  // cannot be compared with triangulated millimetres.
  options.side_by_side = false;
  EXPECT_THROW(Run(options), std::invalid_argument);
  DetectionStreamOptions no_rig = WithCalibration(kCamera);
  no_rig.right_dir = right_dir.path().string();
  EXPECT_THROW(Run(no_rig), std::invalid_argument);
  options.right_dir = right_dir.path().string();
  model_.units = "unknown";
  EXPECT_THROW(Run(options), std::invalid_argument);
  options.stereo_mm_per_unit = 1.0;
  EXPECT_NO_THROW(Run(options));
}

TEST_F(DetectionStreamTest, EveryAndMaxFrames) {
  DetectionStreamOptions options = WithCalibration(kCamera);
  options.every = 2;
  std::vector<FrameRecord> lines = Run(options);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0].frame, "f0.png");
  EXPECT_EQ(lines[1].frame, "f2.png");
  options.every = 1;
  options.max_frames = 1;
  lines = Run(options);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].frame, "f0.png");
}

TEST_F(DetectionStreamTest, PinholeFromTheFocalLength) {
  DetectionStreamOptions options;
  options.camera.fx = kCamera.fx;
  const std::vector<FrameRecord> lines = Run(options);
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0].detections.size(), 1u);
  FrameCameraOptions camera;
  camera.fx = 500;
  camera.cy = 100;
  const CameraIntrinsics c = camera.ForFrame(320, 240, nullptr);
  EXPECT_EQ(c.fx, 500);
  EXPECT_EQ(c.fy, 500);
  EXPECT_EQ(c.cy, 100);
  EXPECT_THROW(FrameCameraOptions().Check(), std::invalid_argument);
}

TEST_F(DetectionStreamTest, CalibrationOfAnotherSizeIsRescaledWithAWarning) {
  CameraIntrinsics half = kCamera.Rescaled(kWidth / 2, kHeight / 2);
  const std::vector<FrameRecord> lines = Run(WithCalibration(half));
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0].detections.size(), 1u);
  // Once, however many frames.
  const std::string log = log_.str();
  EXPECT_EQ(log.rfind("scm-detect: warning: ", 0), 0u) << log;
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
}

TEST_F(DetectionStreamTest, CalibrationOfAnotherAspectRatioFailsEachFrame) {
  CameraIntrinsics wide = kCamera;
  wide.height = 400;
  DetectionStreamSummary summary;
  const std::vector<FrameRecord> lines = Run(WithCalibration(wide), &summary);
  ASSERT_EQ(lines.size(), 4u);
  for (const FrameRecord& r : lines) {
    EXPECT_FALSE(r.error.empty()) << r.frame;
    EXPECT_TRUE(r.detections.empty());
  }
  EXPECT_EQ(summary.errors, 4);
  const std::string log = log_.str();
  EXPECT_EQ(log.rfind("scm-detect: error: ", 0), 0u) << log;
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
}

TEST_F(DetectionStreamTest, TrackingWithSmoothing) {
  DetectionStreamOptions options = WithCalibration(kCamera);
  options.track = true;
  options.smooth = 0.5;
  DetectionStreamSummary summary;
  const std::vector<FrameRecord> lines = Run(options, &summary);
  ASSERT_EQ(lines.size(), 4u);
  ASSERT_EQ(lines[0].detections.size(), 1u);
  ASSERT_EQ(lines[1].detections.size(), 1u);
  // Half way from the first pose to the second: (6, -4) px moved, 3 shown.
  const Eigen::Vector3d t = lines[1].detections[0].cam_from_object.translation;
  EXPECT_NEAR(t.x(), 3 / kCamera.fx * kDistance, 1.0);
  EXPECT_NEAR(t.y(), -2 / kCamera.fy * kDistance, 1.0);
  EXPECT_EQ(summary.flow_frames + summary.detector_frames, 3);
}

TEST_F(DetectionStreamTest, BopRowsAndOverlaysOfTheReadableFrames) {
  const Detector detector({model_}, DetectorOptions());
  test::TempDir out;
  BopCsvSink bop(out.File("bop.csv"), {BopObject{/*obj_id=*/5}});
  OverlaySink overlay(out.File("overlay"), &detector.models());
  DetectionStreamSinks sinks;
  sinks.bop = &bop;
  sinks.bop_scene_id = 2;
  sinks.overlay = &overlay;
  sinks.log = &log_;
  DetectionStream stream(detector, WithCalibration(kCamera), sinks);
  const std::unique_ptr<FrameSource> source =
      OpenFrameSource(dir_.path().string());
  EXPECT_TRUE(stream.Run(source.get()));
  std::ifstream csv(out.File("bop.csv"));
  std::vector<std::string> rows;
  for (std::string line; std::getline(csv, line);) rows.push_back(line);
  ASSERT_EQ(rows.size(), 3u);  // The header, f0 and f1.
  EXPECT_EQ(rows[1].rfind("2,0,5,", 0), 0u) << rows[1];
  EXPECT_EQ(rows[2].rfind("2,1,5,", 0), 0u) << rows[2];
  for (const char* name : {"f0.png", "f1.png", "f2.png"})
    EXPECT_TRUE(std::filesystem::exists(out.path() / "overlay" / name)) << name;
  EXPECT_FALSE(std::filesystem::exists(out.path() / "overlay/f3.png"));
}

TEST_F(DetectionStreamTest, AFailedWriteStopsTheRun) {
  const Detector detector({model_}, DetectorOptions());
  std::ostream closed(nullptr);  // Every write fails.
  DetectionStreamSinks sinks;
  sinks.jsonl = &closed;
  sinks.jsonl_path = "out.jsonl";
  sinks.log = &log_;
  DetectionStream stream(detector, WithCalibration(kCamera), sinks);
  const std::unique_ptr<FrameSource> source =
      OpenFrameSource(dir_.path().string());
  EXPECT_FALSE(stream.Run(source.get()));
  EXPECT_EQ(stream.summary().processed, 1);
  EXPECT_EQ(log_.str(),
            "scm-detect: error: out.jsonl: write failed (disk full or output "
            "closed); stopping\n");
}

TEST_F(DetectionStreamTest, OptionsAreChecked) {
  const Detector detector({model_}, DetectorOptions());
  DetectionStreamOptions options = WithCalibration(kCamera);
  options.every = 0;
  EXPECT_THROW(DetectionStream(detector, options, DetectionStreamSinks()),
               std::invalid_argument);
  options.every = 1;
  options.smooth = 0;
  EXPECT_THROW(DetectionStream(detector, options, DetectionStreamSinks()),
               std::invalid_argument);
}

}  // namespace
}  // namespace scm
