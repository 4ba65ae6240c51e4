#pragma once

#include <memory>
#include <string>
#include <vector>

#include "common/features.h"

namespace scm {

// The two nearest model descriptors of one query descriptor.
struct NearestTwo {
  int first = -1;  // Row in the index, -1 when the index has < 2 rows.
  int second = -1;
  float first_d2 = 0;  // Squared Euclidean distances (uint8 units).
  float second_d2 = 0;
};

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

// Randomized kd-trees (FLANN, through OpenCV's bundled copy) or exact
// brute force (a dense matrix product, for evaluation and small models).
std::unique_ptr<DescriptorIndex> MakeDescriptorIndex(
    const DescriptorMatrix& descriptors, const DescriptorIndexOptions& options);

}  // namespace scm
