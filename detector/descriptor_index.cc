#include "detector/descriptor_index.h"

#include <stdexcept>

#include "common/nearest_neighbors.h"

namespace scm {
namespace {

class NearestNeighborDescriptorIndex : public DescriptorIndex {
 public:
  NearestNeighborDescriptorIndex(const DescriptorMatrix& d,
                                 const DescriptorIndexOptions& o)
      : index_(d,
               o.backend == DescriptorIndexOptions::Backend::kBruteForce
                   ? NearestNeighborIndex::Method::kExact
                   : NearestNeighborIndex::Method::kKdTree,
               o.num_trees, o.num_checks, o.random_seed) {}
  std::vector<NearestTwo> Search(
      const DescriptorMatrix& queries) const override {
    return index_.Search(queries);
  }
  int size() const override { return index_.size(); }
  std::string name() const override {
    return index_.method() == NearestNeighborIndex::Method::kExact
               ? "bruteforce"
               : "kdtree";
  }

 private:
  NearestNeighborIndex index_;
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
  return std::make_unique<NearestNeighborDescriptorIndex>(descriptors, options);
}

}  // namespace scm
