#pragma once

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/features.h"

namespace scm {

// The two nearest indexed descriptors of one query.
struct NearestTwo {
  int first = -1;  // Row in the index; -1 when it has fewer than two rows.
  int second = -1;
  float first_d2 = 0;  // Squared Euclidean distances (uint8 units).
  float second_d2 = 0;
};

// Nearest-neighbour search over 128-byte descriptors: the one place where
// FLANN (randomized kd-trees, through OpenCV's copy of it) and the exact
// dense-product search live. The builder matches image pairs with it, the
// detector matches frames against models.
class NearestNeighborIndex {
 public:
  // kPca: exact search over the descriptors' first pca_dims principal
  // components (of the indexed descriptors) finds pca_candidates
  // candidates, which are then ranked by their exact 128-dimensional
  // distance.
  //
  // kIvf: an inverted file over the same principal components: the rows
  // clustered by k-means into ivf_lists lists (0: about sqrt(rows)); a
  // query scans the ivf_probes lists whose centres are nearest for its
  // pca_candidates candidates, then ranked by their full distance. Its cost
  // grows with the square root of the rows, the PCA search's with the rows.
  enum class Method { kKdTree, kExact, kPca, kIvf };

  // num_trees and num_checks apply to kKdTree; seed fixes FLANN's random
  // tree construction.
  NearestNeighborIndex(const DescriptorMatrix& descriptors, Method method,
                       int num_trees = 4, int num_checks = 128,
                       unsigned seed = 0x5eed, int pca_dims = 32,
                       int pca_candidates = 8, int ivf_lists = 0,
                       int ivf_probes = 8);
  ~NearestNeighborIndex();
  NearestNeighborIndex(const NearestNeighborIndex&) = delete;
  NearestNeighborIndex& operator=(const NearestNeighborIndex&) = delete;

  // For each query row, its two nearest rows. With method kExact and
  // `nearest_query` given, also each indexed row's nearest query (-1 for
  // none), as a mutual check needs.
  std::vector<NearestTwo> Search(
      const DescriptorMatrix& queries,
      std::vector<int>* nearest_query = nullptr) const;

  // For each query row, its k nearest rows (k >= 1) ascending by squared
  // distance, as (d2, row) pairs: query q's are out[q * k, q * k + k),
  // padded with (FLT_MAX, -1) where the index has fewer rows (all of them
  // with fewer than two rows, as Search). kPca and kIvf draw
  // max(k, pca_candidates) candidates; kKdTree is approximate as Search.
  std::vector<std::pair<float, int>> SearchKnn(const DescriptorMatrix& queries,
                                               int k) const;

  int size() const { return rows_; }
  Method method() const { return method_; }

 private:
  struct Kd;
  // Search's stages, one block of n queries from row `start` each; `out`
  // holds the block's n results. SearchExactBlock also fills `best` (when
  // given) with each indexed row's nearest query in the block.
  void SearchPcaBlock(const DescriptorMatrix& queries, Eigen::Index start,
                      Eigen::Index n, NearestTwo* out) const;
  void SearchKdTreeBlock(const DescriptorMatrix& queries, Eigen::Index start,
                         Eigen::Index n, NearestTwo* out) const;
  void SearchExactBlock(const DescriptorMatrix& queries, Eigen::Index start,
                        Eigen::Index n, NearestTwo* out,
                        std::vector<std::pair<float, int>>* best) const;
  // kIvf: each query's k nearest of its candidates (out: n * k pairs).
  void SearchIvfBlock(const DescriptorMatrix& queries, Eigen::Index start,
                      Eigen::Index n, int k, std::pair<float, int>* out) const;
  // kKdTree's k nearest for one block.
  void SearchKnnKdTreeBlock(const DescriptorMatrix& queries, Eigen::Index start,
                            Eigen::Index n, int k,
                            std::pair<float, int>* out) const;
  // The construction's stages: the principal components of the
  // descriptors (kPca, kIvf; sets pca_rows_, pca_mean_, pca_basis_) and the
  // rows projected on them; kPca's 8-row blocks of pca_data_; kIvf's lists.
  Eigen::MatrixXf FitPca(const DescriptorMatrix& descriptors, int pca_dims);
  void BuildPcaBlocks();
  void BuildInvertedFile(const Eigen::MatrixXf& projected, int lists,
                         int probes, unsigned seed);
  // Queries per block of work: the inverted file reads each probed list
  // once for a block's queries that probe it, so it takes larger blocks.
  Eigen::Index QueryBlock() const;
  // SearchKnn's stage for one block (out: n * k pairs).
  void SearchKnnBlock(const DescriptorMatrix& queries, Eigen::Index start,
                      Eigen::Index n, int k, std::pair<float, int>* out) const;

  int rows_ = 0;
  Method method_;
  int num_checks_;
  Eigen::MatrixXf data_;   // kExact, kPca: descriptors as floats.
  Eigen::VectorXf norms_;  // kExact: squared norms.
  int pca_candidates_ = 8;
  Eigen::RowVectorXf pca_mean_;  // kPca: 1 x 128.
  Eigen::MatrixXf pca_basis_;    // kPca: 128 x pca_dims.
  Eigen::MatrixXf pca_data_;     // kPca: rows x pca_dims.
  Eigen::VectorXf pca_norms_;    // kPca: their squared norms.
  DescriptorMatrix pca_rows_;    // kPca: the descriptors, for re-ranking.
  // kPca: pca_data_ in blocks of 8 rows, component-major, and the norms
  // padded with +inf, for the 8-wide kernel.
  std::vector<float> pca_blocked_, pca_blocked_norms_;
  std::unique_ptr<Kd> kd_;
  struct Ivf;
  std::unique_ptr<Ivf> ivf_;
};

// The default search over `rows` indexed descriptors: exact among the
// first principal components up to `pca_max_rows` rows, kd-trees beyond
// (the detector's DescriptorIndexOptions::kAuto and the builder's
// self-detection, measured in docs/experiments.md).
constexpr int kAutoPcaMaxRows = 20000;
NearestNeighborIndex::Method AutoSearchMethod(
    long rows, long pca_max_rows = kAutoPcaMaxRows);

// A query matched to an indexed row.
struct DescriptorMatch {
  int query = 0;
  int row = 0;
};

// The distinctive matches of a search (one per query at most, in query
// order): Lowe's ratio test on the two nearest rows, first_d2 < max_ratio^2
// * second_d2, where two rows of the same point (point_of_row[row] equal)
// are no ambiguity. The detector matches frames to its models with it, and
// the builder predicts with it which points the detector will find.
std::vector<DescriptorMatch> DistinctiveMatches(
    const std::vector<NearestTwo>& nearest,
    const std::vector<int64_t>& point_of_row, double max_ratio);

// The distinctive matches of a k-nearest search (SearchKnn) over the
// descriptors of several objects (group_of_row: each row's object),
// the ratio test taken within each object, so that an alike object's
// descriptor (the same label on another box) does not make a match
// ambiguous for both. Per query: the object of its nearest row, and every
// other object whose nearest row is within share_ratio of the best
// distance (d_object * share_ratio <= d_best: alike objects, both get the
// match and their poses decide), each at its nearest row, when that row
// passes the ratio test against the object's nearest row of another
// point among the k (when the k hold none, against the k-th distance, a
// bound below it; with fewer than k rows in the index, no test). One
// match per query and object; queries in order.
std::vector<DescriptorMatch> DistinctiveMatchesPerGroup(
    const std::vector<std::pair<float, int>>& knn, int k,
    const std::vector<int64_t>& point_of_row,
    const std::vector<int>& group_of_row, double max_ratio, double share_ratio);

// The two nearest of each query of a k-nearest search (k >= 2), as Search
// gives them.
std::vector<NearestTwo> NearestTwoOfKnn(
    const std::vector<std::pair<float, int>>& knn, int k);

}  // namespace scm
