#include "common/product_quantizer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>
#include <opencv2/core.hpp>

namespace scm {
namespace {

bool ValidSubspaces(int m) { return m >= 1 && m <= 128 && 128 % m == 0; }

bool Finite(const std::vector<float>& v) {
  return std::all_of(v.begin(), v.end(),
                     [](float x) { return std::isfinite(x); });
}

// A uniform draw in [0, 1) from the engine's raw output (the standard fixes
// mt19937's sequence, not the distributions').
double Uniform(std::mt19937* rng) { return (*rng)() / 4294967296.0; }

// k-means over n rows of d floats (row-major). Centroids are kept
// dimension-major (c[t * k + j]) so the distance to all of them vectorizes.
class SliceKMeans {
 public:
  SliceKMeans(const std::vector<float>& data, int n, int d, int k)
      : data_(data), n_(n), d_(d), k_(k), c_(static_cast<size_t>(d) * k) {}

  // Squared distances from row i to every centroid, into dist_.
  void Distances(int i) {
    dist_.assign(k_, 0.f);
    const float* x = &data_[static_cast<size_t>(i) * d_];
    for (int t = 0; t < d_; ++t) {
      const float xt = x[t];
      const float* ct = &c_[static_cast<size_t>(t) * k_];
      for (int j = 0; j < k_; ++j) {
        const float e = xt - ct[j];
        dist_[j] += e * e;
      }
    }
  }

  void SetCentroid(int j, int row) {
    for (int t = 0; t < d_; ++t)
      c_[static_cast<size_t>(t) * k_ + j] =
          data_[static_cast<size_t>(row) * d_ + t];
  }

  // k-means++: each new centroid drawn with probability proportional to the
  // squared distance to the nearest one chosen so far.
  void Seed(std::mt19937* rng) {
    std::vector<float> nearest(n_, std::numeric_limits<float>::max());
    int row = static_cast<int>((*rng)() % static_cast<uint32_t>(n_));
    for (int j = 0; j < k_; ++j) {
      SetCentroid(j, row);
      double total = 0;
      for (int i = 0; i < n_; ++i) {
        float s = 0;
        for (int t = 0; t < d_; ++t) {
          const float e = data_[static_cast<size_t>(i) * d_ + t] -
                          c_[static_cast<size_t>(t) * k_ + j];
          s += e * e;
        }
        nearest[i] = std::min(nearest[i], s);
        total += nearest[i];
      }
      if (total <= 0) continue;  // All rows covered: repeat the last centroid.
      double target = Uniform(rng) * total;
      row = n_ - 1;
      for (int i = 0; i < n_; ++i) {
        target -= nearest[i];
        if (target < 0) {
          row = i;
          break;
        }
      }
    }
  }

  void Iterate(int iterations) {
    std::vector<int> assignment(n_);
    std::vector<float> error(n_);
    std::vector<double> sum(static_cast<size_t>(d_) * k_);
    std::vector<int> count(k_);
    for (int it = 0; it < iterations; ++it) {
      for (int i = 0; i < n_; ++i) {
        Distances(i);
        const auto best = std::min_element(dist_.begin(), dist_.end());
        assignment[i] = static_cast<int>(best - dist_.begin());
        error[i] = *best;
      }
      std::fill(sum.begin(), sum.end(), 0.0);
      std::fill(count.begin(), count.end(), 0);
      for (int i = 0; i < n_; ++i) {
        const int j = assignment[i];
        ++count[j];
        for (int t = 0; t < d_; ++t)
          sum[static_cast<size_t>(t) * k_ + j] +=
              data_[static_cast<size_t>(i) * d_ + t];
      }
      for (int j = 0; j < k_; ++j) {
        if (count[j] == 0) {
          // An empty cluster restarts at the row worst served so far.
          const auto worst = std::max_element(error.begin(), error.end());
          if (*worst <= 0) continue;
          SetCentroid(j, static_cast<int>(worst - error.begin()));
          *worst = 0;
          continue;
        }
        for (int t = 0; t < d_; ++t)
          c_[static_cast<size_t>(t) * k_ + j] = static_cast<float>(
              sum[static_cast<size_t>(t) * k_ + j] / count[j]);
      }
    }
  }

  float Centroid(int j, int t) const {
    return c_[static_cast<size_t>(t) * k_ + j];
  }

  uint8_t Rounded(int j, int t) const {
    const float v = std::round(c_[static_cast<size_t>(t) * k_ + j]);
    return static_cast<uint8_t>(std::clamp(v, 0.f, 255.f));
  }

 private:
  const std::vector<float>& data_;
  const int n_, d_, k_;
  std::vector<float> c_;
  std::vector<float> dist_;
};

}  // namespace

void ProductQuantizer::Check() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("product quantizer: " + what);
  };
  if (centroids < 1 || centroids > 256)
    fail(std::to_string(centroids) + " centroids (1..256)");
  if (!rotated()) {
    if (!ValidSubspaces(subspaces))
      fail(std::to_string(subspaces) + " subspaces do not divide 128");
    if (dims != 128)
      fail(std::to_string(dims) + " coordinates without a rotation");
    if (!basis.empty() || !basis_scale.empty() || !coordinate_scale.empty())
      fail("a rotation without a mean");
  } else {
    if (subspaces < 1 || dims < subspaces || dims > 128 || dims % subspaces)
      fail(std::to_string(dims) + " rotated coordinates in " +
           std::to_string(subspaces) + " subspaces");
    const size_t d = static_cast<size_t>(dims);
    if (mean.size() != 128 || basis.size() != d * 128 ||
        basis_scale.size() != d || coordinate_scale.size() != d)
      fail("rotation sizes do not match " + std::to_string(dims) +
           " coordinates");
    if (!Finite(mean) || !Finite(basis_scale) || !Finite(coordinate_scale))
      fail("rotation values are not finite");
    auto negative = [](float x) { return x < 0; };
    if (std::any_of(basis_scale.begin(), basis_scale.end(), negative) ||
        std::any_of(coordinate_scale.begin(), coordinate_scale.end(), negative))
      fail("negative rotation scale");
    // Bounds far beyond what descriptors of 0..255 give (a unit basis row
    // has entries up to 1; a coordinate is at most 255 sqrt(128) ~ 2885),
    // so that decoding stays finite.
    auto above = [](float limit) { return [=](float x) { return x > limit; }; };
    if (std::any_of(mean.begin(), mean.end(), above(255.f)) ||
        std::any_of(mean.begin(), mean.end(), negative) ||
        std::any_of(basis_scale.begin(), basis_scale.end(), above(1.f)) ||
        std::any_of(coordinate_scale.begin(), coordinate_scale.end(),
                    above(100.f)))
      fail("rotation values out of range");
  }
  if (codebook.size() != static_cast<size_t>(centroids) * dims)
    fail("codebook of " + std::to_string(codebook.size()) + " bytes for " +
         std::to_string(subspaces) + " x " + std::to_string(centroids) +
         " centroids of " + std::to_string(slice_dims()));
}

void ProductQuantizerOptions::Check() const {
  if (rotate) {
    if (subspaces < 1 || subspaces * kRotatedSliceDims > 128) {
      throw std::invalid_argument(
          "product quantizer: a rotated quantizer has 1 to " +
          std::to_string(128 / kRotatedSliceDims) + " subspaces, not " +
          std::to_string(subspaces));
    }
  } else if (!ValidSubspaces(subspaces) || subspaces < 8 || subspaces > 64) {
    throw std::invalid_argument(
        "product quantizer: subspaces must be 8, 16, "
        "32 or 64, not " +
        std::to_string(subspaces));
  }
  if (centroids < 1 || centroids > 256)
    throw std::invalid_argument("product quantizer: centroids must be 1..256");
  if (max_training_rows < 1 || iterations < 0)
    throw std::invalid_argument(
        "product quantizer: training rows >= 1 and iterations >= 0");
}

namespace {

// The rotation's float weights: row r of the basis times its scale.
std::vector<float> BasisWeights(const ProductQuantizer& q) {
  std::vector<float> w(q.basis.size());
  for (size_t i = 0; i < w.size(); ++i)
    w[i] = q.basis_scale[i / 128] * static_cast<float>(q.basis[i]);
  return w;
}

// The rotated coordinates of a row: dims values.
void Rotate(const ProductQuantizer& q, const std::vector<float>& weights,
            const uint8_t* row, float* out) {
  float centred[128];
  for (int j = 0; j < 128; ++j) centred[j] = row[j] - q.mean[j];
  for (int r = 0; r < q.dims; ++r) {
    const float* w = &weights[static_cast<size_t>(r) * 128];
    float sum = 0;
    for (int j = 0; j < 128; ++j) sum += w[j] * centred[j];
    out[r] = sum;
  }
}

// The nearest of k centroids to the d values at x (squared distance summed
// in Distance; ties to the lower index); centroid(j) points at centroid j.
template <typename Distance, typename Value, typename CentroidOf>
int NearestCentroid(const Value* x, int d, int k, const CentroidOf& centroid) {
  int best = 0;
  Distance best_d2 = std::numeric_limits<Distance>::max();
  for (int j = 0; j < k; ++j) {
    const auto* c = centroid(j);
    Distance d2 = 0;
    for (int t = 0; t < d; ++t) {
      const Distance e = static_cast<Distance>(x[t]) - c[t];
      d2 += e * e;
    }
    if (d2 < best_d2) {
      best_d2 = d2;
      best = j;
    }
  }
  return best;
}

// The coordinate value of codebook byte `b` of rotated coordinate r.
float CoordinateValue(const ProductQuantizer& q, int r, uint8_t b) {
  return (static_cast<int>(b) - 128) * q.coordinate_scale[r];
}

// Principal components of the sample, dealt to the slices (eigenvalue
// allocation), as q's mean and quantized basis.
void TrainRotation(const DescriptorMatrix& rows, const std::vector<int>& sample,
                   ProductQuantizer* q) {
  const int n = static_cast<int>(sample.size());
  Eigen::Matrix<double, 128, 1> mean = Eigen::Matrix<double, 128, 1>::Zero();
  for (int i : sample) mean += rows.row(i).transpose().cast<double>();
  mean /= std::max(1, n);
  Eigen::Matrix<double, 128, 128> cov = Eigen::Matrix<double, 128, 128>::Zero();
  for (int i : sample) {
    const Eigen::Matrix<double, 128, 1> x =
        rows.row(i).transpose().cast<double>() - mean;
    cov.selfadjointView<Eigen::Lower>().rankUpdate(x);
  }
  cov = cov.selfadjointView<Eigen::Lower>();
  cov /= std::max(1, n);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 128, 128>> eigen(
      cov);
  // Largest first; each slice takes the next component while its summed
  // log variance is the smallest among the slices not yet full.
  const int m = q->subspaces, d = q->slice_dims();
  std::vector<int> taken(m, 0);
  std::vector<double> log_variance(m, 0.0);
  q->mean.assign(128, 0.f);
  for (int j = 0; j < 128; ++j) q->mean[j] = static_cast<float>(mean(j));
  q->basis.assign(static_cast<size_t>(q->dims) * 128, 0);
  q->basis_scale.assign(q->dims, 0.f);
  for (int c = 0; c < q->dims; ++c) {
    const int component = 127 - c;
    int slice = -1;
    for (int s = 0; s < m; ++s)
      if (taken[s] < d && (slice < 0 || log_variance[s] < log_variance[slice]))
        slice = s;
    const int r = slice * d + taken[slice]++;
    log_variance[slice] +=
        std::log(std::max(eigen.eigenvalues()(component), 1e-6));
    Eigen::Matrix<double, 128, 1> v = eigen.eigenvectors().col(component);
    // The sign that makes the largest entry positive, for a result that does
    // not depend on the solver's choice.
    Eigen::Index largest = 0;
    v.cwiseAbs().maxCoeff(&largest);
    if (v(largest) < 0) v = -v;
    const double scale = v.cwiseAbs().maxCoeff() / 127.0;
    q->basis_scale[r] = static_cast<float>(scale);
    for (int j = 0; j < 128; ++j)
      q->basis[static_cast<size_t>(r) * 128 + j] =
          static_cast<int8_t>(std::lround(v(j) / scale));
  }
}

}  // namespace

ProductQuantizer TrainProductQuantizer(const DescriptorMatrix& rows,
                                       const ProductQuantizerOptions& options) {
  options.Check();
  const int n_all = static_cast<int>(rows.rows());
  const int n = std::min(n_all, options.max_training_rows);
  ProductQuantizer q;
  q.subspaces = options.subspaces;
  q.centroids = std::max(1, std::min(options.centroids, n));
  q.dims = options.rotate ? options.subspaces * kRotatedSliceDims : 128;
  const int d = q.slice_dims(), k = q.centroids;
  q.codebook.assign(static_cast<size_t>(k) * q.dims, options.rotate ? 128 : 0);
  if (options.rotate) {
    q.mean.assign(128, 0.f);
    q.basis.assign(static_cast<size_t>(q.dims) * 128, 0);
    q.basis_scale.assign(q.dims, 0.f);
    q.coordinate_scale.assign(q.dims, 0.f);
  }
  if (n_all == 0) return q;
  // An even sample of the rows (all of them when they fit).
  std::vector<int> sample(n);
  for (int i = 0; i < n; ++i)
    sample[i] = static_cast<int>(static_cast<int64_t>(i) * n_all / n);
  // The coordinates that are sliced, n x dims.
  std::vector<float> coords(static_cast<size_t>(n) * q.dims);
  if (options.rotate) {
    TrainRotation(rows, sample, &q);
    const std::vector<float> weights = BasisWeights(q);
    cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
      for (int i = range.start; i < range.end; ++i)
        Rotate(q, weights, rows.row(sample[i]).data(),
               &coords[static_cast<size_t>(i) * q.dims]);
    });
  } else {
    for (int i = 0; i < n; ++i)
      for (int t = 0; t < 128; ++t)
        coords[static_cast<size_t>(i) * 128 + t] = rows(sample[i], t);
  }

  cv::parallel_for_(cv::Range(0, q.subspaces), [&](const cv::Range& range) {
    for (int s = range.start; s < range.end; ++s) {
      std::vector<float> data(static_cast<size_t>(n) * d);
      for (int i = 0; i < n; ++i)
        for (int t = 0; t < d; ++t)
          data[static_cast<size_t>(i) * d + t] =
              coords[static_cast<size_t>(i) * q.dims + s * d + t];
      SliceKMeans kmeans(data, n, d, k);
      if (k == n) {
        for (int j = 0; j < k; ++j) kmeans.SetCentroid(j, j);
      } else {
        std::mt19937 rng(options.random_seed +
                         7919u * static_cast<uint32_t>(s));
        kmeans.Seed(&rng);
        kmeans.Iterate(options.iterations);
      }
      uint8_t* out = q.codebook.data() + static_cast<size_t>(s) * k * d;
      for (int t = 0; t < d; ++t) {
        if (!options.rotate) {
          for (int j = 0; j < k; ++j) out[j * d + t] = kmeans.Rounded(j, t);
          continue;
        }
        // Offset binary with the coordinate's own scale: the largest
        // centroid value maps to 127 steps.
        float largest = 0;
        for (int j = 0; j < k; ++j)
          largest = std::max(largest, std::abs(kmeans.Centroid(j, t)));
        const int r = s * d + t;
        const float scale = largest / 127.f;
        q.coordinate_scale[r] = scale;
        for (int j = 0; j < k; ++j) {
          const long steps =
              scale > 0 ? std::lround(kmeans.Centroid(j, t) / scale) : 0;
          out[j * d + t] =
              static_cast<uint8_t>(128 + std::clamp(steps, -127L, 127L));
        }
      }
    }
  });
  return q;
}

std::vector<uint8_t> EncodeDescriptors(const ProductQuantizer& quantizer,
                                       const DescriptorMatrix& rows) {
  quantizer.Check();
  const int m = quantizer.subspaces, d = quantizer.slice_dims(),
            k = quantizer.centroids;
  const int n = static_cast<int>(rows.rows());
  std::vector<uint8_t> codes(static_cast<size_t>(n) * m);
  if (quantizer.rotated()) {
    // Nearest centroid among the codebook's values in rotated coordinates.
    const std::vector<float> weights = BasisWeights(quantizer);
    std::vector<float> values(quantizer.codebook.size());
    for (int s = 0; s < m; ++s)
      for (int j = 0; j < k; ++j)
        for (int t = 0; t < d; ++t) {
          const size_t at = (static_cast<size_t>(s) * k + j) * d + t;
          values[at] =
              CoordinateValue(quantizer, s * d + t, quantizer.codebook[at]);
        }
    cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
      std::vector<float> y(quantizer.dims);
      for (int i = range.start; i < range.end; ++i) {
        Rotate(quantizer, weights, rows.row(i).data(), y.data());
        for (int s = 0; s < m; ++s) {
          const int best = NearestCentroid<float>(&y[s * d], d, k, [&](int j) {
            return &values[(static_cast<size_t>(s) * k + j) * d];
          });
          codes[static_cast<size_t>(i) * m + s] = static_cast<uint8_t>(best);
        }
      }
    });
    return codes;
  }
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      const uint8_t* row = rows.row(i).data();
      for (int s = 0; s < m; ++s) {
        const int best = NearestCentroid<int>(
            row + s * d, d, k, [&](int j) { return quantizer.centroid(s, j); });
        codes[static_cast<size_t>(i) * m + s] = static_cast<uint8_t>(best);
      }
    }
  });
  return codes;
}

DescriptorMatrix DecodeDescriptors(const ProductQuantizer& quantizer,
                                   const uint8_t* codes, size_t num_rows) {
  quantizer.Check();
  const int m = quantizer.subspaces, d = quantizer.slice_dims(),
            k = quantizer.centroids;
  for (size_t i = 0; i < num_rows * m; ++i) {
    if (codes[i] >= k) {
      throw std::invalid_argument(
          "product quantizer: code " + std::to_string(codes[i]) + " of row " +
          std::to_string(i / m) + " is outside the codebook of " +
          std::to_string(k));
    }
  }
  DescriptorMatrix out(static_cast<Eigen::Index>(num_rows), 128);
  if (!quantizer.rotated()) {
    for (size_t i = 0; i < num_rows; ++i) {
      uint8_t* row = out.row(static_cast<Eigen::Index>(i)).data();
      for (int s = 0; s < m; ++s)
        std::copy_n(quantizer.centroid(s, codes[i * m + s]), d, row + s * d);
    }
    return out;
  }
  // Each centroid's contribution to the 128 entries, then a row is the mean
  // plus its slices' contributions, summed in slice order.
  const std::vector<float> weights = BasisWeights(quantizer);
  std::vector<float> part(static_cast<size_t>(m) * k * 128, 0.f);
  for (int s = 0; s < m; ++s)
    for (int j = 0; j < k; ++j) {
      float* p = &part[(static_cast<size_t>(s) * k + j) * 128];
      const uint8_t* c = quantizer.centroid(s, j);
      for (int t = 0; t < d; ++t) {
        const int r = s * d + t;
        const float value = CoordinateValue(quantizer, r, c[t]);
        const float* w = &weights[static_cast<size_t>(r) * 128];
        for (int e = 0; e < 128; ++e) p[e] += value * w[e];
      }
    }
  cv::parallel_for_(
      cv::Range(0, static_cast<int>(num_rows)), [&](const cv::Range& range) {
        float x[128];
        for (int i = range.start; i < range.end; ++i) {
          std::copy_n(quantizer.mean.data(), 128, x);
          for (int s = 0; s < m; ++s) {
            const float* p =
                &part[(static_cast<size_t>(s) * k + codes[i * m + s]) * 128];
            for (int e = 0; e < 128; ++e) x[e] += p[e];
          }
          uint8_t* row = out.row(i).data();
          for (int e = 0; e < 128; ++e) {
            const float v = std::round(x[e]);
            row[e] = v >= 255.f ? 255 : v > 0.f ? static_cast<uint8_t>(v) : 0;
          }
        }
      });
  return out;
}

}  // namespace scm
