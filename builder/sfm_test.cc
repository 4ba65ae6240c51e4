#include "builder/sfm.h"

#include <algorithm>
#include <filesystem>
#include <optional>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "builder/colmap_database.h"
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

// The camera centres of `model` against the scene's, after a similarity
// fit: the largest error as a fraction of the mean camera distance.
double WorstCentreError(const SfmModel& model, const synth::Scene& scene) {
  std::vector<Eigen::Vector3d> got, truth;
  for (const auto& [id, image] : model.images) {
    for (const synth::ImageTruth& t : scene.images) {
      if (std::filesystem::path(t.file).filename() != image.name) continue;
      got.push_back(image.cam_from_world.SourceCentreOfTarget());
      truth.push_back(t.cam_from_object.SourceCentreOfTarget());
    }
  }
  const std::optional<Sim3d> fit = EstimateSim3dUmeyama(got, truth);
  if (!fit) return 1e9;
  double worst = 0, distance = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    worst = std::max(worst, (*fit * got[i] - truth[i]).norm());
    distance += truth[i].norm() / got.size();
  }
  return worst / distance;
}

// Two rings of a turntable in name order: the sequential window joins them
// only where the list wraps, and alone registers one ring (28 of 48 photos
// measured). RetrievalMode::kAuto then matches and maps again with the
// image-retrieval pairs, which join the rings; a re-run reuses that. (Run
// without the second mapper pass, which registers the other ring from the
// window's pairs too: below.)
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
  options.retry_unregistered = false;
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
  // Every photo the window leaves out is named, with its reason.
  EXPECT_EQ(never.unregistered.size(), 48u - never.num_registered_images);
  for (const UnregisteredPhoto& p : never.unregistered)
    EXPECT_FALSE(p.reason.empty()) << p.name;
  // The window alone and the second pass: the other ring registered from
  // the few pairs across the wrap, at the right poses.
  options.retry_unregistered = true;
  options.workspace = dir.File("ws_never_retry");
  const SfmReport retried_pass = RunStructureFromMotion(set, options, nullptr);
  EXPECT_EQ(retried_pass.num_registered_images, 48);
  EXPECT_EQ(static_cast<int>(retried_pass.retried_registered.size()),
            48 - never.num_registered_images);
  EXPECT_TRUE(retried_pass.unregistered.empty());
  const double worst = WorstCentreError(retried_pass.model, scene);
  std::cerr << "second pass: worst camera centre error " << 100 * worst
            << "% of the distance (first pass alone: "
            << 100 * WorstCentreError(never.model, scene) << "%)\n";
  EXPECT_LT(worst, 0.01);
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

// Each reason, from a database made by hand: two registered photos, one
// with a tenth of the median's features, one matching nothing, two matching
// only each other, one linked to a registered photo by a few matches.
TEST(ExplainUnregistered, NamesEachPhotosReason) {
  test::TempDir dir;
  const std::vector<std::pair<std::string, int>> photos = {
      {"reg_a.png", 800}, {"reg_b.png", 800},   {"few.png", 60},
      {"alone.png", 800}, {"group_1.png", 800}, {"group_2.png", 800},
      {"weak.png", 800}};
  ImageSet set;
  SfmModel model;
  {
    ColmapDatabase db(dir.File("database.db"));
    ColmapCameraRow camera;
    camera.width = 640;
    camera.height = 480;
    camera.params = {500, 500, 320, 240};
    const int64_t camera_id = db.AddCamera(camera);
    for (const auto& [name, count] : photos) {
      const int64_t id = db.AddImage(name, camera_id);
      db.WriteKeypoints(id, std::vector<Keypoint>(count));
      set.images.push_back({name, dir.File(name), 640, 480, ""});
      if (name.rfind("reg_", 0) == 0) {
        SfmImage image;
        image.image_id = id;
        image.name = name;
        model.images[id] = image;
      }
    }
    const auto matches = [](int n) {
      FeatureMatches m;
      for (int i = 0; i < n; ++i) m.emplace_back(i, i);
      return m;
    };
    db.WriteTwoViewGeometry(1, 2, matches(300));
    db.WriteTwoViewGeometry(5, 6, matches(120));
    db.WriteTwoViewGeometry(7, 1, matches(22));
    // Below COLMAP's 15: no link at all.
    db.WriteTwoViewGeometry(4, 2, matches(9));
  }
  const std::vector<UnregisteredPhoto> out =
      ExplainUnregistered(set, model, dir.File("database.db"));
  ASSERT_EQ(out.size(), 5u);
  const auto expect = [&](size_t i, const std::string& name,
                          const std::string& reason) {
    EXPECT_EQ(out[i].name, name);
    EXPECT_NE(out[i].reason.find(reason), std::string::npos)
        << name << ": " << out[i].reason;
  };
  expect(0, "few.png", "too few features (60; the median photo has 800)");
  expect(1, "alone.png", "no overlap");
  expect(2, "group_1.png", "a separate group");
  expect(2, "group_1.png", "group_2.png, 120 verified matches");
  expect(3, "group_2.png", "a separate group");
  expect(4, "weak.png", "too weak a link");
  expect(4, "weak.png", "22 matches (reg_a.png)");
  // Everything registered: nothing to explain (and the database not read).
  for (int64_t id = 3; id <= 7; ++id)
    model.images[id].name = photos[id - 1].first;
  EXPECT_TRUE(ExplainUnregistered(set, model, dir.File("none.db")).empty());
  EXPECT_FALSE(std::filesystem::exists(dir.File("none.db")));
}

}  // namespace
}  // namespace scm
