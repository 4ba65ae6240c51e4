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
//
// A rotated quantizer ("opq", the parametric solution of Ge, He, Ke, Sun,
// "Optimized product quantization", PAMI 2014) first centres a descriptor and
// rotates it onto the first `dims` principal components of the training
// rows, and slices those coordinates; the components are dealt to the slices
// so that each slice's product of variances is about the same (eigenvalue
// allocation). SIFT entries are correlated, so at 16 bytes this reconstructs
// the rows with about 20% less squared error than the plain slicing.
struct ProductQuantizer {
  int subspaces = 0;  // 0: no quantizer.
  int centroids = 0;  // Per subspace, 1..256.
  // The coordinates that are sliced: the 128 entries without a rotation,
  // else the first `dims` rotated coordinates (a multiple of subspaces).
  int dims = 128;
  // subspaces x centroids x slice_dims() bytes, subspace by subspace.
  // Without a rotation they are the descriptor entries. With one, byte b of
  // rotated coordinate r stands for (b - 128) * coordinate_scale[r].
  std::vector<uint8_t> codebook;
  // The rotation, empty without one. Rotated coordinate r of a descriptor x
  // is sum_j basis_scale[r] * basis[r * 128 + j] * (x[j] - mean[j]), and a
  // descriptor is decoded as mean + sum_r coordinate_r * basis row r
  // (scaled), rounded and clamped to 0..255.
  std::vector<float> mean;              // 128.
  std::vector<int8_t> basis;            // dims x 128.
  std::vector<float> basis_scale;       // dims.
  std::vector<float> coordinate_scale;  // dims.

  bool empty() const { return subspaces == 0; }
  bool rotated() const { return !mean.empty(); }
  int slice_dims() const { return subspaces > 0 ? dims / subspaces : 0; }
  const uint8_t* centroid(int subspace, int index) const {
    return codebook.data() +
           (static_cast<size_t>(subspace) * centroids + index) * slice_dims();
  }
  // Throws std::invalid_argument unless the shapes agree: without a
  // rotation, subspaces divides 128 and dims is 128; with one, dims is a
  // multiple of subspaces up to 128, the rotation has its sizes and its
  // values are finite and in range (mean 0..255, basis scales 0..1,
  // coordinate scales 0..100); centroids is in 1..256 and the codebook has
  // its size.
  void Check() const;
};

struct ProductQuantizerOptions {
  // The bytes per descriptor: 8, 16, 32 or 64 without a rotation, 1..32
  // with one.
  int subspaces = 32;
  int centroids = 256;
  // Rotate onto principal components first (above); each slice then holds
  // kRotatedSliceDims of them, so 4 x subspaces components are kept.
  bool rotate = false;
  // k-means runs on at most this many rows (an even sample of the input);
  // every row is encoded.
  int max_training_rows = 16384;
  int iterations = 12;  // Lloyd iterations after k-means++ seeding.
  uint32_t random_seed = 0x5eed;

  void Check() const;
};

// Principal components per slice of a rotated quantizer. Measured on the
// evaluation model (7,189 descriptors, 600 frames): at 16 bytes, keeping 64
// components (4 per slice) detected as well as keeping all 128 (8 per
// slice), with half the codebook.
constexpr int kRotatedSliceDims = 4;

// What scm-build uses unless told otherwise: rotated, 16 bytes ("opq16").
// Measured on two sets of 300 synthetic frames (docs/RESULTS.md, three
// codebook seeds each): 534 of 600 detected correctly against 540 with pq32
// and 531 with pq16, and a model of 1.8% of the raw features instead of
// 2.5% with pq32 on the benchmark turntable.
inline ProductQuantizerOptions DefaultModelQuantizer() {
  ProductQuantizerOptions o;
  o.subspaces = 16;
  o.rotate = true;
  return o;
}

// k-means per subspace (k-means++ seeding, Lloyd iterations, centroids
// rounded to uint8), after the principal component analysis when rotating.
// The result depends only on the rows and the options, not on the thread
// count. Without a rotation and with fewer rows than centroids the codebook
// has one centroid per row, so every row is reproduced exactly.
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
