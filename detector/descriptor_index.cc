#include "detector/descriptor_index.h"

#include <stdexcept>

#include "common/nearest_neighbors.h"
#include "common/options_check.h"

namespace scm {
namespace {

NearestNeighborIndex::Method ChooseMethod(const DescriptorMatrix& d,
                                          const DescriptorIndexOptions& o) {
  using Backend = DescriptorIndexOptions::Backend;
  switch (o.backend) {
    case Backend::kBruteForce:
      return NearestNeighborIndex::Method::kExact;
    case Backend::kKdTree:
      return NearestNeighborIndex::Method::kKdTree;
    case Backend::kPca:
      return NearestNeighborIndex::Method::kPca;
    case Backend::kIvf:
      return NearestNeighborIndex::Method::kIvf;
    case Backend::kAuto:
      break;
  }
  return AutoSearchMethod(d.rows(), o.auto_pca_max_rows);
}

class NearestNeighborDescriptorIndex : public DescriptorIndex {
 public:
  NearestNeighborDescriptorIndex(const DescriptorMatrix& d,
                                 const DescriptorIndexOptions& o)
      : index_(d, ChooseMethod(d, o), o.num_trees, o.num_checks, o.random_seed,
               o.pca_dims, o.pca_candidates, o.ivf_lists, o.ivf_probes) {}
  std::vector<NearestTwo> Search(
      const DescriptorMatrix& queries) const override {
    return index_.Search(queries);
  }
  std::vector<std::pair<float, int>> SearchKnn(const DescriptorMatrix& queries,
                                               int k) const override {
    return index_.SearchKnn(queries, k);
  }
  int size() const override { return index_.size(); }
  std::string name() const override {
    switch (index_.method()) {
      case NearestNeighborIndex::Method::kExact:
        return "bruteforce";
      case NearestNeighborIndex::Method::kPca:
        return "pca";
      case NearestNeighborIndex::Method::kIvf:
        return "ivf";
      default:
        return "kdtree";
    }
  }

 private:
  NearestNeighborIndex index_;
};

}  // namespace

void DescriptorIndexOptions::Check() const {
  const char* s = "descriptor index";
  RequireOption(num_trees >= 1, s, "num_trees", num_trees, ">= 1");
  RequireOption(num_checks >= 1, s, "num_checks", num_checks, ">= 1");
  RequireOption(pca_dims >= 1 && pca_dims <= 128, s, "pca_dims", pca_dims,
                "in [1, 128]");
  RequireOption(pca_candidates >= 2, s, "pca_candidates", pca_candidates,
                ">= 2");
  RequireOption(ivf_lists >= 0, s, "ivf_lists", ivf_lists, ">= 0");
  RequireOption(ivf_probes >= 1, s, "ivf_probes", ivf_probes, ">= 1");
  RequireOption(auto_pca_max_rows >= 0, s, "auto_pca_max_rows",
                auto_pca_max_rows, ">= 0");
}

std::unique_ptr<DescriptorIndex> MakeDescriptorIndex(
    const DescriptorMatrix& descriptors,
    const DescriptorIndexOptions& options) {
  options.Check();
  return std::make_unique<NearestNeighborDescriptorIndex>(descriptors, options);
}

}  // namespace scm
