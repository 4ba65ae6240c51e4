#include "builder/sfm.h"

#include <algorithm>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/synth/scene.h"
#include "tests/synth/texture.h"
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
  // Retrieval adds each image's two best-ranked partners outside the
  // window: image 0 ranks 1 (in the window), 5, 6, 4; the others rank
  // their opposite image first.
  SimilarImages similar;
  similar.ranked.resize(10);
  similar.ranked[0] = {1, 5, 6, 4};
  for (int i = 1; i < 10; ++i) similar.ranked[i] = {(i + 5) % 10};
  options.retrieval_neighbours = 2;
  const auto more = SelectPairs(10, options, &similar);
  for (const auto& p : pairs)
    EXPECT_NE(std::find(more.begin(), more.end(), p), more.end());
  auto has = [&](int i, int j) {
    return std::find(more.begin(), more.end(), std::make_pair(i, j)) !=
           more.end();
  };
  EXPECT_TRUE(has(0, 5));
  EXPECT_TRUE(has(0, 6));
  EXPECT_FALSE(has(0, 4));
  EXPECT_TRUE(has(2, 7));
  EXPECT_TRUE(std::is_sorted(more.begin(), more.end()));
  EXPECT_EQ(more.size(), 30u + 5u + 1u);  // (i, i+5) for i < 5, and (0, 6).
  // Exhaustive sets ignore it.
  options.pairs = PairSelection::kAuto;
  EXPECT_EQ(SelectPairs(10, options, &similar).size(), 45u);
}

// Renders a turntable into dir/images (with masks) and loads it as a
// training set.
ImageSet RenderAndLoad(const test::TempDir& dir,
                       const synth::TurntableOptions& render,
                       synth::Scene* scene) {
  std::vector<cv::Mat> images;
  *scene = synth::RenderTurntable(render, &images);
  synth::WriteScene(dir.File("images"), *scene, images, /*write_masks=*/true);
  ImageSetOptions set_options;
  set_options.images_dir = dir.File("images");
  set_options.masks_dir = dir.File("images/masks");
  return LoadImageSet(set_options);
}

// A re-run with unchanged inputs reuses every finished stage; changing the
// feature options reruns from extraction; rerun_all redoes everything.
TEST(RunStructureFromMotion, ResumesFinishedStages) {
  test::TempDir dir;
  synth::TurntableOptions render;
  render.num_views = 36;
  render.textured_background = false;
  synth::Scene scene;
  const ImageSet set = RenderAndLoad(dir, render, &scene);
  SfmOptions options;
  options.workspace = dir.File("ws");
  options.features.max_num_features = 800;
  options.camera = scene.camera;
  options.pairs = PairSelection::kSequential;
  options.sequential_overlap = 3;
  auto run = [&](const SfmOptions& o) {
    std::vector<std::string> lines;
    const SfmReport r = RunStructureFromMotion(
        set, o, [&](const std::string& s) { lines.push_back(s); });
    int reused = 0;
    for (const auto& l : lines)
      reused += l.find("reusing") != std::string::npos;
    return std::make_pair(r, reused);
  };
  const auto [first, reused_first] = run(options);
  EXPECT_EQ(reused_first, 0);
  EXPECT_GE(first.num_registered_images, 3);
  const auto [second, reused_second] = run(options);
  EXPECT_EQ(reused_second, 3);
  EXPECT_EQ(second.num_registered_images, first.num_registered_images);
  EXPECT_EQ(second.num_features, first.num_features);
  EXPECT_EQ(second.model.points.size(), first.model.points.size());
  options.features.max_num_features = 700;
  const auto [third, reused_third] = run(options);
  EXPECT_EQ(reused_third, 0);
  EXPECT_LT(third.num_features, first.num_features);
  options.rerun_all = true;
  EXPECT_EQ(run(options).second, 0);
}

// Two rings of a turntable in name order: the sequential window joins them
// only where the list wraps, and alone registers one ring (28 of 48 photos
// measured). RetrievalMode::kAuto then matches and maps again with the
// image-retrieval pairs, which join the rings; a re-run reuses that.
TEST(RunStructureFromMotion, RetrievalPairsJoinTheRingsWhenTheWindowCannot) {
  test::TempDir dir;
  synth::TurntableOptions render;
  render.num_views = 24;
  render.elevations_deg = {25, 55};
  synth::Scene scene;
  const ImageSet set = RenderAndLoad(dir, render, &scene);
  SfmOptions options;
  options.workspace = dir.File("ws");
  options.camera = scene.camera;
  std::vector<std::string> lines;
  auto progress = [&](const std::string& s) { lines.push_back(s); };
  const SfmReport r = RunStructureFromMotion(set, options, progress);
  EXPECT_EQ(r.num_registered_images, 48);
  EXPECT_TRUE(r.used_retrieval);
  const bool retried = std::any_of(lines.begin(), lines.end(), [](auto& l) {
    return l.find("matching again with image-retrieval pairs") !=
           std::string::npos;
  });
  EXPECT_TRUE(retried);
  lines.clear();
  const SfmReport again = RunStructureFromMotion(set, options, progress);
  EXPECT_EQ(again.num_registered_images, 48);
  EXPECT_EQ(std::count_if(
                lines.begin(), lines.end(),
                [](auto& l) { return l.find("reusing") != std::string::npos; }),
            3);
  // Never: the window alone.
  options.retrieval_mode = RetrievalMode::kNever;
  options.workspace = dir.File("ws_never");
  const SfmReport never = RunStructureFromMotion(set, options, nullptr);
  EXPECT_FALSE(never.used_retrieval);
  EXPECT_LT(never.num_registered_images, 48);
}

// Photos of one texture at `contrast` (1 = as generated) around mid grey.
ImageSet WriteTexturePhotos(const test::TempDir& dir, const std::string& sub,
                            double contrast) {
  std::filesystem::create_directories(dir.File(sub));
  for (int i = 0; i < 5; ++i) {
    cv::Mat colour = synth::MakeTexture(synth::TextureStyle::kMixed, 320, 240,
                                        static_cast<uint32_t>(40 + i));
    cv::Mat gray, scaled;
    cv::cvtColor(colour, gray, cv::COLOR_BGR2GRAY);
    gray.convertTo(scaled, CV_8U, contrast, 128 * (1 - contrast));
    cv::imwrite(dir.File(sub + "/p" + std::to_string(i) + ".png"), scaled);
  }
  ImageSetOptions set_options;
  set_options.images_dir = dir.File(sub);
  return LoadImageSet(set_options);
}

TEST(ChooseContrastThreshold, LowersTheThresholdOnlyForWeakTexture) {
  test::TempDir dir;
  FeatureOptions features;  // contrast_threshold 0.04
  const ImageSet strong = WriteTexturePhotos(dir, "strong", 1.0);
  const ContrastChoice keep = ChooseContrastThreshold(strong, features, 200);
  EXPECT_EQ(keep.threshold, 0.04);
  EXPECT_GE(keep.initial_median, 200);
  EXPECT_EQ(keep.sample_size, 5);

  // The same texture at a tenth of the contrast: few features at 0.04, and
  // a lower threshold reaches the asked median.
  const ImageSet weak = WriteTexturePhotos(dir, "weak", 0.1);
  const ContrastChoice lowered = ChooseContrastThreshold(weak, features, 200);
  EXPECT_LT(lowered.initial_median, 200);
  EXPECT_LT(lowered.threshold, 0.04);
  EXPECT_GE(lowered.threshold, 0.005);
  EXPECT_GE(lowered.median, 200);
  EXPECT_GT(lowered.median, lowered.initial_median);

  // A blank set stops at the floor; min_features 0 changes nothing.
  const ImageSet blank = WriteTexturePhotos(dir, "blank", 0.0);
  const ContrastChoice floor = ChooseContrastThreshold(blank, features, 200);
  EXPECT_EQ(floor.threshold, 0.005);
  EXPECT_EQ(floor.median, 0);
  EXPECT_EQ(ChooseContrastThreshold(weak, features, 0).threshold, 0.04);
}

}  // namespace
}  // namespace scm
