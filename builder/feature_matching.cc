#include "builder/feature_matching.h"

#include <cmath>
#include <stdexcept>

#include "common/nearest_neighbors.h"

namespace scm {

void PairMatchingOptions::Check() const {
  if (!(max_ratio > 0 && max_ratio <= 1) || !(max_distance > 0) ||
      num_trees < 1 || num_checks < 1) {
    throw std::invalid_argument("pair matching: option out of range");
  }
}

nlohmann::json PairMatchingOptions::Fingerprint() const {
  // The binding lists every field: a field added to the struct stops this
  // compiling until it is written here too.
  const auto& [max_ratio, max_distance, cross_check, num_trees, num_checks,
               max_brute_force_products] = *this;
  return {max_ratio, max_distance, cross_check,
          num_trees, num_checks,   max_brute_force_products};
}

struct ImageDescriptorIndex::Impl {
  std::unique_ptr<NearestNeighborIndex> kd;  // Built only for large images.
};

ImageDescriptorIndex::ImageDescriptorIndex(const DescriptorMatrix& descriptors,
                                           const PairMatchingOptions& options)
    : impl_(std::make_unique<Impl>()),
      rows_(static_cast<int>(descriptors.rows())),
      options_(options) {
  options.Check();
  impl_->kd = std::make_unique<NearestNeighborIndex>(
      descriptors, NearestNeighborIndex::Method::kKdTree, options.num_trees,
      options.num_checks);
}

ImageDescriptorIndex::~ImageDescriptorIndex() = default;

void ImageDescriptorIndex::Search2(const DescriptorMatrix& queries,
                                   std::vector<int>* first,
                                   std::vector<int>* second,
                                   std::vector<float>* d_first,
                                   std::vector<float>* d_second) const {
  const std::vector<NearestTwo> nn = impl_->kd->Search(queries);
  const size_t n = nn.size();
  first->resize(n);
  second->resize(n);
  d_first->resize(n);
  d_second->resize(n);
  for (size_t i = 0; i < n; ++i) {
    (*first)[i] = nn[i].first;
    (*second)[i] = nn[i].second;
    (*d_first)[i] = nn[i].first_d2;
    (*d_second)[i] = nn[i].second_d2;
  }
}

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
  if (a.rows() < 2 || b.rows() < 2) return {};
  std::vector<int> ab1, ab2, ba1, ba2;
  std::vector<float> dab1, dab2, dba1, dba2;
  if (static_cast<double>(a.rows()) * b.rows() <=
      options.max_brute_force_products) {
    // Small images: one exact dense product gives both directions.
    const NearestNeighborIndex exact(b, NearestNeighborIndex::Method::kExact);
    const std::vector<NearestTwo> nn = exact.Search(a, &ba1);
    for (const NearestTwo& r : nn) {
      ab1.push_back(r.first);
      dab1.push_back(r.first_d2);
      dab2.push_back(r.second_d2);
    }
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
