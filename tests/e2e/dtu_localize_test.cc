// Real photos: a model of dtu_scan37 built from its even-numbered views
// localizes the odd-numbered ones (the detector issue's real-data test),
// and tracking through all the views in order, as a video, reports no
// wrong pose (the trust issue's real sequence).
// The model frame is aligned to the benchmark's frame through the model's
// own training cameras; errors are against the benchmark's calibration.
// Skipped when ../shared/data is absent.
#include <algorithm>
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>

#include "builder/build.h"
#include "common/ground_truth.h"
#include "common/image_io.h"
#include "common/model.h"
#include "detector/detector.h"
#include "detector/flow_tracker.h"
#include "eval/evaluate.h"
#include "tests/test_util.h"

namespace scm {
namespace {

namespace fs = std::filesystem;

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

TEST(DtuLocalization, EvenViewsModelLocalizesOddViews) {
  const fs::path data = "../shared/data/dtu_scan37";
  if (!fs::exists(data)) GTEST_SKIP() << data << " not present";
  const GroundTruthCameras truth = ReadCamsTxt((data / "cams.txt").string());
  test::TempDir dir;
  fs::create_directories(dir.File("train/masks"));
  std::vector<std::string> test_names, all_names;
  for (const std::string& path :
       ListImageFiles((data / "images").string(), nullptr)) {
    const std::string name = fs::path(path).filename().string();
    all_names.push_back(name);
    const int index = std::stoi(name);
    if (index % 2 == 1) {
      test_names.push_back(name);
      continue;
    }
    fs::create_symlink(fs::absolute(path), dir.File("train/" + name));
    fs::create_symlink(fs::absolute(data / "masks" / (name + ".png")),
                       dir.File("train/masks/" + name + ".png"));
  }
  ASSERT_EQ(test_names.size(), 24u);
  // A calibrated camera: the benchmark's intrinsics (nearly equal for all
  // views), no distortion.
  const GroundTruthCamera& c0 = truth.cameras.at(0);
  CameraIntrinsics camera = CameraIntrinsics::Pinhole(800, 600, c0.fx);
  camera.fy = c0.fy;
  camera.cx = c0.cx;
  camera.cy = c0.cy;
  WriteCalibration(dir.File("camera.yaml"), camera);

  BuildOptions build;
  build.images_dir = dir.File("train");
  build.masks_dir = dir.File("train/masks");
  build.camera_path = dir.File("camera.yaml");
  build.out = dir.File("dtu_even.scm");
  RunBuild(build, nullptr);
  const ObjectModel model = ReadModel(build.out);

  std::vector<std::pair<std::string, Rigid3d>> model_cams;
  for (const ModelCamera& c : model.cameras)
    model_cams.emplace_back(c.name, c.cam_from_object);
  const std::vector<FrameTruth> all_truth =
      ReadCamsTxtTruth((data / "cams.txt").string());
  const Alignment alignment = AlignModelToTruth(model_cams, all_truth);
  EXPECT_GE(alignment.num_cameras, 23) << "of 25 training views";

  const Detector detector({model}, DetectorOptions());
  EvaluationOptions options;
  // Distances to the object: the median of the model's points.
  Eigen::Vector3d centre;
  for (int a = 0; a < 3; ++a) {
    std::vector<double> v;
    for (const auto& p : model.points) v.push_back(p[a]);
    centre[a] = Median(v);
  }
  options.object_centre = alignment.gt_from_model * centre;
  // Each view's pose by `detect` (full detection, or a tracker's next
  // frame), scored against the benchmark.
  auto evaluate = [&](const std::vector<std::string>& names, auto detect) {
    std::vector<FrameTruth> frame_truth;
    std::vector<FrameResult> results;
    for (const std::string& name : names) {
      const GroundTruthCamera* gt = truth.Find(name);
      EXPECT_NE(gt, nullptr) << name;
      if (gt == nullptr) continue;
      CameraIntrinsics k = camera;
      k.fx = gt->fx;
      k.fy = gt->fy;
      k.cx = gt->cx;
      k.cy = gt->cy;
      const DetectionReport r =
          detect(ReadImageGray((data / "images" / name).string()), k);
      FrameResult fr;
      fr.frame = name;
      if (!r.detections.empty())
        fr.cam_from_object = r.detections[0].cam_from_object;
      results.push_back(fr);
      FrameTruth t;
      t.file = name;
      t.cam_from_object = gt->cam_from_world;
      frame_truth.push_back(t);
    }
    return Evaluate(frame_truth, results, alignment, options);
  };
  auto full = [&](const cv::Mat& image, const CameraIntrinsics& k) {
    return detector.Detect(image, k);
  };
  const Evaluation e = evaluate(test_names, full);
  std::fprintf(stderr, "%s", EvaluationMarkdown(e, alignment, options).c_str());
  // Targets (detector issue): >= 90% localized, median rotation error < 1
  // degree, median translation error < 1% of the camera-object distance.
  // Measured 23/24, 0.33 degrees, 0.43% (2026-12-14).
  EXPECT_GE(e.all.correct, 22) << "of 24 odd views";
  ASSERT_FALSE(e.all.rotation_deg.empty());
  EXPECT_LT(Median(e.all.rotation_deg), 1.0);
  EXPECT_LT(Median(e.all.translation_ratio), 0.01);

  // Every view in order as a video (11-30 degrees between views): tracking
  // (optical flow, SIFT near the previous pose) reports no wrong pose and
  // finds as many right ones as full detection. Before tracking kept the
  // full detection's bar, 8 of its 47 poses here were wrong (9-35 degrees),
  // all from the local search near the previous pose (2026-12-17).
  const Evaluation e_full = evaluate(all_names, full);
  SequenceTracker tracker(detector, FlowTrackingOptions());
  const Evaluation e_track =
      evaluate(all_names, [&](const cv::Mat& image, const CameraIntrinsics& k) {
        return tracker.Next(image, k);
      });
  std::fprintf(stderr,
               "all %zu views in order: full detection %d detected, %d "
               "correct; tracking %d detected, %d correct (%d by flow)\n",
               all_names.size(), e_full.all.detected, e_full.all.correct,
               e_track.all.detected, e_track.all.correct,
               tracker.flow_frames());
  EXPECT_EQ(e_track.all.detected, e_track.all.correct) << "wrong poses";
  EXPECT_EQ(e_full.all.detected, e_full.all.correct) << "wrong poses";
  EXPECT_GE(e_track.all.correct, e_full.all.correct);
}

}  // namespace
}  // namespace scm
