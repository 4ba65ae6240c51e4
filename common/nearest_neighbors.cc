#include "common/nearest_neighbors.h"

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <opencv2/core.hpp>
#include <opencv2/flann.hpp>

namespace scm {
namespace {

cv::Mat ToFloat(const DescriptorMatrix& d) {
  cv::Mat u8(static_cast<int>(d.rows()), 128, CV_8U,
             const_cast<uint8_t*>(d.data()));
  cv::Mat f;
  u8.convertTo(f, CV_32F);
  return f;
}

// An empty two-best record, then row j at squared distance d offered to it.
NearestTwo NoneYet() {
  NearestTwo t;
  t.first_d2 = t.second_d2 = std::numeric_limits<float>::max();
  return t;
}

void Offer(NearestTwo* t, float d, int j) {
  if (d < t->first_d2) {
    t->second_d2 = t->first_d2;
    t->second = t->first;
    t->first_d2 = d;
    t->first = j;
  } else if (d < t->second_d2) {
    t->second_d2 = d;
    t->second = j;
  }
}

}  // namespace

struct NearestNeighborIndex::Kd {
  cv::Mat data;
  std::unique_ptr<cv::flann::Index> index;
};

NearestNeighborIndex::NearestNeighborIndex(const DescriptorMatrix& descriptors,
                                           Method method, int num_trees,
                                           int num_checks, unsigned seed,
                                           int pca_dims, int pca_candidates)
    : rows_(static_cast<int>(descriptors.rows())),
      method_(method),
      num_checks_(num_checks),
      pca_candidates_(pca_candidates) {
  if (num_trees < 1 || num_checks < 1) {
    throw std::invalid_argument(
        "nearest neighbours: num_trees and num_checks must be >= 1");
  }
  if (method == Method::kPca &&
      (pca_dims < 1 || pca_dims > 128 || pca_candidates < 2)) {
    throw std::invalid_argument(
        "nearest neighbours: PCA dimensions must be in [1, 128] and "
        "candidates >= 2");
  }
  if (rows_ < 2) return;
  if (method == Method::kExact) {
    data_ = descriptors.cast<float>();
    norms_ = data_.rowwise().squaredNorm();
    return;
  }
  kd_ = std::make_unique<Kd>();
  if (method == Method::kPca) {
    data_ = descriptors.cast<float>();
    pca_mean_ = data_.colwise().mean();
    const Eigen::MatrixXf centred = data_.rowwise() - pca_mean_;
    const Eigen::MatrixXf cov =
        (centred.transpose() * centred) / static_cast<float>(rows_);
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXf> eig(cov);
    // Eigenvalues ascend: the last columns are the principal components.
    pca_basis_ = eig.eigenvectors().rightCols(pca_dims);
    pca_data_ = centred * pca_basis_;
    pca_norms_ = pca_data_.rowwise().squaredNorm();
    pca_candidates_ = std::min(pca_candidates_, rows_);
    return;
  }
  kd_ = std::make_unique<Kd>();
  kd_->data = ToFloat(descriptors);
  std::srand(seed);  // FLANN draws split dimensions with std::rand.
  kd_->index = std::make_unique<cv::flann::Index>(
      kd_->data, cv::flann::KDTreeIndexParams(num_trees),
      cvflann::FLANN_DIST_L2);
}

NearestNeighborIndex::~NearestNeighborIndex() = default;

std::vector<NearestTwo> NearestNeighborIndex::Search(
    const DescriptorMatrix& queries, std::vector<int>* nearest_query) const {
  std::vector<NearestTwo> out(static_cast<size_t>(queries.rows()));
  if (nearest_query) nearest_query->assign(rows_, -1);
  if (rows_ < 2 || queries.rows() == 0) return out;
  if (method_ != Method::kExact && nearest_query) {
    throw std::invalid_argument(
        "nearest neighbours: nearest_query needs the exact method");
  }
  // Blocks of queries run in parallel (OpenCV's thread pool); each writes
  // its own rows, and the exact method's per-row bests are merged in block
  // order afterwards, so results do not depend on the thread count.
  constexpr Eigen::Index kBlock = 256;
  const int num_blocks =
      static_cast<int>((queries.rows() + kBlock - 1) / kBlock);
  std::vector<std::vector<std::pair<float, int>>> block_best(
      nearest_query ? num_blocks : 0);
  cv::parallel_for_(cv::Range(0, num_blocks), [&](const cv::Range& range) {
    for (int b = range.start; b < range.end; ++b) {
      const Eigen::Index start = b * kBlock;
      const Eigen::Index n = std::min(kBlock, queries.rows() - start);
      if (method_ == Method::kPca) {
        // Candidates: the pca_candidates nearest in the principal subspace
        // (one dense product per block), then exact distances among them.
        const Eigen::MatrixXf q = queries.middleRows(start, n).cast<float>();
        const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic,
                            Eigen::RowMajor>
            pq = (q.rowwise() - pca_mean_) * pca_basis_;
        // n x rows_, row-major: each query's products are contiguous.
        const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic,
                            Eigen::RowMajor>
            dot = pq * pca_data_.transpose();
        const int k = pca_candidates_;
        std::vector<std::pair<float, int>> cand(static_cast<size_t>(k));
        for (Eigen::Index i = 0; i < n; ++i) {
          std::fill(cand.begin(), cand.end(),
                    std::make_pair(std::numeric_limits<float>::max(), -1));
          const float* row = dot.row(i).data();
          float worst = std::numeric_limits<float>::max();
          for (int j = 0; j < rows_; ++j) {
            // |q - x|^2 minus |q|^2, which is the same for every j.
            const float d = pca_norms_[j] - 2 * row[j];
            if (d >= worst) continue;
            int a = k - 1;
            while (a > 0 && cand[a - 1].first > d) {
              cand[a] = cand[a - 1];
              --a;
            }
            cand[a] = {d, j};
            worst = cand[k - 1].first;
          }
          NearestTwo& two = out[static_cast<size_t>(start + i)];
          two = NoneYet();
          for (const auto& [approx, j] : cand) {
            if (j >= 0) Offer(&two, (data_.row(j) - q.row(i)).squaredNorm(), j);
          }
        }
        continue;
      }
      if (method_ == Method::kKdTree) {
        cv::Mat q;
        const DescriptorMatrix block = queries.middleRows(start, n);
        cv::Mat(static_cast<int>(n), 128, CV_8U,
                const_cast<uint8_t*>(block.data()))
            .convertTo(q, CV_32F);
        cv::Mat idx(static_cast<int>(n), 2, CV_32S);
        cv::Mat dist(static_cast<int>(n), 2, CV_32F);
        kd_->index->knnSearch(q, idx, dist, 2,
                              cv::flann::SearchParams(num_checks_));
        for (int i = 0; i < idx.rows; ++i) {
          out[static_cast<size_t>(start + i)] = {
              idx.at<int>(i, 0), idx.at<int>(i, 1), dist.at<float>(i, 0),
              dist.at<float>(i, 1)};
        }
        continue;
      }
      // Exact: d^2 = |q|^2 + |x|^2 - 2 q.x, one dense product per block.
      std::vector<std::pair<float, int>>* best =
          nearest_query ? &block_best[b] : nullptr;
      if (best) best->assign(rows_, {std::numeric_limits<float>::max(), -1});
      const Eigen::MatrixXf q = queries.middleRows(start, n).cast<float>();
      const Eigen::VectorXf qn = q.rowwise().squaredNorm();
      const Eigen::MatrixXf dot = data_ * q.transpose();  // rows_ x n.
      for (Eigen::Index i = 0; i < n; ++i) {
        NearestTwo& two = out[static_cast<size_t>(start + i)];
        two = NoneYet();
        const float* col = dot.col(i).data();
        for (int j = 0; j < rows_; ++j) {
          const float d = std::max(0.0f, qn[i] + norms_[j] - 2 * col[j]);
          Offer(&two, d, j);
          if (best && d < (*best)[j].first) {
            (*best)[j] = {d, static_cast<int>(start + i)};
          }
        }
      }
    }
  });
  if (nearest_query) {
    std::vector<float> best_d(rows_, std::numeric_limits<float>::max());
    for (const auto& block : block_best) {
      for (int j = 0; j < rows_; ++j) {
        if (block[j].first < best_d[j]) {
          best_d[j] = block[j].first;
          (*nearest_query)[j] = block[j].second;
        }
      }
    }
  }
  return out;
}

}  // namespace scm
