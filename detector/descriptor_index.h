#pragma once

#include <memory>
#include <string>
#include <vector>

#include "common/features.h"
#include "common/nearest_neighbors.h"

namespace scm {

// Nearest-neighbour search over the representative descriptors of all loaded
// models, behind one interface so a backend can be swapped.
class DescriptorIndex {
 public:
  virtual ~DescriptorIndex() = default;
  // For each query row, its two nearest rows of the index.
  virtual std::vector<NearestTwo> Search(
      const DescriptorMatrix& queries) const = 0;
  // For each query row, its k nearest rows, ascending (NearestNeighborIndex
  // ::SearchKnn's layout).
  virtual std::vector<std::pair<float, int>> SearchKnn(
      const DescriptorMatrix& queries, int k) const = 0;
  virtual int size() const = 0;
  virtual std::string name() const = 0;
};

struct DescriptorIndexOptions {
  // kPca: exact search among the first pca_dims principal components, the
  // pca_candidates nearest ranked by their full distance (its cost grows
  // with the index size, a kd-tree's hardly). kAuto: kPca up to
  // auto_pca_max_rows indexed descriptors, kKdTree beyond (kIvf when the
  // Detector holds several models). Measured on the
  // demo model (5,303 descriptors, 2,704 queries per frame): PCA 27-30 ms
  // per frame and every match that passes the ratio test exactly, against
  // 59-74 ms and 98.4% for the kd-trees (docs/RESULTS.md).
  // kIvf: an inverted file over the same principal components (k-means
  // lists, ivf_probes of them scanned per query; nearest_neighbors.h).
  enum class Backend { kAuto, kKdTree, kBruteForce, kPca, kIvf };
  Backend backend = Backend::kAuto;
  int num_trees = 4;     // Randomized kd-trees (FLANN).
  int num_checks = 128;  // Leaves visited per query (FLANN).
  int pca_dims = 32;
  int pca_candidates = 8;
  int ivf_lists = 0;  // 0: about sqrt(descriptors).
  int ivf_probes = 8;
  int auto_pca_max_rows = kAutoPcaMaxRows;
  uint32_t random_seed = 0x5eed;  // FLANN's random tree construction.

  void Check() const;
};

// Randomized kd-trees (FLANN), exact brute force (a dense matrix product,
// for evaluation) or the PCA search, all from common/nearest_neighbors.h.
std::unique_ptr<DescriptorIndex> MakeDescriptorIndex(
    const DescriptorMatrix& descriptors, const DescriptorIndexOptions& options);

}  // namespace scm
