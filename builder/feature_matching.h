#pragma once

#include <memory>
#include <vector>

#include <nlohmann/json.hpp>

#include "builder/colmap_database.h"
#include "common/features.h"

namespace scm {

// The project's own putative matching for structure-from-motion: exact
// (dense product) for small images, randomized kd-trees (OpenCV's FLANN) per
// image for large ones, Lowe's ratio test, a distance limit
// and a mutual (cross) check, the same criteria COLMAP's SIFT matcher uses.
// COLMAP then verifies the matches geometrically.
struct PairMatchingOptions {
  double max_ratio = 0.8;     // Lowe's ratio of best to second-best distance.
  double max_distance = 0.7;  // Unit-norm descriptor distance limit.
  bool cross_check = true;    // Keep only mutual nearest neighbours.
  int num_trees = 4;          // Randomized kd-trees per image.
  int num_checks = 64;        // Leaves visited per query.
  // Pairs with at most this many descriptor pairs (rows_a * rows_b) are
  // matched exactly by one dense product, which is faster there.
  double max_brute_force_products = 4e6;

  void Check() const;
  // Every field, in declaration order: the matching stage's record of these
  // options (stage_manifest.h), so a change to any of them reruns it.
  nlohmann::json Fingerprint() const;
};

// An approximate nearest-neighbour index over one image's descriptors.
class ImageDescriptorIndex {
 public:
  ImageDescriptorIndex(const DescriptorMatrix& descriptors,
                       const PairMatchingOptions& options);
  ~ImageDescriptorIndex();
  ImageDescriptorIndex(const ImageDescriptorIndex&) = delete;
  ImageDescriptorIndex& operator=(const ImageDescriptorIndex&) = delete;

  // For every query row: indices and squared float distances of the two
  // nearest descriptors (-1 when the image has fewer than two).
  void Search2(const DescriptorMatrix& queries, std::vector<int>* first,
               std::vector<int>* second, std::vector<float>* d_first,
               std::vector<float>* d_second) const;
  int size() const { return rows_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int rows_ = 0;
  PairMatchingOptions options_;
};

// Putative matches between images a and b (keypoint index pairs a -> b).
FeatureMatches MatchImagePair(const DescriptorMatrix& a,
                              const ImageDescriptorIndex& index_a,
                              const DescriptorMatrix& b,
                              const ImageDescriptorIndex& index_b,
                              const PairMatchingOptions& options);

}  // namespace scm
