#include "common/detection_record.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

DetectionRecord MakeDetection() {
  DetectionRecord d;
  d.model = "mug";
  d.score = 0.75;
  d.confidence = 0.5;
  d.confidence_features = {1, 2.5, -3, 0.25, 1};
  d.cam_from_object =
      Rigid3d(AngleAxisDeg(30, {0.2, 1, 0.1}), Eigen::Vector3d(1, -2, 300));
  d.units = "mm";
  d.num_inliers = 40;
  d.num_matches = 120;
  d.num_gated = 90;
  d.mean_reproj_px = 0.75;
  d.mean_view_angle_deg = 12.5;
  d.alternative_rms_ratio = 1.5;
  d.guided = true;
  d.tracked = false;
  d.flow = true;
  d.rotation_std_deg = 0.125;
  d.translation_std_ratio = 0.0625;
  d.surface_support = 0.875;
  return d;
}

TEST(DetectionRecord, Nominal) {
  FrameRecord frame;
  frame.frame = "frame_0003.png";
  frame.detections = {MakeDetection()};
  frame.timing_ms = {{"features", 12.5}, {"total", 20}};
  frame.num_features = 812;
  frame.rss_mb = 64.5;
  const std::string line = WriteJsonLine(frame);
  EXPECT_EQ(line.find('\n'), std::string::npos);
  EXPECT_EQ(line.rfind("{\"detections\":[{", 0), 0u) << line;

  const FrameRecord back = ParseJsonLine(line);
  EXPECT_EQ(back.frame, frame.frame);
  EXPECT_TRUE(back.error.empty());
  EXPECT_EQ(back.timing_ms, frame.timing_ms);
  EXPECT_EQ(back.num_features, 812);
  ASSERT_TRUE(back.rss_mb.has_value());
  EXPECT_EQ(*back.rss_mb, 64.5);
  ASSERT_EQ(back.detections.size(), 1u);
  const DetectionRecord& a = frame.detections[0];
  const DetectionRecord& b = back.detections[0];
  EXPECT_EQ(b.model, a.model);
  EXPECT_EQ(b.score, a.score);
  EXPECT_EQ(b.confidence, a.confidence);
  EXPECT_EQ(b.confidence_features, a.confidence_features);
  EXPECT_THAT(b.cam_from_object, test::PoseNear(a.cam_from_object, 1e-9, 1e-9));
  EXPECT_EQ(b.units, a.units);
  EXPECT_EQ(b.num_inliers, a.num_inliers);
  EXPECT_EQ(b.num_matches, a.num_matches);
  EXPECT_EQ(b.num_gated, a.num_gated);
  EXPECT_EQ(b.mean_reproj_px, a.mean_reproj_px);
  EXPECT_EQ(b.mean_view_angle_deg, a.mean_view_angle_deg);
  EXPECT_EQ(b.alternative_rms_ratio, a.alternative_rms_ratio);
  EXPECT_EQ(b.guided, a.guided);
  EXPECT_EQ(b.tracked, a.tracked);
  EXPECT_EQ(b.flow, a.flow);
  EXPECT_EQ(b.rotation_std_deg, a.rotation_std_deg);
  EXPECT_EQ(b.translation_std_ratio, a.translation_std_ratio);
  EXPECT_EQ(b.surface_support, a.surface_support);
  // Absent when not measured.
  frame.detections[0].surface_support.reset();
  EXPECT_FALSE(
      ParseJsonLine(WriteJsonLine(frame)).detections[0].surface_support);
}

TEST(DetectionRecord, TheLineIsTheDocumentedFormat) {
  FrameRecord frame;
  frame.frame = "a.png";
  DetectionRecord d;
  d.model = "m";
  d.cam_from_object =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 2));
  frame.detections = {d};
  frame.timing_ms = {{"total", 1.5}};
  frame.num_features = 3;
  EXPECT_EQ(WriteJsonLine(frame),
            R"({"detections":[{"R":[1.0,0.0,0.0,0.0,1.0,0.0,0.0,0.0,1.0],)"
            R"("alternative_rms_ratio":0.0,"confidence":-1.0,)"
            R"("confidence_features":[],"flow":false,"gated":0,)"
            R"("guided":false,"inliers":0,"matches":0,"model":"m",)"
            R"("quaternion_wxyz":[1.0,0.0,0.0,0.0],)"
            R"("reproj_px":0.0,"roll_pitch_yaw_deg":[0.0,-0.0,0.0],)"
            R"("score":0.0,"std_rotation_deg":0.0,)"
            R"("std_translation_ratio":0.0,"t":[0.0,0.0,2.0],)"
            R"("tracked":false,"units":"","view_angle_deg":0.0}],)"
            R"("frame":"a.png","num_features":3,"timing_ms":{"total":1.5}})");
}

TEST(DetectionRecord, AFrameWithAnErrorHasNoTiming) {
  FrameRecord frame;
  frame.frame = "7";
  frame.error = "empty frame";
  EXPECT_EQ(WriteJsonLine(frame),
            R"({"detections":[],"error":"empty frame","frame":"7"})");
  const FrameRecord back = ParseJsonLine(WriteJsonLine(frame));
  EXPECT_EQ(back.error, "empty frame");
  EXPECT_EQ(back.num_features, -1);
  EXPECT_TRUE(back.timing_ms.empty());
  EXPECT_FALSE(back.rss_mb.has_value());
}

TEST(DetectionRecord, ANameThatIsNotUtf8RoundTripsThroughFrameHex) {
  FrameRecord frame;
  frame.frame = "bad\xff\xfe.png";
  const std::string line = WriteJsonLine(frame);
  EXPECT_NE(line.find(R"("frame":"bad\\xff\\xfe.png")"), std::string::npos)
      << line;
  EXPECT_NE(line.find(R"("frame_hex":"626164fffe2e706e67")"), std::string::npos)
      << line;
  EXPECT_EQ(ParseJsonLine(line).frame, frame.frame);
}

TEST(DetectionRecord, ANonFiniteConfidenceIsWrittenAsNullAndReadAsAbsent) {
  FrameRecord frame;
  frame.frame = "a";
  frame.detections.push_back(MakeDetection());
  frame.detections[0].confidence = std::numeric_limits<double>::quiet_NaN();
  const std::string line = WriteJsonLine(frame);
  EXPECT_NE(line.find(R"("confidence":null)"), std::string::npos) << line;
  EXPECT_EQ(ParseJsonLine(line).detections[0].confidence, -1);
}

TEST(DetectionRecord, OlderLinesAndNumberedFrames) {
  const FrameRecord r = ParseJsonLine(
      R"({"frame":7,"detections":[{"score":0.2,"R":[1,0,0,0,1,0,0,0,1],)"
      R"("t":[0,0,1]}]})");
  EXPECT_EQ(r.frame, "7");
  ASSERT_EQ(r.detections.size(), 1u);
  EXPECT_EQ(r.detections[0].score, 0.2);
  EXPECT_EQ(r.detections[0].confidence, -1);
  EXPECT_TRUE(r.detections[0].confidence_features.empty());
  EXPECT_EQ(r.detections[0].cam_from_object.translation.z(), 1);
  EXPECT_EQ(r.num_features, -1);
}

TEST(DetectionRecord, MalformedLinesAreRejected) {
  for (const char* line : {
           "{not json",
           "",
           "[]",
           R"({"detections":[]})",              // No frame.
           R"({"frame":"a"})",                  // No detections.
           R"({"frame":[1],"detections":[]})",  // A frame of no kind.
           R"({"frame":"a","detections":[{"score":1}]})",  // No pose.
           R"({"frame":"a","detections":[{"R":[1,0,0],"t":[0,0,1]}]})",
           R"({"frame":"a","detections":[{"R":[1,0,0,0,1,0,0,0,"x"],)"
           R"("t":[0,0,1]}]})",
           R"({"frame":"a","detections":[{"model":3,"R":[1,0,0,0,1,0,0,0,1],)"
           R"("t":[0,0,1]}]})",
       }) {
    EXPECT_ANY_THROW(ParseJsonLine(line)) << line;
  }
}

}  // namespace
}  // namespace scm
