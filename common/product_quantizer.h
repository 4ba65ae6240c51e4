#pragma once

#include <cstdint>
#include <vector>

#include "common/features.h"

namespace scm {

// Product quantization of 128-byte descriptors (Jegou, Douze, Schmid 2011):
// a descriptor is cut into `subspaces` equal slices, and each slice is stored
// as the index of its nearest centroid in that slice's own codebook. With 32
// subspaces of 256 centroids a descriptor takes 32 bytes instead of 128. The
// detector decodes the codes back into 128-byte rows when it loads a model
// and matches frames against those (asymmetric distance: the frame's
// descriptors are not quantized).
struct ProductQuantizer {
  int subspaces = 0;  // 0: no quantizer.
  int centroids = 0;  // Per subspace, 1..256.
  // subspaces x centroids x slice_dims() values, subspace by subspace.
  std::vector<uint8_t> codebook;

  bool empty() const { return subspaces == 0; }
  int slice_dims() const { return subspaces > 0 ? 128 / subspaces : 0; }
  const uint8_t* centroid(int subspace, int index) const {
    return codebook.data() +
           (static_cast<size_t>(subspace) * centroids + index) * slice_dims();
  }
  // Throws std::invalid_argument unless subspaces divides 128, centroids is
  // in 1..256 and the codebook has their size.
  void Check() const;
};

struct ProductQuantizerOptions {
  int subspaces = 32;  // 8, 16, 32 or 64: the bytes per descriptor.
  int centroids = 256;
  // k-means runs on at most this many rows (an even sample of the input);
  // every row is encoded.
  int max_training_rows = 16384;
  int iterations = 12;  // Lloyd iterations after k-means++ seeding.
  uint32_t seed = 0x5eed;

  void Check() const;
};

// k-means per subspace (k-means++ seeding, Lloyd iterations, centroids
// rounded to uint8). The result depends only on the rows and the options,
// not on the thread count. With fewer rows than centroids the codebook has
// one centroid per row, so every row is reproduced exactly.
ProductQuantizer TrainProductQuantizer(const DescriptorMatrix& rows,
                                       const ProductQuantizerOptions& options);

// Codes, rows x subspaces bytes: each slice's nearest centroid (squared
// Euclidean distance; ties to the lower index).
std::vector<uint8_t> EncodeDescriptors(const ProductQuantizer& quantizer,
                                       const DescriptorMatrix& rows);

// Rows x 128 descriptors from `num_rows` x subspaces codes. Throws
// std::invalid_argument for a code outside the codebook.
DescriptorMatrix DecodeDescriptors(const ProductQuantizer& quantizer,
                                   const uint8_t* codes, size_t num_rows);

}  // namespace scm
