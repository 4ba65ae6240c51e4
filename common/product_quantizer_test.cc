#include "common/product_quantizer.h"

#include <limits>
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

// Rows whose entries are correlated, as SIFT's are: `factors` latent
// values spread over all 128 entries, plus per-entry noise.
DescriptorMatrix CorrelatedRows(int rows, int factors, double noise) {
  auto& rng = test::TestRng();
  std::normal_distribution<double> normal(0, 1);
  Eigen::MatrixXd mix(factors, 128);
  for (int f = 0; f < factors; ++f)
    for (int k = 0; k < 128; ++k) mix(f, k) = 12 * normal(rng) / (1 + f / 4.0);
  DescriptorMatrix out(rows, 128);
  for (int i = 0; i < rows; ++i) {
    Eigen::RowVectorXd z(factors);
    for (int f = 0; f < factors; ++f) z(f) = normal(rng);
    const Eigen::RowVectorXd x = z * mix;
    for (int k = 0; k < 128; ++k)
      out(i, k) = static_cast<uint8_t>(
          std::clamp(std::lround(100 + x(k) + noise * normal(rng)), 0L, 255L));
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
  // The rotation too.
  o.rotate = true;
  o.subspaces = 16;
  cv::setNumThreads(1);
  const ProductQuantizer rotated_one = TrainProductQuantizer(rows, o);
  cv::setNumThreads(4);
  const ProductQuantizer rotated_four = TrainProductQuantizer(rows, o);
  const std::vector<uint8_t> codes = EncodeDescriptors(rotated_four, rows);
  const DescriptorMatrix decoded_four =
      DecodeDescriptors(rotated_four, codes.data(), rows.rows());
  cv::setNumThreads(1);
  EXPECT_TRUE(DecodeDescriptors(rotated_one, codes.data(), rows.rows()) ==
              decoded_four);
  cv::setNumThreads(threads);
  EXPECT_EQ(rotated_one.codebook, rotated_four.codebook);
  EXPECT_EQ(rotated_one.basis, rotated_four.basis);
  EXPECT_EQ(rotated_one.mean, rotated_four.mean);
  EXPECT_EQ(EncodeDescriptors(rotated_one, rows), codes);
}

TEST(ProductQuantizer, RotationCutsTheErrorOnCorrelatedRows) {
  const DescriptorMatrix rows = CorrelatedRows(3000, 24, 3);
  ProductQuantizerOptions plain;
  plain.subspaces = 16;
  ProductQuantizerOptions rotated = plain;
  rotated.rotate = true;
  const ProductQuantizer q = TrainProductQuantizer(rows, rotated);
  EXPECT_TRUE(q.rotated());
  EXPECT_EQ(q.dims, 16 * kRotatedSliceDims);
  EXPECT_EQ(q.codebook.size(), 256u * q.dims);
  const double mse_plain = MeanSquaredError(
      RoundTrip(TrainProductQuantizer(rows, plain), rows), rows);
  const double mse_rotated = MeanSquaredError(RoundTrip(q, rows), rows);
  EXPECT_LT(mse_rotated, 0.5 * mse_plain);
  // More bytes, less error, as without the rotation.
  rotated.subspaces = 24;
  EXPECT_LT(MeanSquaredError(
                RoundTrip(TrainProductQuantizer(rows, rotated), rows), rows),
            mse_rotated);
}

TEST(ProductQuantizer, RotatedBasisIsOrthonormalAndSlicesBalanced) {
  const DescriptorMatrix rows = CorrelatedRows(2000, 24, 3);
  ProductQuantizerOptions o;
  o.subspaces = 8;
  o.rotate = true;
  const ProductQuantizer q = TrainProductQuantizer(rows, o);
  ASSERT_EQ(q.dims, 32);
  Eigen::MatrixXd w(q.dims, 128);
  for (int r = 0; r < q.dims; ++r)
    for (int j = 0; j < 128; ++j)
      w(r, j) = q.basis_scale[r] * q.basis[static_cast<size_t>(r) * 128 + j];
  const Eigen::MatrixXd gram = w * w.transpose();
  EXPECT_LT(
      (gram - Eigen::MatrixXd::Identity(q.dims, q.dims)).cwiseAbs().maxCoeff(),
      0.02);
  // Eigenvalue allocation: the eight largest components (each slice's
  // first coordinate) go to eight different slices, so each slice's first
  // coordinate has a larger variance than any slice's last.
  Eigen::VectorXd variance(q.dims);
  const Eigen::RowVectorXd mean = rows.cast<double>().colwise().mean();
  const Eigen::MatrixXd y =
      (rows.cast<double>().rowwise() - mean) * w.transpose();
  for (int r = 0; r < q.dims; ++r) variance(r) = y.col(r).squaredNorm();
  double smallest_first = 1e300, largest_last = 0;
  for (int s = 0; s < 8; ++s) {
    smallest_first = std::min(smallest_first, variance(s * 4));
    largest_last = std::max(largest_last, variance(s * 4 + 3));
  }
  EXPECT_GT(smallest_first, largest_last);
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
  // Rotated: 1..32 slices of four components.
  o = ProductQuantizerOptions();
  o.rotate = true;
  for (int m : {0, 33}) {
    o.subspaces = m;
    EXPECT_THROW(o.Check(), std::invalid_argument) << m;
  }
  o.subspaces = 12;  // Need not divide 128 once rotated.
  EXPECT_NO_THROW(o.Check());
  const ProductQuantizer good = TrainProductQuantizer(rows, o);
  EXPECT_NO_THROW(good.Check());
  ProductQuantizer bad = good;
  bad.basis.pop_back();
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  bad = good;
  bad.coordinate_scale[3] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  bad = good;
  bad.basis_scale[0] = -1;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  bad = good;
  bad.coordinate_scale[1] = 1e30f;  // Would decode to infinities.
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  bad = good;
  bad.mean[7] = 300;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  bad = good;
  bad.dims = 50;  // Not a multiple of 12.
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  // No rows: a valid one-centroid codebook and no codes.
  const ProductQuantizer none =
      TrainProductQuantizer(DescriptorMatrix(), ProductQuantizerOptions());
  EXPECT_NO_THROW(none.Check());
  EXPECT_TRUE(EncodeDescriptors(none, DescriptorMatrix()).empty());
  ProductQuantizerOptions rotate_none;
  rotate_none.rotate = true;
  const ProductQuantizer rotated_none =
      TrainProductQuantizer(DescriptorMatrix(), rotate_none);
  EXPECT_NO_THROW(rotated_none.Check());
  EXPECT_TRUE(EncodeDescriptors(rotated_none, DescriptorMatrix()).empty());
}

}  // namespace
}  // namespace scm
