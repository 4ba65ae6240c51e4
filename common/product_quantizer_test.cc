#include "common/product_quantizer.h"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "tests/test_util.h"

namespace scm {
namespace {

// Rows drawn around `clusters` random centres (SIFT-like: mostly small
// values), with per-entry noise.
DescriptorMatrix ClusteredRows(int rows, int clusters, double noise) {
  auto& rng = test::TestRng();
  std::uniform_int_distribution<int> value(0, 120), pick(0, clusters - 1);
  std::normal_distribution<double> jitter(0, noise);
  DescriptorMatrix centres(clusters, 128), out(rows, 128);
  for (int c = 0; c < clusters; ++c)
    for (int k = 0; k < 128; ++k) centres(c, k) = value(rng);
  for (int i = 0; i < rows; ++i) {
    const int c = pick(rng);
    for (int k = 0; k < 128; ++k)
      out(i, k) = static_cast<uint8_t>(
          std::clamp(std::lround(centres(c, k) + jitter(rng)), 0L, 255L));
  }
  return out;
}

double MeanSquaredError(const DescriptorMatrix& a, const DescriptorMatrix& b) {
  return (a.cast<double>() - b.cast<double>()).squaredNorm() / a.rows();
}

DescriptorMatrix RoundTrip(const ProductQuantizer& q,
                           const DescriptorMatrix& rows) {
  const std::vector<uint8_t> codes = EncodeDescriptors(q, rows);
  EXPECT_EQ(codes.size(), static_cast<size_t>(rows.rows()) * q.subspaces);
  return DecodeDescriptors(q, codes.data(), rows.rows());
}

TEST(ProductQuantizer, FewerRowsThanCentroidsAreReproducedExactly) {
  const DescriptorMatrix rows = ClusteredRows(100, 100, 30);
  ProductQuantizerOptions o;  // 32 x 256: 100 centroids, one per row.
  const ProductQuantizer q = TrainProductQuantizer(rows, o);
  EXPECT_EQ(q.centroids, 100);
  EXPECT_TRUE(RoundTrip(q, rows) == rows);
}

TEST(ProductQuantizer, ErrorFallsWithSubspacesAndWithLloydIterations) {
  const DescriptorMatrix rows = ClusteredRows(3000, 600, 12);
  double previous = 1e30;
  for (int m : {8, 16, 32, 64}) {
    ProductQuantizerOptions o;
    o.subspaces = m;
    const double mse =
        MeanSquaredError(RoundTrip(TrainProductQuantizer(rows, o), rows), rows);
    EXPECT_LT(mse, previous) << m << " subspaces";
    previous = mse;
  }
  // The 64-subspace code keeps the descriptors close: its error is a small
  // fraction of the rows' spread around their mean.
  const Eigen::RowVectorXd mean = rows.cast<double>().colwise().mean();
  const double spread =
      (rows.cast<double>().rowwise() - mean).squaredNorm() / rows.rows();
  EXPECT_LT(previous, 0.1 * spread);
  // k-means++ seeding alone is worse than after the Lloyd iterations.
  ProductQuantizerOptions seeded;
  seeded.iterations = 0;
  ProductQuantizerOptions iterated;
  const double mse_seeded = MeanSquaredError(
      RoundTrip(TrainProductQuantizer(rows, seeded), rows), rows);
  const double mse_iterated = MeanSquaredError(
      RoundTrip(TrainProductQuantizer(rows, iterated), rows), rows);
  EXPECT_LT(mse_iterated, 0.95 * mse_seeded);
}

TEST(ProductQuantizer, EncodePicksTheNearestCentroid) {
  const DescriptorMatrix rows = ClusteredRows(500, 40, 20);
  ProductQuantizerOptions o;
  o.subspaces = 16;
  o.centroids = 12;
  const ProductQuantizer q = TrainProductQuantizer(rows, o);
  const std::vector<uint8_t> codes = EncodeDescriptors(q, rows);
  const int d = q.slice_dims();
  for (int i = 0; i < 500; i += 7) {
    for (int s = 0; s < 16; ++s) {
      int best = -1, best_d2 = 1 << 30;
      for (int j = 0; j < q.centroids; ++j) {
        int d2 = 0;
        for (int t = 0; t < d; ++t) {
          const int e = rows(i, s * d + t) - q.centroid(s, j)[t];
          d2 += e * e;
        }
        if (d2 < best_d2) best_d2 = d2, best = j;
      }
      EXPECT_EQ(codes[i * 16 + s], best) << "row " << i << " subspace " << s;
    }
  }
}

TEST(ProductQuantizer, SameCodebookOnAnyThreadCount) {
  const DescriptorMatrix rows = ClusteredRows(2000, 300, 15);
  ProductQuantizerOptions o;
  o.max_training_rows = 1500;  // A sample: its rows are chosen evenly.
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const ProductQuantizer one = TrainProductQuantizer(rows, o);
  cv::setNumThreads(4);
  const ProductQuantizer four = TrainProductQuantizer(rows, o);
  cv::setNumThreads(threads);
  EXPECT_EQ(one.codebook, four.codebook);
  EXPECT_EQ(EncodeDescriptors(one, rows), EncodeDescriptors(four, rows));
}

TEST(ProductQuantizer, RejectsBadShapesAndCodes) {
  ProductQuantizerOptions o;
  for (int m : {0, 7, 4, 128}) {
    o.subspaces = m;
    EXPECT_THROW(o.Check(), std::invalid_argument) << m;
  }
  o = ProductQuantizerOptions();
  o.centroids = 257;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  const DescriptorMatrix rows = ClusteredRows(50, 5, 10);
  ProductQuantizerOptions small;
  small.centroids = 4;
  ProductQuantizer q = TrainProductQuantizer(rows, small);
  std::vector<uint8_t> codes = EncodeDescriptors(q, rows);
  codes[17] = 4;
  EXPECT_THROW(DecodeDescriptors(q, codes.data(), rows.rows()),
               std::invalid_argument);
  q.codebook.pop_back();
  EXPECT_THROW(q.Check(), std::invalid_argument);
  // No rows: a valid one-centroid codebook and no codes.
  const ProductQuantizer none =
      TrainProductQuantizer(DescriptorMatrix(), ProductQuantizerOptions());
  EXPECT_NO_THROW(none.Check());
  EXPECT_TRUE(EncodeDescriptors(none, DescriptorMatrix()).empty());
}

}  // namespace
}  // namespace scm
