// Real photos: a model of dtu_scan37 built from its even-numbered views
// localizes the odd-numbered ones (the detector issue's real-data test).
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
  std::vector<std::string> test_names;
  for (const std::string& path :
       ListImageFiles((data / "images").string(), nullptr)) {
    const std::string name = fs::path(path).filename().string();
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
  std::vector<FrameTruth> test_truth;
  std::vector<FrameResult> results;
  for (const std::string& name : test_names) {
    const GroundTruthCamera* gt = truth.Find(name);
    ASSERT_NE(gt, nullptr) << name;
    CameraIntrinsics k = camera;
    k.fx = gt->fx;
    k.fy = gt->fy;
    k.cx = gt->cx;
    k.cy = gt->cy;
    const DetectionReport r =
        detector.Detect(ReadImageGray((data / "images" / name).string()), k);
    FrameResult fr;
    fr.frame = name;
    if (!r.detections.empty())
      fr.cam_from_object = r.detections[0].cam_from_object;
    results.push_back(fr);
    FrameTruth t;
    t.file = name;
    t.cam_from_object = gt->cam_from_world;
    test_truth.push_back(t);
  }
  EvaluationOptions options;
  // Distances to the object: the median of the model's points.
  Eigen::Vector3d centre;
  for (int a = 0; a < 3; ++a) {
    std::vector<double> v;
    for (const auto& p : model.points) v.push_back(p[a]);
    centre[a] = Median(v);
  }
  options.object_centre = alignment.gt_from_model * centre;
  const Evaluation e = Evaluate(test_truth, results, alignment, options);
  std::fprintf(stderr, "%s", EvaluationMarkdown(e, alignment, options).c_str());
  // Targets (detector issue): >= 90% localized, median rotation error < 1
  // degree, median translation error < 1% of the camera-object distance.
  // Measured 23/24, 0.33 degrees, 0.43% (2026-12-14).
  EXPECT_GE(e.all.correct, 22) << "of 24 odd views";
  ASSERT_FALSE(e.all.rotation_deg.empty());
  EXPECT_LT(Median(e.all.rotation_deg), 1.0);
  EXPECT_LT(Median(e.all.translation_ratio), 0.01);
}

}  // namespace
}  // namespace scm
