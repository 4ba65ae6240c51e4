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
  const auto kd =
      MakeDescriptorIndex(model, DescriptorIndexOptions())->Search(queries);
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
                       DescriptorIndexOptions::Backend::kBruteForce}) {
    DescriptorIndexOptions o;
    o.backend = backend;
    const auto r =
        MakeDescriptorIndex(one, o)->Search(RandomDescriptors(3, rng));
    ASSERT_EQ(r.size(), 3u);
    EXPECT_EQ(r[0].first, -1);  // Fewer than two rows: no ratio test possible.
  }
}

}  // namespace
}  // namespace scm
