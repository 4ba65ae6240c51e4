#include "detector/descriptor_index.h"

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <stdexcept>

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

class KdTreeIndex : public DescriptorIndex {
 public:
  KdTreeIndex(const DescriptorMatrix& d, const DescriptorIndexOptions& o)
      : rows_(static_cast<int>(d.rows())), checks_(o.num_checks) {
    if (rows_ < 2) return;
    data_ = ToFloat(d);
    std::srand(o.random_seed);  // FLANN draws split dimensions with rand().
    index_ = std::make_unique<cv::flann::Index>(
        data_, cv::flann::KDTreeIndexParams(o.num_trees),
        cvflann::FLANN_DIST_L2);
  }
  std::vector<NearestTwo> Search(
      const DescriptorMatrix& queries) const override {
    std::vector<NearestTwo> out(static_cast<size_t>(queries.rows()));
    if (rows_ < 2 || queries.rows() == 0) return out;
    cv::Mat idx(static_cast<int>(queries.rows()), 2, CV_32S);
    cv::Mat dist(static_cast<int>(queries.rows()), 2, CV_32F);
    index_->knnSearch(ToFloat(queries), idx, dist, 2,
                      cv::flann::SearchParams(checks_));
    for (int i = 0; i < idx.rows; ++i) {
      out[i] = {idx.at<int>(i, 0), idx.at<int>(i, 1), dist.at<float>(i, 0),
                dist.at<float>(i, 1)};
    }
    return out;
  }
  int size() const override { return rows_; }
  std::string name() const override { return "kdtree"; }

 private:
  int rows_;
  int checks_;
  cv::Mat data_;
  std::unique_ptr<cv::flann::Index> index_;
};

class BruteForceIndex : public DescriptorIndex {
 public:
  explicit BruteForceIndex(const DescriptorMatrix& d)
      : data_(d.cast<float>()), norms_(data_.rowwise().squaredNorm()) {}
  std::vector<NearestTwo> Search(
      const DescriptorMatrix& queries) const override {
    std::vector<NearestTwo> out(static_cast<size_t>(queries.rows()));
    if (data_.rows() < 2) return out;
    // In blocks of queries, to bound the distance matrix's memory.
    constexpr Eigen::Index kBlock = 512;
    for (Eigen::Index start = 0; start < queries.rows(); start += kBlock) {
      const Eigen::Index n = std::min(kBlock, queries.rows() - start);
      const Eigen::MatrixXf q = queries.middleRows(start, n).cast<float>();
      const Eigen::VectorXf qn = q.rowwise().squaredNorm();
      const Eigen::MatrixXf dot = q * data_.transpose();
      for (Eigen::Index i = 0; i < n; ++i) {
        NearestTwo& r = out[static_cast<size_t>(start + i)];
        float d1 = std::numeric_limits<float>::max(), d2 = d1;
        int j1 = -1, j2 = -1;
        for (Eigen::Index j = 0; j < data_.rows(); ++j) {
          const float d = std::max(0.0f, qn[i] + norms_[j] - 2 * dot(i, j));
          if (d < d1) {
            d2 = d1;
            j2 = j1;
            d1 = d;
            j1 = static_cast<int>(j);
          } else if (d < d2) {
            d2 = d;
            j2 = static_cast<int>(j);
          }
        }
        r = {j1, j2, d1, d2};
      }
    }
    return out;
  }
  int size() const override { return static_cast<int>(data_.rows()); }
  std::string name() const override { return "bruteforce"; }

 private:
  Eigen::MatrixXf data_;
  Eigen::VectorXf norms_;
};

}  // namespace

void DescriptorIndexOptions::Check() const {
  if (num_trees < 1 || num_checks < 1) {
    throw std::invalid_argument(
        "descriptor index: num_trees and num_checks must be >= 1");
  }
}

std::unique_ptr<DescriptorIndex> MakeDescriptorIndex(
    const DescriptorMatrix& descriptors,
    const DescriptorIndexOptions& options) {
  options.Check();
  if (options.backend == DescriptorIndexOptions::Backend::kBruteForce) {
    return std::make_unique<BruteForceIndex>(descriptors);
  }
  return std::make_unique<KdTreeIndex>(descriptors, options);
}

}  // namespace scm
