#include "builder/feature_matching.h"

#include <algorithm>
#include <set>

#include <gtest/gtest.h>

#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

// Two views 10 degrees apart of the synthetic turntable.
std::pair<FeatureSet, FeatureSet> TwoViews() {
  synth::TurntableOptions render;
  render.num_views = 36;
  render.textured_background = false;
  std::vector<cv::Mat> images;
  synth::RenderTurntable(render, &images);
  FeatureOptions fo;
  fo.max_num_features = 1500;
  return {ExtractFeatures(images[0], fo), ExtractFeatures(images[1], fo)};
}

TEST(MatchImagePair, ExactAndTreeSearchAgree) {
  const auto [a, b] = TwoViews();
  PairMatchingOptions exact;
  PairMatchingOptions tree;
  tree.max_brute_force_products = 0;  // Force kd-tree search.
  const ImageDescriptorIndex ia(a.descriptors, tree), ib(b.descriptors, tree);
  const FeatureMatches m_exact =
      MatchImagePair(a.descriptors, ia, b.descriptors, ib, exact);
  const FeatureMatches m_tree =
      MatchImagePair(a.descriptors, ia, b.descriptors, ib, tree);
  ASSERT_GT(m_exact.size(), 100u);
  const std::set<std::pair<uint32_t, uint32_t>> exact_set(m_exact.begin(),
                                                          m_exact.end());
  int common = 0;
  for (const auto& m : m_tree) common += exact_set.count(m);
  EXPECT_GT(common, 0.9 * m_exact.size());
  // Matches are mutual and within the distance limit; keypoints matched
  // move little between 10-degree views of a centred object.
  std::set<uint32_t> used_b;
  for (const auto& [i, j] : m_exact) {
    EXPECT_TRUE(used_b.insert(j).second) << "b keypoint matched twice";
    const double d = (a.descriptors.row(i).cast<double>() -
                      b.descriptors.row(j).cast<double>())
                         .norm() /
                     512.0;
    EXPECT_LE(d, exact.max_distance + 1e-6);
  }
  int near = 0;
  for (const auto& [i, j] : m_exact) {
    near += std::hypot(a.keypoints[i].x - b.keypoints[j].x,
                       a.keypoints[i].y - b.keypoints[j].y) < 60;
  }
  EXPECT_GT(near, 0.9 * m_exact.size());
}

TEST(MatchImagePair, RatioTestRejectsAmbiguity) {
  // Two identical descriptors in b: the ratio test drops the match.
  DescriptorMatrix a = DescriptorMatrix::Zero(2, 128),
                   b = DescriptorMatrix::Zero(3, 128);
  a(0, 0) = 200;
  a(1, 5) = 200;
  b(0, 0) = 200;
  b(1, 0) = 200;
  b(2, 5) = 200;
  PairMatchingOptions o;
  const ImageDescriptorIndex ia(a, o), ib(b, o);
  const FeatureMatches m = MatchImagePair(a, ia, b, ib, o);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0], std::make_pair(1u, 2u));
  const DescriptorMatrix empty(0, 128);
  const ImageDescriptorIndex ie(empty, o);
  EXPECT_TRUE(MatchImagePair(a, ia, empty, ie, o).empty());
}

}  // namespace
}  // namespace scm
