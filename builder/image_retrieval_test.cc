#include "builder/image_retrieval.h"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "builder/sfm.h"
#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

// Three places, four images of each: an image holds its place's
// descriptors with noise, in its own order, plus unrelated ones.
TEST(RankSimilarImages, ImagesOfOnePlaceRankFirst) {
  std::mt19937& rng = test::TestRng();
  std::uniform_int_distribution<int> byte(0, 120), noise(-6, 6);
  std::vector<DescriptorMatrix> places(3, DescriptorMatrix(300, 128));
  for (auto& p : places)
    for (int r = 0; r < p.rows(); ++r)
      for (int c = 0; c < 128; ++c) p(r, c) = static_cast<uint8_t>(byte(rng));
  std::vector<DescriptorMatrix> images;
  for (int i = 0; i < 12; ++i) {
    const DescriptorMatrix& place = places[i % 3];
    DescriptorMatrix d(400, 128);
    std::vector<int> order(300);
    for (int k = 0; k < 300; ++k) order[k] = k;
    std::shuffle(order.begin(), order.end(), rng);
    for (int r = 0; r < 400; ++r)
      for (int c = 0; c < 128; ++c)
        d(r, c) = static_cast<uint8_t>(
            r < 300 ? std::clamp(place(order[r], c) + noise(rng), 0, 255)
                    : byte(rng));
    images.push_back(d);
  }
  images.push_back(DescriptorMatrix(0, 128));  // An image without features.
  // By sampled matching (sets up to max_matching_images) and by the
  // vocabulary (larger sets).
  for (int max_matching : {300, 0}) {
    RetrievalOptions options;
    options.max_matching_images = max_matching;
    options.num_words = 64;
    options.train_descriptors = 2000;
    const SimilarImages s = RankSimilarImages(images, options);
    ASSERT_EQ(s.ranked.size(), 13u);
    EXPECT_EQ(s.num_words, max_matching > 0 ? 0 : 64);
    for (int i = 0; i < 12; ++i) {
      ASSERT_EQ(s.ranked[i].size(), 12u);
      for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(s.ranked[i][k] % 3, i % 3)
            << "image " << i << " rank " << k << " max " << max_matching;
        EXPECT_GT(s.similarity[i][k], s.similarity[i][3]);
      }
    }
    EXPECT_EQ(s.similarity[12][0], 0.0f);
    // The same seed, the same ranking.
    EXPECT_EQ(RankSimilarImages(images, options).ranked, s.ranked);
    options.train_descriptors = 10;  // Fewer than words.
    EXPECT_THROW(RankSimilarImages(images, options), std::invalid_argument);
  }
}

// A turntable seen from two elevations, each ring in name order: the
// sequential window links the rings only where the list wraps; retrieval
// pairs each photo with the other ring's photos at its azimuth.
TEST(RankSimilarImages, LinksTheRingsOfATurntable) {
  synth::TurntableOptions render;
  render.num_views = 24;
  render.elevations_deg = {25, 55};
  render.textured_background = false;
  std::vector<cv::Mat> photos;
  synth::RenderTurntable(render, &photos);
  std::vector<DescriptorMatrix> descriptors;
  FeatureOptions features;
  for (const cv::Mat& p : photos) {
    cv::Mat gray;
    cv::cvtColor(p, gray, cv::COLOR_BGR2GRAY);
    descriptors.push_back(ExtractFeatures(gray, features).descriptors);
  }
  SfmOptions options;
  options.workspace = "unused";
  const SimilarImages s = RankSimilarImages(descriptors, options.retrieval);
  const auto window = SelectPairs(48, options);
  const auto with_retrieval = SelectPairs(48, options, &s);
  auto cross = [](const std::vector<std::pair<int, int>>& pairs, int gap) {
    int n = 0;  // Pairs across the rings, at most `gap` steps apart.
    for (const auto& [i, j] : pairs) {
      if ((i < 24) == (j < 24)) continue;
      const int d = std::abs(i % 24 - j % 24);
      n += std::min(d, 24 - d) <= gap;
    }
    return n;
  };
  EXPECT_LE(cross(window, 2), 8);  // Only where the list wraps.
  // Retrieval adds pairs across the rings near each photo's azimuth.
  // Measured (2026-12-15): by sampled matching 63 such pairs of the 240
  // added; the vocabulary (used above 300 photos) gave 21-31 over four
  // seeds and both SIFT extractors, about what partners drawn at random
  // give (~25).
  EXPECT_GE(cross(with_retrieval, 2), 5 * 8);
  // The other ring's photo at the same azimuth ranks early (the photos
  // next to it in its own ring, which the window already pairs, rank
  // first): median rank 15 of 47 by matching, 23-26 (chance) by the
  // vocabulary.
  std::vector<int> ranks;
  for (int i = 0; i < 48; ++i) {
    const int partner = i < 24 ? i + 24 : i - 24;
    ranks.push_back(static_cast<int>(
        std::find(s.ranked[i].begin(), s.ranked[i].end(), partner) -
        s.ranked[i].begin()));
  }
  std::nth_element(ranks.begin(), ranks.begin() + 24, ranks.end());
  EXPECT_LE(ranks[24], 19);
  EXPECT_GT(with_retrieval.size(), window.size());
  EXPECT_LE(with_retrieval.size(), window.size() + 48u * 5);
}

}  // namespace
}  // namespace scm
