#include "builder/sfm.h"

#include <algorithm>

#include <gtest/gtest.h>

#include "common/rigid3.h"
#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

TEST(SelectPairs, ExhaustiveAndSequential) {
  SfmOptions options;
  options.workspace = "unused";
  EXPECT_EQ(SelectPairs(10, options).size(), 45u);
  options.pairs = PairSelection::kSequential;
  options.sequential_overlap = 3;
  const auto pairs = SelectPairs(10, options);
  EXPECT_EQ(pairs.size(), 30u);
  // The ring closes.
  EXPECT_NE(std::find(pairs.begin(), pairs.end(), std::make_pair(0, 9)),
            pairs.end());
  EXPECT_EQ(std::find(pairs.begin(), pairs.end(), std::make_pair(0, 5)),
            pairs.end());
}

// Rendered turntable (object masks given) -> COLMAP -> cameras that match the
// ground truth after a similarity alignment.
TEST(RunStructureFromMotion, SyntheticTurntable) {
  test::TempDir dir;
  synth::TurntableOptions render;
  render.num_views = 36;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderTurntable(render, &images);
  synth::WriteScene(dir.File("images"), scene, images, /*write_masks=*/true);

  ImageSetOptions set_options;
  set_options.images_dir = dir.File("images");
  set_options.masks_dir = dir.File("images/masks");
  const ImageSet set = LoadImageSet(set_options);
  ASSERT_EQ(set.images.size(), 36u);

  SfmOptions options;
  options.workspace = dir.File("workspace");
  options.features.max_num_features = 2000;
  options.camera = scene.camera;
  options.pairs = PairSelection::kSequential;
  std::vector<std::string> log;
  const SfmReport report = RunStructureFromMotion(
      set, options, [&](const std::string& s) { log.push_back(s); });
  EXPECT_EQ(log.size(), 3u);
  EXPECT_GE(report.num_registered_images, 35);
  EXPECT_GT(report.model.points.size(), 1000u);
  EXPECT_LT(report.model.MeanReprojectionError(), 1.0);

  // Align SfM camera centres to the ground truth and compare rotations.
  std::map<std::string, Rigid3d> truth;
  for (const auto& t : scene.images) truth[t.file] = t.cam_from_object;
  std::vector<Eigen::Vector3d> sfm_centres, gt_centres;
  for (const auto& [id, im] : report.model.images) {
    sfm_centres.push_back(im.cam_from_world.SourceCentreOfTarget());
    gt_centres.push_back(truth.at(im.name).SourceCentreOfTarget());
  }
  const auto object_from_world = EstimateSim3dUmeyama(sfm_centres, gt_centres);
  ASSERT_TRUE(object_from_world.has_value());
  std::vector<double> errors;
  for (const auto& [id, im] : report.model.images) {
    const Rigid3d cam_from_object =
        object_from_world->TransformCamFromSource(im.cam_from_world);
    errors.push_back(
        RotationAngleDeg(cam_from_object.rotation, truth.at(im.name).rotation));
  }
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.5);
  EXPECT_LT(AlignmentRmsError(*object_from_world, sfm_centres, gt_centres),
            0.01 * render.distance);
}

}  // namespace
}  // namespace scm
