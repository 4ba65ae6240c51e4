#include "common/nearest_neighbors.h"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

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
                            NearestNeighborIndex::Method::kPca,
                            NearestNeighborIndex::Method::kIvf}) {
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

// The exact k nearest (d2, row) by brute force, ascending.
std::vector<std::pair<float, int>> BruteForceKnn(const DescriptorMatrix& index,
                                                 const DescriptorMatrix& q,
                                                 int row, int k) {
  std::vector<std::pair<float, int>> all;
  for (int r = 0; r < index.rows(); ++r) {
    float d2 = 0;
    for (int c = 0; c < 128; ++c) {
      const float diff = static_cast<float>(index(r, c)) - q(row, c);
      d2 += diff * diff;
    }
    all.emplace_back(d2, r);
  }
  std::sort(all.begin(), all.end());
  all.resize(k);
  return all;
}

TEST(NearestNeighborIndex, KnnMatchesBruteForce) {
  // Random rows, and for each query k planted rows at growing distances
  // (every byte shifted by 2, 4, ...): the k nearest, in order.
  const int k = 5, num_queries = 30;
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> byte(20, 200);
  DescriptorMatrix index(400 + num_queries * k, 128), queries(num_queries, 128);
  for (int r = 0; r < index.rows(); ++r)
    for (int c = 0; c < 128; ++c) index(r, c) = static_cast<uint8_t>(byte(rng));
  for (int q = 0; q < num_queries; ++q) {
    for (int c = 0; c < 128; ++c)
      queries(q, c) = static_cast<uint8_t>(byte(rng));
    for (int j = 0; j < k; ++j)
      for (int c = 0; c < 128; ++c)
        index(400 + q * k + j, c) =
            static_cast<uint8_t>(queries(q, c) + 2 * (j + 1));
  }
  for (const auto method : {NearestNeighborIndex::Method::kExact,
                            NearestNeighborIndex::Method::kPca,
                            NearestNeighborIndex::Method::kKdTree}) {
    const NearestNeighborIndex nn(index, method);
    const std::vector<std::pair<float, int>> knn = nn.SearchKnn(queries, k);
    ASSERT_EQ(knn.size(), static_cast<size_t>(num_queries * k));
    for (int q = 0; q < num_queries; ++q) {
      const auto want = BruteForceKnn(index, queries, q, k);
      for (int i = 0; i < k; ++i) {
        EXPECT_EQ(want[i].second, 400 + q * k + i);
        EXPECT_EQ(knn[q * k + i].second, want[i].second)
            << static_cast<int>(method) << " " << q << " " << i;
        EXPECT_NEAR(knn[q * k + i].first, want[i].first,
                    1e-3f * want[i].first + 1);
      }
    }
  }
}

TEST(NearestNeighborIndex, InvertedFileListsAndProbes) {
  const Data d = MakeData(3000, 200);
  // Every list probed: the same as the PCA search over all rows.
  const NearestNeighborIndex all(d.index, NearestNeighborIndex::Method::kIvf, 4,
                                 128, 7, 32, 8, /*ivf_lists=*/16,
                                 /*ivf_probes=*/16);
  const NearestNeighborIndex pca(d.index, NearestNeighborIndex::Method::kPca);
  const std::vector<NearestTwo> a = all.Search(d.queries);
  const std::vector<NearestTwo> b = pca.Search(d.queries);
  for (int q = 0; q < 200; ++q) {
    EXPECT_EQ(a[q].first, b[q].first) << q;
    EXPECT_EQ(a[q].second, b[q].second) << q;
  }
  // One list of many probed: still the copied row for most queries (the
  // query lies in its row's list unless the noise crosses a boundary).
  const NearestNeighborIndex one(d.index, NearestNeighborIndex::Method::kIvf, 4,
                                 128, 7, 32, 8, 64, 1);
  const std::vector<NearestTwo> c = one.Search(d.queries);
  int right = 0;
  for (int q = 0; q < 200; ++q) right += c[q].first == d.truth[q];
  EXPECT_GE(right, 180);
  EXPECT_THROW(NearestNeighborIndex(d.index, NearestNeighborIndex::Method::kIvf,
                                    4, 128, 7, 32, 8, 16, 0),
               std::invalid_argument);
}

// More queries than one block of work (each list's rows are read once for
// a block's queries that probe it): every list probed is still the PCA
// search's answer, and the answer does not depend on the thread count.
TEST(NearestNeighborIndex, InvertedFileOverManyBlocks) {
  const Data d = MakeData(3000, 1300);
  const NearestNeighborIndex all(d.index, NearestNeighborIndex::Method::kIvf, 4,
                                 128, 7, 32, 8, /*ivf_lists=*/16,
                                 /*ivf_probes=*/16);
  const NearestNeighborIndex pca(d.index, NearestNeighborIndex::Method::kPca);
  const auto a = all.SearchKnn(d.queries, 4);
  const auto b = pca.SearchKnn(d.queries, 4);
  ASSERT_EQ(a.size(), b.size());
  for (size_t j = 0; j < a.size(); ++j) {
    EXPECT_EQ(a[j].second, b[j].second) << j;
    EXPECT_EQ(a[j].first, b[j].first) << j;
  }
  const NearestNeighborIndex some(d.index, NearestNeighborIndex::Method::kIvf,
                                  4, 128, 7, 32, 8, 64, 4);
  const int threads = cv::getNumThreads();
  const auto many = some.SearchKnn(d.queries, 4);
  cv::setNumThreads(1);
  const auto one = some.SearchKnn(d.queries, 4);
  cv::setNumThreads(threads);
  EXPECT_EQ(many, one);
  int right = 0;
  for (int q = 0; q < 1300; ++q) right += many[q * 4].second == d.truth[q];
  EXPECT_GE(right, 1250);
}

TEST(NearestNeighborIndex, KnnPadsWhenTheIndexIsSmall) {
  const Data d = MakeData(3, 2);
  const NearestNeighborIndex index(d.index,
                                   NearestNeighborIndex::Method::kExact);
  const auto knn = index.SearchKnn(d.queries, 5);
  ASSERT_EQ(knn.size(), 10u);
  EXPECT_GE(knn[2].second, 0);
  EXPECT_EQ(knn[3].second, -1);
  EXPECT_EQ(knn[4].second, -1);
  EXPECT_THROW(index.SearchKnn(d.queries, 0), std::invalid_argument);
  // One row: no neighbours, as Search gives none.
  const Data one = MakeData(1, 1);
  for (const auto method : {NearestNeighborIndex::Method::kExact,
                            NearestNeighborIndex::Method::kPca,
                            NearestNeighborIndex::Method::kKdTree,
                            NearestNeighborIndex::Method::kIvf})
    EXPECT_EQ(NearestNeighborIndex(one.index, method)
                  .SearchKnn(one.queries, 2)[0]
                  .second,
              -1);
}

// Rows (d2, row) of one query, for the per-group ratio test.
std::vector<std::pair<float, int>> Query(
    std::initializer_list<std::pair<float, int>> rows) {
  return rows;
}

TEST(DistinctiveMatchesPerGroup, AnAlikeObjectDoesNotMakeAMatchAmbiguous) {
  // Rows 0, 1: object 0 (points 0, 1); rows 2, 3: object 1 (points 2, 3);
  // row 4: object 1, point 2 again.
  const std::vector<int64_t> point = {0, 1, 2, 3, 2};
  const std::vector<int> group = {0, 0, 1, 1, 1};
  const int k = 4;
  // Object 0 at 100, object 1 (its twin's label) at 105, each object's
  // second point far: a match to both, where the global test takes none.
  auto knn = Query({{100, 0}, {105, 2}, {400, 1}, {420, 3}});
  auto m = DistinctiveMatchesPerGroup(knn, k, point, group, 0.8, 0.8);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0].row, 0);
  EXPECT_EQ(m[1].row, 2);
  EXPECT_TRUE(DistinctiveMatches(NearestTwoOfKnn(knn, k), point, 0.8).empty());
  // Object 1 clearly worse than the best (ratio 0.5 < 0.8): object 0 only.
  knn = Query({{100, 0}, {400, 2}, {500, 1}, {600, 3}});
  m = DistinctiveMatchesPerGroup(knn, k, point, group, 0.8, 0.8);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].row, 0);
  // Ambiguous within object 0 (its second point at 110): only object 1,
  // which is within the share ratio and distinct within itself.
  knn = Query({{100, 0}, {105, 2}, {110, 1}, {420, 3}});
  m = DistinctiveMatchesPerGroup(knn, k, point, group, 0.8, 0.8);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].row, 2);
  // Rows of the same point are no ambiguity: object 1's second point is
  // row 3, not row 4.
  knn = Query({{100, 2}, {101, 4}, {400, 3}, {900, 0}});
  m = DistinctiveMatchesPerGroup(knn, k, point, group, 0.8, 0.8);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].row, 2);
  // No second point of the object among the k: the k-th distance bounds
  // it (100 < 0.64 * 200 passes, 100 < 0.64 * 120 does not).
  knn = Query({{100, 2}, {101, 4}, {110, 4}, {200, 4}});
  EXPECT_EQ(DistinctiveMatchesPerGroup(knn, k, point, group, 0.8, 0.8).size(),
            1u);
  knn = Query({{100, 2}, {101, 4}, {110, 4}, {120, 4}});
  EXPECT_TRUE(
      DistinctiveMatchesPerGroup(knn, k, point, group, 0.8, 0.8).empty());
  EXPECT_THROW(DistinctiveMatchesPerGroup(knn, 3, point, group, 0.8, 0.8),
               std::invalid_argument);
}

}  // namespace
}  // namespace scm
