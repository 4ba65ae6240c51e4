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
  virtual int size() const = 0;
  virtual std::string name() const = 0;
};

struct DescriptorIndexOptions {
  enum class Backend { kKdTree, kBruteForce };
  Backend backend = Backend::kKdTree;
  int num_trees = 4;     // Randomized kd-trees (FLANN).
  int num_checks = 128;  // Leaves visited per query (FLANN).
  uint32_t random_seed = 0x5eed;

  void Check() const;
};

// Randomized kd-trees (FLANN) or exact brute force (a dense matrix
// product, for evaluation and small models), both from
// common/nearest_neighbors.h.
std::unique_ptr<DescriptorIndex> MakeDescriptorIndex(
    const DescriptorMatrix& descriptors, const DescriptorIndexOptions& options);

}  // namespace scm
