#pragma once

// Image retrieval for loop closure: which images of a set look alike. Up to
// max_matching_images images, by matching: each pair of images is matched
// on a sample of their descriptors, and the ratio-test matches counted. For
// larger sets, by a visual vocabulary (k-means over a sample of the set's
// own SIFT descriptors) and tf-idf weighted word histograms compared by
// cosine (n^2 sample matchings grow too slow there).
// Long sets are matched in a sequential window; retrieval adds the pairs
// the window misses: where a turntable ring closes, between the rings of
// several camera elevations, where a walk-around comes back.

#include <cstdint>
#include <vector>

#include "common/features.h"

namespace scm {

struct RetrievalOptions {
  // Sets of at most this many images are ranked by sampled matching.
  int max_matching_images = 300;
  int matching_descriptors = 256;   // Sampled per image for matching.
  int num_words = 512;              // Vocabulary size.
  int train_descriptors = 16000;    // Sampled over the set for k-means.
  int descriptors_per_image = 800;  // Sampled per image for its histogram.
  int iterations = 8;               // Lloyd iterations.
  uint32_t random_seed = 0x5eed;    // Sampling and initial centres.

  void Check() const;
};

struct SimilarImages {
  // For each image, the other images by decreasing similarity (all of
  // them), and the similarities alongside: ratio-test matches between the
  // two samples (both directions), or the vocabulary histograms' cosine.
  std::vector<std::vector<int>> ranked;
  std::vector<std::vector<float>> similarity;
  int num_words = 0;  // Of the vocabulary actually built (<= num_words);
                      // 0 when ranked by matching.
};

// Ranks every image's neighbours. Images without descriptors rank the
// others in index order with similarity 0. Deterministic for a seed.
SimilarImages RankSimilarImages(const std::vector<DescriptorMatrix>& images,
                                const RetrievalOptions& options);

}  // namespace scm
