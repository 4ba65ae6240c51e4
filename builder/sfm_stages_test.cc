#include "builder/sfm_stages.h"

#include <cstddef>
#include <tuple>
#include <type_traits>
#include <utility>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/test_util.h"

namespace scm {
namespace {

// Every field of each options struct, by reference. The bindings stop
// compiling when a struct gains a field: add it here, and the tests below
// check that it reaches its stage's fingerprint.
auto Fields(FeatureOptions& o) {
  auto& [extractor, max_num_features, num_octave_layers, contrast_threshold,
         edge_threshold, sigma, first_octave, root_sift] = o;
  return std::tie(extractor, max_num_features, num_octave_layers,
                  contrast_threshold, edge_threshold, sigma, first_octave,
                  root_sift);
}
auto Fields(StaticSuppressionOptions& o) {
  auto& [enabled, radius_px, max_scale_ratio, max_orientation_diff_deg,
         max_descriptor_distance, min_image_fraction, min_images,
         min_static_fraction] = o;
  return std::tie(enabled, radius_px, max_scale_ratio, max_orientation_diff_deg,
                  max_descriptor_distance, min_image_fraction, min_images,
                  min_static_fraction);
}
auto Fields(PairMatchingOptions& o) {
  auto& [max_ratio, max_distance, cross_check, num_trees, num_checks,
         max_brute_force_products] = o;
  return std::tie(max_ratio, max_distance, cross_check, num_trees, num_checks,
                  max_brute_force_products);
}
auto Fields(CameraIntrinsics& c) {
  auto& [width, height, fx, fy, cx, cy, distortion] = c;
  return std::tuple_cat(
      std::tie(width, height, fx, fy, cx, cy),
      std::apply([](auto&... k) { return std::tie(k...); }, distortion));
}
// The stages' options, down to their leaves (the camera when it is set).
auto Fields(FeatureStageOptions& o) {
  auto& [features, camera, static_background] = o;
  return std::tuple_cat(Fields(features), Fields(*camera),
                        Fields(static_background));
}
auto Fields(MatchingStageOptions& o) {
  auto& [matcher, pair_matching] = o;
  return std::tuple_cat(std::tie(matcher), Fields(pair_matching));
}
auto Fields(MappingStageOptions& o) {
  auto& [camera_fixed, retry_unregistered] = o;
  return std::tie(camera_fixed, retry_unregistered);
}

// Another valid value of a field (a two-valued enum's other value).
template <typename T>
void Perturb(T& v) {
  if constexpr (std::is_same_v<T, bool>) {
    v = !v;
  } else if constexpr (std::is_enum_v<T>) {
    v = static_cast<T>(static_cast<std::underlying_type_t<T>>(v) ^ 1);
  } else if constexpr (std::is_integral_v<T>) {
    v += 1;
  } else {
    static_assert(std::is_floating_point_v<T>);
    v = v == 0 ? 0.01 : v * 1.25;
  }
}

template <typename F, size_t... k>
void ForEachIndex(F&& f, std::index_sequence<k...>) {
  (f(std::integral_constant<size_t, k>{}), ...);
}

// Calls f(field index) for every field of `Options`.
template <typename Options, typename F>
void ForEachFieldIndex(F&& f) {
  constexpr size_t n =
      std::tuple_size_v<decltype(Fields(std::declval<Options&>()))>;
  ForEachIndex(f, std::make_index_sequence<n>{});
}

// `base` with field k changed.
template <typename Options, size_t k>
Options WithFieldChanged(const Options& base,
                         std::integral_constant<size_t, k>) {
  Options changed = base;
  Perturb(std::get<k>(Fields(changed)));
  return changed;
}

// Feature stage options with a calibration of 160 x 120 photos.
FeatureStageOptions FeatureStageOptionsWithCamera() {
  FeatureStageOptions o;
  CameraIntrinsics c;
  c.width = 160;
  c.height = 120;
  c.fx = c.fy = 150;
  c.cx = 79.5;
  c.cy = 59.5;
  c.distortion = {0.01, -0.02, 0.001, 0.002, 0.003};
  o.camera = c;
  return o;
}

TEST(StageFingerprint, EveryFeatureStageOptionChangesIt) {
  const FeatureStageOptions base = FeatureStageOptionsWithCamera();
  EXPECT_EQ(base.Fingerprint(), FeatureStageOptionsWithCamera().Fingerprint());
  int num_fields = 0;
  ForEachFieldIndex<FeatureStageOptions>([&](auto k) {
    ++num_fields;
    EXPECT_NE(WithFieldChanged(base, k).Fingerprint(), base.Fingerprint())
        << "field " << k;
  });
  // FeatureOptions, the camera (its distortion's 5), the static options.
  EXPECT_EQ(num_fields, 8 + 11 + 8);
  FeatureStageOptions no_camera = base;
  no_camera.camera.reset();
  EXPECT_NE(no_camera.Fingerprint(), base.Fingerprint());
}

TEST(StageFingerprint, EveryMatchingAndMappingStageOptionChangesIt) {
  const MatchingStageOptions matching;
  int num_fields = 0;
  ForEachFieldIndex<MatchingStageOptions>([&](auto k) {
    ++num_fields;
    EXPECT_NE(WithFieldChanged(matching, k).Fingerprint(),
              matching.Fingerprint())
        << "field " << k;
  });
  EXPECT_EQ(num_fields, 1 + 6);
  const MappingStageOptions mapping;
  ForEachFieldIndex<MappingStageOptions>([&](auto k) {
    EXPECT_NE(WithFieldChanged(mapping, k).Fingerprint(), mapping.Fingerprint())
        << "field " << k;
  });
}

// The records workspaces already hold stay valid: the fingerprints are the
// JSON the stages wrote before they came from the options structs.
TEST(StageFingerprint, KeepsTheRecordedFormat) {
  const MatchingStageOptions matching;
  EXPECT_EQ(matching.Fingerprint(), nlohmann::json::parse(
                                        R"({"matcher": "project",
                    "options": [0.8, 0.7, true, 4, 64, 4000000.0]})"));
  EXPECT_EQ(FeatureStageOptions().Fingerprint().at("static"),
            nlohmann::json::parse("[true, 2.0, 1.3, 6.0, 0.3, 0.3, 3, 0.02]"));
  EXPECT_EQ(FeatureStageOptions().Fingerprint().at("camera"), nullptr);
  EXPECT_EQ(FeatureStageOptionsWithCamera().Fingerprint().at("camera"),
            nlohmann::json::parse("[160, 120, 150.0, 150.0, 79.5, 59.5, "
                                  "[0.01, -0.02, 0.001, 0.002, 0.003]]"));
  // Without the second pass (added 2026-12-22), the record from before it.
  MappingStageOptions mapping;
  mapping.camera_fixed = true;
  mapping.retry_unregistered = false;
  EXPECT_EQ(mapping.Fingerprint(),
            nlohmann::json::parse(
                R"({"args": ["--Mapper.ba_refine_focal_length", "0",
                             "--Mapper.ba_refine_principal_point", "0",
                             "--Mapper.ba_refine_extra_params", "0"]})"));
  mapping.retry_unregistered = true;
  const MappingStageOptions without = {true, false};
  EXPECT_EQ(mapping.Fingerprint().at("args"), without.Fingerprint().at("args"));
  EXPECT_EQ(mapping.Fingerprint().at("retry").size(), 14u);
}

// Every SfmOptions field that changes a stage's result is in that stage's
// options; the others (where and how fast it runs, what counts as success)
// never force a stage to run again.
TEST(SplitByStage, PlacesEachResultChangingOption) {
  SfmOptions options;
  options.workspace = "ws";
  const SfmStageOptions base = SplitByStage(options);
  auto changes = [&](auto change) {
    SfmOptions o = options;
    change(o);
    const SfmStageOptions s = SplitByStage(o);
    return s.features.Fingerprint() != base.features.Fingerprint() ||
           s.matching.Fingerprint() != base.matching.Fingerprint() ||
           s.mapping.Fingerprint() != base.mapping.Fingerprint();
  };
  EXPECT_TRUE(changes([](SfmOptions& o) { o.features.sigma = 2; }));
  EXPECT_TRUE(
      changes([](SfmOptions& o) { o.static_background.min_images = 4; }));
  EXPECT_TRUE(
      changes([](SfmOptions& o) { o.matcher = SfmOptions::Matcher::kColmap; }));
  EXPECT_TRUE(changes([](SfmOptions& o) { o.pair_matching.num_checks = 32; }));
  EXPECT_TRUE(changes([](SfmOptions& o) {
    o.camera = FeatureStageOptionsWithCamera().camera;
  }));
  EXPECT_FALSE(changes([](SfmOptions& o) { o.workspace = "elsewhere"; }));
  EXPECT_FALSE(changes([](SfmOptions& o) { o.num_threads = 3; }));
  EXPECT_FALSE(changes([](SfmOptions& o) { o.colmap_binary = "/opt/colmap"; }));
  EXPECT_FALSE(changes([](SfmOptions& o) { o.rerun_all = true; }));
  EXPECT_FALSE(changes([](SfmOptions& o) { o.min_registered_images = 9; }));
  // Pair selection changes the pair list, the matching stage's other input.
  EXPECT_FALSE(changes([](SfmOptions& o) { o.sequential_overlap = 2; }));
  EXPECT_TRUE(SplitByStage([&] {
                SfmOptions o = options;
                o.camera = FeatureStageOptionsWithCamera().camera;
                return o;
              }())
                  .mapping.camera_fixed);
}

// A few textured photos of 160 x 120 in dir/images.
ImageSet WritePhotos(const test::TempDir& dir, int count) {
  std::filesystem::create_directories(dir.File("images"));
  cv::RNG rng(7);
  for (int i = 0; i < count; ++i) {
    cv::Mat image(120, 160, CV_8UC1);
    rng.fill(image, cv::RNG::UNIFORM, 0, 256);
    cv::GaussianBlur(image, image, cv::Size(0, 0), 1.5);
    cv::imwrite(dir.File("images/photo_" + std::to_string(i) + ".png"), image);
  }
  ImageSetOptions set_options;
  set_options.images_dir = dir.File("images");
  return LoadImageSet(set_options);
}

// The features stage runs with each changed option and is reused only with
// the options it ran with last.
TEST(RunFeatureStage, RerunsWhenAnyOptionChanges) {
  test::TempDir dir;
  const ImageSet images = WritePhotos(dir, 3);
  SfmStageContext context;
  context.workspace = PrepareSfmWorkspace(dir.File("ws"));
  StageManifest manifest(context.workspace.manifest);
  context.manifest = &manifest;
  // Without a camera: the photos' sizes need no calibration to match.
  FeatureStageOptions base;
  const FeatureStageResult first = RunFeatureStage(images, base, context);
  EXPECT_FALSE(first.reused);
  EXPECT_GT(first.num_features, 0);
  const FeatureStageResult again = RunFeatureStage(images, base, context);
  EXPECT_TRUE(again.reused);
  EXPECT_EQ(again.num_features, first.num_features);
  // From a record of `base`: `changed` runs, then is reused.
  auto run_changed = [&](const FeatureStageOptions& changed,
                         const std::string& what) {
    RunFeatureStage(images, base, context);
    EXPECT_FALSE(RunFeatureStage(images, changed, context).reused) << what;
    EXPECT_TRUE(RunFeatureStage(images, changed, context).reused) << what;
  };
  ForEachFieldIndex<FeatureOptions>([&](auto k) {
    FeatureStageOptions changed = base;
    changed.features = WithFieldChanged(base.features, k);
    run_changed(changed, "features field " + std::to_string(k));
  });
  ForEachFieldIndex<StaticSuppressionOptions>([&](auto k) {
    FeatureStageOptions changed = base;
    changed.static_background = WithFieldChanged(base.static_background, k);
    run_changed(changed, "static field " + std::to_string(k));
  });
  FeatureStageOptions calibrated = base;
  calibrated.camera = FeatureStageOptionsWithCamera().camera;
  run_changed(calibrated, "camera");
  // And back to the first options: run again, not reused from long ago.
  EXPECT_FALSE(RunFeatureStage(images, base, context).reused);
}

// The matching and mapping stages' reuse: only with the recorded inputs
// and only when every earlier stage was reused.
TEST(RunMatchingStage, ReusesOnlyTheRecordedInputs) {
  test::TempDir dir;
  const ImageSet images = WritePhotos(dir, 3);
  SfmStageContext context;
  context.workspace = PrepareSfmWorkspace(dir.File("ws"));
  StageManifest manifest(context.workspace.manifest);
  context.manifest = &manifest;
  MatchingStageInput input;
  input.images = &images;
  input.pairs = {{0, 1}, {0, 2}, {1, 2}};
  input.may_reuse = true;
  const MatchingStageOptions options;
  manifest.Record(
      "matching",
      MatchingStageInputs(PairListText(images, input.pairs), 3, options),
      {{"verified_pairs", 2}, {"retrieval", false}, {"seconds", 1.5}});
  // No COLMAP needed (context.colmap is null): the record is reused.
  const MatchingStageResult reused = RunMatchingStage(input, options, context);
  EXPECT_TRUE(reused.reused);
  EXPECT_EQ(reused.num_verified_pairs, 2);
  // Any changed option, or another pair list, would run it again.
  ForEachFieldIndex<MatchingStageOptions>([&](auto k) {
    EXPECT_EQ(
        manifest.Finished("matching",
                          MatchingStageInputs(PairListText(images, input.pairs),
                                              3, WithFieldChanged(options, k))),
        nullptr)
        << "field " << k;
  });
  const std::vector<std::pair<int, int>> fewer = {{0, 1}, {1, 2}};
  EXPECT_EQ(manifest.Finished(
                "matching",
                MatchingStageInputs(PairListText(images, fewer), 2, options)),
            nullptr);
}

TEST(PairListText, NamesEachPair) {
  ImageSet images;
  for (const char* name : {"a.png", "b.png", "c.png"}) {
    ImageEntry e;
    e.name = name;
    images.images.push_back(e);
  }
  EXPECT_EQ(PairListText(images, {{0, 1}, {1, 2}}),
            "a.png b.png\nb.png c.png\n");
  const RawMatchList raw =
      RawMatchText(images, {{0, 1}, {0, 2}, {1, 2}},
                   {FeatureMatches{{3, 4}, {5, 6}}, FeatureMatches{},
                    FeatureMatches{{1, 2}}});
  EXPECT_EQ(raw.text, "a.png b.png\n3 4\n5 6\n\nb.png c.png\n1 2\n\n");
  EXPECT_EQ(raw.num_matches, 3);
  EXPECT_EQ(raw.num_pairs, 2);
}

}  // namespace
}  // namespace scm
