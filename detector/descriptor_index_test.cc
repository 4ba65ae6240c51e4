#include "detector/descriptor_index.h"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

DescriptorMatrix RandomDescriptors(int n, std::mt19937& rng) {
  std::uniform_int_distribution<int> u(0, 60);
  DescriptorMatrix d(n, 128);
  for (int i = 0; i < d.size(); ++i) d.data()[i] = static_cast<uint8_t>(u(rng));
  return d;
}

TEST(DescriptorIndex, KdTreeAgreesWithBruteForce) {
  auto& rng = test::TestRng();
  const DescriptorMatrix model = RandomDescriptors(3000, rng);
  // Queries: noisy copies of model rows.
  DescriptorMatrix queries(200, 128);
  std::uniform_int_distribution<int> noise(-3, 3);
  for (int i = 0; i < 200; ++i)
    for (int k = 0; k < 128; ++k)
      queries(i, k) = static_cast<uint8_t>(
          std::clamp(model(i * 7, k) + noise(rng), 0, 255));
  DescriptorIndexOptions exact;
  exact.backend = DescriptorIndexOptions::Backend::kBruteForce;
  const auto bf = MakeDescriptorIndex(model, exact)->Search(queries);
  DescriptorIndexOptions kd_options;
  kd_options.backend = DescriptorIndexOptions::Backend::kKdTree;
  const auto kd = MakeDescriptorIndex(model, kd_options)->Search(queries);
  int agree = 0;
  for (int i = 0; i < 200; ++i) {
    EXPECT_EQ(bf[i].first, i * 7);  // Exact search finds the source row.
    EXPECT_LE(bf[i].first_d2, bf[i].second_d2);
    agree += kd[i].first == bf[i].first;
  }
  EXPECT_GE(agree, 190);
  EXPECT_EQ(MakeDescriptorIndex(model, exact)->name(), "bruteforce");
}

TEST(DescriptorIndex, TinyIndexes) {
  auto& rng = test::TestRng();
  const DescriptorMatrix one = RandomDescriptors(1, rng);
  for (auto backend : {DescriptorIndexOptions::Backend::kKdTree,
                       DescriptorIndexOptions::Backend::kBruteForce,
                       DescriptorIndexOptions::Backend::kPca}) {
    DescriptorIndexOptions o;
    o.backend = backend;
    const auto r =
        MakeDescriptorIndex(one, o)->Search(RandomDescriptors(3, rng));
    ASSERT_EQ(r.size(), 3u);
    EXPECT_EQ(r[0].first, -1);  // Fewer than two rows: no ratio test possible.
  }
}

// Descriptors with SIFT-like structure: a few hundred "patterns" (random
// low-rank mixtures), so principal components mean something.
DescriptorMatrix StructuredDescriptors(int n, std::mt19937& rng) {
  std::normal_distribution<float> g(0, 1);
  Eigen::MatrixXf basis(12, 128);
  for (int i = 0; i < basis.size(); ++i) basis.data()[i] = g(rng);
  DescriptorMatrix d(n, 128);
  for (int r = 0; r < n; ++r) {
    Eigen::RowVectorXf w(12);
    for (int k = 0; k < 12; ++k) w(k) = g(rng);
    const Eigen::RowVectorXf v = w * basis;
    for (int c = 0; c < 128; ++c) {
      d(r, c) = static_cast<uint8_t>(
          std::clamp(40.0f + 8.0f * v(c) + 2.0f * g(rng), 0.0f, 255.0f));
    }
  }
  return d;
}

TEST(DescriptorIndex, PcaMatchesExactSearch) {
  auto& rng = test::TestRng();
  const DescriptorMatrix model = StructuredDescriptors(4000, rng);
  DescriptorMatrix queries(300, 128);
  std::uniform_int_distribution<int> noise(-4, 4);
  for (int i = 0; i < 300; ++i)
    for (int k = 0; k < 128; ++k)
      queries(i, k) = static_cast<uint8_t>(
          std::clamp(model(i * 13, k) + noise(rng), 0, 255));
  DescriptorIndexOptions exact, pca;
  exact.backend = DescriptorIndexOptions::Backend::kBruteForce;
  pca.backend = DescriptorIndexOptions::Backend::kPca;
  const auto bf = MakeDescriptorIndex(model, exact)->Search(queries);
  const auto p = MakeDescriptorIndex(model, pca)->Search(queries);
  int first = 0, both = 0;
  for (int i = 0; i < 300; ++i) {
    first += p[i].first == bf[i].first;
    both += p[i].first == bf[i].first && p[i].second == bf[i].second;
    // Distances are the exact ones for whatever was found.
    if (p[i].first == bf[i].first) {
      EXPECT_FLOAT_EQ(p[i].first_d2, bf[i].first_d2);
    }
    EXPECT_LE(p[i].first_d2, p[i].second_d2);
  }
  EXPECT_GE(first, 297);
  EXPECT_GE(both, 285);
  EXPECT_EQ(MakeDescriptorIndex(model, pca)->name(), "pca");
  // kAuto: PCA for this size, kd-trees beyond the limit.
  DescriptorIndexOptions automatic;
  EXPECT_EQ(MakeDescriptorIndex(model, automatic)->name(), "pca");
  automatic.auto_pca_max_rows = 1000;
  EXPECT_EQ(MakeDescriptorIndex(model, automatic)->name(), "kdtree");
  pca.pca_dims = 0;
  EXPECT_THROW(MakeDescriptorIndex(model, pca), std::invalid_argument);
}

}  // namespace
}  // namespace scm
