#include "common/nearest_neighbors.h"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

// Random descriptors, and queries that are noisy copies of known rows.
struct Data {
  DescriptorMatrix index, queries;
  std::vector<int> truth;  // The row each query was copied from.
};

Data MakeData(int rows, int num_queries) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> byte(0, 255), noise(-3, 3);
  std::uniform_int_distribution<int> pick(0, rows - 1);
  Data d;
  d.index.resize(rows, 128);
  for (int r = 0; r < rows; ++r)
    for (int k = 0; k < 128; ++k)
      d.index(r, k) = static_cast<uint8_t>(byte(rng));
  d.queries.resize(num_queries, 128);
  for (int q = 0; q < num_queries; ++q) {
    const int r = pick(rng);
    d.truth.push_back(r);
    for (int k = 0; k < 128; ++k)
      d.queries(q, k) = static_cast<uint8_t>(
          std::clamp(static_cast<int>(d.index(r, k)) + noise(rng), 0, 255));
  }
  return d;
}

// The exact two nearest rows by brute force.
NearestTwo BruteForce(const DescriptorMatrix& index, const DescriptorMatrix& q,
                      int row) {
  NearestTwo best;
  best.first_d2 = best.second_d2 = 1e30f;
  for (int r = 0; r < index.rows(); ++r) {
    float d2 = 0;
    for (int k = 0; k < 128; ++k) {
      const float diff = static_cast<float>(index(r, k)) - q(row, k);
      d2 += diff * diff;
    }
    if (d2 < best.first_d2) {
      best.second = best.first;
      best.second_d2 = best.first_d2;
      best.first = r;
      best.first_d2 = d2;
    } else if (d2 < best.second_d2) {
      best.second = r;
      best.second_d2 = d2;
    }
  }
  return best;
}

TEST(NearestNeighborIndex, ExactMatchesBruteForce) {
  const Data d = MakeData(300, 40);
  const NearestNeighborIndex index(d.index,
                                   NearestNeighborIndex::Method::kExact);
  EXPECT_EQ(index.size(), 300);
  const std::vector<NearestTwo> found = index.Search(d.queries);
  ASSERT_EQ(found.size(), 40u);
  for (int q = 0; q < 40; ++q) {
    const NearestTwo want = BruteForce(d.index, d.queries, q);
    EXPECT_EQ(found[q].first, want.first) << q;
    EXPECT_EQ(found[q].second, want.second) << q;
    EXPECT_NEAR(found[q].first_d2, want.first_d2, 1e-2f * want.first_d2 + 1);
    EXPECT_NEAR(found[q].second_d2, want.second_d2, 1e-3f * want.second_d2 + 1);
    EXPECT_EQ(found[q].first, d.truth[q]);
  }
}

TEST(NearestNeighborIndex, KdTreeAndPcaFindTheCopiedRows) {
  const Data d = MakeData(2000, 100);
  for (const auto method : {NearestNeighborIndex::Method::kKdTree,
                            NearestNeighborIndex::Method::kPca}) {
    const NearestNeighborIndex index(d.index, method);
    const std::vector<NearestTwo> found = index.Search(d.queries);
    int right = 0;
    for (int q = 0; q < 100; ++q) {
      right += found[q].first == d.truth[q];
      EXPECT_LE(found[q].first_d2, found[q].second_d2);
    }
    // Near copies among random rows: approximate search finds nearly all.
    EXPECT_GE(right, 95) << static_cast<int>(method);
  }
}

TEST(NearestNeighborIndex, FewerThanTwoRows) {
  DescriptorMatrix one(1, 128);
  one.setConstant(9);
  const NearestNeighborIndex index(one, NearestNeighborIndex::Method::kExact);
  const std::vector<NearestTwo> found = index.Search(one);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].second, -1);
}

TEST(NearestNeighborIndex, MutualNearestQuery) {
  const Data d = MakeData(50, 50);
  const NearestNeighborIndex index(d.index,
                                   NearestNeighborIndex::Method::kExact);
  std::vector<int> nearest_query;
  const std::vector<NearestTwo> found = index.Search(d.queries, &nearest_query);
  ASSERT_EQ(nearest_query.size(), 50u);
  for (int r = 0; r < 50; ++r) {
    if (nearest_query[r] < 0) continue;
    // Row r's nearest query has no query nearer to r.
    const int q = nearest_query[r];
    float d2 = 0;
    for (int k = 0; k < 128; ++k) {
      const float diff = static_cast<float>(d.index(r, k)) - d.queries(q, k);
      d2 += diff * diff;
    }
    for (int other = 0; other < 50; ++other) {
      float e2 = 0;
      for (int k = 0; k < 128; ++k) {
        const float diff =
            static_cast<float>(d.index(r, k)) - d.queries(other, k);
        e2 += diff * diff;
      }
      EXPECT_GE(e2 + 1e-2f * e2 + 1, d2) << r << " " << other;
    }
  }
  (void)found;
}

}  // namespace
}  // namespace scm
