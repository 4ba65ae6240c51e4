#include "common/product_quantizer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>

namespace scm {
namespace {

bool ValidSubspaces(int m) { return m >= 1 && m <= 128 && 128 % m == 0; }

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
  if (!ValidSubspaces(subspaces))
    fail(std::to_string(subspaces) + " subspaces do not divide 128");
  if (centroids < 1 || centroids > 256)
    fail(std::to_string(centroids) + " centroids (1..256)");
  if (codebook.size() != static_cast<size_t>(centroids) * 128)
    fail("codebook of " + std::to_string(codebook.size()) + " bytes for " +
         std::to_string(subspaces) + " x " + std::to_string(centroids) +
         " centroids");
}

void ProductQuantizerOptions::Check() const {
  if (!ValidSubspaces(subspaces) || subspaces < 8 || subspaces > 64) {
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

ProductQuantizer TrainProductQuantizer(const DescriptorMatrix& rows,
                                       const ProductQuantizerOptions& options) {
  options.Check();
  const int n_all = static_cast<int>(rows.rows());
  const int n = std::min(n_all, options.max_training_rows);
  ProductQuantizer q;
  q.subspaces = options.subspaces;
  q.centroids = std::max(1, std::min(options.centroids, n));
  const int d = q.slice_dims(), k = q.centroids;
  q.codebook.assign(static_cast<size_t>(k) * 128, 0);
  if (n_all == 0) return q;
  // An even sample of the rows (all of them when they fit).
  std::vector<int> sample(n);
  for (int i = 0; i < n; ++i)
    sample[i] = static_cast<int>(static_cast<int64_t>(i) * n_all / n);

  cv::parallel_for_(cv::Range(0, q.subspaces), [&](const cv::Range& range) {
    for (int s = range.start; s < range.end; ++s) {
      std::vector<float> data(static_cast<size_t>(n) * d);
      for (int i = 0; i < n; ++i)
        for (int t = 0; t < d; ++t)
          data[static_cast<size_t>(i) * d + t] = rows(sample[i], s * d + t);
      SliceKMeans kmeans(data, n, d, k);
      if (k == n) {
        for (int j = 0; j < k; ++j) kmeans.SetCentroid(j, j);
      } else {
        std::mt19937 rng(options.seed + 7919u * static_cast<uint32_t>(s));
        kmeans.Seed(&rng);
        kmeans.Iterate(options.iterations);
      }
      uint8_t* out = q.codebook.data() + static_cast<size_t>(s) * k * d;
      for (int j = 0; j < k; ++j)
        for (int t = 0; t < d; ++t) out[j * d + t] = kmeans.Rounded(j, t);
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
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      const uint8_t* row = rows.row(i).data();
      for (int s = 0; s < m; ++s) {
        const uint8_t* x = row + s * d;
        int best = 0, best_d2 = std::numeric_limits<int>::max();
        for (int j = 0; j < k; ++j) {
          const uint8_t* c = quantizer.centroid(s, j);
          int d2 = 0;
          for (int t = 0; t < d; ++t) {
            const int e = int{x[t]} - int{c[t]};
            d2 += e * e;
          }
          if (d2 < best_d2) {
            best_d2 = d2;
            best = j;
          }
        }
        codes[static_cast<size_t>(i) * m + s] = static_cast<uint8_t>(best);
      }
    }
  });
  return codes;
}

DescriptorMatrix DecodeDescriptors(const ProductQuantizer& quantizer,
                                   const uint8_t* codes, size_t num_rows) {
  quantizer.Check();
  const int m = quantizer.subspaces, d = quantizer.slice_dims();
  DescriptorMatrix out(static_cast<Eigen::Index>(num_rows), 128);
  for (size_t i = 0; i < num_rows; ++i) {
    uint8_t* row = out.row(static_cast<Eigen::Index>(i)).data();
    for (int s = 0; s < m; ++s) {
      const int code = codes[i * m + s];
      if (code >= quantizer.centroids) {
        throw std::invalid_argument(
            "product quantizer: code " + std::to_string(code) + " of row " +
            std::to_string(i) + " is outside the codebook of " +
            std::to_string(quantizer.centroids));
      }
      std::copy_n(quantizer.centroid(s, code), d, row + s * d);
    }
  }
  return out;
}

}  // namespace scm
