#include "builder/feature_matching.h"

#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>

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

}  // namespace

void PairMatchingOptions::Check() const {
  if (!(max_ratio > 0 && max_ratio <= 1) || !(max_distance > 0) ||
      num_trees < 1 || num_checks < 1) {
    throw std::invalid_argument("pair matching: option out of range");
  }
}

struct ImageDescriptorIndex::Impl {
  cv::Mat data;
  std::unique_ptr<cv::flann::Index> index;
};

ImageDescriptorIndex::ImageDescriptorIndex(const DescriptorMatrix& descriptors,
                                           const PairMatchingOptions& options)
    : impl_(std::make_unique<Impl>()),
      rows_(static_cast<int>(descriptors.rows())),
      options_(options) {
  options.Check();
  if (rows_ < 2) return;
  impl_->data = ToFloat(descriptors);
  // Fixed seeds (FLANN draws split dimensions with std::rand): the same
  // input gives the same trees.
  std::srand(0x5eed);
  cv::theRNG().state = 0x5eed;
  impl_->index = std::make_unique<cv::flann::Index>(
      impl_->data, cv::flann::KDTreeIndexParams(options.num_trees),
      cvflann::FLANN_DIST_L2);
}

ImageDescriptorIndex::~ImageDescriptorIndex() = default;

void ImageDescriptorIndex::Search2(const DescriptorMatrix& queries,
                                   std::vector<int>* first,
                                   std::vector<int>* second,
                                   std::vector<float>* d_first,
                                   std::vector<float>* d_second) const {
  const int n = static_cast<int>(queries.rows());
  first->assign(n, -1);
  second->assign(n, -1);
  d_first->assign(n, 0);
  d_second->assign(n, 0);
  if (rows_ < 2 || n == 0) return;
  cv::Mat indices(n, 2, CV_32S), dists(n, 2, CV_32F);
  impl_->index->knnSearch(ToFloat(queries), indices, dists, 2,
                          cv::flann::SearchParams(options_.num_checks));
  for (int i = 0; i < n; ++i) {
    (*first)[i] = indices.at<int>(i, 0);
    (*second)[i] = indices.at<int>(i, 1);
    (*d_first)[i] = dists.at<float>(i, 0);
    (*d_second)[i] = dists.at<float>(i, 1);
  }
}

namespace {

// Exact nearest neighbours through one matrix product: for small images a
// dense product beats tree search (d^2 = |a|^2 + |b|^2 - 2 a.b).
void BruteForce2(const DescriptorMatrix& a, const DescriptorMatrix& b,
                 std::vector<int>* ab1, std::vector<float>* dab1,
                 std::vector<float>* dab2, std::vector<int>* ba1) {
  const Eigen::MatrixXf fa = a.cast<float>(), fb = b.cast<float>();
  const Eigen::VectorXf na = fa.rowwise().squaredNorm(),
                        nb = fb.rowwise().squaredNorm();
  const Eigen::MatrixXf dot = fa * fb.transpose();
  const int n = static_cast<int>(a.rows()), m = static_cast<int>(b.rows());
  ab1->assign(n, -1);
  dab1->assign(n, 0);
  dab2->assign(n, 0);
  ba1->assign(m, -1);
  std::vector<float> best_col(m, std::numeric_limits<float>::max());
  for (int i = 0; i < n; ++i) {
    float d1 = std::numeric_limits<float>::max(), d2 = d1;
    int j1 = -1;
    for (int j = 0; j < m; ++j) {
      const float d = std::max(0.0f, na[i] + nb[j] - 2 * dot(i, j));
      if (d < d1) {
        d2 = d1;
        d1 = d;
        j1 = j;
      } else if (d < d2) {
        d2 = d;
      }
      if (d < best_col[j]) {
        best_col[j] = d;
        (*ba1)[j] = i;
      }
    }
    (*ab1)[i] = j1;
    (*dab1)[i] = d1;
    (*dab2)[i] = d2;
  }
}

}  // namespace

FeatureMatches MatchImagePair(const DescriptorMatrix& a,
                              const ImageDescriptorIndex& index_a,
                              const DescriptorMatrix& b,
                              const ImageDescriptorIndex& index_b,
                              const PairMatchingOptions& options) {
  // Squared distances: descriptors are unit vectors scaled by 512.
  const float max_d2 =
      static_cast<float>(std::pow(options.max_distance * 512.0, 2));
  const float ratio2 =
      static_cast<float>(options.max_ratio * options.max_ratio);
  std::vector<int> ab1, ab2, ba1, ba2;
  std::vector<float> dab1, dab2, dba1, dba2;
  if (a.rows() < 2 || b.rows() < 2) return {};
  if (static_cast<double>(a.rows()) * b.rows() <=
      options.max_brute_force_products) {
    BruteForce2(a, b, &ab1, &dab1, &dab2, &ba1);
  } else {
    index_b.Search2(a, &ab1, &ab2, &dab1, &dab2);
    if (options.cross_check) index_a.Search2(b, &ba1, &ba2, &dba1, &dba2);
  }
  FeatureMatches matches;
  for (int i = 0; i < static_cast<int>(ab1.size()); ++i) {
    const int j = ab1[i];
    if (j < 0 || dab1[i] > max_d2 || dab1[i] >= ratio2 * dab2[i]) continue;
    if (options.cross_check && ba1[j] != i) continue;
    matches.emplace_back(static_cast<uint32_t>(i), static_cast<uint32_t>(j));
  }
  return matches;
}

}  // namespace scm
