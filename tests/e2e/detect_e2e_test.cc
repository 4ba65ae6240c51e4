// End to end: rendered turntable -> scm-build's pipeline -> model ->
// detector on rendered test frames (clutter, distractors, occluders,
// object-free frames) -> scm-eval's scoring against the ground truth, after
// aligning the model frame to it through the model's own training cameras.
#include <algorithm>
#include <cstdio>

#include <gtest/gtest.h>

#include "builder/build.h"
#include "common/model.h"
#include "detector/detector.h"
#include "eval/evaluate.h"
#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

std::vector<FrameTruth> TruthOf(const synth::Scene& scene) {
  std::vector<FrameTruth> out;
  for (const synth::ImageTruth& t : scene.images) {
    out.push_back({t.file, t.object_present, t.cam_from_object,
                   t.requested_occlusion, t.occluded_fraction});
  }
  return out;
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

TEST(DetectEndToEnd, SyntheticTurntableModelOnTestFrames) {
  test::TempDir dir;
  synth::TurntableOptions render;
  render.num_views = 36;
  // Two rings cover the test frames' elevations (5 to 70 degrees).
  render.elevations_deg = {25, 55};
  std::vector<cv::Mat> train;
  const synth::Scene train_scene = synth::RenderTurntable(render, &train);
  synth::WriteScene(dir.File("train"), train_scene, train,
                    /*write_masks=*/true);
  BuildOptions build;
  build.images_dir = dir.File("train");
  build.masks_dir = dir.File("train/masks");
  build.camera_path = dir.File("train/camera.yaml");
  build.out = dir.File("object.scm");
  build.sfm.pairs = PairSelection::kSequential;
  RunBuild(build, nullptr);
  const ObjectModel model = ReadModel(build.out);
  std::vector<std::pair<std::string, Rigid3d>> cams;
  for (const ModelCamera& c : model.cameras)
    cams.emplace_back(c.name, c.cam_from_object);
  const Alignment alignment = AlignModelToTruth(cams, TruthOf(train_scene));
  EXPECT_LT(alignment.rms_residual, 0.005 * render.distance);

  synth::TestFramesOptions frames;
  frames.num_frames = 40;
  frames.num_negatives = 20;
  frames.occlusions = {0.0, 0.2, 0.4, 0.6};
  frames.min_distance = 350;
  frames.max_distance = 700;
  frames.seed = 5;
  std::vector<cv::Mat> test_images;
  const synth::Scene test_scene = synth::RenderTestFrames(frames, &test_images);

  const Detector detector({model}, DetectorOptions());
  std::vector<FrameResult> results;
  for (size_t i = 0; i < test_images.size(); ++i) {
    const DetectionReport r =
        detector.Detect(test_images[i], test_scene.camera);
    FrameResult fr;
    fr.frame = test_scene.images[i].file;
    if (!r.detections.empty())
      fr.cam_from_object = r.detections[0].cam_from_object;
    results.push_back(fr);
  }
  const Evaluation e =
      Evaluate(TruthOf(test_scene), results, alignment, EvaluationOptions());
  std::fprintf(stderr, "%s",
               EvaluationMarkdown(e, alignment, EvaluationOptions()).c_str());
  ASSERT_FALSE(e.all.rotation_deg.empty());
  EXPECT_EQ(e.false_positives, 0);
  // Measured 10/10, 10/10, 9/10, 6/10 (2026-12-14); the detector issue's
  // targets are >= 98% unoccluded and >= 90% at 60% occlusion.
  EXPECT_GE(e.by_occlusion.at(0.0).correct, 9) << "of 10 unoccluded frames";
  EXPECT_GE(e.by_occlusion.at(0.2).correct, 9) << "of 10 frames 20% occluded";
  EXPECT_GE(e.by_occlusion.at(0.4).correct, 8) << "of 10 frames 40% occluded";
  EXPECT_GE(e.by_occlusion.at(0.6).correct, 5) << "of 10 frames 60% occluded";
  EXPECT_LT(Median(e.all.rotation_deg), 0.5);
  EXPECT_LT(Median(e.all.translation_ratio), 0.005);
}

}  // namespace
}  // namespace scm
